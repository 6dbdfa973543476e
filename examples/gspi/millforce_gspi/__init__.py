"""A gain-scheduled PI force controller for millforce, as a plugin of its own (docs/controllers.md).

The law. The slide command u (µm) drives the measured mean force F (N) through the process gain g = dF/du
(N/µm) and, to first order, one lag T1: the slide's (``lag_s``: the guide's time constant and dead time)
plus the revolution mean's (half a revolution, (N − 1)/2 samples, told by ``set_revolution``). The PI

    u(k) = u(k−1) + K·(e(k) − a·e(k−1)),   e = F_ref − F,   a = exp(−Ts/T1),   K = (1 − p)/((1 − a)·ĝ)

puts its zero on the lag (a pole-zero cancellation) and its gain on the estimate ĝ of g, so that on the
first-order plant F(k+1) = a·F(k) + (1 − a)·(g·u(k) + c) with ĝ = g the closed loop is exactly

    F/F_ref = (1 − p)·q⁻¹ / (1 − p·q⁻¹),   p = exp(−Ts/``tcl_s``):

a step of the reference reaches 1 − p^n of its size n samples after it, whatever g is: the schedule
keeps the dynamics as the process gain changes (a fixed-gain integral controller's change with g).

The estimate. ĝ is the slope of F over v, the command through the same first-order lag
(v(k+1) = a·v(k) + (1 − a)·u(k); then F = g·v + c on that plant), by instrumental variables: the
instrument z is the reference through the designed closed loop (from the first reference on), and
ĝ = cov(z, F)/cov(z, v) over an exponential memory of ``memory_s``. The instrument moves only with the
reference, so noise and disturbances (a depth step, a harder zone), which it does not see, do not bias
ĝ, and without a reference change ĝ stays where it is (no drift), as it does out of the cut
(F < MIN_FORCE_N): ĝ learns from set-point changes only, and a change of the process gain (a deeper cut)
shows in it at the next one. It starts from ``ghat0_n_per_um`` (or a taught model's gain) and is kept
within a factor SPAN of it. The command is clamped to the interval the simulator sets (anti-windup: the
recursion continues from the clamped command).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

from controller import ForceController, Tunable, Tuning
from controller.control.interface import AT_ACTIVE, AT_GAIN, AT_OFFSET

__all__ = ["GainScheduledPI"]

SPAN = 20.0  # ĝ stays within [ĝ0 / SPAN, ĝ0 · SPAN]
# ĝ is updated once the instrument has moved: its variance over the memory above MIN_STD_N². It starts at
# the reference and follows only the reference, so nothing but a reference change moves it
MIN_STD_N = 0.01
MIN_FORCE_N = 0.5  # below this force the tool is out of the cut (g = 0 there): ĝ is not updated


class GainScheduledPI(ForceController):
    """gain-scheduled PI: the PI zero on the slide's lag, its gain on the estimated process gain."""

    name: ClassVar[str] = "gs-pi"
    label: ClassVar[str] = ("gs-pi: PI with its zero on the slide's lag and its gain scheduled on the "
                            "process gain estimated by instrumental variables (example plugin)")  # fmt: skip
    tunables: ClassVar[tuple[Tunable, ...]] = (
        Tunable("tcl_s", 0.02, lo=0.002, hi=1.0, unit="s",
                description="time constant of the closed loop the PI is designed for"),
        Tunable("lag_s", 0.006, lo=0.0, hi=0.2, unit="s",
                description="the slide's lag the PI zero cancels (guide and dead time), besides half a "
                            "spindle revolution of the revolution mean"),
        Tunable("ghat0_n_per_um", 0.02, lo=1e-4, hi=10.0, unit="N/µm",
                description="process gain the schedule starts from"),
        Tunable("memory_s", 2.0, lo=0.05, hi=60.0, unit="s", description="memory of the gain estimate"),
    )  # fmt: skip

    def __init__(self, tuning: Tuning, ts_s: float) -> None:
        super().__init__(tuning, ts_s)
        self.samples_per_rev = 1.0
        self.params: dict[str, float] = {t.name: float(t.default) for t in self.tunables}
        self.lo_um, self.hi_um = -tuning.travel_um, tuning.travel_um
        self.start_gain: float | None = None  # a taught model's gain, for the next reset
        self._derive()
        self.reset()

    # -- tuning --------------------------------------------------------------------------------
    def set_params(self, params: Mapping[str, float]) -> None:
        self.params.update(params)
        self._derive()

    def set_revolution(self, samples_per_rev: float) -> None:
        self.samples_per_rev = samples_per_rev
        self._derive()

    def set_limits(self, lo_um: float, hi_um: float) -> None:
        self.lo_um, self.hi_um = lo_um, hi_um

    def _derive(self) -> None:
        ts = self.ts_s
        lag = self.params["lag_s"] + max(0.0, self.samples_per_rev - 1.0) / 2.0 * ts
        self.a = math.exp(-ts / lag) if lag > 0.0 else 0.0
        self.p = math.exp(-ts / self.params["tcl_s"])
        self.lam = math.exp(-ts / self.params["memory_s"])
        g0 = self.params["ghat0_n_per_um"]
        self.g_lo, self.g_hi = g0 / SPAN, g0 * SPAN

    def gains(self) -> tuple[float, float]:
        """(Kp µm/N, Ki µm/(N·s)) of the PI at the present ĝ: u = Kp·e + Ki·∫e dt."""
        k = (1.0 - self.p) / ((1.0 - self.a) * self.ghat)
        return self.a * k, (1.0 - self.a) * k / self.ts_s

    # -- the loop ------------------------------------------------------------------------------
    def reset(self, start_um: float = 0.0) -> None:
        self.k = 0
        self.u = min(max(start_um, self.lo_um), self.hi_um)
        self.v = self.u  # the model's filtered command, at rest at the start
        self.e_prev = math.nan
        self.z = math.nan  # the instrument: the reference through the designed closed loop
        g0 = self.params["ghat0_n_per_um"] if self.start_gain is None else self.start_gain
        self.ghat = min(max(g0, self.g_lo), self.g_hi)
        self.mean_z = self.mean_v = self.mean_f = 0.0
        self.c_zf = self.c_zv = self.c_zz = 0.0
        self.n_seen = 0

    def step(self, force_n: float, reference_n: float) -> float:
        self.k += 1
        if not math.isfinite(force_n):  # no valid measurement: hold
            return self.u
        if not math.isfinite(self.z):
            self.z = reference_n  # noise-free: the measured force never enters the instrument
        self._estimate(force_n)
        e = reference_n - force_n
        de = e - self.a * (self.e_prev if math.isfinite(self.e_prev) else e)
        k_gain = (1.0 - self.p) / ((1.0 - self.a) * self.ghat)
        u = self.u + k_gain * de
        self.u = min(max(u, self.lo_um), self.hi_um)
        self.e_prev = e
        self.v = self.a * self.v + (1.0 - self.a) * self.u
        self.z = self.p * self.z + (1.0 - self.p) * reference_n
        return self.u

    def _estimate(self, force_n: float) -> None:
        """One exponentially weighted update of cov(z, F), cov(z, v), var(z) (deviations from the running
        means, the weights' sum cancelling in the ratio); ĝ = cov(z, F) / cov(z, v)."""
        lam, w = self.lam, 1.0 - self.lam
        if self.n_seen == 0:
            self.mean_z, self.mean_v, self.mean_f = self.z, self.v, force_n
        self.n_seen += 1
        dz, dv, df = self.z - self.mean_z, self.v - self.mean_v, force_n - self.mean_f
        self.c_zf = lam * (self.c_zf + w * dz * df)
        self.c_zv = lam * (self.c_zv + w * dz * dv)
        self.c_zz = lam * (self.c_zz + w * dz * dz)
        self.mean_z += w * dz
        self.mean_v += w * dv
        self.mean_f += w * df
        if self.c_zz > MIN_STD_N * MIN_STD_N and self.c_zv != 0.0 and force_n > MIN_FORCE_N:
            self.ghat = min(max(self.c_zf / self.c_zv, self.g_lo), self.g_hi)

    # -- a model to start from, and what it knows -------------------------------------------------
    def gain_estimate_n_per_um(self) -> float:
        return self.ghat

    def offset_estimate_n(self) -> float:
        return self.mean_f - self.ghat * self.mean_v if self.n_seen else math.nan

    def start_from_gain(self, gain_n_per_um: float) -> bool:
        self.start_gain = gain_n_per_um
        return True

    def fill_estimates(self, out: list[float], at: int) -> None:
        super().fill_estimates(out, at)
        out[at + AT_ACTIVE] = 0.0
        out[at + AT_GAIN] = self.ghat
        out[at + AT_OFFSET] = self.offset_estimate_n()

    def describe(self) -> dict[str, Any]:
        """The design now: ĝ, the lag's pole a, the closed-loop pole p and the PI gains."""
        kp, ki = self.gains()
        return {"ghat_n_per_um": self.ghat, "a": self.a, "p": self.p, "kp_um_per_n": kp, "ki_um_per_ns": ki}
