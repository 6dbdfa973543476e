"""The adaptive force controller on the known plant structure: estimate only what is unknown.

The guide's dynamics and the mean per revolution are known (:mod:`controller.known_plant`), so the
command history is filtered through them, x = B1/A1·u (µm, the slide position as the revolution mean
sees it), and the force is modelled as F(k) = g·x(k) + c: g the process gain dF/dy (N/µm), c an offset
(N). θ = [g, c] in that order everywhere. Per sample k, with F(k) just measured (+ force, u + towards
the material):

1. x(k) = α·x(k−1) + Σ b1_i u(k−i) (A1 = 1 − α q⁻¹) from the *applied* (clamped) commands;
2. a two-state recursive estimator of θ with random-walk drift, P += Q, Q = diag((q_g·ĝ)², (q_c·F)²) (the
   gain drifts by a fraction q_g of itself per sample, the offset by a fraction q_c of the force), then
   the instrumental-variable update with regressor φ = [x, 1] and instrument ζ = [z, 1],
   z = Am_r(1)/Am_r·F_ref (the reference model of ωn, ξ) started at the first force (the response the
   design promises, noise-free):
   K = Pζ/(σ² + φᵀPζ), θ += K·(F − φᵀθ), P −= K·φᵀP. With ζ = φ (``instrumental`` false) this is the
   Kalman filter of a random-walk θ, i.e. least squares. In closed loop the noise of F reaches x through
   the controller, so least squares follows that correlation where the plant gives little excitation;
   the instrument is uncorrelated with the noise. Without excitation (a constant reference) it carries
   no information and the estimate stays where it is (measurements: docs/adaptive.md). ĝ is projected
   onto [g_min, g_max] (a rejection);
3. u(k) = (T·z(k) − T1·ĉ − Σ s1_j (F(k−j) − ĉ)) / ĝ − Σ_{i≥1} r_i u(k−i), slew limited and clamped to
   [lo, hi]; the clamped value re-enters the R recursion (Åström–Wittenmark anti-windup with A0 = 1).
   T = Am/B1(1) with Am the regulation polynomial (ωn_reg, ξ_reg) and T1 = T(1); z, the reference
   model's output, is the set-point response the design promises (ωn, ξ): two degrees of freedom.

R, S1, T1 come from :func:`controller.known_plant.design_known` (off the hot path: when ωn, ξ,
ωn_reg, ξ_reg, the integral flag or the revolution change). R does not depend on ĝ: per sample only
the estimator and a division run. Input hygiene as in :mod:`controller.adaptive`: a non-finite force
holds the last command and suspends the estimator and the S part until it has left the F history; a
non-finite estimate is re-initialised (event ``estimator_fault``).
"""

from __future__ import annotations

import math
from typing import Final

from .known_plant import design_known, known_plant
from .poles import am_at_one, desired_poles
from .safety import held_within
from .tuning import Tuning

_P_GAIN0_REL: Final = 1.0  # initial standard deviation of ĝ relative to ĝ0
_P_OFFSET0_N: Final = 10.0  # initial standard deviation of ĉ (N)


def _design_key(t: Tuning) -> tuple[float, float, float, float, bool]:
    """The tunables R, S1, T and the reference model depend on."""
    return (t.wn_rad_s, t.xi, t.wn_reg_rad_s, t.xi_reg, t.integral)


