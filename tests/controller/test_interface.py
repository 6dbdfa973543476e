"""The one controller interface: every built-in writes exactly its estimate channels, says what it knows
through the same methods, and the simulator's reset gives a run equal bit for bit to a fresh one."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller import Simulator, load_scenario
from controller.channels import CHANNELS, NO_ESTIMATOR, POS
from controller.control.interface import ESTIMATE_CHANNELS, ForceController
from controller.control.poles import desired_poles
from controller.run.recording import N_CHANNELS
from controller.run.scenario import builtin_names

MODES = ["robust", "paper", "fixed", "off"]
SENTINEL = -12345.678


@pytest.mark.parametrize("mode", [*MODES, "robust-arx"])
def test_a_controller_writes_its_estimate_channels_and_no_other(mode: str) -> None:
    sc = load_scenario("paper-fig7")
    tuning = sc.tuning.replace(known_plant=False) if mode == "robust-arx" else sc.tuning
    sim = Simulator(sc, mode=mode.removesuffix("-arx"), seed=0, tuning=tuning)
    for _ in range(300):
        sim.step()
    ctrl = sim.controller
    assert isinstance(ctrl, ForceController)
    out = [SENTINEL] * (N_CHANNELS + 2)
    ctrl.fill_estimates(out, 1)
    written = {c.name for i, c in enumerate(CHANNELS) if out[1 + i] != SENTINEL}
    assert written == set(ESTIMATE_CHANNELS)
    assert out[0] == SENTINEL and out[-1] == SENTINEL
    assert list(ESTIMATE_CHANNELS) == sorted(ESTIMATE_CHANNELS, key=POS.__getitem__)
    at = {name: out[1 + POS[name]] for name in ESTIMATE_CHANNELS}
    snap = sim.snapshot()
    if ctrl.structure == "ARX":  # θ of the active estimator, no known-plant estimate
        est = snap["estimators"][snap["active"]]
        assert [at["theta_a1"], at["theta_a2"], at["theta_b0"], at["theta_b1"]] == est["theta"]
        assert math.isnan(at["gain_n_per_um"]) and math.isnan(at["offset_n"])
        assert at["active"] == snap["active"] and at["trace_p"] == pytest.approx(est["trace_p"])
    elif ctrl.structure == "known plant":  # ĝ and ĉ under their names, no ARX coefficients
        assert [at["gain_n_per_um"], at["offset_n"]] == snap["estimators"][0]["theta"]
        assert ctrl.gain_estimate_n_per_um() == at["gain_n_per_um"] > 0
        assert all(math.isnan(at[f"theta_{c}"]) for c in ("a1", "a2", "b0", "b1"))
        assert at["active"] == 0
    else:  # model-free: nothing estimated
        assert at["active"] == NO_ESTIMATOR and snap["estimators"] is None and snap["design"] is None
        estimated = [n for n in ESTIMATE_CHANNELS if n.startswith(("theta", "gain", "offset"))]
        assert all(math.isnan(at[n]) for n in estimated)
        assert at["guard_ok"] == 1.0 and at["rejections"] == 0.0
        assert sim.loop_polys() is None and math.isnan(sim.gains_at_wn()[0])
        assert math.isnan(ctrl.gain_estimate_n_per_um()) and not ctrl.start_from_gain(0.02)
    if ctrl.structure:
        polys = sim.loop_polys()
        assert polys is not None and len(polys) == 6
        # the poles the tuning asks for, as [re, im] pairs: the roots of z² + m1 z + m2 (eq. 6-8)
        m1, m2 = desired_poles(sim.tuning.wn_rad_s, sim.tuning.xi, sim.ts_s)
        want = np.sort_complex(np.roots([1.0, m1, m2]))
        got = np.sort_complex([complex(*p) for p in snap["design"]["desired_poles"]])
        assert np.allclose(got, want, rtol=0, atol=1e-12)


def _run(sim: Simulator, n: int) -> np.ndarray:
    rows = np.empty((n, N_CHANNELS))
    out = [0.0] * N_CHANNELS
    for i in range(n):
        sim.step()
        sim.fill_sample(out, 0)
        rows[i] = out
    return rows


@pytest.mark.parametrize("name", builtin_names())
def test_reset_and_rerun_equals_a_fresh_run_bit_for_bit(name: str) -> None:
    """As Gymnasium tests reset(seed): a run, a reset, the run again, and a fresh simulator of the same
    scenario and seed all give the same samples to the bit (NaN where NaN), and the same events. The
    run is the scenario's duration (its schedule, repeat passes and spindle changes included), 1.5 s of
    an endless one."""
    sc = load_scenario(name)
    n = round((sc.duration_s or 1.5) / sc.machine.ts_s)
    sim = Simulator(sc, seed=7)
    first = _run(sim, n)
    events = list(sim.events)
    sim.reset()
    kept = sim.tuning  # a reset keeps the tuning as it is now: a scheduled change of a tunable too
    again = _run(sim, n)
    fresh_sim = Simulator(sc, seed=7)
    fresh = _run(fresh_sim, n)
    assert first.tobytes() == fresh.tobytes()
    assert events == fresh_sim.events
    if kept != sc.tuning:  # chatter-avoid raises the reference: the rerun is a fresh run from that tuning
        fresh_sim = Simulator(sc, seed=7, tuning=kept)
        fresh = _run(fresh_sim, n)
    assert again.tobytes() == fresh.tobytes()
    assert sim.events == fresh_sim.events


@pytest.mark.parametrize(("name", "mode"), [("paper-fig7", "paper"), ("recontour", "fixed")])
def test_reset_keeps_the_live_mode_and_tuning_and_equals_a_fresh_run_of_them(name: str, mode: str) -> None:
    sc = load_scenario(name)
    sim = Simulator(sc, seed=2)
    _run(sim, 2000)
    sim.set_mode(mode)
    sim.set_tuning(reference_n=sc.tuning.reference_n + 0.5)
    _run(sim, 500)
    sim.reset()
    n = round(sc.duration_s / sc.machine.ts_s)
    fresh = Simulator(sc, seed=2, mode=mode, tuning=sim.tuning)
    assert _run(sim, n).tobytes() == _run(fresh, n).tobytes()
