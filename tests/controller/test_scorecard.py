"""The scorecard's summary of a controller's runs (controller.run.scorecard) against the same summary
computed by hand (statistics.median, plain sums), and its independence of the order the runs came in."""

from __future__ import annotations

import statistics

from hypothesis import given, settings
from hypothesis import strategies as st

from controller.run.scorecard import scorecard

DESIGN_RISE_S = 0.04


def record(family: str, seed: int, *, steady: float | None, step: float | None, sat: int = 0,
           alarms: int = 0, gain: float | None = None, rise: float | None = None,
           over: float | None = None) -> dict:  # fmt: skip
    figures = {"steady_rms_error_n": steady, "step_rms_error_n": step, "samples": 1000,
               "saturated_samples": sat, "alarms": alarms}  # fmt: skip
    if gain is not None:
        figures.update(rise_time_s=rise, overshoot_pct=over)
    return {"family": family, "case": f"{family}-{gain}", "seed": seed, "gain": gain, "figures": figures}


RUNS = [
    record("builtin", 0, steady=0.10, step=0.30, sat=100, alarms=1),
    record("builtin", 1, steady=0.20, step=None),
    record("setpoint", 0, steady=0.40, step=0.90, sat=10),
    record("sensor", 0, steady=None, step=0.50, alarms=2),
    record("gain", 0, steady=5.0, step=9.0, gain=0.5, rise=0.044, over=1.0),
    record("gain", 1, steady=5.0, step=9.0, gain=0.5, rise=0.052, over=3.0),
    record("gain", 2, steady=5.0, step=9.0, gain=0.5, rise=None, over=0.0),
    record("gain", 0, steady=5.0, step=9.0, gain=2.0, rise=0.020, over=40.0, sat=890),
]


def test_the_summary_is_the_hand_computed_one() -> None:
    c = scorecard(RUNS, DESIGN_RISE_S)
    assert c["steady_rms_error_n"] == statistics.median([0.10, 0.20, 0.40])  # gain runs left out
    assert c["step_rms_error_n"] == statistics.median([0.30, 0.90, 0.50])
    assert c["saturated_share"] == (100 + 10 + 890) / 8000
    assert (c["alarms"], c["alarms_unprovoked"], c["runs"]) == (3, 1, 8)
    half, double = c["gains"]
    assert half["gain"] == 0.5 and half["runs"] == 3 and half["never_risen"] == 1
    assert half["rise_ratio"] == statistics.median([0.044 / DESIGN_RISE_S, 0.052 / DESIGN_RISE_S])
    assert half["overshoot_pct"] == statistics.median([1.0, 3.0, 0.0])
    assert double["rise_ratio"] == 0.020 / DESIGN_RISE_S and double["overshoot_pct"] == 40.0
    assert (c["rise_ratio_min"], c["rise_ratio_max"]) == (double["rise_ratio"], half["rise_ratio"])
    assert c["overshoot_pct_max"] == 40.0 and c["never_risen"] == 1
    fam = c["families"]
    assert list(fam) == ["builtin", "setpoint", "sensor", "gain"]
    assert fam["builtin"] == {"runs": 2, "steady_rms_error_n": statistics.median([0.1, 0.2]),
                              "step_rms_error_n": 0.30,
                              "saturated_share": 100 / 2000, "alarms": 1}  # fmt: skip
    assert fam["sensor"]["steady_rms_error_n"] is None


def test_without_runs_of_a_kind_its_figures_are_none() -> None:
    c = scorecard(RUNS[:2], DESIGN_RISE_S)
    assert c["gains"] == [] and c["rise_ratio_min"] is None and c["overshoot_pct_max"] is None


@settings(max_examples=30, deadline=None)
@given(st.permutations(RUNS))
def test_the_order_of_the_runs_changes_no_figure(runs: list[dict]) -> None:
    a = scorecard(RUNS, DESIGN_RISE_S)
    b = scorecard(runs, DESIGN_RISE_S)
    a.pop("families")
    b.pop("families")  # its keys follow the first appearance of each family
    assert a == b
