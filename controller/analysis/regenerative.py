"""Time-domain simulation of regenerative milling: a check of the stability lobes of our own.

The tool point (modes of :class:`controller.plant.structure.ModalStructure`) is advanced in sub-steps
dt = τ/substeps of the tooth period τ = 60/(nN), so the delay is a whole number of sub-steps and the
surface the previous tooth left is a stored sample, not an interpolation. Each mode is discretised
exactly for a force held over the sub-step (zero-order hold: :meth:`~controller.plant.structure.Mode.zoh`,
the one discretisation the machine model uses too); the force is that of the chip at the sub-step's
middle. The chip of tooth j is the
nominal chip plus the regeneration,

    h_j = f_z sin φ_j + (x(t) − x(t − τ)) sin φ_j + (y(t) − y(t − τ)) cos φ_j,

clipped at zero unless asked not to (the tooth leaves the cut when the vibration outruns the feed),
with the forces of
:mod:`controller.analysis.lobes` (F_t = K_t a_p h, F_r = K_n a_p h; F_x = −F_t cos φ − F_r sin φ, F_y = F_t
sin φ −
F_r cos φ). The cut starts on a perfect surface, so the entry transient is the perturbation.

Sampled once per tooth period, the forced response of a stable cut repeats: the differences
d_k = q(t_k) − q(t_{k−1}) decay. In an unstable cut they grow (a Hopf boundary: a new frequency; a flip:
an alternating sign) until the tooth leaves the cut.

On request (``sample_s``) the run also returns the cutting force on the tool (F_x, F_y) as a
dynamometer with an ideal bandwidth reports it: the mean over each interval [i T, (i + 1) T) of the
force held over the sub-steps, each sub-step split exactly at the interval edges (the machine model's
samples are such interval means too). A stable cut settles into the forced force, the same in every
tooth period (the regeneration of a periodic response is zero); an unstable one adds the growing
chatter force. This is a signal to test chatter detection against, independent of any detector.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..plant.structure import ModalStructure
from .lobes import Cut


@dataclass(frozen=True)
class Regeneration:
    """A run: the displacement (m) once per tooth period q_k = (x, y)(k τ) and the growth ratio, the rms
    of |d_k| over the last quarter of the run over that of periods 2 to 2 + an eighth of the run, just
    after the entry (> 1 grows, < 1 decays)."""

    samples_m: npt.NDArray[np.float64]
    growth: float
    # with sample_s: the interval means (F_x, F_y) of the force on the tool (N), one row per whole
    # interval of sample_s from the start of the cut; else None
    force_n: npt.NDArray[np.float64] | None = None
    sample_s: float | None = None


def simulate(structure: ModalStructure, cut: Cut, rpm: float, ap_m: float, *, fz_m: float = 5e-5,
             tooth_periods: int = 300, substeps: int = 100, leave_cut: bool = True,
             sample_s: float | None = None) -> Regeneration:  # fmt: skip
    """Run the regenerative cut at rpm (1/min) and axial depth ap_m (m), feed per tooth fz_m (m), for
    tooth_periods periods of substeps sub-steps each. leave_cut=False keeps negative chips (the linear
    model the lobes describe: an unstable cut grows without bound); with True an unstable cut's growth
    saturates once the teeth jump out of the cut. sample_s (s, ≥ the sub-step): also return the force's
    interval means every sample_s (the displacements are the same with or without). Raises ValueError
    when a mode lies above the Nyquist frequency of the sub-step."""
    if tooth_periods < 8 or substeps < 4:
        raise ValueError("tooth_periods must be ≥ 8 and substeps ≥ 4")
    tau = 60.0 / (rpm * cut.teeth)
    dt = tau / substeps
    structure.check_substep(dt)
    if sample_s is not None and not (math.isfinite(sample_s) and dt <= sample_s <= tooth_periods * tau):
        raise ValueError(f"sample_s must lie in [{dt:g}, {tooth_periods * tau:g}] s (a sub-step to the run), "
                         f"got {sample_s!r}")  # fmt: skip
    forces: list[tuple[float, float]] = []
    acc_x = acc_y = 0.0  # ∫F dt over the open interval (N·s)
    edge = sample_s if sample_s is not None else math.inf  # end of the open interval (s)
    modes = structure.modes()
    coef = [mode.zoh(dt) for _, mode in modes]
    in_x = [d == "x" for d, _ in modes]
    pos = [0.0] * len(modes)
    vel = [0.0] * len(modes)
    hist_x = [0.0] * substeps  # ring buffer: the surface one tooth period back
    hist_y = [0.0] * substeps
    st, ex = cut.engagement()
    omega = 2.0 * math.pi * rpm / 60.0
    pitch = 2.0 * math.pi / cut.teeth
    kt, kn = cut.kt_n_m2 * ap_m, cut.kn_n_m2 * ap_m
    samples = np.zeros((tooth_periods + 1, 2))
    half = 0.5 * dt
    x = y = 0.0
    for step in range(tooth_periods * substeps):
        slot = step % substeps
        if slot == 0:
            samples[step // substeps] = (x, y)
        # the chip at the middle of the sub-step (displacement extrapolated with the velocity): a force
        # held from the start of the sub-step would lag by dt/2 and act as a negative damping
        xm = ym = 0.0
        for i in range(len(pos)):
            if in_x[i]:
                xm += pos[i] + half * vel[i]
            else:
                ym += pos[i] + half * vel[i]
        dx, dy = xm - hist_x[slot], ym - hist_y[slot]
        hist_x[slot], hist_y[slot] = xm, ym
        fx = fy = 0.0
        base = (omega * (step * dt + half)) % pitch
        for j in range(cut.teeth):
            phi = base + j * pitch
            if st <= phi <= ex:
                s, c = math.sin(phi), math.cos(phi)
                h = fz_m * s + dx * s + dy * c
                if h > 0.0 or not leave_cut:
                    ft, fr = kt * h, kn * h
                    fx += -ft * c - fr * s
                    fy += ft * s - fr * c
        if sample_s is not None:
            t_lo, t_hi = step * dt, (step + 1) * dt
            while t_hi >= edge:  # the sub-step closes an interval: split it at the edge
                acc_x += fx * (edge - t_lo)
                acc_y += fy * (edge - t_lo)
                forces.append((acc_x / sample_s, acc_y / sample_s))
                acc_x = acc_y = 0.0
                t_lo = edge
                edge = (len(forces) + 1) * sample_s
            acc_x += fx * (t_hi - t_lo)
            acc_y += fy * (t_hi - t_lo)
        x = y = 0.0
        for i, (a11, a12, a21, a22, b1, b2) in enumerate(coef):
            f = fx if in_x[i] else fy
            p, v = pos[i], vel[i]
            pos[i] = a11 * p + a12 * v + b1 * f
            vel[i] = a21 * p + a22 * v + b2 * f
            if in_x[i]:
                x += pos[i]
            else:
                y += pos[i]
    samples[-1] = (x, y)
    d = np.linalg.norm(np.diff(samples, axis=0), axis=1)
    q = len(d) // 4
    early = float(np.sqrt(np.mean(d[2 : 2 + q // 2] ** 2)))
    late = float(np.sqrt(np.mean(d[-q:] ** 2)))
    force = np.array(forces, dtype=float).reshape(-1, 2) if sample_s is not None else None
    return Regeneration(samples, late / early if early > 0.0 else math.inf, force, sample_s)
