"""Stability lobes of regenerative milling: the zero-order solution and semi-discretisation.

Model (straight flutes, the machine model's conventions, see :mod:`controller.plant.cutting`): tooth j at
immersion angle φ_j(t) = Ω t + 2πj/N (from the feed-normal Y axis in the sense of rotation, Ω = 2πn/60)
cuts the chip h_j = [Δx sin φ_j + Δy cos φ_j] g(φ_j) of the surface the previous tooth left, Δq = q(t) −
q(t − τ), τ = 60/(nN) the tooth period, g = 1 inside the engagement [φ_st, φ_ex] (up milling [0, φ_e],
down milling [π − φ_e, π], φ_e = arccos(1 − 2a_e/D)). Its forces F_t = K_t a_p h, F_r = K_n a_p h,
resolved like the machine model (F_x = −F_t cos φ − F_r sin φ, F_y = F_t sin φ − F_r cos φ), give the
delayed differential equation of the tool point (modes of :class:`controller.plant.structure.ModalStructure`)

    F(t) = −a_p H(t) (q(t) − q(t − τ)),   H(t) = Σ_j g(φ_j) [[s(K_t c + K_n s), c(K_t c + K_n s)],
                                                               [−s(K_t s − K_n c), −c(K_t s − K_n c)]]

(s = sin φ_j, c = cos φ_j; H in N/m², a_p in m, q in m). This is the equation of Insperger & Stépán's
milling examples (T. Insperger, G. Stépán, Int. J. Numer. Meth. Engng 55 (2002) 503–518 and 61 (2004)
117–141: for one mode in X their h(t) = Σ g sin φ (K_t cos φ + K_n sin φ) is H_xx).

Zero-order approximation (Y. Altintas, E. Budak, CIRP Annals 44 (1995) 357–362): H(t) is replaced by
its mean over the tooth period H₀ = N/(2π) ∫ H dφ, so q = G(iω_c) F with the receptance matrix
G = diag(G_x, G_y) gives det(I + a_p (1 − e^{−iω_cτ}) H₀ G) = 0. With λ an eigenvalue of H₀ G(iω_c), a real
a_p requires ω_c τ = π + 2 arg λ (mod 2π) and then (1 − e^{−iω_cτ}) λ = 2 Re λ, i.e.

    a_lim = −1 / (2 Re λ)   (Re λ < 0),   n_k = 60 ω_c / (N (ε + 2πk)),  ε = (π + 2 arg λ) mod 2π.

For one mode in one direction λ = h₀ G(iω_c) with h₀ the direction's entry of H₀, so the lowest limit
over all speeds is a_lim,min = −1/(2 h₀ min Re G) = 2kζ(1 + ζ)/h₀ when h₀ > 0 (min Re G =
−1/(4kζ(1 + ζ)) at ω = ω_n √(1 + 2ζ)) and 1/(2 |h₀| max Re G) = 2kζ(1 − ζ)/|h₀| when h₀ < 0 (max Re G =
1/(4kζ(1 − ζ)) at ω = ω_n √(1 − 2ζ)).

Semi-discretisation (Insperger & Stépán 2002, 2004): in modal coordinates u (state z = (u, u̇)) the
equation is ż = (A₀ + a_p C(t)) z + a_p D(t) u(t − τ). The tooth period is cut into m steps Δt = τ/m;
on each step C and D are replaced by their means (exact integrals of H over the step's angles) and the
delayed u by the straight line through its two neighbouring samples; the step's solution is exact
(one matrix exponential of the augmented system). The map from (z_i, u_{i−1}, …, u_{i−m}) over one
tooth period is the monodromy matrix; the cut is stable when its spectral radius is < 1. A critical
multiplier on the negative real axis is a flip (period doubling) boundary; complex ones are Hopf
(secondary Hopf) boundaries. Unlike the zero-order solution, this follows the time-periodic H(t) and
finds the flip lobes of low radial immersion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ..params import CuttingParams
from ..plant.structure import ModalStructure

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Cut:
    """The cutter and the cut: teeth N, tangential and radial (normal) cutting coefficients K_t, K_n
    (N/m² = N per m of depth per m of chip), radial immersion a_e/D in (0, 1], up or down milling."""

    teeth: int
    kt_n_m2: float
    kn_n_m2: float
    radial_immersion: float
    up_milling: bool

    def __post_init__(self) -> None:
        if not (isinstance(self.teeth, int) and 1 <= self.teeth <= 16):
            raise ValueError(f"teeth must be a whole number in [1, 16], got {self.teeth}")
        if not (math.isfinite(self.kt_n_m2) and self.kt_n_m2 > 0.0):
            raise ValueError(f"kt_n_m2 must be a finite number > 0 N/m², got {self.kt_n_m2}")
        if not (math.isfinite(self.kn_n_m2) and self.kn_n_m2 >= 0.0):
            raise ValueError(f"kn_n_m2 must be a finite number ≥ 0 N/m², got {self.kn_n_m2}")
        if not (0.0 < self.radial_immersion <= 1.0):
            raise ValueError(f"radial_immersion (a_e/D) must lie in (0, 1], got {self.radial_immersion}")

    def engagement(self) -> tuple[float, float]:
        """Entry and exit angle φ_st, φ_ex (rad)."""
        phi = math.acos(max(-1.0, 1.0 - 2.0 * self.radial_immersion))
        return (0.0, phi) if self.up_milling else (math.pi - phi, math.pi)


def cut_of(cutting: CuttingParams, ae_mm: float) -> Cut:
    """The cut of the machine model's cutting parameters (N/mm² → N/m²) at width of cut ae_mm (mm,
    capped at the diameter: a slot)."""
    if not (math.isfinite(ae_mm) and ae_mm > 0.0):
        raise ValueError(f"ae_mm must be a width of cut > 0 mm, got {ae_mm}")
    return Cut(cutting.teeth, cutting.ktc_n_mm2 * 1e6, cutting.krc_n_mm2 * 1e6,
               min(1.0, ae_mm / cutting.diameter_mm), cutting.up_milling)  # fmt: skip


def _h_integral(cut: Cut, phi: FloatArray) -> FloatArray:
    """Antiderivative in φ of one tooth's H (shape (..., 2, 2), N/m²·rad)."""
    s, c = np.sin(phi), np.cos(phi)
    s2, sc, c2 = 0.5 * (phi - s * c), 0.5 * s * s, 0.5 * (phi + s * c)  # ∫s², ∫sc, ∫c²
    kt, kn = cut.kt_n_m2, cut.kn_n_m2
    out: FloatArray = np.stack([np.stack([kt * sc + kn * s2, kt * c2 + kn * sc], -1),
                                np.stack([-kt * s2 + kn * sc, -kt * sc + kn * c2], -1)], -2)  # fmt: skip
    return out


