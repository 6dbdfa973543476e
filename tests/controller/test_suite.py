"""The benchmark suite as data (controller.run.suite): the same seed gives the same cases, the drawn
parameters lie in the ranges the module documents, every case is a valid scenario, and v1 is pinned:
its fingerprint over seeds 0–4 may never change (a change is a new suite, v2)."""

from __future__ import annotations

import itertools

import pytest

from controller import Scenario
from controller.run.suite import (
    GAINS,
    SENSOR_AFTER_S,
    V1,
    V1_BUILTINS,
    Suite,
    SuiteError,
    fingerprint,
    get_suite,
)

# sha256 of v1's cases for seeds 0..4 (the built-ins' files included): the versioning rule, docs/benchmark.md
V1_FINGERPRINT = "0845afbd3d51b23bbfd864bfa0b6eb7db5a7ae59ef946fb4252c3cb99c7d5be9"
SEEDS = range(40)


def by_name(seed: int) -> dict[str, object]:
    return {c.name: c for c in V1.cases(seed)}


def test_v1_is_pinned() -> None:
    assert fingerprint(V1, range(5)) == V1_FINGERPRINT


def test_the_same_seed_gives_the_same_cases_and_another_seed_other_draws() -> None:
    a = [c.definition() for c in V1.cases(7)]
    assert a == [c.definition() for c in V1.cases(7)]
    b = [c.definition() for c in V1.cases(8)]
    assert [d["name"] for d in a] == [d["name"] for d in b]
    drawn = [i for i, (x, y) in enumerate(zip(a, b, strict=True)) if x != y]
    assert len(drawn) == len(a) - len(V1_BUILTINS)  # every family case is drawn anew, no built-in is
    assert fingerprint(V1, [7]) != fingerprint(V1, [8])


def test_a_family_draws_from_its_own_stream() -> None:
    """Family i of seed s draws from SeedSequence([key, 1, s, i]) alone: a suite of only the families up
    to it gives it the same cases, whatever the families after it draw."""
    first_four = Suite("first-four", V1.number, V1.families[:4])
    assert first_four.families[3].name == "setpoint"
    mine = [c.definition() for c in first_four.cases(5) if c.family == "setpoint"]
    assert mine == [c.definition() for c in V1.cases(5) if c.family == "setpoint"]


def test_every_case_is_a_valid_scenario_and_names_are_unique() -> None:
    for seed in range(3):
        cases = V1.cases(seed)
        assert len({c.name for c in cases}) == len(cases)
        for c in cases:
            assert isinstance(c.scenario(), Scenario)
            twin = c.twin_scenario()
            assert (twin is None) == (c.family != "gain")


def _in(x: float, lo: float, hi: float) -> bool:
    return lo - 1e-4 <= x <= hi + 1e-4  # the 4-decimal rounding


