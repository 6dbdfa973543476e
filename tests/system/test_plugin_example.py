"""The example plugin (gs-pi, examples/gspi), installed beside millforce and found by its entry point,
through every door a controller has: the command line (simulate, session, bench), REST (listed,
selected, tuned; in the OpenAPI document) and the live loop, a real server on loopback."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

from app.cli.main import main
from conftest import require_example_plugin, wait_for

require_example_plugin()


def test_simulate_runs_gs_pi_by_its_name_with_its_tunables(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "paper-fig7", "--controller", "gs-pi", "--set", "tcl_s=0.03", "--json"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["controller"] == "gs-pi" and m["saturated_fraction"] == 0.0
    assert main(["simulate", "paper-fig7", "--controller", "gs-pi", "--set", "tcl_s=3"]) == 2
    assert "--set tcl_s: tcl_s = 3 is not allowed: [0.002, 1]" in capsys.readouterr().err


def test_a_session_runs_under_gs_pi_and_its_expectations_hold(capsys: pytest.CaptureFixture[str]) -> None:
    # paper-fig7's session: tracked through the step, no saturation (the robust-only lines do not apply)
    assert main(["session", "paper-fig7", "--controller", "gs-pi", "--no-record"]) == 0
    out = capsys.readouterr().out
    assert "session paper-fig7 PASSED" in out and "gs-pi" in out


def test_bench_scores_gs_pi_in_worker_processes(tmp_path: Path) -> None:
    """Worker processes find the plugin by its entry point; at the nominal process gain its step rises as
    its own closed form says: F/F_ref = (1 − p)·q⁻¹/(1 − p·q⁻¹), a first-order lag of ``tcl_s``, whose
    10–90 % rise time is ln 9 · tcl_s (the revolution mean adds a little)."""
    from millforce_gspi import GainScheduledPI

    out = tmp_path / "card"
    assert main(["bench", "gs-pi", "--seeds", "1", "--family", "gain", "--workers", "2", "-q",
                 "--out", str(out)]) == 0  # fmt: skip
    card = json.loads((out / "scorecard.json").read_text())
    gspi = card["controllers"]["gs-pi"]
    assert [r["family"] for r in gspi["runs"]] == ["gain"] * 5 and gspi["never_risen"] == 0
    nominal = next(g for g in gspi["gains"] if g["gain"] == 1.0)
    rise_s = nominal["rise_ratio"] * card["design"]["rise_time_s"]
    tcl_s = next(t.default for t in GainScheduledPI.tunables if t.name == "tcl_s")
    assert rise_s == pytest.approx(math.log(9.0) * tcl_s, rel=0.1)


def test_rest_lists_selects_and_tunes_gs_pi_and_the_live_loop_runs_it(make_live_server: Any) -> None:
    srv = make_live_server("paper-fig7", speed=1.0, running=False)
    url = srv.url
    gs = next(c for c in httpx.get(url + "/api/controllers").json()["controllers"] if c["name"] == "gs-pi")
    assert gs["origin"].startswith("entry point gs-pi = millforce_gspi:GainScheduledPI")
    assert [t["name"] for t in gs["tunables"]] == ["tcl_s", "lag_s", "ghat0_n_per_um", "memory_s"]
    doc = httpx.get(url + "/openapi.json").json()
    assert "/api/controllers/gs-pi/tuning" in doc["paths"]
    st = httpx.put(url + "/api/controller", json={"mode": "gs-pi"}).json()
    assert st["mode"] == "gs-pi" and st["controller_tuning"]["tcl_s"] == 0.02
    st = httpx.patch(url + "/api/controllers/gs-pi/tuning", json={"tcl_s": 0.025}).json()
    assert st["controller_tuning"]["tcl_s"] == 0.025
    assert httpx.post(url + "/api/run", json={"action": "start"}).status_code == 200
    # in real time through the depth step (0.4 s): the reference tracked, ĝ near the plant's gain, no alarm
    assert wait_for(lambda: httpx.get(url + "/api/state").json()["t_s"] > 0.8, timeout=30.0)
    st = httpx.get(url + "/api/state").json()
    assert st["mode"] == "gs-pi" and st["run"] in ("running", "finished")
    # no alarm of the machine's (a lagging_loop notice is the test machine's load, not the controller's)
    assert [a["kind"] for a in st["alarms"] if a["kind"] != "lagging_loop"] == []
    fields = "t_s,force_n,reference_n,gain_n_per_um"
    tel = httpx.get(url + "/api/telemetry", params={"fields": fields, "since": 0, "limit": 50_000}).json()
    t, f, r = (np.array(tel[k], dtype=float) for k in ("t_s", "force_n", "reference_n"))
    after = (t >= 0.5) & (t <= 0.8)
    assert np.sqrt(np.mean((f[after] - r[after]) ** 2)) < 0.25  # the session's own expectation
    ghat = [g for g in tel["gain_n_per_um"] if g is not None]
    assert ghat and 0.01 < ghat[-1] < 0.04  # the plant's slope here is ≈ 0.019 N/µm
    assert {o["controller"] for o in st["health"]["last_overruns"]} <= {"gs-pi", "robust"}
