"""One case of a benchmark suite under one controller: its runs and its figures.

The figures of a run (:func:`run_figures`; forces in N, times in s, shares as fractions):

- ``steady_rms_error_n``: RMS of F − F_ref over the samples the force loop owns (past the scenario's
  ``transient_s``, not in a repeat pass: :func:`controller.analysis.metrics.force_controlled`), with a
  finite force, outside every after-step window and outside the case's ``blind_t_s`` (a sensor fault,
  where the measured force is not the force); None when there is no such sample.
- ``step_rms_error_n``: the same over the after-step windows: :data:`controller.run.suite.STEP_WINDOW_S`
  from each set-point step (``steps_t_s``) and from the first sample at or past each workpiece step or
  disturbance onset (``steps_x_mm``); None for a case without steps.
- ``samples``, ``saturated_samples``: how many samples, and how many with the command at a limit.
- ``alarms``: alarms raised (the event log's ``alarm`` entries: overload, sensor, stuck slide, tool
  breakage, inclusion, and whatever else the safety layer raises).

The gain family's case adds its set-point step response: the run with the step minus its twin without
(same seed: the noise cancels), over the step's size, smoothed by a centred mean of
:data:`SMOOTH_S` (the revolution mean leaves ±0.07 N of noise at σ 0.5 N), from the step's first sample;
``rise_time_s`` its 10–90 % rise time (None: it never reaches 90 %), ``overshoot_pct`` its peak beyond
the step. :func:`design_step` is the response the tuning's set-point dynamics (ωn, ξ) promise on the
machine's known guide, dead time and revolution mean
(:meth:`controller.control.known_plant.KnownDesign.promised_step`), smoothed the same way: the design
every controller's rise time and overshoot are set against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..analysis.metrics import force_controlled
from ..analysis.step_response import centred_mean, overshoot_pct, rise_time_s, rms, window_mask
from ..control.known_plant import design_known, known_plant
from ..control.poles import desired_poles
from .scenario import Scenario
from .simulate import SimulationResult, simulate
from .simulator import Simulator
from .suite import GAIN_SEEN_S, STEP_WINDOW_S, Case

SMOOTH_S = 0.01  # the centred mean of the step responses, the design's too
RESPONSE_EVERY = 10  # the step response kept for plots: every 10th sample (2 ms)
RESPONSE_BEFORE_S = 0.05  # and from this long before the step


@dataclass
class CaseRun:
    """``figures``: JSON-able numbers (None where undefined); ``results``: the simulations (the run, and
    the gain family's twin); ``response``: the gain family's smoothed step response for plots, every
    RESPONSE_EVERY-th sample from RESPONSE_BEFORE_S before the step (else None)."""

    figures: dict[str, Any]
    results: list[SimulationResult] = field(default_factory=list)
    response: np.ndarray | None = None


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def step_times_s(case: Case, d: dict[str, np.ndarray]) -> list[float]:
    """The starts of the after-step windows of a run's arrays ``d`` (s): the set-point steps, and the time
    of the first sample at or past each workpiece step that the run reaches."""
    t = d["t_s"]
    x = d["x_mm"]
    out = list(case.steps_t_s)
    for sx in case.steps_x_mm:
        reached = np.flatnonzero(x >= sx)
        if len(reached):
            out.append(float(t[reached[0]]))
    return sorted(out)


def run_figures(case: Case, res: SimulationResult) -> dict[str, Any]:
    """The figures of one run (module docstring)."""
    d = res.data
    t = d["t_s"]
    f = d["force_n"]
    err = f - d["reference_n"]
    owned = force_controlled(d, res.scenario.metrics.transient_s) & np.isfinite(f)
    for t0, t1 in case.blind_t_s:
        owned &= (t < t0) | (t >= t1)
    steps = step_times_s(case, d)
    in_step = window_mask(t, steps, STEP_WINDOW_S)
    return {
        "steady_rms_error_n": _finite(rms(err[owned & ~in_step])),
        "step_rms_error_n": _finite(rms(err[owned & in_step])) if steps else None,
        "samples": len(t),
        "saturated_samples": int(np.sum(d["saturated"])),
        "alarms": sum(1 for _, kind, _ in res.events if kind == "alarm"),
    }


def _response(step: np.ndarray, ts_s: float, i0: int) -> tuple[float | None, float | None]:
    """(10–90 % rise time, overshoot %) of a smoothed response whose step is at sample i0."""
    after = step[i0:]
    return _finite(rise_time_s(after, ts_s)), _finite(overshoot_pct(after))


def step_response(run: SimulationResult, twin: SimulationResult) -> tuple[np.ndarray, int]:
    """(the smoothed unit step response over the whole run, the index of the step's first sample): the
    run minus its twin over the step's size (the references' difference there), a centred mean of
    SMOOTH_S. A run whose reference never leaves its twin's has no step: index len(run)."""
    ref = run.data["reference_n"]
    moved = np.flatnonzero(ref != twin.data["reference_n"])
    if not len(moved):
        return np.zeros(len(ref)), len(ref)
    i0 = int(moved[0])
    diff = (run.data["force_n"] - twin.data["force_n"]) / (ref[i0] - twin.data["reference_n"][i0])
    ts = run.scenario.machine.ts_s
    return centred_mean(np.nan_to_num(diff), max(1, round(SMOOTH_S / ts))), i0


def design_step(sc: Scenario) -> dict[str, Any]:
    """The design's step response on ``sc``'s machine and tuning (module docstring): its rise time (s),
    overshoot (%), and the response from RESPONSE_BEFORE_S before the step, every RESPONSE_EVERY-th
    sample, for plots."""
    ts = sc.machine.ts_s
    m = Simulator(sc, mode="off").machine
    a1, b1 = known_plant(m.params.guide.tau_mag_s, m.guide.delay_steps, ts, m.samples_per_rev)
    tun = sc.tuning
    m1, m2 = desired_poles(tun.wn_rad_s, tun.xi, ts)
    des = design_known(a1, b1, m1, m2, integral=tun.integral)
    i0 = round(RESPONSE_BEFORE_S / ts)
    raw = np.concatenate([np.zeros(i0), des.promised_step(round(GAIN_SEEN_S / ts))])
    smooth = centred_mean(raw, max(1, round(SMOOTH_S / ts)))
    rise, over = _response(smooth, ts, i0)
    return {"rise_time_s": rise, "overshoot_pct": over, "wn_rad_s": tun.wn_rad_s, "xi": tun.xi,
            "response": smooth[::RESPONSE_EVERY], "response_ts_s": ts * RESPONSE_EVERY}  # fmt: skip


def run_case(case: Case, controller: str, seed: int) -> CaseRun:
    """Simulate ``case`` under ``controller`` (a name, as :func:`controller.run.simulate` takes it) with
    the dynamometer seeded by ``seed``; its figures, and for the gain family its step response."""
    res = simulate(case.scenario(), controller=controller, seed=seed)
    figures = run_figures(case, res)
    twin_sc = case.twin_scenario()
    if twin_sc is None:
        return CaseRun(figures, [res])
    twin = simulate(twin_sc, controller=controller, seed=seed)
    smooth, i0 = step_response(res, twin)
    ts = res.scenario.machine.ts_s
    figures["rise_time_s"], figures["overshoot_pct"] = _response(smooth, ts, i0)
    start = max(0, i0 - round(RESPONSE_BEFORE_S / ts))
    return CaseRun(figures, [res, twin], smooth[start::RESPONSE_EVERY])
