"""What the wearing tool does to the force loops (the built-in worn-tool cut, VB 0.02 → 0.119 mm in 20 mm):
the process gain dF/dy drifts up; `fixed` gets faster with it, as the linearised loop at the true gain
says; whether `robust`'s estimate follows the drift within 10 % is pinned as the target it does not meet
(docs/tool-wear.md gives the figures and the reason)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.signal import lfilter

from controller import load_scenario, simulate
from controller.control.known_plant import rise_time_s
from controller.run.scenario import ScheduleEvent
from controller.run.simulator import Simulator

EARLY_S, LATE_S = 0.4, 1.6  # the two +10 % set-point steps, near the cut's start and its end
STEP_FOR_S = 0.35
SEEDS = (0, 1)


def run(sc, mode: str, seed: int, probe_at: tuple[float, ...] = ()) -> tuple[np.ndarray, dict[float, float]]:
    """The measured force of every sample up to the last step's response, and the true small-signal gain
    dF/dy (N/µm) at the radial position at each time of ``probe_at``."""
    sim = Simulator(sc, mode=mode, seed=seed)
    n = round((LATE_S + STEP_FOR_S) / sim.ts_s)
    at = {round(t / sim.ts_s): t for t in probe_at}
    force = np.empty(n)
    gains = {}
    for k in range(n):
        sim.step()
        force[k] = sim.force_n
        if k + 1 in at:
            gains[at[k + 1]] = sim.true_gain_n_per_um()
    return force, gains


def step_response(mode: str) -> tuple[dict[float, float], dict[float, float]]:
    """90 % rise times (s) of the +10 % steps at EARLY_S and LATE_S, each the mean over SEEDS of the run
    with the step minus the same run without it (the same noise, the same wear: both cancel), smoothed over
    10 ms; and the true gain at each step's time (mean over the seeds)."""
    sc = load_scenario("worn-tool")
    ts, ref = sc.machine.ts_s, sc.tuning.reference_n
    rises, gains = {}, {}
    bases = [run(sc, mode, s, (EARLY_S, LATE_S)) for s in SEEDS]
    for at in (EARLY_S, LATE_S):
        stepped = dataclasses.replace(sc, schedule=(ScheduleEvent(at, (("reference_n", 1.1 * ref),)),))
        diffs = [
            simulate(stepped, controller=mode, seed=s, duration_s=at + STEP_FOR_S).force_n
            - base[: round((at + STEP_FOR_S) / ts)]
            for s, (base, _) in zip(SEEDS, bases, strict=True)
        ]
        rel = np.mean(diffs, axis=0) / (0.1 * ref)
        w = round(0.01 / ts)
        smooth = np.convolve(rel, np.ones(w) / w, mode="same")[round(at / ts) : round((at + STEP_FOR_S) / ts)]
        rises[at] = rise_time_s(smooth, ts)
        gains[at] = float(np.mean([g[at] for _, g in bases]))
    return rises, gains


def fixed_loop_rise_s(gain_n_per_um: float) -> float:
    """The 90 % rise time (s) of `fixed` on the linearised plant g·B1/A1 (the known guide and revolution
    mean, controller.control.known_plant): u(k) = u(k−1) + Ki·Ts·(F_ref − F(k))."""
    sc = load_scenario("worn-tool")
    sim = Simulator(sc, mode="fixed")
    a1, b1 = sim.known_plant_polys()
    ki = sc.tuning.ki_um_per_ns * sim.ts_s
    num = gain_n_per_um * ki * np.asarray(b1)
    den = np.convolve(a1, [1.0, -1.0])
    size = max(len(num), len(den))
    num, den = np.pad(num, (0, size - len(num))), np.pad(den, (0, size - len(den)))
    return rise_time_s(lfilter(num, den + num, np.ones(round(STEP_FOR_S / sim.ts_s))), sim.ts_s)


def test_fixed_gets_faster_as_the_tool_wears_as_its_linearised_loop_says():
    rises, gains = step_response("fixed")
    measured = rises[LATE_S] / rises[EARLY_S]
    predicted = fixed_loop_rise_s(gains[LATE_S]) / fixed_loop_rise_s(gains[EARLY_S])
    assert gains[LATE_S] / gains[EARLY_S] > 1.3  # the wear (and the slide backing off) raised dF/dy
    assert measured == pytest.approx(predicted, rel=0.05)  # measured 0.75, predicted 0.75 (2 seeds)
    assert measured < 0.85


NOT_TRACKED = (
    "measured: ĝ/g = 1.04–1.61 after 0.3 s over 5 seeds (docs/tool-wear.md): the wear's force "
    "ramp during the approach is correlated with the instrument and read as gain, and a constant "
    "reference excites nothing after it"
)


@pytest.mark.xfail(strict=True, reason=NOT_TRACKED)
def test_robust_tracks_the_drifting_gain_within_10_percent():
    """The target: `robust`'s ĝ within 10 % of the true dF/dy at the radial position throughout the cut
    (after the metrics' 0.3 s transient), every 50 ms."""
    sim = Simulator(load_scenario("worn-tool"), mode="robust", seed=0)
    ratios = []
    for k in range(1, 10_001):
        sim.step()
        if k % 250 == 0 and sim.t_s >= 0.3:
            ratios.append(sim.controller.gain_estimate_n_per_um() / sim.true_gain_n_per_um())
    assert np.all(np.abs(np.array(ratios) - 1.0) <= 0.10), f"ĝ/g from {min(ratios):.3f} to {max(ratios):.3f}"
