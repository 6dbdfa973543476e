"""The window of a spectrum (app.live.spectrum.window_of): the newest run, its present spindle speed,
finite samples only, the first revolution of a stretch cut short left out, whole revolutions; each case
against the indices worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.live.spectrum import spectrum_body, window_of

TS = 2e-4


def columns(rpm: list[tuple[int, float]], run: list[tuple[int, int]] | None = None) -> dict[str, np.ndarray]:
    """Columns of runs of samples: rpm as (count, speed) pieces, run_id likewise (default: one run)."""
    speed = np.concatenate([np.full(n, v) for n, v in rpm])
    n = len(speed)
    ids = np.concatenate([np.full(c, float(i)) for c, i in run]) if run else np.ones(n)
    t = np.arange(n) * TS
    return {"t_s": t, "run_id": ids, "spindle_rpm": speed, "ff_n": np.sin(t * 700), "force_n": np.ones(n)}


def test_a_steady_stretch_longer_than_asked_is_taken_whole():
    cols = columns([(6000, 6000.0)])
    assert window_of(cols, ["ff_n"], 5000, TS) == (1000, 6000, "")  # 100 revolutions of 50 samples


def test_a_speed_change_starts_the_window_one_revolution_after_it():
    cols = columns([(3000, 6000.0), (1000, 8000.0)])  # 8000 rpm: 37.5 samples per revolution
    start, stop, why = window_of(cols, ["ff_n"], 5000, TS)
    # 1000 samples at 8000 rpm less the first (38 samples, the ceiling of 37.5): 962 left, 12 × 75 = 900
    assert (start, stop, why) == (4000 - 900, 4000, "")


def test_a_new_run_and_a_dropout_end_the_window():
    cols = columns([(4000, 6000.0)], run=[(1500, 1), (2500, 2)])
    assert window_of(cols, ["ff_n"], 5000, TS) == (4000 - 2450, 4000, "")  # 2500 − 50: 49 revolutions
    cols["force_n"][3700] = math.nan
    assert window_of(cols, ["ff_n"], 5000, TS) == (4000 - 2450, 4000, "")  # not a channel asked for
    assert window_of(cols, ["ff_n", "force_n"], 5000, TS) == (4000 - 200, 4000, "")  # 299 − 50 → 4 revs
    cols["ff_n"][-1] = math.nan
    assert window_of(cols, ["ff_n"], 5000, TS)[2] == "the newest sample is not finite (a dropout)"


def test_fewer_than_two_revolutions_are_no_window():
    cols = columns([(140, 6000.0)])
    start, stop, why = window_of(cols, ["ff_n"], 5000, TS)
    assert start == stop and why == "fewer than 2 revolutions at 6000 1/min in this run yet"
    body = spectrum_body(cols, ["ff_n"], ts_s=TS, teeth=2, noise_n=0.5, seconds=1.0, max_points=100)
    assert body["ready"] is False and body["reason"] == why and body["channels"] == {}
    assert window_of(columns([(150, 6000.0)]), ["ff_n"], 5000, TS) == (50, 150, "")  # 150 − 50: two


@pytest.mark.parametrize(("n_max", "want"), [(1000, 900), (5000, 4800), (137, 86)])
def test_whole_revolutions_or_the_closest_to_whole(n_max, want):
    """7000 rpm: 42.857 samples per revolution, 7 revolutions are 300 samples; below 300 the closest to
    whole of 2 (85.71) and 3 (128.57) revolutions."""
    start, stop, _ = window_of(columns([(6000, 7000.0)]), ["ff_n"], n_max, TS)
    assert stop - start == want
