"""The nearest stable pocket of the stability lobes: where to move the spindle speed when the cut chatters.

The pockets are the speeds between the lobes where the limiting depth exceeds the present one. They are
proposed by the zero-order solution (:mod:`controller.analysis.lobes`), which gives them in closed form
and cheaply: per eigenvalue branch, the chatter frequencies ω_c whose limit a_lim(ω_c) lies below the
depth map onto unstable speed intervals n_k = 60 ω_c/(N(ε + 2πk)), one per lobe k; the stable speeds are
what the intervals leave. The zero-order solution misses the flip lobes of low radial immersion, so every
proposal is checked by semi-discretisation (the spectral radius of the monodromy matrix at that speed and
depth, the cut the force loop will have there) before it is taken; a refused one is excluded with a band
around it and the next nearest is tried.

Speeds in 1/min, depths in m.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..plant.structure import ModalStructure
from .lobes import Cut, _zoa_branch_eps, spectral_radius

EXCLUDE = 0.02  # a refused proposal excludes ± this fraction of its speed
INSET = 0.02  # a proposal lies this fraction of the speed inside its pocket (at most a quarter of it)


def zoa_unstable(structure: ModalStructure, cut: Cut, ap_m: float, rpm_lo: float, rpm_hi: float, *,
                 points: int = 2000) -> list[tuple[float, float]]:  # fmt: skip
    """The speed intervals (1/min, merged, ascending) within [rpm_lo, rpm_hi] where the zero-order
    solution puts the limit below ap_m (m). Each run of unstable chatter frequencies is taken with its
    neighbours on the frequency grid, so the intervals hold the boundary."""
    out: list[tuple[float, float]] = []
    two_pi = 2.0 * math.pi
    for w, a, eps in _zoa_branch_eps(structure, cut, points):
        bad = np.isfinite(a) & (a < ap_m)
        if not np.any(bad):
            continue
        # runs of unstable frequencies, split where the phase wraps (a new lobe numbering)
        jump = np.abs(np.diff(eps)) > math.pi
        idx = np.flatnonzero(bad)
        starts = [int(idx[0])]
        ends = []
        for i, j in itertools.pairwise(idx):
            if j != i + 1 or jump[i]:
                ends.append(int(i))
                starts.append(int(j))
        ends.append(int(idx[-1]))
        k_max = math.ceil(60.0 * float(w.max()) / (cut.teeth * two_pi * rpm_lo)) + 1
        k = np.arange(k_max + 1)[:, None]
        for i0, i1 in zip(starts, ends, strict=True):
            lo_i, hi_i = max(i0 - 1, 0), min(i1 + 1, w.size - 1)
            ws, es = w[lo_i : hi_i + 1], eps[lo_i : hi_i + 1]
            if lo_i < i0 and abs(es[1] - es[0]) > math.pi:  # the neighbour lies across a wrap: not it
                ws, es = ws[1:], es[1:]
            if hi_i > i1 and abs(es[-1] - es[-2]) > math.pi:
                ws, es = ws[:-1], es[:-1]
            speeds = 60.0 * ws[None, :] / (cut.teeth * (es[None, :] + two_pi * k))
            for s0, s1 in zip(speeds.min(axis=1), speeds.max(axis=1), strict=True):
                if s1 >= rpm_lo and s0 <= rpm_hi:
                    out.append((max(float(s0), rpm_lo), min(float(s1), rpm_hi)))
    out.sort()
    merged: list[tuple[float, float]] = []
    for s0, s1 in out:
        if merged and s0 <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(merged[-1][1], s1))
        else:
            merged.append((s0, s1))
    return merged


def _complement(bad: list[tuple[float, float]], lo: float, hi: float) -> list[tuple[float, float]]:
    out = []
    at = lo
    for s0, s1 in bad:
        if s0 > at:
            out.append((at, s0))
        at = max(at, s1)
    if at < hi:
        out.append((at, hi))
    return out


@dataclass(frozen=True)
class Pocket:
    """The speed chosen (1/min), the spectral radius there at margin × the depth (< 1), and the speeds the
    semi-discretisation refused before it (1/min)."""

    rpm: float
    spectral_radius: float
    refused: tuple[float, ...]


def nearest_stable_speed(structure: ModalStructure, cut_at: Callable[[float], Cut], rpm_now: float,
                         ap_m: float, rpm_lo: float, rpm_hi: float, *, margin: float = 1.25,
                         steps: int = 40, tries: int = 4) -> Pocket | None:  # fmt: skip
    """The speed in [rpm_lo, rpm_hi] nearest to rpm_now (1/min) where the cut stays stable at margin ×
    ap_m (m): the zero-order solution's pockets at the present cut ``cut_at(rpm_now)``, nearest first,
    each proposal INSET inside its pocket and checked by semi-discretisation at the cut it will be
    ``cut_at(rpm)``; at most ``tries`` checks. None when none passes."""
    depth = margin * ap_m
    # the present speed chatters: not a candidate, whatever the zero-order solution says
    excluded: list[tuple[float, float]] = [((1.0 - EXCLUDE) * rpm_now, (1.0 + EXCLUDE) * rpm_now)]
    refused: list[float] = []
    bad = zoa_unstable(structure, cut_at(rpm_now), depth, rpm_lo, rpm_hi)
    for _ in range(tries):
        pockets = _complement(sorted([*bad, *excluded]), rpm_lo, rpm_hi)
        best: float | None = None
        for p0, p1 in pockets:
            inset = min(INSET * rpm_now, 0.25 * (p1 - p0))
            c = float(round(min(max(rpm_now, p0 + inset), p1 - inset)))  # a whole speed, as S programs it
            if not p0 <= c <= p1:
                continue
            if best is None or abs(c - rpm_now) < abs(best - rpm_now):
                best = c
        if best is None:
            return None
        rho = spectral_radius(structure, cut_at(best), best, depth, steps=steps)
        if rho < 1.0:
            return Pocket(best, rho, tuple(refused))
        refused.append(best)
        excluded.append(((1.0 - EXCLUDE) * best, (1.0 + EXCLUDE) * best))
        excluded.sort()
        merged: list[tuple[float, float]] = []
        for s0, s1 in excluded:
            if merged and s0 <= merged[-1][1]:
                merged[-1] = (merged[-1][0], max(merged[-1][1], s1))
            else:
                merged.append((s0, s1))
        excluded = merged
    return None