def mean_cutting_matrix(cut: Cut, phi0: FloatArray, phi1: FloatArray) -> FloatArray:
    """Mean of H (N/m², shape (len(phi0), 2, 2)) while tooth 0 turns from phi0 to phi1 (rad, within one
    pitch 2π/N), summed over the teeth; the engagement window is applied exactly."""
    st, ex = cut.engagement()
    phi0, phi1 = np.asarray(phi0, float), np.asarray(phi1, float)
    total = np.zeros((phi0.size, 2, 2))
    for j in range(cut.teeth):
        shift = 2.0 * math.pi * j / cut.teeth
        lo = np.clip(phi0 + shift, st, ex)
        hi = np.clip(phi1 + shift, st, ex)
        total += _h_integral(cut, hi) - _h_integral(cut, lo)
    mean: FloatArray = total / (phi1 - phi0)[:, None, None]
    return mean


def mean_over_tooth_period(cut: Cut) -> FloatArray:
    """H₀ = N/(2π) ∫_{φ_st}^{φ_ex} H dφ (N/m², 2×2): Altintas–Budak's directional matrix times K_t/2·N/(2π)
    in their notation."""
    st, ex = cut.engagement()
    h = _h_integral(cut, np.array([st, ex]))
    h0: FloatArray = cut.teeth / (2.0 * math.pi) * (h[1] - h[0])
    return h0


# ---------------------------------------------------------------------------------------------- ZOA


def _frequency_grid(structure: ModalStructure, points: int) -> FloatArray:
    """Chatter frequencies (rad/s): a log grid over the modes, denser within ±30 half-power bandwidths."""
    modes = [m for _, m in structure.modes()]
    lo = 0.3 * min(m.omega_rad_s for m in modes)
    hi = 3.0 * max(m.omega_rad_s for m in modes)
    parts = [np.geomspace(lo, hi, points)]
    for m in modes:
        band = 30.0 * max(m.damping, 1e-4) * m.omega_rad_s
        parts.append(np.linspace(max(lo, m.omega_rad_s - band), min(hi, m.omega_rad_s + band), points))
    w: FloatArray = np.unique(np.concatenate(parts))
    return w


