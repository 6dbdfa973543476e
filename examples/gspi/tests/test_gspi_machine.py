"""gs-pi on millforce's simulated machine, found through its entry point: listed with its tunables, and a
set-point step whose 90 % rise time stays at the design's at process gains ×0.25 … ×4 (the closed form of
the first-order design: tcl_s·ln 10), where the fixed-gain integral controller's changes several-fold."""

from __future__ import annotations

import dataclasses
import importlib.metadata as md
import math

import numpy as np
import pytest

from controller import controller_names, load_scenario, scenario_from_dict, simulate
from controller.run import registry

TS = 2e-4
STEP_AT_S = 0.8  # the measured step; the one at 0.3 s teaches ĝ


def test_the_entry_point_registers_gs_pi_with_its_tunables() -> None:
    eps = {ep.name: ep.value for ep in md.entry_points(group="millforce.controllers")}
    assert eps.get("gs-pi") == "millforce_gspi:GainScheduledPI"
    assert "gs-pi" in controller_names()
    spec = registry.controller_spec("gs-pi")
    assert spec.origin.startswith("entry point gs-pi = millforce_gspi:GainScheduledPI (millforce-gspi ")
    assert [(t.name, t.unit, t.lo, t.hi) for t in spec.tunables] == [
        ("tcl_s", "s", 0.002, 1.0), ("lag_s", "s", 0.0, 0.2), ("ghat0_n_per_um", "N/µm", 1e-4, 10.0),
        ("memory_s", "s", 0.05, 60.0),
    ]  # fmt: skip


def gain_scenario(k: float, second_step: bool):
    """paper-fig7's machine with every cutting coefficient ×k (process gain ×k), F_ref = 9·k N: +10 % at
    0.3 s, and +10 % more at STEP_AT_S when ``second_step``."""
    base = load_scenario("paper-fig7")
    cut = base.machine.cutting
    scaled = dataclasses.replace(cut, ktc_n_mm2=cut.ktc_n_mm2 * k, krc_n_mm2=cut.krc_n_mm2 * k,
                                 kte_n_mm=cut.kte_n_mm * k, kre_n_mm=cut.kre_n_mm * k)  # fmt: skip
    ref = 9.0 * k
    schedule = [{"at_s": 0.3, "reference_n": 1.1 * ref}]
    if second_step:
        schedule.append({"at_s": STEP_AT_S, "reference_n": 1.2 * ref})
    sc = scenario_from_dict({
        "name": f"gain-x{k:g}", "duration_s": 1.05, "operating": {"x_start_mm": 80.0},
        "workpiece": {"ap_mm": 2.0}, "tuning": {"reference_n": ref}, "schedule": schedule,
        "safety": {"overload_limit_n": 20.0 * max(k, 1.0), "overload_hard_n": 30.0 * max(k, 1.0),
                   "breakage_min_n": 2.0 * min(k, 1.0), "inclusion_min_n": 2.0 * min(k, 1.0)},
    })  # fmt: skip
    return dataclasses.replace(sc, machine=dataclasses.replace(sc.machine, cutting=scaled)), ref


def rise_time_s(controller: str, k: float) -> float:
    """90 % rise time of the step at STEP_AT_S: the run with it minus the same run (same seed, the same
    noise) without it, over the step's size, after a 10 ms centred mean; inf when it does not reach 90 %
    within the run."""
    with_step, ref = gain_scenario(k, True)
    without, _ = gain_scenario(k, False)
    d = simulate(with_step, controller=controller, seed=0).force_n - simulate(without, controller=controller,
                                                                              seed=0).force_n  # fmt: skip
    unit = np.convolve(d / (0.1 * ref), np.ones(50) / 50, mode="same")[round(STEP_AT_S / TS) : -50]
    hit = unit >= 0.9
    return float(np.argmax(hit)) * TS if hit.any() else math.inf  # inf: not within the run


def test_the_rise_time_stays_at_the_design_across_process_gains() -> None:
    design = 0.02 * math.log(10.0)  # tcl_s · ln 10: the first-order closed loop's 90 % rise
    gs = {k: rise_time_s("gs-pi", k) for k in (0.25, 1.0, 4.0)}
    assert all(0.75 * design <= t <= 1.25 * design for t in gs.values()), gs
    fixed = {k: rise_time_s("fixed", k) for k in (0.25, 4.0)}
    assert fixed[0.25] / fixed[4.0] > 5.0, fixed  # the fixed gain's dynamics follow the process gain


@pytest.mark.parametrize("k", [0.25, 4.0])
def test_the_estimate_finds_the_process_gain(k: float) -> None:
    sc, _ = gain_scenario(k, True)
    res = simulate(sc, controller="gs-pi", seed=1)
    nominal = simulate(gain_scenario(1.0, True)[0], controller="gs-pi", seed=1)
    # the plant's gain scales with k exactly (every cutting coefficient): ĝ must follow it
    assert res.gain_n_per_um[-1] / nominal.gain_n_per_um[-1] == pytest.approx(k, rel=0.1)


def test_it_tracks_paper_fig7_through_its_depth_step() -> None:
    res = simulate("paper-fig7", controller="gs-pi", seed=0, tcl_s=0.02)
    m = res.metrics()
    off = simulate("paper-fig7", controller="off", seed=0).metrics()
    assert m["post_step_rms_error_n"] < 0.2 * off["post_step_rms_error_n"]
    assert m["saturated_fraction"] == 0.0 and not [e for e in res.events if e[1] == "controller_fault"]
