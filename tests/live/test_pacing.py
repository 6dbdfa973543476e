"""The pacer on an injected wall clock: samples owed per tick, fractional carry, overruns caught up,
a starved tick's backlog dropped and counted."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.live.pacing import BACKLOG_MAX_S, TICK_S, Pacer

TS = 0.0002


def _run(pacer: Pacer, now: float) -> int:
    tick = pacer.due(now)
    assert tick is not None
    pacer.finish(tick, now)
    return tick.steps


@pytest.mark.parametrize(("speed", "per_tick"), [(1.0, 50), (0.1, 5), (10.0, 500)])
def test_on_time_ticks_owe_speed_times_tick_over_ts(speed: float, per_tick: int) -> None:
    p = Pacer(100.0, TS, speed)
    assert p.due(100.0 + TICK_S * 0.999) is None  # not yet
    for i in range(1, 21):
        now = 100.0 + i * TICK_S
        assert p.next_tick == pytest.approx(now)
        tick = p.due(now)
        assert tick is not None and tick.steps == per_tick and not tick.overrun and not tick.starved
        assert p.finish(tick, now) == 0.0


def test_fractional_counts_carry_over() -> None:
    p = Pacer(0.0, TS, 0.33)  # 16.5 samples per tick
    steps = [_run(p, i * TICK_S) for i in range(1, 101)]
    assert set(steps) == {16, 17}
    assert sum(steps) == math.floor(100 * 16.5 + 1e-9)


def test_a_late_tick_is_an_overrun_and_catches_up_on_the_grid() -> None:
    p = Pacer(0.0, TS, 1.0)
    now = 0.045  # deadline 0.01; 35 ms late: ticks 1..4 are due
    tick = p.due(now)
    assert tick is not None and tick.overrun and not tick.starved
    assert tick.late_s == pytest.approx(0.035)
    assert tick.steps == 4 * 50
    assert p.finish(tick, now) == 0.0
    assert p.next_tick == pytest.approx(0.05)  # the grid of the anchor, not now + tick
    assert _run(p, 0.05) == 50


def test_a_starved_tick_runs_one_tick_drops_the_backlog_and_reanchors() -> None:
    p = Pacer(0.0, TS, 2.0)
    late = BACKLOG_MAX_S + 0.15
    tick = p.due(TICK_S + late)
    assert tick is not None and tick.starved and tick.overrun
    assert tick.steps == 100  # one tick's worth at 2x
    after = TICK_S + late + 0.003  # the samples took 3 ms of wall time
    assert p.finish(tick, after) == pytest.approx((after - TICK_S) * 2.0)
    assert p.next_tick == pytest.approx(after + TICK_S)
    assert _run(p, after + TICK_S) == 100


def test_reset_changes_speed_and_sample_time() -> None:
    p = Pacer(0.0, TS, 1.0)
    _run(p, TICK_S)
    p.reset(5.0, 0.001, 0.5)
    assert p.due(5.0 + TICK_S * 0.5) is None
    assert _run(p, 5.0 + TICK_S) == 5


@given(
    speed=st.floats(0.1, 10.0),
    gaps=st.lists(st.floats(0.0, BACKLOG_MAX_S), min_size=1, max_size=60),
)
def test_without_starvation_machine_time_follows_the_wall_clock(speed: float, gaps: list[float]) -> None:
    """Wake-ups at any times no later than the backlog limit: the samples run so far are exactly those
    due at the last tick boundary passed, floor(floor(elapsed / tick) · speed · tick / ts)."""
    p = Pacer(0.0, TS, speed)
    now = 0.0
    total = 0
    for gap in gaps:
        now += gap  # the next deadline is after the previous wake-up: never more than gap late
        tick = p.due(now)
        if tick is None:
            continue
        assert not tick.starved
        total += tick.steps
        assert p.finish(tick, now) == 0.0
        ticks = int(now / TICK_S + 1e-9)
        assert total == int(ticks * speed * TICK_S / TS + 1e-9)