def _tracked_eigenvalues(m: npt.NDArray[Any]) -> npt.NDArray[np.complex128]:
    """Eigenvalues of a sequence of 2×2 matrices, each branch continued from the previous point."""
    ev = np.asarray(np.linalg.eigvals(m), dtype=np.complex128)
    for i in range(1, len(ev)):
        if abs(ev[i, 0] - ev[i - 1, 1]) + abs(ev[i, 1] - ev[i - 1, 0]) < (
            abs(ev[i, 0] - ev[i - 1, 0]) + abs(ev[i, 1] - ev[i - 1, 1])
        ):
            ev[i] = ev[i, ::-1]
    out: npt.NDArray[np.complex128] = ev
    return out


def zoa_curves(structure: ModalStructure, cut: Cut, *,
               points: int = 4000) -> list[tuple[FloatArray, FloatArray]]:  # fmt: skip
    """The zero-order boundary per eigenvalue branch as (ω_c rad/s, a_lim m); NaN where Re λ ≥ 0."""
    return [(w, a) for w, a, _ in _zoa_branch_eps(structure, cut, points)]


def _zoa_branch_eps(structure: ModalStructure, cut: Cut,
                    points: int) -> list[tuple[FloatArray, FloatArray, FloatArray]]:  # fmt: skip
    """Per eigenvalue branch: ω_c (rad/s), a_lim (m, NaN where Re λ ≥ 0) and the phase ε (rad)."""
    w = _frequency_grid(structure, points)
    g = np.zeros((w.size, 2, 2), dtype=complex)
    g[:, 0, 0] = structure.frf("x", w)
    g[:, 1, 1] = structure.frf("y", w)
    ev = _tracked_eigenvalues(mean_over_tooth_period(cut)[None] @ g)
    out = []
    for b in range(2):
        lam = ev[:, b]
        neg = lam.real < 0.0
        a = np.where(neg, -0.5 / np.where(neg, lam.real, -1.0), np.nan)
        eps = np.mod(math.pi + 2.0 * np.angle(lam), 2.0 * math.pi)
        out.append((w, a, eps))
    return out


def zoa_limit(structure: ModalStructure, cut: Cut, rpm: npt.ArrayLike, *, points: int = 4000) -> FloatArray:
    """Limiting axial depth (m) of the zero-order solution at each spindle speed rpm (1/min): the lowest
    of all lobes k = 0, 1, … and eigenvalue branches there; inf where no lobe reaches the speed."""
    n = np.asarray(rpm, dtype=float)
    order = np.argsort(n)
    targets = n[order]
    best = np.full(targets.size, np.inf)
    for w, a, eps in _zoa_branch_eps(structure, cut, points):
        k_max = math.ceil(60.0 * w.max() / (cut.teeth * 2.0 * math.pi * max(targets.min(), 1.0))) + 1
        for k in range(k_max + 1):
            speed = 60.0 * w / (cut.teeth * (eps + 2.0 * math.pi * k))
            ok = np.isfinite(a[:-1]) & np.isfinite(a[1:]) & (np.abs(eps[1:] - eps[:-1]) < math.pi)
            s0, s1, a0, a1 = speed[:-1][ok], speed[1:][ok], a[:-1][ok], a[1:][ok]
            lo, hi = np.minimum(s0, s1), np.maximum(s0, s1)
            i_lo = np.searchsorted(targets, lo, "left")
            counts = np.searchsorted(targets, hi, "right") - i_lo
            if counts.sum() == 0:
                continue
            seg = np.repeat(np.arange(s0.size), counts)
            tgt = i_lo[seg] + np.arange(seg.size) - np.repeat(np.cumsum(counts) - counts, counts)
            span = s1[seg] - s0[seg]
            frac = np.where(span != 0.0, (targets[tgt] - s0[seg]) / np.where(span != 0.0, span, 1.0), 0.0)
            np.minimum.at(best, tgt, a0[seg] + frac * (a1[seg] - a0[seg]))
    out = np.empty_like(best)
    out[order] = best
    return out


# ----------------------------------------------------------------------------------------------- SD

_PADE_Q = 6
_PADE_C = [math.factorial(2 * _PADE_Q - k) * math.factorial(_PADE_Q)
           / (math.factorial(2 * _PADE_Q) * math.factorial(k) * math.factorial(_PADE_Q - k))
           for k in range(_PADE_Q + 1)]  # fmt: skip


