"""The tool point's periodic forced response to a steady cut: where a run with a vibrating tool starts.

A stable cut at constant conditions settles into a response that repeats every tooth period τ; then
q(t) − q(t − τ) = 0, the regeneration vanishes and the force is that of the chip f_z sin φ. The response is
the Fourier series of that force over the tooth pitch through each mode's receptance,

    q_i(t) = Σ_h c_h G_i(i h ω_τ) e^{i h ω_τ t},   ω_τ = N Ω,

with c_h the force's coefficients from ``BINS`` exact interval means over the pitch (the closed form of
:meth:`ForceModel.chip_integral`), each turned into the point value's coefficient by removing the bin
mean's sinc. The engagement follows the Y deflection (a_e + s·y): the series is solved again with the
engagement of the last one's y, ``ITERATIONS`` times (the deflection changes the width by micrometres).
Starting the modes and the history of the surface on this response starts the run in the steady cut the
rigid tool's pre-roll stands for, instead of striking a tool at rest (whose entry transient, tens of
micrometres with a compliant mode, is no part of any scenario). Positions in m, velocities in m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .cutting import ForceModel
from .structure import ModalStructure

BINS = 128
ITERATIONS = 2


@dataclass(frozen=True)
class PeriodicStart:
    """Each mode's position and velocity at t = 0 (X modes first, as ModalStructure.modes), the tool
    point's (x, y) at the history's instants (m) and the wall's radial deflection (µm, + towards the
    material) where a tooth last generated it."""

    pos_m: tuple[float, ...]
    vel_m_s: tuple[float, ...]
    history_x_m: tuple[float, ...]
    history_y_m: tuple[float, ...]
    wall_um: float


def periodic_start(structure: ModalStructure, model: ForceModel, *, rpm: float, ae_mm: float, up: bool,
                   diameter_mm: float, times_s: list[float]) -> PeriodicStart:  # fmt: skip
    """The periodic response of the cut at rpm (1/min) and width of cut ae_mm (mm; the conditions set
    in ``model``), tooth 0 at angle 0 at t = 0, evaluated at t = 0 and at ``times_s`` (s, the history's
    instants, before 0)."""
    teeth = model.teeth
    pitch = 2.0 * math.pi / teeth
    omega = 2.0 * math.pi * rpm / 60.0  # rad/s of the cutter
    w_tooth = omega * teeth
    sign = 1.0 if up else -1.0
    modes = structure.modes()
    start = np.arange(BINS) * pitch / BINS
    width = pitch / BINS
    h = np.arange(BINS // 2 + 1)
    # a bin's mean of e^{ihNφ} over [φ, φ + width) is e^{ihNφ} e^{iπh/B} sinc(h/B)
    sinc = np.sinc(h / BINS) * np.exp(1j * math.pi * h / BINS)
    gains = [mode.frf(h * w_tooth) for _, mode in modes]
    y_bins = np.zeros(BINS)
    spectra: list[np.ndarray] = []
    for _ in range(ITERATIONS if structure.y else 1):
        force = np.zeros((2, BINS))
        for b in range(BINS):
            ae = ae_mm + sign * y_bins[b] * 1e3 if ae_mm < diameter_mm else ae_mm
            if ae <= 0.0:
                continue
            c = 1.0 - 2.0 * ae / diameter_mm
            phi_ex = math.pi if c <= -1.0 else math.acos(c)
            lo, hi = (0.0, phi_ex) if up else (math.pi - phi_ex, math.pi)
            ff, fn = model.chip_integral(float(start[b]), width, lo, hi, 0.0, 0.0)
            force[0, b], force[1, b] = ff / width, fn / width
        coef = np.fft.rfft(force, axis=1) / BINS / sinc  # the point values' coefficients
        spectra = [coef[0 if d == "x" else 1] * g for (d, _), g in zip(modes, gains, strict=True)]
        mid = (start + 0.5 * width) * teeth  # the bins' middles as tooth-period phase
        y_bins = sum((_series(s, mid) for (d, _), s in zip(modes, spectra, strict=True) if d == "y"),
                     np.zeros(BINS))  # fmt: skip

    def at(phase: np.ndarray, deriv: bool) -> list[np.ndarray]:
        return [_series(s * (1j * h * w_tooth) if deriv else s, phase) for s in spectra]

    zero = np.zeros(1)
    pos = [float(v[0]) for v in at(zero, False)]
    vel = [float(v[0]) for v in at(zero, True)]
    past = np.asarray(times_s, dtype=float) * w_tooth
    resp = at(past, False)
    hx = sum((r for (d, _), r in zip(modes, resp, strict=True) if d == "x"), np.zeros(past.size))
    hy = sum((r for (d, _), r in zip(modes, resp, strict=True) if d == "y"), np.zeros(past.size))
    # the last tooth at the wall (φ = 0 up milling, π down) before t = 0, as tooth-period phase
    gen = 0.0 if up else math.pi
    back = (0.0 - gen) % pitch  # the angle the cutter turned since
    wall_y = sum((r for (d, _), r in zip(modes, at(np.array([-back * teeth]), False), strict=True)
                  if d == "y"), np.zeros(1))  # fmt: skip
    return PeriodicStart(tuple(pos), tuple(vel), tuple(float(v) for v in hx), tuple(float(v) for v in hy),
                         float(sign * wall_y[0] * 1e6))  # fmt: skip


def _series(spectrum: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """Σ_h X_h e^{ih·phase} of a real signal from its one-sided coefficients (the h > 0 terms twice)."""
    h = np.arange(spectrum.size)
    terms = spectrum[None, :] * np.exp(1j * np.outer(phase, h))
    out: np.ndarray = terms[:, 0].real + 2.0 * terms[:, 1:].real.sum(axis=1)
    return out
