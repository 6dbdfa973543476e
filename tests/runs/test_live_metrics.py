"""A live recording's metrics are the headless definition (transient rule included), computed from the
recorded samples: the same cut recorded live and headless gives the same RMS error."""

from __future__ import annotations

import numpy as np
import pytest

from app.live.loop import LiveLoop
from app.runs.live_recorder import LiveRecorder
from app.runs.store import RunStore
from app.runs.writer import record_result
from conftest import wait_for
from controller import load_scenario, simulate


@pytest.mark.parametrize("controller", ["robust", "off"])
def test_live_and_headless_recordings_of_one_cut_agree(tmp_path, controller):
    seed = 4
    with LiveLoop("paper-fig7", mode=controller, seed=seed, speed=None, running=False) as loop:
        loop.start()
        rec = LiveRecorder(loop, tmp_path, label="live")
        loop.run("start")  # from t = 0 to the scenario's end, as fast as the machine goes
        assert wait_for(lambda: loop.state().get("run") == "finished", timeout=60.0)
        live_id = rec.stop()
    headless = simulate(load_scenario("paper-fig7"), controller=controller, seed=seed)
    head_id = record_result(headless, tmp_path)
    store = RunStore(tmp_path)
    live, head = store.get(live_id), store.get(head_id)
    assert live.n_samples == head.n_samples == len(headless)  # the start-up is in both
    # the live loop ran the same simulator: equal within noise (here to rounding)
    assert live.metrics["rms_error_n"] == pytest.approx(head.metrics["rms_error_n"], rel=1e-9)
    # and it is the post-transient RMS, not the RMS of every sample (start-up included)
    run = store.read(live_id)
    err = run.data["force_n"] - run.data["reference_n"]
    everything = float(np.sqrt(np.mean(err**2)))
    assert live.metrics["rms_error_n"] != pytest.approx(everything, rel=1e-3)
    assert run.metrics["post_step_rms_error_n"] == pytest.approx(headless.metrics()["post_step_rms_error_n"])
    # the design the run ended with is stored with it, live as headless: the same loop
    if controller == "robust":
        assert run.loop is not None and store.read(head_id).loop is not None
        for key in ("a", "b", "r", "s", "t", "tf"):
            assert run.loop[key] == pytest.approx(store.read(head_id).loop[key], rel=1e-9, abs=1e-15)
    else:
        assert run.loop is None
