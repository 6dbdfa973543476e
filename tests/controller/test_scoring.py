"""A benchmark case's figures (controller.run.scoring) on constructed runs whose answers are known, the
step response of the common-random-numbers pair, the design's response against the second order it is
designed from, and two whole cases: an uncontrolled cut never rises, the default controller rises within
the design's margin."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from controller import scenario_from_dict
from controller.run.scoring import SMOOTH_S, design_step, run_case, run_figures, step_response
from controller.run.simulate import SimulationResult
from controller.run.suite import STEP_WINDOW_S, V1, Case

TS = 0.0002


def run_of(force: np.ndarray, ref: np.ndarray, *, x0: float = 80.0, events: list | None = None,
           saturated: np.ndarray | None = None) -> SimulationResult:  # fmt: skip
    n = len(force)
    t = np.arange(1, n + 1) * TS
    data = {"t_s": t, "x_mm": x0 + 10.0 * t, "force_n": force, "reference_n": ref,
            "saturated": np.zeros(n, bool) if saturated is None else saturated}  # fmt: skip
    sc = scenario_from_dict({"name": "made", "metrics": {"transient_s": 0.3}})
    return SimulationResult(sc, "fixed", 0, data, events or [])


@pytest.fixture(scope="module")
def gain_x1() -> Case:
    (case,) = [c for c in V1.cases(0) if c.name == "gain-x1"]
    return case


def test_steady_and_after_step_rms_of_a_known_error() -> None:
    """Error 0 before the transient, a sine of amplitude 0.2 N over whole periods elsewhere, a constant
    1.5 N inside the two after-step windows (one set-point step, one workpiece step reached at x)."""
    n = 6000  # 1.2 s
    t = np.arange(1, n + 1) * TS
    err = 0.2 * np.sin(2 * np.pi * t / 0.01)  # 50 samples a period
    steps = [0.5, 0.9]  # 0.9 s: where x = 80 + 10·t passes 89 mm
    inside = (t >= 0.5) & (t < 0.5 + STEP_WINDOW_S) | (t >= 0.9) & (t < 0.9 + STEP_WINDOW_S)
    err[inside] = 1.5
    err[t < 0.3] = 7.0  # the transient: not judged
    ref = np.full(n, 10.0)
    case = Case("made", "made", {}, steps_t_s=(steps[0],), steps_x_mm=(89.0,))
    sat = np.zeros(n, bool)
    sat[:123] = True
    events = [(0.1, "alarm", "overload"), (0.2, "saturation_on", ""), (0.4, "alarm", "sensor")]
    fig = run_figures(case, run_of(ref + err, ref, events=events, saturated=sat))
    outside = (t >= 0.3) & ~inside
    assert fig["steady_rms_error_n"] == pytest.approx(math.sqrt(np.mean(err[outside] ** 2)), rel=1e-12)
    assert fig["steady_rms_error_n"] == pytest.approx(0.2 / math.sqrt(2), rel=2e-2)  # whole periods, nearly
    assert fig["step_rms_error_n"] == pytest.approx(1.5, rel=1e-12)
    assert (fig["samples"], fig["saturated_samples"], fig["alarms"]) == (n, 123, 2)


def test_blind_intervals_and_nonfinite_forces_are_left_out() -> None:
    n = 6000
    t = np.arange(1, n + 1) * TS
    ref = np.full(n, 10.0)
    force = ref + 0.1
    force[(t >= 0.6) & (t < 0.65)] = 30.0  # a stale signal's garbage, in the blind interval
    force[(t >= 0.8) & (t < 0.81)] = np.nan  # a dropout
    case = Case("sensor", "made", {}, blind_t_s=((0.6, 0.65),))
    fig = run_figures(case, run_of(force, ref))
    assert fig["steady_rms_error_n"] == pytest.approx(0.1, rel=1e-12)
    assert fig["step_rms_error_n"] is None  # no steps


def test_the_step_response_is_the_difference_of_the_pair_over_the_step() -> None:
    n = 3000
    rng = np.random.default_rng(3)
    noise = rng.normal(0, 0.07, n)  # the same in both runs: common random numbers
    ref_twin = np.full(n, 9.0)
    ref = ref_twin.copy()
    i0 = 1500
    ref[i0:] = 9.9
    k = np.arange(n - i0) * TS
    shape = 1 - np.exp(-k / 0.01)
    force_twin = 9.0 + noise
    force = force_twin.copy()
    force[i0:] += 0.9 * shape
    smooth, j0 = step_response(run_of(force, ref), run_of(force_twin, ref_twin))
    assert j0 == i0
    m = round(SMOOTH_S / TS)
    padded = np.concatenate([np.zeros(m // 2), np.zeros(i0), shape, np.full(m - m // 2 - 1, shape[-1])])
    expected = np.convolve(padded, np.ones(m) / m, "valid")
    assert np.allclose(smooth, expected, rtol=0, atol=1e-12)  # the noise cancels exactly
    same, none = step_response(run_of(force_twin, ref_twin), run_of(force_twin, ref_twin))
    assert none == n and not same.any()


def test_the_design_rises_like_the_second_order_it_is_designed_from(gain_x1: Case) -> None:
    """The design's reference model is the second order at (ωn, ξ); the known guide (5 ms lag), dead
    time and the revolution mean delay it but barely stretch it: its 10–90 % rise time lies within 10 %
    of the continuous second order's (root finding on the closed form), and it does not overshoot more
    than the second order (ξ = 0.9: 0.15 %) by more than a tenth of a percent."""
    d = design_step(gain_x1.scenario())
    wn, xi = d["wn_rad_s"], d["xi"]
    wd = wn * math.sqrt(1 - xi * xi)

    def y(t: float) -> float:
        return 1 - math.exp(-xi * wn * t) / math.sqrt(1 - xi * xi) * math.sin(wd * t + math.acos(xi))

    peak = math.pi / wd
    rise = brentq(lambda t: y(t) - 0.9, 0, peak) - brentq(lambda t: y(t) - 0.1, 0, peak)
    assert d["rise_time_s"] == pytest.approx(rise, rel=0.10)
    assert d["overshoot_pct"] <= 100 * math.exp(-math.pi * xi / math.sqrt(1 - xi * xi)) + 0.1
    assert d["response"][-1] == pytest.approx(1.0, abs=2e-3)  # DC gain 1


def test_an_uncontrolled_cut_never_rises(gain_x1: Case) -> None:
    run = run_case(gain_x1, "off", 0)
    assert run.figures["rise_time_s"] is None
    assert run.figures["overshoot_pct"] == pytest.approx(0.0, abs=1e-9)  # the slide held: no change at all
    assert run.response is not None and np.max(np.abs(run.response)) < 1e-9


def test_the_default_controller_rises_as_designed(gain_x1: Case) -> None:
    """The known-plant controller is designed for the design's set-point response (docs/adaptive.md
    measures its 90 % rise time at 1.09–1.13× the design's over the process gains): its 10–90 % rise
    time within 25 % of the design's, its overshoot within 5 points of it."""
    design = design_step(gain_x1.scenario())
    run = run_case(gain_x1, "robust", 0)
    assert run.figures["rise_time_s"] == pytest.approx(design["rise_time_s"], rel=0.25)
    assert run.figures["overshoot_pct"] <= design["overshoot_pct"] + 5.0
    assert len(run.results) == 2 and run.results[1].scenario.schedule == ()