def batched_expm(a: FloatArray) -> FloatArray:
    """e^A of a stack of small square matrices (..., n, n): diagonal Padé (6, 6) after scaling the stack
    to a row-sum norm ≤ 1/2, then squaring (error far below 1e-12 relative at that norm). One vectorised
    pass over the stack, where scipy.linalg.expm loops in Python per matrix."""
    norm = float(np.max(np.sum(np.abs(a), axis=-1))) if a.size else 0.0
    squarings = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
    x = a / 2.0**squarings
    eye = np.broadcast_to(np.eye(a.shape[-1]), a.shape)
    num = _PADE_C[0] * eye
    den = _PADE_C[0] * eye
    power = eye
    for k in range(1, _PADE_Q + 1):
        power = power @ x
        num = num + _PADE_C[k] * power
        den = den + (-1) ** k * _PADE_C[k] * power
    e: FloatArray = np.asarray(np.linalg.solve(den, num), dtype=np.float64)
    for _ in range(squarings):
        e = e @ e
    return e


@dataclass(frozen=True)
class _Modal:
    """Modal form: P (2×M) maps modal to physical displacement, A₀ (2M×2M), 1/m per mode."""

    p: FloatArray
    a0: FloatArray
    inv_mass: FloatArray


def _modal(structure: ModalStructure) -> _Modal:
    modes = structure.modes()
    m = len(modes)
    p = np.zeros((2, m))
    a0 = np.zeros((2 * m, 2 * m))
    inv_mass = np.zeros(m)
    for i, (direction, mode) in enumerate(modes):
        p[0 if direction == "x" else 1, i] = 1.0
        a0[i, m + i] = 1.0
        a0[m + i, i] = -(mode.omega_rad_s**2)
        a0[m + i, m + i] = -2.0 * mode.damping * mode.omega_rad_s
        inv_mass[i] = 1.0 / mode.mass_kg
    return _Modal(p, a0, inv_mass)


def monodromy(structure: ModalStructure, cut: Cut, rpm: float, ap_m: float, *, steps: int = 40) -> FloatArray:
    """The semi-discretised map over one tooth period (square, 2M + M·steps) at rpm (1/min), a_p (m)."""
    maps: FloatArray = monodromies(structure, cut, np.array([rpm], dtype=float), ap_m, steps=steps)[0]
    return maps


def monodromies(structure: ModalStructure, cut: Cut, rpm: npt.ArrayLike, ap_m: float, *,
                steps: int = 40) -> FloatArray:  # fmt: skip
    """:func:`monodromy` at each of the spindle speeds rpm (1/min) at once (shape (len(rpm), d, d)): the
    steps' cutting matrices depend on the angles only, the speeds change the step's duration."""
    if steps < 2:
        raise ValueError(f"steps must be ≥ 2, got {steps}")
    n = np.asarray(rpm, dtype=float).ravel()
    md = _modal(structure)
    nm = md.p.shape[1]
    dt = 60.0 / (n * cut.teeth) / steps  # (S,)
    pitch = 2.0 * math.pi / cut.teeth
    edges = np.linspace(0.0, pitch, steps + 1)
    h = mean_cutting_matrix(cut, edges[:-1], edges[1:])  # (steps, 2, 2)
    kc = ap_m * md.inv_mass[None, :, None] * (md.p.T[None] @ h @ md.p[None])  # (steps, M, M)
    big = np.zeros((steps, 4 * nm, 4 * nm))
    big[:, : 2 * nm, : 2 * nm] = md.a0
    big[:, nm : 2 * nm, :nm] -= kc
    big[:, nm : 2 * nm, 2 * nm : 3 * nm] = kc
    big[:, 2 * nm : 3 * nm, 3 * nm :] = np.eye(nm)
    e = batched_expm(big[None] * dt[:, None, None, None])  # (S, steps, 4M, 4M)
    phi = e[:, :, : 2 * nm, : 2 * nm]
    g0 = e[:, :, : 2 * nm, 2 * nm : 3 * nm]
    g1 = e[:, :, : 2 * nm, 3 * nm :] / dt[:, None, None, None]
    dim = 2 * nm + nm * steps
    x = np.broadcast_to(np.eye(dim), (n.size, dim, dim)).copy()
    for i in range(steps):
        last = x[:, dim - nm :]
        second = x[:, dim - 2 * nm : dim - nm]
        z_new = phi[:, i] @ x[:, : 2 * nm] + (g0[:, i] - g1[:, i]) @ last + g1[:, i] @ second
        x = np.concatenate([z_new, x[:, :nm], x[:, 2 * nm : dim - nm]], axis=1)
    return x


