"""The health watch: which of the loop's lags become lagging_loop alarms, and when."""

from __future__ import annotations

import time
from typing import Any

from app.api.routes_safety import HealthWatch
from app.live.loop import RUNNING
from conftest import wait_for


class _Machine:
    def __init__(self) -> None:
        self.alarms: list[str] = []
        self.log_lines: list[tuple[str, str]] = []

    def log(self, kind: str, detail: str) -> None:
        self.log_lines.append((kind, detail))

    def raise_alarm(self, kind: str, message: str) -> None:
        assert kind == "lagging_loop"
        self.alarms.append(message)


class _Loop:
    """What the watch reads of a LiveLoop: its health figures, run number and state, and ``call``."""

    def __init__(self) -> None:
        self.alive = True
        self.run_state = RUNNING
        self.speed = 1.0
        self.run_id = 1
        self.overruns = 0
        self.figures: dict[str, Any] = {"rtf": 1.0, "lateness_p99_ms": 1.0, "overruns": 0, "dropped_s": 0.0}
        self.machine = _Machine()

    def health(self) -> dict[str, Any]:
        return dict(self.figures)

    def call(self, fn: Any) -> None:
        fn(self.machine)


def test_each_finding_is_reported_at_its_onset_and_a_new_run_starts_afresh() -> None:
    loop = _Loop()
    watch = HealthWatch(loop, period_s=0.01)  # type: ignore[arg-type]
    watch.start()
    try:
        alarms = loop.machine.alarms
        time.sleep(0.1)
        assert alarms == []  # healthy: nothing
        loop.figures["lateness_p99_ms"] = 60.0  # late ticks: an onset
        assert wait_for(lambda: len(alarms) == 1, 2)
        assert "tick lateness p99 60.0 ms" in alarms[0]
        time.sleep(0.1)
        assert len(alarms) == 1  # still late: not reported again within REPORT_EVERY_S
        loop.figures["dropped_s"] = 0.2  # a stall dropped machine time: a new finding, reported at once
        assert wait_for(lambda: len(alarms) == 2, 2)
        assert "200 ms of machine time dropped" in alarms[1] and "tick lateness" not in alarms[1]
        loop.run_id = 2  # a reset: the new run has no alarm, its lag is an onset
        assert wait_for(lambda: len(alarms) == 3, 2)
        assert "tick lateness" in alarms[2]
        loop.figures["lateness_p99_ms"] = 1.0
        assert wait_for(lambda: watch.lagging is False, 2)
        assert loop.machine.log_lines[-1] == ("fault_cleared", "lagging_loop: real time again")
    finally:
        watch.stop()
