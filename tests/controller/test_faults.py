"""Each injected fault is detected (event), shown (snapshot) and handled as documented; the detectors
raise nothing on healthy runs; the loop-health judgement."""

from __future__ import annotations

import math

import pytest

from controller import MODES, builtin_names, load_scenario
from controller.run.scenario import scenario_from_dict
from controller.run.simulator import Simulator
from controller.supervision.faults import FaultDetectors, judge_loop_health
from controller.supervision.overload import SafetyParams


def run(sim: Simulator, n: int) -> None:
    for _ in range(n):
        sim.step()


def kinds(sim: Simulator, kind: str) -> list[str]:
    return [d for _, k, d in sim.events if k == kind]


def faulted(fault: str, *, before: int = 1000, after: int = 500) -> Simulator:
    sim = Simulator(load_scenario("paper-fig7"), seed=2)
    run(sim, before)
    assert not kinds(sim, "fault_detected") and not sim.alarms
    sim.inject_fault(fault)
    run(sim, after)
    return sim


@pytest.mark.parametrize(
    "name", ["demo", "paper-fig7", "paper-fig8", "material-zone", "unknown-geometry", "spindle-change"]
)
@pytest.mark.parametrize("mode", ["robust", "fixed"])
def test_no_false_detections_on_healthy_runs(name: str, mode: str) -> None:
    sim = Simulator(load_scenario(name), mode=mode, seed=3)
    run(sim, 2500)  # 0.5 s
    assert kinds(sim, "fault_detected") == [] and sim.alarms == []


def test_dropout_detected_shown_and_held() -> None:
    sim = faulted("dropout", after=10)
    assert any(d.startswith("dropout") for d in kinds(sim, "fault_detected"))
    snap = sim.snapshot()
    assert "dropout" in snap["faults_detected"] and snap["alarms"][0]["kind"] == "sensor_fault"
    held = sim.command_um
    run(sim, 100)  # 20 ms of NaN: the command holds and stays finite
    assert sim.command_um == held and math.isfinite(sim.command_um)
    sim.inject_fault("clear")
    run(sim, 60)  # the mean stays NaN while a bad sample is inside its one-revolution window
    assert any(d.startswith("dropout") for d in kinds(sim, "fault_cleared"))
    assert "dropout" not in sim.snapshot()["faults_detected"]


def test_stale_detected_and_the_controller_holds() -> None:
    sim = faulted("stale", after=30)
    assert any(d.startswith("stale") for d in kinds(sim, "fault_detected"))
    assert "stale" in sim.snapshot()["faults_detected"]
    assert sim.alarms[0]["kind"] == "sensor_fault"
    held = sim.command_um
    run(sim, 200)
    assert sim.command_um == held  # a frozen signal is treated as no signal
    assert "tool_breakage" not in sim.snapshot()["faults_detected"]  # judged on a valid signal only
    sim.inject_fault("clear")
    run(sim, 5)
    assert "stale" not in sim.snapshot()["faults_detected"]


def test_spike_detected_one_revolution_late_and_only_logged() -> None:
    sim = faulted("spike", after=60)
    ev = [d for d in kinds(sim, "fault_detected") if d.startswith("spike")]
    assert len(ev) == 1
    assert sim.alarms == []  # the revolution mean attenuates it 50×: an event, no alarm
    run(sim, 200)
    assert len([d for d in kinds(sim, "fault_detected") if d.startswith("spike")]) == 1


def spikes(sim: Simulator, since: int = 0) -> list[str]:
    return [d for _, k, d in sim.events[since:] if k == "fault_detected" and d.startswith("spike")]


# the spike detector judges a sample against its neighbours of a rigid tool's force; a compliant tool
# point's vibration (the chatter scenarios) roughens the force so that it reports spikes: not covered
RIGID = [n for n in builtin_names() if load_scenario(n).structure is None]


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", RIGID)
def test_spike_detector_quiet_on_every_normal_cut_and_sees_every_injected_spike(name: str, mode: str) -> None:
    """No spike event without an injected spike over a whole built-in scenario (demo: 3 s) under every
    controller, the paper's bursting loop included; then spikes injected every 61 ms along the same run
    (while the detector has a whole history: a revolution is a whole number of samples, and not within two
    revolutions of a re-engagement) are each reported within a revolution and a sample.
    The paper's loop moves the slide so fast at times that a spike near a tooth's edge cannot be told
    from the cut; there most of them, elsewhere every one."""
    sc = load_scenario(name)
    dur = sc.duration_s or 3.0
    clean = Simulator(sc, mode=mode, seed=4)
    run(clean, round(dur / clean.ts_s))
    assert spikes(clean) == []
    sim = Simulator(sc, mode=mode, seed=4)
    run(sim, 1500)  # 0.3 s: the approach
    seen = tried = 0
    while sim.t_s + 0.07 < dur:
        run(sim, 305)
        if not sim.detectors.spike_ready:
            continue
        n = len(sim.events)
        sim.inject_fault("spike")
        run(sim, round(sim.machine.samples_per_rev) + 2)
        if not sim.detectors.spike_ready:  # a re-engagement meanwhile started the history afresh
            continue
        tried += 1
        seen += len(spikes(sim, n)) == 1
    assert tried >= 2
    if mode == "paper":
        assert seen >= 0.75 * tried, (seen, tried)
    else:
        assert seen == tried, (seen, tried)


