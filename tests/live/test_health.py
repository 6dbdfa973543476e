"""The loop's health figures: garbage-collector pauses lined up with late ticks."""

from __future__ import annotations

import gc
import time

import pytest

from app.live.health import GcPauses, HealthStats


def _garbage(n: int) -> None:
    for _ in range(n):  # reference cycles: only the cyclic collector frees them
        a: list[object] = []
        a.append(a)


def test_a_collection_is_timed_and_counted_by_its_generation() -> None:
    pauses = GcPauses()
    pauses.install()
    try:
        _garbage(50_000)
        t0 = time.perf_counter()
        gc.collect(2)
        t1 = time.perf_counter()
    finally:
        pauses.remove()
    assert pauses._callback not in gc.callbacks
    assert pauses.collections[2] >= 1
    start, end, gen = next(e for e in pauses.log if e[2] == 2 and e[0] >= t0)
    assert t0 <= start <= end <= t1 and gen == 2
    # all of the collection lies within [t0, t1]; half of [start, end] lies within its first half
    assert pauses.overlap_s(t0, t1) >= end - start
    mid = (start + end) / 2
    assert pauses.overlap_s(start, mid) == pytest.approx(mid - start, abs=1e-12)
    assert pauses.overlap_s(end, end + 1.0) == 0.0
    assert pauses.longest_s >= end - start and pauses.total_s >= end - start


def test_an_overrun_reports_the_collection_within_its_lateness() -> None:
    stats = HealthStats()
    stats.gc.install()
    try:
        t_due = time.perf_counter()
        _garbage(50_000)
        gc.collect(2)  # the tick due at t_due waits through this
        now = time.perf_counter()
    finally:
        stats.gc.remove()
    stats.overrun(time.time(), 1.25, now - t_due, now)
    collected_s = sum(e - s for s, e, _ in stats.gc.log if s >= t_due)
    (entry,) = stats.figures(stepping=True, speed=1.0, step_us=None)["last_overruns"]
    assert entry["t_s"] == 1.25 and entry["late_ms"] == pytest.approx((now - t_due) * 1e3)
    assert entry["gc_ms"] == pytest.approx(collected_s * 1e3) and 0.0 < entry["gc_ms"] <= entry["late_ms"]
    # an overrun with no collection in its lateness says so
    later = time.perf_counter() + 1.0
    stats.overrun(time.time(), 2.0, 0.5, later)
    assert stats.figures(stepping=True, speed=1.0, step_us=None)["last_overruns"][-1]["gc_ms"] == 0.0