class GainAdaptiveController:
    """Adaptive RST control of F = g·B1/A1·u + c with B1/A1 known. ``tau_mag_s``, ``dead_steps``: the
    guide's time constant (s) and dead time (samples); ``samples_per_rev``: the revolution window."""

    def __init__(self, tuning: Tuning, ts_s: float, *, tau_mag_s: float, dead_steps: int,
                 samples_per_rev: float, adapt: bool = True) -> None:  # fmt: skip
        self.ts_s = ts_s
        self.tau_mag_s = tau_mag_s
        self.dead_steps = dead_steps
        self.samples_per_rev = samples_per_rev
        self.adapt = adapt
        self.events: list[tuple[int, str, str]] = []
        self.tuning = tuning
        self.lo_um = -tuning.travel_um
        self.hi_um = tuning.travel_um
        self.gain0 = tuning.gain0_n_per_um
        self.offset0: float = math.nan  # NaN: taken from the first sample
        self.r: list[float] = [1.0]
        self.s1: list[float] = [0.0]
        self.b1: list[float] = [0.0]
        # the coefficients after the first: the per-sample sums run over them zipped with the history
        self._r_tail: list[float] = []
        self._s1_tail: list[float] = []
        self._b1_tail: list[float] = []
        self.t1 = 0.0
        self._alpha = 0.0
        self._m1 = self._m2 = self._am1 = 0.0  # the reference model Am_r (ωn, ξ)
        self._p1 = self._p2 = self._ty = 0.0  # the regulation polynomial Am (ωn_reg, ξ_reg); 1/B1(1)
        self._z1 = self._z2 = 0.0
        self.u_hist: list[float] = []
        self.f_hist: list[float] = []
        self._apply_tuning(tuning)
        self._redesign()
        self.reset()

    # -- configuration -------------------------------------------------------------------------
    def _apply_tuning(self, t: Tuning) -> None:
        self._slew_um = t.slew_um
        self._q_gain = t.gain_drift
        self._q_offset = t.offset_drift
        self._noise_var = t.force_noise_n * t.force_noise_n
        self._gmin = t.gain_min_n_per_um
        self._gmax = t.gain_max_n_per_um
        self._dead_zone = t.dead_zone_n
        self._instrumental = t.instrumental

    def _redesign(self) -> None:
        t = self.tuning
        a1, b1 = known_plant(self.tau_mag_s, self.dead_steps, self.ts_s, self.samples_per_rev)
        m1, m2 = desired_poles(t.wn_rad_s, t.xi, self.ts_s)
        self._m1, self._m2 = m1, m2
        self._am1 = am_at_one(t.wn_rad_s, t.xi, self.ts_s)
        p1, p2 = desired_poles(t.wn_reg_rad_s, t.xi_reg, self.ts_s)
        self._p1, self._p2 = p1, p2
        pa1 = am_at_one(t.wn_reg_rad_s, t.xi_reg, self.ts_s)
        des = design_known(a1, b1, p1, p2, integral=t.integral, am1=pa1, reference=(m1, m2, self._am1))
        self._ty = 1.0 / float(sum(b1))
        self.design = des
        self.r = [float(v) for v in des.r]
        self.s1 = [float(v) for v in des.s1]
        self.b1 = [float(v) for v in b1]
        self._r_tail = self.r[1:]
        self._s1_tail = self.s1[1:]
        self._b1_tail = self.b1[1:]
        self._alpha = -float(a1[1])
        self.t1 = des.t1
        # a running controller keeps its past; a longer history is extended with its oldest value
        n = max(len(self.r), len(self.b1))
        if self.u_hist and len(self.u_hist) != n:
            self.u_hist = (self.u_hist + [self.u_hist[-1]] * n)[:n]
        ns = len(self.s1)
        if self.f_hist and len(self.f_hist) != ns:
            self.f_hist = (self.f_hist + [self.f_hist[-1]] * ns)[:ns]

    def set_tuning(self, tuning: Tuning) -> None:
        """Apply new tunables between samples (a new ωn, ξ, ωn_reg, ξ_reg or integral flag redesigns)."""
        old = self.tuning
        self.tuning = tuning
        self._apply_tuning(tuning)
        if _design_key(tuning) != _design_key(old):
            self._redesign()
        if tuning.travel_um != old.travel_um:
            self.set_limits(-tuning.travel_um, tuning.travel_um)

    def set_limits(self, lo_um: float, hi_um: float) -> None:
        """The clamp interval of the command from the next sample (µm, lo ≤ hi)."""
        if not (lo_um <= hi_um):
            raise ValueError(f"need lo_um ≤ hi_um, got {lo_um}, {hi_um}")
        self.lo_um = lo_um
        self.hi_um = hi_um

    def set_revolution(self, samples_per_rev: float) -> None:
        """A new spindle speed: the revolution window M, and so B1 and R, S1, change."""
        if samples_per_rev != self.samples_per_rev:
            self.samples_per_rev = samples_per_rev
            self._redesign()

    def set_initial_model(self, gain_n_per_um: float, offset_n: float = math.nan) -> None:
        """θ0 for the next :meth:`reset` (a taught-in model); a NaN offset is taken from the first
        sample."""
        if not (math.isfinite(gain_n_per_um) and gain_n_per_um > 0):
            raise ValueError(f"gain_n_per_um must be finite and > 0, got {gain_n_per_um}")
        self.gain0 = gain_n_per_um
        self.offset0 = offset_n

    # -- state ---------------------------------------------------------------------------------
    def reset(self, start_um: float = 0.0) -> None:
        self.k = 0
        self.u_hist = [start_um] * max(len(self.r), len(self.b1))  # u(k−1), u(k−2), …, newest first
        self.f_hist = [math.nan] * len(self.s1)  # F(k−1), … (only the S part reads them)
        self._started = False
        self._hold = 0
        self.x_um = start_um
        self.rejections = 0
        self.guard_ok = True
        self._reset_estimator()

    def _reset_estimator(self) -> None:
        g0 = self.gain0
        self.g = g0
        self.c = self.offset0
        self.p00 = (_P_GAIN0_REL * g0) ** 2
        self.p01 = self.p10 = 0.0
        self.p11 = _P_OFFSET0_N**2

    # -- the step ------------------------------------------------------------------------------
    def step(self, force_n: float, reference_n: float) -> float:
        """Measured F(k) and reference F_ref(k) in, clamped slide command u(k) out (µm)."""
        u_hist = self.u_hist
        x = self._alpha * self.x_um  # x(k) = α x(k−1) + Σ b1_i u(k−i): A1 = 1 − α q⁻¹
        # zip without strict=: the history may be longer than a tail, and mypyc compiles only a zip of
        # positional arguments into an index loop
        for b, v in zip(self._b1_tail, u_hist):  # noqa: B905 (b1_i, u(k−i) for i = 1, 2, …)
            x += b * v
        self.x_um = x
        if not self._started:
            self._started = True
            if force_n - force_n == 0.0:
                if self.c - self.c != 0.0:  # offset from the first sample: F = ĝ·x + c
                    self.c = force_n - self.g * x
                for j in range(len(self.f_hist)):
                    self.f_hist[j] = force_n
                self._z1 = self._z2 = force_n
        if self.c - self.c != 0.0:
            self.c = 0.0 if force_n - force_n != 0.0 else force_n - self.g * x
        f_hist = self.f_hist
        if force_n - force_n != 0.0:  # NaN or inf: hold, and keep it out of the F history
            self._hold = len(f_hist)
            u = u_hist[0]
        elif self._hold:
            self._hold -= 1
            u = u_hist[0]
        else:
            # instrument: the reference through Am(1)/Am, started at the first force: noise-free, so the
            # estimate is not biased by the noise the loop feeds back into x (closed-loop identification)
            z1 = self._z1
            z2 = self._z2
            z = self._am1 * reference_n - self._m1 * z1 - self._m2 * z2
            self._z2 = z1
            self._z1 = z
            if self.adapt:
                self._estimate(x, force_n, z if self._instrumental else x)
            g = self.g
            c = self.c
            # T·z − T(1)·ĉ with T = Am/B1(1), written around Am(1) = T1·B1(1) so that it keeps full
            # precision when z is steady (1 + p1 + p2 is a difference of numbers near 2)
            acc = self.t1 * (z - c) - self._ty * (self._p1 * (z - z1) + self._p2 * (z - z2)) \
                - self.s1[0] * (force_n - c)
            for s, f in zip(self._s1_tail, f_hist):  # noqa: B905 (s1_j, F(k−j) for j = 1, 2, …)
                acc -= s * (f - c)
            acc /= g
            for a, v in zip(self._r_tail, u_hist):  # noqa: B905 (r_i, u(k−i) for i = 1, 2, …)
                acc -= a * v
            u = acc
            prev = u_hist[0]
            slew = self._slew_um
            u = prev + slew if u > prev + slew else prev - slew if u < prev - slew else u
        u = held_within(u, u_hist[0], self.lo_um, self.hi_um)
        u_hist.pop()
        u_hist.insert(0, u)
        if f_hist:
            f_hist.pop()
            f_hist.insert(0, force_n)
        self.k += 1
        return u

    def _estimate(self, x: float, force_n: float, v: float) -> None:
        """One update with regressor φ = [x, 1] and instrument ζ = [v, 1] (v = x: least squares)."""
        g = self.g
        q = self._q_gain * g
        p00 = self.p00 + q * q
        p01 = self.p01
        p10 = self.p10
        qc = self._q_offset * force_n
        p11 = self.p11 + qc * qc
        e = force_n - g * x - self.c
        if abs(e) <= self._dead_zone:  # no information beyond the noise: only the drift grows P
            self.p00, self.p11 = p00, p11
            return
        h0 = p00 * v + p01  # P ζ
        h1 = p10 * v + p11
        w0 = x * p00 + p10  # φᵀ P
        w1 = x * p01 + p11
        s = self._noise_var + x * h0 + h1
        k0 = h0 / s
        k1 = h1 / s
        g += k0 * e
        c = self.c + k1 * e
        self.p00 = p00 - k0 * w0
        self.p01 = p01 - k0 * w1
        self.p10 = p10 - k1 * w0
        self.p11 = p11 - k1 * w1
        p_sum = self.p00 + self.p01 + self.p10 + self.p11
        if not (g - g == 0.0 and c - c == 0.0 and p_sum - p_sum == 0.0):  # x − x = 0: x finite
            self.events.append((self.k, "estimator_fault", "non-finite estimate, re-initialised"))
            self._reset_estimator()
            self.c = force_n - self.g * x
            return
        ok = True
        if g < self._gmin:
            g = self._gmin
            ok = False
        elif g > self._gmax:
            g = self._gmax
            ok = False
        if not ok:
            self.rejections += 1
        self.guard_ok = ok
        self.g = g
        self.c = c

    # -- introspection (not on the hot path) ---------------------------------------------------
    @property
    def theta(self) -> list[float]:
        """[ĝ (N/µm), ĉ (N)]."""
        return [self.g, self.c]
