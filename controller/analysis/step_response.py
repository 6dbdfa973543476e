"""Figures of a step response and of a force error, from sampled arrays: rise time, overshoot, RMS.

A step response here is normalised: 0 before the step, 1 the size of the step (the commanded change of
the reference), sampled every ``ts_s`` seconds from the step's sample on. Times in s, overshoot in % of
the step. Each function is a plain closed rule, so that a benchmark of any controller applies the same
one (controller.run.suite, docs/benchmark.md).
"""

from __future__ import annotations

import math

import numpy as np

from ..control import known_plant


def crossing_time_s(step: np.ndarray, ts_s: float, level: float) -> float:
    """The first time the response reaches ``level`` (linear interpolation between the samples on either
    side; 0 when the first sample is already there), NaN when it never does (the rule of the known-plant
    design's promised rise time, :func:`controller.control.known_plant.rise_time_s`)."""
    return known_plant.rise_time_s(step, ts_s, level)


def rise_time_s(step: np.ndarray, ts_s: float, lo: float = 0.1, hi: float = 0.9) -> float:
    """The 10–90 % rise time (by default): from the first crossing of ``lo`` to the first crossing of
    ``hi`` (s); NaN when the response never reaches ``hi``."""
    return crossing_time_s(step, ts_s, hi) - crossing_time_s(step, ts_s, lo)


def overshoot_pct(step: np.ndarray) -> float:
    """How far the response's peak lies beyond the step (% of the step, 0 when it never passes it); NaN
    for an empty response."""
    if not len(step):
        return math.nan
    return float(max(0.0, float(np.max(step)) - 1.0) * 100.0)


def centred_mean(x: np.ndarray, n: int) -> np.ndarray:
    """The centred moving mean over ``n`` samples (the ends padded with the first and last value), as
    long as ``x``; ``x`` itself for n ≤ 1."""
    if n <= 1:
        return np.asarray(x, dtype=float).copy()
    k = np.ones(n) / n
    pad = np.concatenate([np.full(n // 2, x[0]), x, np.full(n - n // 2 - 1, x[-1])])
    out: np.ndarray = np.convolve(pad, k, mode="valid")
    return out


def rms(x: np.ndarray) -> float:
    """Root mean square (NaN for no samples)."""
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if len(x) else math.nan


def window_mask(t_s: np.ndarray, starts_s: list[float] | tuple[float, ...], length_s: float) -> np.ndarray:
    """The samples with start ≤ t < start + length_s for any of the ``starts_s`` (s)."""
    mask = np.zeros(len(t_s), dtype=bool)
    for t0 in starts_s:
        mask |= (t_s >= t0) & (t_s < t0 + length_s)
    return mask
