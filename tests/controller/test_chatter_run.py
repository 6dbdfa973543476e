"""Chatter in a run (controller.run.chatter): detected in chatter-onset within ten revolutions of the depth
step, in no other built-in scenario; the alarm (severity, acknowledgement, active while detected); the
reactions bringing the cut back to stable and the force back to its reference; the nearest stable pocket
against the lobes; the deflection in the deviation trigger; the settings' errors naming the key."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest

from controller import Simulator, builtin_names, load_scenario, simulate
from controller.analysis.lobes import cut_of, spectral_radius, zoa_limit
from controller.analysis.pockets import nearest_stable_speed, zoa_unstable
from controller.params import CuttingParams
from controller.plant.structure import ModalStructure, Mode
from controller.run.scenario import Scenario, ScenarioError, scenario_from_dict
from controller.supervision.chatter_params import ChatterSettings

BENCH_MODE = {"frequency_hz": 922.0, "damping": 0.011, "mass_kg": 0.03993}
X_MODE = ModalStructure(x=(Mode.from_mass(922.0, 0.011, 0.03993),))


def events(r: Any, kind: str) -> list[tuple[float, str, str]]:
    return [e for e in r.events if e[1] == kind]


def with_reaction(sc: Scenario, **changes: Any) -> Scenario:
    return dataclasses.replace(sc, chatter=dataclasses.replace(sc.chatter, **changes))


# --------------------------------------------------------------------------------------------- onset


def test_chatter_onset_is_detected_within_ten_revolutions_of_the_step_across_the_lobe() -> None:
    sc = load_scenario("chatter-onset")
    assert sc.structure is not None and sc.chatter.detect
    # the step crosses the lobe: stable before, unstable after (semi-discretisation, the cut's width)
    cut = cut_of(sc.machine.cutting, sc.operating.ae0_mm)
    assert spectral_radius(sc.structure, cut, 6000.0, 2.0e-3) < 1.0
    assert spectral_radius(sc.structure, cut, 6000.0, 3.5e-3) > 1.0
    step_s = (84.0 - sc.operating.x_start_mm) / sc.operating.feed_mm_s
    latency = []
    for seed in range(3):
        r = simulate(sc, seed=seed, duration_s=0.6)
        onsets = events(r, "chatter_detected")
        assert len(onsets) == 1 and onsets[0][0] > step_s
        latency.append((onsets[0][0] - step_s) * 6000.0 / 60.0)
        assert r.data["chatter"][r.t_s < step_s].sum() == 0
        assert r.data["chatter"][-1] == 1  # it keeps chattering: the slide is held
    assert float(np.median(latency)) <= 10.0


@pytest.mark.parametrize("name", [n for n in builtin_names() if n not in ("chatter-onset", "chatter-avoid")])
def test_no_chatter_is_detected_in_any_other_built_in_scenario(name: str) -> None:
    sc = load_scenario(name)
    sc = with_reaction(sc, detect=True)  # on for the rigid ones too
    r = simulate(sc, seed=1, duration_s=min(sc.duration_s or sc.default_duration_s, 1.0))
    assert not events(r, "chatter_detected") and not r.data["chatter"].any()


# --------------------------------------------------------------------------------------------- alarm


def test_the_chatter_alarm_is_a_warning_active_while_detected_and_acknowledged_like_the_others() -> None:
    sim = Simulator(load_scenario("chatter-onset"), seed=1)
    while not sim.chatter.detected:
        sim.step()
    (alarm,) = sim.snapshot()["alarms"]
    assert alarm["kind"] == "chatter" and alarm["severity"] == "warning" and alarm["reaction"] == "message"
    assert alarm["condition"] == "chatter" and alarm["active"] and not alarm["acknowledged"]
    assert sim.snapshot()["chatter"] == {"detect": True, "detected": True, "reaction": "message"}
    assert sim.acknowledge_alarms() == 1
    (alarm,) = sim.snapshot()["alarms"]
    assert alarm["acknowledged"] and alarm["active"]  # acknowledged, and the chatter goes on
    assert sim.feed_override == 1.0 and not sim.retracted  # a message: the cut goes on


def test_a_repeat_of_an_unacknowledged_chatter_alarm_counts_in_it_and_reacts_once() -> None:
    sc = with_reaction(load_scenario("chatter-avoid"), reaction="width_of_cut")
    sim = Simulator(sc, seed=1)
    for _ in range(round(1.5 / sim.ts_s)):
        sim.step()
    ons = [e for e in sim.events if e[1] == "chatter_detected"]
    commands = [e for e in sim.events if e[1] == "command" and "(chatter)" in e[2]]
    (alarm,) = sim.alarms
    assert alarm["count"] == len(ons) and len(commands) == 1


# ----------------------------------------------------------------------------------------- reactions


def _tail(r: Any, from_s: float) -> dict[str, float]:
    w = r.t_s >= from_s
    err = r.force_n[w] - r.reference_n[w]
    return {"rms_n": float(np.sqrt(np.mean(err * err))), "chatter": float(r.data["chatter"][w].mean())}


def test_moving_the_spindle_to_the_nearest_pocket_ends_the_chatter_and_the_loop_holds_the_reference() -> None:
    sc = load_scenario("chatter-avoid")
    moved = simulate(sc, seed=1)
    kept = simulate(with_reaction(sc, reaction="message"), seed=1)
    (onset,) = events(moved, "chatter_detected")
    (command,) = [e for e in events(moved, "command") if "(chatter)" in e[2]]
    assert command[0] == onset[0] and "spindle 6000 →" in command[2]
    new_rpm = float(command[2].split("→ ")[1].split(" ")[0])
    assert new_rpm != 6000.0 and sc.chatter.rpm_min <= new_rpm <= sc.chatter.rpm_max
    (cleared,) = events(moved, "chatter_cleared")
    assert (cleared[0] - onset[0]) * new_rpm / 60.0 < 20.0  # within twenty revolutions of the move
    late = _tail(moved, 1.0)
    assert late["chatter"] == 0.0 and late["rms_n"] < 0.2  # stable, and the force at its reference
    assert abs(float(np.mean(moved.force_n[moved.t_s >= 1.0])) - 14.0) < 0.05
    still = _tail(kept, 1.0)
    assert still["chatter"] == 1.0 and still["rms_n"] > 2.0 * late["rms_n"]
    # the new speed is stable by the lobes at the width the loop settled to
    width = float(np.mean(moved.data["nominal_ae_mm"][-100:] + moved.data["radial_um"][-100:] * 1e-3))
    cut = cut_of(sc.machine.cutting, width)
    assert sc.structure is not None
    assert spectral_radius(sc.structure, cut, new_rpm, 2.0e-3) < 1.0
    assert spectral_radius(sc.structure, cut, 6000.0, 2.0e-3) > 1.0


def test_reducing_the_width_of_cut_ends_the_chatter_and_the_loop_holds_the_lowered_reference() -> None:
    sc = with_reaction(load_scenario("chatter-avoid"), reaction="width_of_cut")
    r = simulate(sc, seed=1)
    (command,) = [e for e in events(r, "command") if "(chatter)" in e[2]]
    assert "reference 14.00 →" in command[2] and "through the slide" in command[2]
    low = float(command[2].split("→ ")[1].split(" ")[0])
    assert low < 14.0 and r.reference_n[-1] == pytest.approx(low, abs=0.006)
    assert events(r, "chatter_cleared")
    late = _tail(r, 1.0)
    assert late["chatter"] == 0.0 and late["rms_n"] < 0.2
    assert not [e for e in events(r, "command") if "spindle" in e[2]]  # the speed stays


def test_the_nearest_stable_speed_is_stable_by_semi_discretisation_and_nearer_ones_are_not() -> None:
    cut = cut_of(CuttingParams(), 0.5)
    pocket = nearest_stable_speed(X_MODE, lambda rpm: cut, 6000.0, 2.0e-3, 3000.0, 12000.0, margin=1.25)
    assert pocket is not None and pocket.spectral_radius < 1.0
    assert spectral_radius(X_MODE, cut, pocket.rpm, 1.25 * 2.0e-3) == pytest.approx(pocket.spectral_radius)
    # no speed between the present one and the chosen one (beyond the excluded ±2 %) is stable
    between = np.linspace(6000.0, pocket.rpm, 12)[1:-1]
    between = between[np.abs(between - 6000.0) > 0.02 * 6000.0]
    assert all(spectral_radius(X_MODE, cut, float(n), 2.5e-3) >= 1.0 or abs(n - pocket.rpm) < 0.05 * 6000.0
               for n in between)  # fmt: skip


def test_the_unstable_speed_intervals_are_where_the_zero_order_limit_lies_below_the_depth() -> None:
    cut = cut_of(CuttingParams(), 0.4)
    bad = zoa_unstable(X_MODE, cut, 2.0e-3, 3000.0, 12000.0)
    n = np.linspace(3000.0, 12000.0, 901)
    lim = zoa_limit(X_MODE, cut, n)
    inside = np.array([any(a <= v <= b for a, b in bad) for v in n])
    # every speed the zero-order solution calls unstable lies in an interval; the intervals hold little
    # more (their ends are taken with the neighbouring chatter frequencies)
    assert np.all(inside[lim < 2.0e-3])
    assert np.mean(inside[lim >= 2.0e-3]) < 0.05


# ----------------------------------------------------------------------------- surface, deviation


def test_the_static_deflection_of_a_compliant_tool_leaves_stock_the_deviation_trigger_reports() -> None:
    def run(structure: dict[str, Any] | None) -> Any:
        d: dict[str, Any] = {"name": "sle", "mode": "off", "duration_s": 0.3,
                             "operating": {"ae0_mm": 0.343}, "workpiece": {"ap_mm": 2.0},
                             "machine": {"dynamometer": {"noise_n": 0.0}},
                             "coordination": {"mode": "slide"}}  # fmt: skip
        if structure is not None:
            d["machine"]["structure"] = structure
        return simulate(scenario_from_dict(d), seed=0)

    k = 1.5e5  # N/m: a slender tool, slow enough that the wall sees about the static deflection
    soft = run({"y": [{"frequency_hz": 10.0, "damping": 0.3, "stiffness_n_m": k}]})
    rigid = run(None)
    assert not events(rigid, "nc_deviation")
    assert [e for e in events(soft, "nc_deviation") if "stock left" in e[2]]
    # the tool yields away from the material by F̄_fn/k (F_fn < 0 in up milling pushes it out)
    fy = float(np.mean(soft.ffn_n[soft.t_s > 0.15]))
    assert fy < 0.0
    stock_um = -float(np.mean(soft.deviation_um[soft.t_s > 0.15]))
    assert stock_um == pytest.approx(-fy / k * 1e6, rel=0.03)
    assert stock_um > 20.0


# --------------------------------------------------------------------------------------------- errors


@pytest.mark.parametrize(("table", "structure", "message"), [
    ({"rpm_max": 40000.0}, True, r"chatter\.rpm_max must lie in \[600, 30000\] 1/min, got 40000\.0"),
    ({"rpm_min": 9000.0, "rpm_max": 8000.0}, True,
     r"chatter\.rpm_min = 9000 must lie below chatter\.rpm_max"),
    ({"reaction": "spindle_speed"}, False,
     r"chatter\.reaction = 'spindle_speed' needs \[machine\.structure\]"),
    ({"reaction": "stop"}, True, r"chatter\.reaction must be one of message, spindle_speed, width_of_cut"),
    ({"width_factor": 1.0}, True, r"chatter\.width_factor must lie in \(0, 1\)"),
    ({"ratio": -1.0}, True, r"chatter\.ratio must lie in \[0, 100\]"),
    ({"detector": 1}, True, r"\[chatter\] unknown key 'detector'"),
])  # fmt: skip
def test_bad_chatter_settings_are_refused_naming_the_key(table: dict[str, Any], structure: bool,
                                                         message: str) -> None:  # fmt: skip
    d: dict[str, Any] = {"name": "bad", "chatter": table}
    if structure:
        d["machine"] = {"structure": {"x": [BENCH_MODE]}}
    with pytest.raises(ScenarioError, match=message):
        scenario_from_dict(d)


def test_detection_is_on_with_the_structure_and_off_without_by_default() -> None:
    assert scenario_from_dict({"name": "a", "machine": {"structure": {"x": [BENCH_MODE]}}}).chatter.detect
    assert not scenario_from_dict({"name": "b"}).chatter.detect
    on = scenario_from_dict({"name": "c", "chatter": {"detect": True}}).chatter
    assert on == ChatterSettings(detect=True)
    assert not math.isnan(scenario_from_dict({"name": "d"}).chatter.detector.noise_n)