def test_spike_detector_inactive_at_a_fractional_revolution() -> None:
    det = FaultDetectors(SafetyParams(), 0.0002, 37.5)
    assert not det.spike_active
    assert FaultDetectors(SafetyParams(), 0.0002, 50.0).spike_active


def test_stuck_slide_detected_feed_held_and_restored_after_clear_and_ack() -> None:
    # a stuck slide that the command does not ask to move is invisible (and harmless): a lower set-point
    # makes the controller ask for a retreat of ~100 µm, which the slide does not follow
    sim = faulted("stuck", after=1)
    sim.set_tuning(reference_n=8.0)
    run(sim, 500)
    assert any(d.startswith("stuck") for d in kinds(sim, "fault_detected"))
    snap = sim.snapshot()
    assert "stuck" in snap["faults_detected"] and snap["feed_hold"]
    assert sim.alarms[0]["kind"] == "slide_stuck" and sim.machine.feed_mm_s == 0.0
    sim.acknowledge_alarms()  # still stuck: the feed stays held; the unchanged condition does not re-alarm
    run(sim, 50)
    assert sim.machine.feed_mm_s == 0.0 and all(a["acknowledged"] for a in sim.alarms)
    assert sim.snapshot()["alarms"][0]["active"] is True
    sim.inject_fault("clear")
    run(sim, 50)
    assert "stuck" not in sim.snapshot()["faults_detected"]
    sim.acknowledge_alarms()
    assert sim.machine.feed_mm_s == 10.0


def test_tool_breakage_detected_and_retracted() -> None:
    sim = faulted("tool_breakage", after=200)
    assert any(d.startswith("tool_breakage") for d in kinds(sim, "fault_detected"))
    snap = sim.snapshot()
    assert "tool_breakage" in snap["faults_detected"] and snap["retracted"] and snap["mode"] == "off"
    assert sim.alarms[0]["kind"] == "tool_breakage"
    run(sim, 250)
    assert sim.command_um == -sim.tuning.travel_um and sim.machine.slide_um < -190.0


def test_inclusion_detected_and_alarmed_without_stopping() -> None:
    sim = faulted("inclusion", after=100)
    assert any(d.startswith("inclusion") for d in kinds(sim, "fault_detected"))
    assert sim.alarms[0]["kind"] == "inclusion" and sim.alarms[0]["reaction"] == "message"
    assert sim.mode == "robust" and sim.machine.feed_mm_s == 10.0


def test_scheduled_fault_sequence_is_detected() -> None:
    sc = scenario_from_dict(
        {
            "name": "f",
            "schedule": [
                {"at_s": 0.1, "fault": "dropout"},
                {"at_s": 0.12, "fault": "clear"},
                {"at_s": 0.2, "fault": "stuck"},
                {"at_s": 0.22, "reference_n": 9.0},
            ],
        }
    )
    sim = Simulator(sc)
    run(sim, 1500)
    det = kinds(sim, "fault_detected")
    assert any(d.startswith("dropout") for d in det) and any(d.startswith("stuck") for d in det)


def test_judge_loop_health() -> None:
    ok = {"rtf": 1.0, "lateness_p99_ms": 1.0, "overruns": 0}
    assert judge_loop_health(ok) == []
    assert judge_loop_health({**ok, "rtf": 0.0}) == []  # not stepping
    assert judge_loop_health({**ok, "rtf": 0.5}, speed=None) == []  # as fast as possible
    slow = judge_loop_health({"rtf": 0.8, "lateness_p99_ms": 30.0, "overruns": 7}, prev_overruns=1)
    assert [k for k, _ in slow] == ["fault_detected"] * 3
    assert all(d.startswith("lagging_loop") for _, d in slow) and "6 overrun" in slow[2][1]
    # one late tick that was caught up with is jitter, not an alarm
    assert judge_loop_health({**ok, "lateness_p99_ms": 12.0, "overruns": 2}, prev_overruns=0) == []
    stalled = judge_loop_health({**ok, "dropped_s": 0.15}, prev_dropped_s=0.05)
    assert len(stalled) == 1 and "100 ms of machine time dropped" in stalled[0][1]
    assert judge_loop_health({**ok, "lateness_p99_ms": None}) == []