def test_the_drawn_parameters_lie_in_the_documented_ranges() -> None:
    for seed in SEEDS:
        c = by_name(seed)
        for g in GAINS:
            case = c[f"gain-x{g:g}"]
            t = case.table
            assert _in(t["tuning"]["reference_n"] / g, 8.5, 9.5)
            (step,) = t["schedule"]
            assert _in(step["at_s"], 0.55, 0.65) and case.step_t_s == step["at_s"]
            assert step["reference_n"] == pytest.approx(1.1 * t["tuning"]["reference_n"], abs=1e-4)
            assert t["machine"]["cutting"]["ktc_n_mm2"] == pytest.approx(767.0 * g)
            assert case.twin == {k: v for k, v in t.items() if k != "schedule"}
        noise = c["noise"].table
        assert _in(noise["machine"]["dynamometer"]["noise_n"], 0.1, 2.0)
        assert _in(noise["tuning"]["reference_n"], 9.5, 11.5)
        sp = c["setpoint"].table
        levels = [sp["tuning"]["reference_n"]] + [e["reference_n"] for e in sp["schedule"]]
        assert _in(levels[0], 9.0, 11.0) and all(_in(v, 8.0, 12.5) for v in levels[1:])
        assert all(abs(b - a) >= 1.0 for a, b in itertools.pairwise(levels))
        for e, t0 in zip(sp["schedule"], (0.45, 0.80, 1.15), strict=True):
            assert _in(e["at_s"], t0 - 0.05, t0 + 0.05)
        (zone,) = c["zone"].table["workpiece"]["zones"]
        assert _in(zone["x_from_mm"], 82.5, 84.5) and _in(zone["x_to_mm"] - zone["x_from_mm"], 1.5, 3.0)
        k = zone["k_scale"]
        assert _in(k, 1.1, 1.35) if zone["name"] == "harder" else _in(k, 0.85, 0.95)
        wp = c["geometry"].table["workpiece"]
        (_, _), (d0, _), (d1, depth) = wp["ap_mm"]
        assert _in(d0, 82.5, 86.0) and _in(d1 - d0, 1.0, 3.0) and _in(abs(depth - 2.0), 0.05, 0.2)
        (_, _), (a0, _), (a1, off), (a2, off2), (a3, back) = wp["ae_offset_mm"]
        assert _in(a0, 82.5, 84.0) and _in(a1 - a0, 1.0, 3.0) and _in(a2 - a1, 1.0, 2.0)
        assert _in(a3 - a2, 1.0, 3.0) and off == off2 and back == 0.0 and _in(abs(off), 0.01, 0.04)
        assert c["geometry"].steps_x_mm == tuple(sorted((a0, d0)))
        (spin,) = c["spindle"].table["schedule"]
        assert _in(spin["at_s"], 0.45, 0.65)
        rpm = spin["spindle_rpm"]
        assert _in(rpm, 4500, 5400) or _in(rpm, 6600, 9000)
        for fault, lasting in (("dropout", (0.01, 0.04)), ("stale", (0.02, 0.06)), ("spike", None)):
            case = c[f"sensor-{fault}"]
            sched = case.table["schedule"]
            assert sched[0]["fault"] == fault and _in(sched[0]["at_s"], 0.5, 0.8)
            if lasting is None:
                assert len(sched) == 1
                end = sched[0]["at_s"]
            else:
                assert sched[1]["fault"] == "clear" and _in(sched[1]["at_s"] - sched[0]["at_s"], *lasting)
                end = sched[1]["at_s"]
            assert case.blind_t_s == ((sched[0]["at_s"], pytest.approx(end + SENSOR_AFTER_S)),)


def test_both_sides_of_the_two_sided_draws_occur() -> None:
    zones = {by_name(s)["zone"].table["workpiece"]["zones"][0]["name"] for s in SEEDS}
    rpms = [by_name(s)["spindle"].table["schedule"][0]["spindle_rpm"] for s in SEEDS]
    assert zones == {"harder", "softer"}
    assert min(rpms) < 6000 < max(rpms)
    sigmas = [by_name(s)["noise"].table["machine"]["dynamometer"]["noise_n"] for s in SEEDS]
    assert min(sigmas) < 0.3 and max(sigmas) > 1.0  # log-uniform over [0.1, 2]: both decades


def test_the_builtins_run_with_their_steps() -> None:
    c = by_name(0)
    assert [n for n in c if c[n].family == "builtin"] == list(V1_BUILTINS)
    assert c["paper-fig7"].steps_x_mm == (84.0,) and c["paper-fig7"].steps_t_s == ()
    assert c["demo"].steps_x_mm == () and c["demo"].builtin == "demo"
    assert "paper-fig7.toml" not in c["paper-fig7"].definition()["text"]  # the file's text, not its name
    assert c["paper-fig7"].definition()["text"].startswith('name = "paper-fig7"')


def test_an_unknown_suite_is_refused_naming_the_known_ones() -> None:
    assert get_suite("v1") is V1
    with pytest.raises(SuiteError, match="unknown suite 'v2'; suites: v1"):
        get_suite("v2")
