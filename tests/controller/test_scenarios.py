"""Scenario behaviour judged by medians over seeds, against the force model's reachability."""

from __future__ import annotations

import numpy as np
import pytest

from controller import MODES, builtin_names, load_scenario, simulate

SEEDS = range(5)


def medians(scenario: str, controller: str, keys: list[str]) -> dict[str, float]:
    rows = [simulate(scenario, controller=controller, seed=s).metrics() for s in SEEDS]
    return {k: float(np.median([r[k] for r in rows])) for k in keys}


def test_paper_fig7_robust_tracks_through_the_step():
    keys = ["post_step_rms_error_n", "step_peak_deviation_pct", "saturated_fraction"]
    m = medians("paper-fig7", "robust", keys)
    assert m["post_step_rms_error_n"] <= 0.25
    assert m["step_peak_deviation_pct"] <= 10.0
    assert m["saturated_fraction"] == 0.0


def test_paper_fig7_uncontrolled_stays_far_from_the_reference():
    rows = [simulate("paper-fig7", controller="off", seed=s) for s in SEEDS]
    gaps = [np.mean(np.abs(r.force_n[r.t_s >= 0.3] - 10.5)) for r in rows]
    assert np.median(gaps) >= 2.0


@pytest.mark.parametrize("controller", ["robust", "paper"])
def test_paper_fig8_is_unreachable(controller):
    rows = [simulate("paper-fig8", controller=controller, seed=s) for s in SEEDS]
    sat = [r.metrics()["saturated_fraction"] for r in rows]
    if controller == "robust":
        assert np.median(sat) > 0.5
    for r in rows:
        after = r.t_s >= r.metrics()["step_t_s"]
        assert np.max(r.force_n[after]) < 15.5
        assert r.metrics()["reachable"] is False


def test_paper_fig7_is_reachable_from_the_force_model():
    assert simulate("paper-fig7", controller="off", duration_s=0.5).metrics()["reachable"] is True


@pytest.mark.parametrize("scenario", builtin_names())
@pytest.mark.parametrize("controller", MODES)
def test_every_controller_runs_every_scenario_within_travel(scenario, controller):
    duration = 2.0 if load_scenario(scenario).duration_s is None else None
    r = simulate(scenario, controller=controller, seed=1, duration_s=duration)
    assert np.all(np.isfinite(r.force_n)) and np.all(np.isfinite(r.command_um))
    assert np.max(np.abs(r.command_um)) <= 200.0
    assert np.max(np.abs(r.slide_um)) <= 200.0


def test_same_seed_same_run_different_seed_different_noise():
    a = simulate("paper-fig7", seed=7, duration_s=0.3)
    b = simulate("paper-fig7", seed=7, duration_s=0.3)
    c = simulate("paper-fig7", seed=8, duration_s=0.3)
    for name, arr in a.data.items():
        np.testing.assert_array_equal(arr, b.data[name], err_msg=name)
    assert not np.array_equal(a.ff_n, c.ff_n)
    # the noise is the only difference: the first command (before any noise) agrees
    assert a.command_um[0] == c.command_um[0]
    # a numpy integer seed (a sweep over np.arange) is the same seed
    n = simulate("paper-fig7", seed=np.int64(7), duration_s=0.3)
    for name, arr in a.data.items():
        np.testing.assert_array_equal(arr, n.data[name], err_msg=name)
