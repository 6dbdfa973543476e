"""Alarms an operator can handle: ids and severities, acknowledgement one by one, no re-alarm of an
acknowledged unchanged condition, and the recovery after a retract."""

from __future__ import annotations

import pytest

from controller import load_scenario
from controller.overload import SEVERITIES, SEVERITY, severity_of
from controller.simulator import AlarmError, Simulator


def run(sim: Simulator, n: int) -> None:
    for _ in range(n):
        sim.step()


def broken_tool() -> Simulator:
    """paper-fig7 cutting at 10.5 N, then the tool breaks: alarm, retract, mode off."""
    sim = Simulator(load_scenario("paper-fig7"), seed=2)
    run(sim, 1000)
    sim.inject_fault("tool_breakage")
    run(sim, 300)
    return sim


def test_every_alarm_kind_has_a_known_severity() -> None:
    assert set(SEVERITY.values()) <= set(SEVERITIES)
    assert severity_of("unknown", "retract") == "critical"
    assert severity_of("unknown", "feed_hold") == "warning"
    assert severity_of("unknown") == "notice"


def test_tool_breakage_alarm_has_an_id_a_severity_and_an_honest_mode_label() -> None:
    sim = broken_tool()
    (alarm,) = sim.snapshot()["alarms"]
    assert alarm["kind"] == "tool_breakage" and alarm["severity"] == "critical" and alarm["id"] == 1
    snap = sim.snapshot()
    assert snap["retracted"] and snap["mode"] == "off"
    assert "retracted to -200 µm" in snap["mode_label"] and "start position" not in snap["mode_label"]


def test_acknowledge_by_id_and_an_unknown_id_changes_nothing() -> None:
    sim = broken_tool()
    sim.raise_alarm("lagging_loop", "late", "message")
    ids = [a["id"] for a in sim.alarms]
    assert ids == [1, 2]
    with pytest.raises(AlarmError, match="no alarm with id 7"):
        sim.acknowledge_alarms([2, 7])
    assert not any(a["acknowledged"] for a in sim.alarms)
    assert sim.acknowledge_alarms([2]) == 1
    assert [a["acknowledged"] for a in sim.alarms] == [False, True]
    assert sim.acknowledge_alarms([2]) == 0  # twice is harmless


def test_an_acknowledged_unchanged_condition_is_not_alarmed_again() -> None:
    sim = broken_tool()
    sim.acknowledge_alarms()
    run(sim, 2000)
    assert len(sim.alarms) == 1 and sim.alarms[0]["acknowledged"]


def test_recovery_after_tool_breakage_needs_the_acknowledgement_then_cuts_again() -> None:
    sim = broken_tool()
    with pytest.raises(AlarmError, match="acknowledge every alarm"):
        sim.recover("robust")
    assert sim.retracted and sim.mode == "off"  # refused: nothing changed
    sim.acknowledge_alarms([sim.alarms[0]["id"]])
    sim.recover("robust")
    assert sim.mode == "robust" and not sim.retracted and sim.machine.faults.names() == []
    run(sim, 5000)  # 1 s: back into the cut and on the reference
    f = sim.force_n
    assert abs(f - sim.reference_n) < 0.5, f
    assert len(sim.alarms) == 1  # the recovered cut raises nothing new
    assert -200.0 <= sim.machine.slide_um <= 200.0


def test_recover_refuses_an_unknown_mode() -> None:
    sim = broken_tool()
    sim.acknowledge_alarms()
    with pytest.raises(ValueError, match="mode"):
        sim.recover("turbo")
    assert sim.retracted
