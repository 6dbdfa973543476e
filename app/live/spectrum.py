"""The window of a force spectrum: which recent samples are transformed (GET /api/spectrum, the run
reports). The numerics are :mod:`controller.analysis.spectrum`'s; this module picks the samples.

From the newest sample back, at most ``seconds`` of samples are taken that all belong to the newest
sample's run, were cut at its spindle speed and are finite in every channel asked for (a dropout's NaN
ends the window). A stretch that is cut short that way, rather than by ``seconds``, loses its first
revolution: the revolution mean (``force_n``) still spans the samples before it. Of what is left, the
longest tail that spans a whole number (≥ 2) of revolutions is transformed
(:func:`controller.analysis.spectrum.whole_revolutions`), so every spindle and tooth harmonic lies on a
bin and shows its amplitude. Amplitudes in N, frequencies in Hz.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from controller.analysis.spectrum import (
    WINDOW,
    amplitude_spectrum,
    harmonic_marks,
    noise_floor,
    peak_hold,
    whole_revolutions,
)

CHANNELS = ("ff_n", "ffn_n", "force_n")  # what a spectrum can be taken of: the forces, in N
RAW = ("ff_n", "ffn_n")  # the dynamometer's channels, whose noise floor σ√(6/N) is stated
MIN_REVS = 2
SECONDS_RANGE = (0.01, 10.0)
DEFAULT_SECONDS = 1.0
MAX_POINTS_RANGE = (16, 25_001)  # 10 s at 5 kHz is 25 001 bins
DEFAULT_MAX_POINTS = 4096
COLUMNS = ("t_s", "run_id", "spindle_rpm")


def _not_ready(reason: str, base: dict[str, Any]) -> dict[str, Any]:
    return {**base, "ready": False, "reason": reason, "samples": 0, "revolutions": 0, "freq_hz": [],
            "channels": {}}  # fmt: skip


def window_of(cols: Mapping[str, np.ndarray], fields: Sequence[str], n_max: int,
              ts_s: float) -> tuple[int, int, str]:  # fmt: skip
    """(start, stop, reason) of the samples to transform, indices into the columns (oldest first;
    ``run_id`` optional, ``spindle_rpm`` and ``fields`` required); stop − start spans whole revolutions,
    or start == stop and the reason says why there is none."""
    rpm = cols["spindle_rpm"]
    n = len(rpm)
    if n == 0:
        return 0, 0, "no samples yet"
    last = n - 1
    keep = np.ones(n, dtype=bool)
    if "run_id" in cols:
        keep &= cols["run_id"] == cols["run_id"][last]
    keep &= rpm == rpm[last]
    for f in fields:
        keep &= np.isfinite(cols[f])
    if not keep[last]:
        return n, n, "the newest sample is not finite (a dropout)"
    breaks = np.flatnonzero(~keep)
    start = int(breaks[-1]) + 1 if breaks.size else 0
    start = max(start, n - n_max)
    spr = 60.0 / (float(rpm[last]) * ts_s)
    if not (math.isfinite(spr) and spr > 0.0):
        return n, n, "the spindle stands still"
    if n - start < n_max:  # cut short: the revolution mean still spans samples before the stretch
        start += math.ceil(spr)
    samples, _ = whole_revolutions(spr, max(0, n - start), min_revs=MIN_REVS)
    if samples == 0:
        why = f"fewer than {MIN_REVS} revolutions at {rpm[last]:g} 1/min in this run yet"
        return n, n, why
    return n - samples, n, ""


def spectrum_body(cols: Mapping[str, np.ndarray], fields: Sequence[str], *, ts_s: float, teeth: int,
                  noise_n: float, seconds: float, max_points: int) -> dict[str, Any]:  # fmt: skip
    """The body of a spectrum of ``fields`` over at most ``seconds`` of the columns ``cols`` (see the
    module docstring; the columns as read, oldest first), with the harmonic marks of ``teeth`` teeth and
    the noise floor of the dynamometer's σ = noise_n (N)."""
    n_max = max(1, round(seconds / ts_s))
    base: dict[str, Any] = {"ts_s": ts_s, "teeth": teeth, "window": WINDOW, "fields": list(fields),
                            "seconds_asked": seconds}  # fmt: skip
    start, stop, reason = window_of(cols, fields, n_max, ts_s)
    if stop - start == 0:
        return _not_ready(reason, base)
    rpm = float(cols["spindle_rpm"][stop - 1])
    n = stop - start
    spr = 60.0 / (rpm * ts_s)
    marks = harmonic_marks(rpm, teeth, ts_s)
    specs = {f: amplitude_spectrum(cols[f][start:stop], ts_s) for f in fields}
    first = next(iter(specs.values()))
    freq, held = peak_hold(first.freq_hz, np.array([s.amplitude for s in specs.values()]), max_points)
    channels = {}
    for row, (f, s) in zip(held, specs.items(), strict=True):
        channels[f] = {"amplitude_n": row.tolist(), "mean_n": s.mean,
                       "harmonics_n": [s.at(h) for h in marks.harmonics_hz]}  # fmt: skip
    t = cols["t_s"]
    return {**base, "ready": True, "reason": "", "samples": n, "revolutions": round(n / spr),
            "t_from_s": float(t[start]), "t_to_s": float(t[stop - 1]), "spindle_rpm": rpm,
            "spindle_hz": marks.spindle_hz, "tooth_hz": marks.tooth_hz, "nyquist_hz": marks.nyquist_hz,
            "resolution_hz": first.resolution_hz, "bins": len(first.amplitude), "points": len(freq),
            "noise_floor_n": noise_floor(noise_n, n), "harmonics_hz": list(marks.harmonics_hz),
            "aliases": [{"freq_hz": a, "order": k} for a, k in marks.aliases],
            "freq_hz": freq.tolist(), "channels": channels}  # fmt: skip
