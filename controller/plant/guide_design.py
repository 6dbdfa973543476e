"""The magnetic guide's own position loop: its gains, and its linearisation at any position of the slide.

SI inside (m, m/s, A, N). Linearised about a rest point y0 (:mod:`controller.plant.magnet_pair`), the
slide of mass m obeys m·ÿ = k_s·δy + k_i·δic + F_load. The guide's digital controller runs once per
sample ts: it reads the slide's position y and velocity v at the sample's start and sets the control
current, held over the sample (the amplifier's current loop settles well inside it),

    ic = Kp·(r − y) − Kd·v − (i0/g0)·r,

r being the command after a transport delay of d − 1 samples (d = dead_time_s/ts rounded). The last term
is the rest current at r, exact at every position (MagnetPair.rest_current_a), so that without load the
slide comes to rest at y = r anywhere in the gap. No integral action: against a static load F the loop
has the finite stiffness k_i·Kp − k_s, and the slide yields by F/(k_i·Kp − k_s).

The gains (:func:`design_loop`) come from the linearisation at the centre, discretised exactly (zero-order
hold, x = [y, v]: x(k+1) = Φ·x(k) + Γ·ic(k), the interval mean ȳ(k) = Hx·x(k) + Hu·ic(k)). K = [Kp, Kd]
places the two closed-loop poles at α = e^(−ts/τ_mag), the linear guide's pole, and at a fast pole p: the
loop's own lag takes the place of the dead time's last sample. p is chosen so that the mean delay
Σ k·h_k/Σ h_k of the interval-mean position's response to the command (in samples) is the linear guide's,
d + τ/ts: for H(z) = N(z)/D(z) the mean delay is D'(1)/D(1) − N'(1)/N(1), state feedback does not move the
zeros of N, and so

    1/(1 − p) = d + τ/ts − (d − 1) − 1/(1 − α) + N'(1)/N(1)

with N the numerator of the open-loop ȳ(z)/ic(z). N is palindromic (its coefficients read the same
backwards, for any mass and magnets), so N'(1)/N(1) = 1 and p = 1 − 1/(2 + τ/ts − 1/(1 − α)) depends on
τ/ts alone: 0.3318 at τ = 5 ms, ts = 200 µs, with the interval-mean step response within 0.8 % of the
linear guide's (tests, docs/magnetic-guide.md).

Away from the centre the loop keeps the centre's gains while k_i and k_s both grow by g0²/(g0² − y0²):
:func:`loop_polys` gives the linearised guide at any rest point, in the form of
:func:`controller.control.known_plant.guide_polys`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..params import GuideParams
from .magnet_pair import MagnetPair


class GuideDesignError(ValueError):
    """Guide parameters whose loop cannot take the place of one sample of the dead time."""


@dataclass(frozen=True)
class Linearised:
    """The zero-order-hold discretisation over ts of m·ÿ = k_s·y + k_i·ic (x = [y, v], SI): x(k+1) =
    phi·x(k) + gamma·ic(k); the interval mean of y, hx·x(k) + hu·ic(k); k_i (N/A) and k_s (N/m)."""

    phi: np.ndarray
    gamma: np.ndarray
    hx: np.ndarray
    hu: float
    current_gain_n_a: float
    stiffness_n_m: float


def linearise(params: GuideParams, ts_s: float, y_um: float = 0.0) -> Linearised:
    """The slide at rest at ``y_um`` (µm) without load, discretised exactly (the matrix exponential of the
    system augmented by the input and by the integral of y)."""
    from scipy.linalg import expm

    pair = MagnetPair(params)
    y = y_um * 1e-6
    ic = pair.rest_current_a(y)
    ki = pair.current_gain_n_a(y, ic)
    ks = pair.stiffness_n_m(y, ic)
    m = params.mass_kg
    big = np.zeros((4, 4))  # [y, v, ∫y, ic]
    big[0, 1] = 1.0
    big[1, 0] = ks / m
    big[1, 3] = ki / m
    big[2, 0] = 1.0
    e = expm(big * ts_s)
    return Linearised(e[:2, :2].copy(), e[:2, 3].copy(), e[2, :2] / ts_s, float(e[2, 3] / ts_s), ki, ks)


@dataclass(frozen=True)
class GuideLoop:
    """The guide's position loop: ic = kp·(r − y) − kd·v − rest·r (A, with y, r in m and v in m/s);
    poles α (``slow_pole``) and ``fast_pole`` at the centre; r is the command ``transport_steps``
    samples late; ``stiffness_n_m`` = k_i·kp − k_s at the centre (N/m)."""

    kp_a_m: float
    kd_a_s_m: float
    rest_a_m: float
    slow_pole: float
    fast_pole: float
    transport_steps: int
    stiffness_n_m: float


def dead_steps(params: GuideParams, ts_s: float) -> int:
    """The dead time d in samples (as the linear guide rounds it)."""
    return round(params.dead_time_s / ts_s)


def _numerator(lin: Linearised) -> np.ndarray:
    """N(z) of the open-loop ȳ(z)/ic(z) = (Hx·adj(zI − Φ)·Γ + Hu·det(zI − Φ))/det(zI − Φ), descending
    powers of z."""
    p, g, h, hu = lin.phi, lin.gamma, lin.hx, lin.hu
    tr = p[0, 0] + p[1, 1]
    det = p[0, 0] * p[1, 1] - p[0, 1] * p[1, 0]
    c1 = h[0] * g[0] + h[1] * g[1]
    c0 = h[0] * (p[0, 1] * g[1] - p[1, 1] * g[0]) + h[1] * (p[1, 0] * g[0] - p[0, 0] * g[1])
    return np.array([hu, c1 - hu * tr, c0 + hu * det])


def design_loop(params: GuideParams, ts_s: float) -> GuideLoop:
    """The gains of the module docstring (GuideDesignError when the fast pole falls outside [0, α))."""
    d = dead_steps(params, ts_s)
    if d < 1:
        raise GuideDesignError(f"dead_time_s = {params.dead_time_s!r}: the magnetic guide needs at least one "
                               f"sample of dead time (ts_s = {ts_s:g} s)")  # fmt: skip
    pair = MagnetPair(params)
    tau = params.tau_mag_s
    alpha = math.exp(-ts_s / tau)
    w = math.sqrt(pair.stiffness_n_m(0.0, 0.0) / params.mass_kg)  # the magnets' unstable pole (rad/s)
    if w * ts_s >= 5.0:
        raise GuideDesignError(f"the magnets' unstable pole √(k_s/m) = {w:.4g} rad/s grows "
                               f"e^{w * ts_s:.3g}-fold in a sample of {ts_s:g} s: no loop at that rate "
                               f"holds the slide (mass_kg, bias_current_a, coil_turns, pole_area_mm2 set "
                               f"k_s/m)")  # fmt: skip
    lin = linearise(params, ts_s, 0.0)
    n = _numerator(lin)
    mean_delay_n = float(np.polyval(np.polyder(n), 1.0) / np.polyval(n, 1.0))  # 1: N is palindromic
    inv = 1.0 + tau / ts_s + 1.0 / math.expm1(-ts_s / tau) + mean_delay_n  # 1/(1 − α) = −1/expm1(−ts/τ)
    fast = 1.0 - 1.0 / inv if inv > 0 else -math.inf
    if not (0.0 <= fast < alpha):
        raise GuideDesignError(f"the magnetic guide's loop cannot take the place of one sample of the dead "
                               f"time: its fast pole {fast:.3g} falls outside [0, {alpha:.4g}) (tau_mag_s = "
                               f"{tau:g} s is too short against ts_s = {ts_s:g} s)")  # fmt: skip
    # Ackermann: K = [0 1]·[Γ, ΦΓ]⁻¹·(Φ² − (α + p)Φ + αp·I)
    phi, gam = lin.phi, lin.gamma
    ctrb = np.column_stack([gam, phi @ gam])
    char = phi @ phi - (alpha + fast) * phi + alpha * fast * np.eye(2)
    kp, kd = (np.linalg.solve(ctrb.T, np.array([0.0, 1.0])) @ char).tolist()
    rest = pair.bias_a / pair.gap0_m
    return GuideLoop(kp, kd, rest, alpha, fast, d - 1, lin.current_gain_n_a * kp - lin.stiffness_n_m)


def loop_polys(params: GuideParams, ts_s: float, y_um: float = 0.0,
               loop: GuideLoop | None = None) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(A_g, B_g): the interval-mean slide position over the command of the guide linearised at rest at
    ``y_um`` (µm), with the transport delay and the one sample between command and measurement,
    ascending powers of q⁻¹, as :func:`controller.control.known_plant.guide_polys` gives the linear
    guide's (B_g(1)/A_g(1) = 1: at rest without load the slide is where it is commanded)."""
    loop = loop or design_loop(params, ts_s)
    lin = linearise(params, ts_s, y_um)
    k = np.array([loop.kp_a_m, loop.kd_a_s_m])
    phi = lin.phi - np.outer(lin.gamma, k)
    hx = lin.hx - lin.hu * k
    cl = Linearised(phi, lin.gamma, hx, lin.hu, lin.current_gain_n_a, lin.stiffness_n_m)
    num = _numerator(cl) * (loop.kp_a_m - loop.rest_a_m)
    a_g = np.array([1.0, -(phi[0, 0] + phi[1, 1]), phi[0, 0] * phi[1, 1] - phi[0, 1] * phi[1, 0]])
    return a_g, np.concatenate([np.zeros(loop.transport_steps + 1), num])


def stiffness_n_m(params: GuideParams, ts_s: float, y_um: float = 0.0,
                  loop: GuideLoop | None = None) -> float:  # fmt: skip
    """The loop's static stiffness against a load at rest at ``y_um`` (N/m): k_i(y)·Kp − k_s(y)."""
    loop = loop or design_loop(params, ts_s)
    pair = MagnetPair(params)
    y = y_um * 1e-6
    ic = pair.rest_current_a(y)
    return pair.current_gain_n_a(y, ic) * loop.kp_a_m - pair.stiffness_n_m(y, ic)