def spectral_radius(structure: ModalStructure, cut: Cut, rpm: float, ap_m: float, *,
                    steps: int = 40) -> float:  # fmt: skip
    """Largest |multiplier| of the monodromy matrix; < 1 is a stable cut."""
    return float(np.max(np.abs(np.linalg.eigvals(monodromy(structure, cut, rpm, ap_m, steps=steps)))))


def spectral_radii(structure: ModalStructure, cut: Cut, rpm: npt.ArrayLike, ap_m: float, *,
                   steps: int = 40) -> FloatArray:  # fmt: skip
    """:func:`spectral_radius` at each of the spindle speeds rpm (1/min), in one batch."""
    maps = monodromies(structure, cut, rpm, ap_m, steps=steps)
    radii: FloatArray = np.max(np.abs(np.linalg.eigvals(maps)), axis=-1)
    return radii


def critical_multiplier(structure: ModalStructure, cut: Cut, rpm: float, ap_m: float, *,
                        steps: int = 40) -> complex:  # fmt: skip
    """The multiplier of largest modulus."""
    mu = np.linalg.eigvals(monodromy(structure, cut, rpm, ap_m, steps=steps))
    return complex(mu[np.argmax(np.abs(mu))])


def boundary_kind(mu: complex) -> str:
    """'flip' (period doubling) for a critical multiplier on the negative real axis, 'fold' on the
    positive one, else 'hopf'."""
    if abs(mu.imag) < 1e-6 * max(abs(mu), 1e-300):
        return "flip" if mu.real < 0.0 else "fold"
    return "hopf"


def sd_limit(structure: ModalStructure, cut: Cut, rpm: float, *, ap_max_m: float, steps: int = 40,
             scan: int = 24, tol_m: float = 1e-6) -> tuple[float, str]:  # fmt: skip
    """Smallest unstable a_p (m) at rpm: a scan of ``scan`` depths up to ap_max_m brackets the first
    instability, bisection narrows it to tol_m. Returns (a_lim, kind), (inf, '') when stable up to
    ap_max_m."""
    prev = 0.0
    for ap in np.linspace(ap_max_m / scan, ap_max_m, scan):
        if spectral_radius(structure, cut, rpm, float(ap), steps=steps) >= 1.0:
            lo, hi = prev, float(ap)
            while hi - lo > tol_m:
                mid = 0.5 * (lo + hi)
                if spectral_radius(structure, cut, rpm, mid, steps=steps) >= 1.0:
                    hi = mid
                else:
                    lo = mid
            return 0.5 * (lo + hi), boundary_kind(critical_multiplier(structure, cut, rpm, hi, steps=steps))
        prev = float(ap)
    return math.inf, ""


# ------------------------------------------------------------------------------------------- public


@dataclass(frozen=True)
class Lobes:
    """Limiting axial depth over spindle speed: rpm (1/min), zoa_mm and sd_mm (mm; inf: no limit found
    up to ap_max_mm), sd_kind ('hopf', 'flip', 'fold' or '' with no limit)."""

    rpm: FloatArray
    zoa_mm: FloatArray
    sd_mm: FloatArray
    sd_kind: tuple[str, ...]
    ap_max_mm: float


def lobes(structure: ModalStructure, cut: Cut, rpm: npt.ArrayLike, *, ap_max_mm: float = 10.0,
          steps: int = 40, scan: int = 24) -> Lobes:  # fmt: skip
    """Stability lobes by both methods at the spindle speeds rpm (1/min, > 0)."""
    n = np.asarray(rpm, dtype=float).ravel()
    if n.size == 0 or not np.all(np.isfinite(n) & (n > 0.0)):
        raise ValueError("rpm must be one or more finite speeds > 0 1/min")
    if not (math.isfinite(ap_max_mm) and ap_max_mm > 0.0):
        raise ValueError(f"ap_max_mm must be a finite depth > 0 mm, got {ap_max_mm}")
    zoa = zoa_limit(structure, cut, n) * 1e3
    sd = []
    kinds = []
    for speed in n:
        a, kind = sd_limit(structure, cut, float(speed), ap_max_m=ap_max_mm * 1e-3, steps=steps, scan=scan,
                           tol_m=ap_max_mm * 1e-7)  # fmt: skip
        sd.append(a * 1e3)
        kinds.append(kind)
    return Lobes(n, zoa, np.array(sd), tuple(kinds), ap_max_mm)
