"""The HTTP API with TestClient: every endpoint, and every kind of bad input refused with 422 while the
state stays as it was."""

from __future__ import annotations

import csv
import io
import json
import math
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.live.loop import LiveLoop
from controller import builtin_names
from controller.control.poles import desired_poles
from controller.control.tuning import RANGES

TS = 0.0002
DOC_KEYS = {"seq", "t_s", "x_mm", "reference_n", "force_n", "ff_n", "ffn_n", "command_um", "slide_um",
            "saturated", "travel_um", "air_gap_um", "ap_mm", "spindle_rpm", "feed_mm_s", "mode", "mode_label",
            "tuning", "tuning_ranges", "estimators", "active", "design", "reachable", "health", "run",
            "scenario", "alarms"}  # fmt: skip


def _loop(c: TestClient) -> LiveLoop:
    return c.loop  # type: ignore[attr-defined,no-any-return]


def _essentials(st: dict[str, Any]) -> dict[str, Any]:
    return {k: st[k] for k in ("tuning", "mode", "reference_n", "scenario", "run", "k", "run_id")} | {
        "speed": st["health"]["speed"]
    }


# -- reads ------------------------------------------------------------------------------------------
def test_state_has_every_documented_field(client: TestClient) -> None:
    st = client.get("/api/state").json()
    assert set(st) >= DOC_KEYS
    assert st["scenario"] == "demo" and st["mode"] == "robust" and st["run"] == "paused"
    assert set(st["health"]) >= {"rtf", "speed", "lateness_p50_ms", "lateness_p99_ms", "overruns"}
    assert st["tuning_ranges"]["wn_rad_s"] == list(RANGES["wn_rad_s"])
    # the default loop: one estimator of the known plant's gain and offset, θ = [ĝ, ĉ]
    assert len(st["estimators"]) == 1 and len(st["estimators"][0]["theta"]) == 2 and st["active"] == 0
    assert set(st["design"]) >= {"r", "s", "t", "poles", "desired_poles", "guard_ok", "structure", "integral"}
    assert st["design"]["structure"] == "known plant" and st["design"]["integral"] is True
    assert set(st["estimate"]) >= {"model_gain_wn_n_per_um", "true_gain_wn_n_per_um", "ratio", "rejections",
                                   "rejections_per_s"}  # fmt: skip
    assert set(st["teach"]) >= {"teaching", "taught_reference_n", "tool", "material"}
    assert set(st["reachable"]) == {"min_n", "max_n", "ok", "limit"}
    # the paper's algorithm: two ARX estimators, θ = [a1, a2, b0, b1]
    st = client.put("/api/controller", json={"mode": "paper"}).json()
    assert len(st["estimators"]) == 2 and len(st["estimators"][0]["theta"]) == 4
    assert set(st["design"]) >= {"r", "s", "t", "poles", "desired_poles", "guard_ok"}


def test_scenarios_lists_the_builtins(client: TestClient) -> None:
    items = client.get("/api/scenarios").json()["scenarios"]
    assert [d["name"] for d in items] == builtin_names()
    assert all(d["description"] for d in items)


def test_openapi_carries_the_core_ranges(client: TestClient) -> None:
    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    wn = schemas["TuningIn"]["properties"]["wn_rad_s"]
    assert (wn["minimum"], wn["maximum"]) == RANGES["wn_rad_s"]
    assert schemas["TuningIn"]["additionalProperties"] is False
    assert set(schemas["TuningIn"]["properties"]) >= {"wn_rad_s", "xi", "lam", "reset_steps"}


def test_uplot_is_served_from_its_package(client: TestClient) -> None:
    js = client.get("/vendor/uplot/uPlot.iife.js")
    assert js.status_code == 200 and "uPlot" in js.text and "javascript" in js.headers["content-type"]
    assert client.get("/vendor/uplot/uPlot.min.css").status_code == 200
    assert client.get("/vendor/uplot/__init__.py").status_code == 404


# -- writes -----------------------------------------------------------------------------------------
def test_setpoint_change_shows_in_telemetry(client: TestClient) -> None:
    seq0 = client.post("/api/run", json={"action": "step", "steps": 20}).json()["seq"]
    st = client.put("/api/setpoint", json={"force_n": 12.0}).json()
    assert st["reference_n"] == 12.0
    client.post("/api/run", json={"action": "step", "steps": 100})
    tel = client.get("/api/telemetry", params={"since": seq0 - 20, "fields": "reference_n,t_s"}).json()
    assert tel["seq"] == list(range(1, seq0 + 101))
    ref = tel["reference_n"]
    assert set(ref[:seq0]) == {10.5} and set(ref[seq0:]) == {12.0}
    assert set(tel) == {"seq", "reference_n", "t_s", "oldest_seq", "newest_seq", "more"}


def _pole_pairs(wn: float, xi: float) -> list[complex]:
    m1, m2 = desired_poles(wn, xi, TS)
    return sorted(np.roots([1.0, m1, m2]), key=lambda z: z.imag)


def _assert_pairs(got: list[list[float]], want: list[complex]) -> None:
    got = sorted(got, key=lambda p: p[1])
    for (re, im), z in zip(got, want, strict=True):
        assert re == pytest.approx(z.real, abs=1e-12) and im == pytest.approx(z.imag, abs=1e-12)


def _among(poles: list[list[float]], want: list[complex]) -> bool:
    zs = [complex(*p) for p in poles]
    return all(min(abs(p - z) for p in zs) < 1e-6 for z in want)


def test_tuning_change_shows_in_the_design(client: TestClient) -> None:
    before = client.get("/api/state").json()["design"]
    # the known-plant design: ωn, ξ shape the set-point response (the reference model's poles), ωn_reg,
    # ξ_reg place the closed loop's poles
    st = client.patch("/api/tuning", json={"wn_rad_s": 120.0, "xi": 0.7}).json()
    assert st["tuning"]["wn_rad_s"] == 120.0 and st["tuning"]["xi"] == 0.7
    assert st["design"]["desired_poles"] != before["desired_poles"]
    _assert_pairs(st["design"]["desired_poles"], _pole_pairs(120.0, 0.7))
    assert st["design"]["poles"] == before["poles"]
    assert _among(st["design"]["poles"], _pole_pairs(80.0, 0.9))
    st = client.patch("/api/tuning", json={"wn_reg_rad_s": 60.0, "xi_reg": 0.7}).json()
    _assert_pairs(st["design"]["regulation_poles"], _pole_pairs(60.0, 0.7))
    assert _among(st["design"]["poles"], _pole_pairs(60.0, 0.7))
    # the paper's ARX design places ωn, ξ for both: the nominal closed loop has Am's poles among its own
    st = client.put("/api/controller", json={"mode": "paper"}).json()
    assert _among(st["design"]["poles"], _pole_pairs(120.0, 0.7))
    st = client.patch("/api/tuning", json={"wn_rad_s": 60.0}).json()
    assert _among(st["design"]["poles"], _pole_pairs(60.0, 0.7))


def test_controller_switch(client: TestClient) -> None:
    for mode in ("paper", "fixed", "off", "robust"):
        st = client.put("/api/controller", json={"mode": mode}).json()
        assert st["mode"] == mode
        assert (st["design"] is None) == (mode in ("fixed", "off"))
        assert st["mode_label"].startswith(mode)
        st = client.post("/api/run", json={"action": "step", "steps": 10}).json()
        assert st["mode"] == mode


def test_scenario_switch_by_name_and_inline(client: TestClient) -> None:
    client.post("/api/run", json={"action": "step", "steps": 50})
    st = client.put("/api/scenario", json={"name": "paper-fig8"}).json()
    assert st["scenario"] == "paper-fig8" and st["k"] == 0 and st["reference_n"] == 15.5
    st = client.post("/api/run", json={"action": "step", "steps": 10}).json()
    assert st["k"] == 10
    inline = {"name": "flat", "duration_s": 0.5, "tuning": {"reference_n": 9.0}, "mode": "fixed",
              "workpiece": {"ap_mm": 2.0}}  # fmt: skip
    st = client.put("/api/scenario", json={"scenario": inline, "seed": 3}).json()
    assert st["scenario"] == "flat" and st["mode"] == "fixed" and st["reference_n"] == 9.0
    assert st["seed"] == 3 and st["duration_s"] == 0.5


def test_pause_step_resume_advance_machine_time_exactly(client: TestClient) -> None:
    st0 = client.post("/api/run", json={"action": "pause"}).json()
    for n in (1, 13, 500):
        st = client.post("/api/run", json={"action": "step", "steps": n}).json()
        assert st["k"] - st0["k"] == n
        assert st["t_s"] - st0["t_s"] == pytest.approx(n * TS, abs=1e-12)
        st0 = st
    st = client.post("/api/run", json={"action": "resume"}).json()
    assert st["run"] == "running"
    st = client.post("/api/run", json={"action": "pause"}).json()
    assert st["run"] == "paused" and st["k"] >= st0["k"]
    assert client.get("/api/state").json()["k"] == st["k"]
    st = client.post("/api/run", json={"action": "reset"}).json()
    assert st["k"] == 0 and st["t_s"] == 0.0


def test_speed(client: TestClient) -> None:
    assert client.put("/api/run/speed", json={"factor": 2.5}).json()["health"]["speed"] == 2.5
    assert client.put("/api/run/speed", json={"factor": None}).json()["health"]["speed"] is None
    assert client.put("/api/run/speed", json={"factor": 1}).json()["health"]["speed"] == 1


def test_events_since(client: TestClient) -> None:
    client.put("/api/controller", json={"mode": "paper"})  # the paper's staggered covariance resets
    client.put("/api/setpoint", json={"force_n": 11.0})
    client.post("/api/run", json={"action": "step", "steps": 600})  # a covariance reset at k = 250, 500
    evs = client.get("/api/events").json()
    kinds = {e["kind"] for e in evs["events"]}
    assert {"command", "cov_reset"} <= kinds
    last = evs["events"][-1]["id"]
    assert evs["newest_id"] == last
    assert client.get("/api/events", params={"since": last}).json()["events"] == []
    assert all(set(e) >= {"id", "t_s", "kind", "detail"} for e in evs["events"])


def test_telemetry_decimation_limit_and_fields(client: TestClient) -> None:
    client.post("/api/run", json={"action": "step", "steps": 1000})
    tel = client.get("/api/telemetry", params={"every": 100}).json()
    assert tel["seq"] == list(range(100, 1001, 100))
    assert set(tel) >= {"force_n", "theta_a1", "reach_max_n", "saturated"}
    tel = client.get("/api/telemetry", params={"since": 0, "limit": 10}).json()
    assert tel["seq"] == list(range(1, 11)) and tel["more"] is True
    tel = client.get("/api/telemetry", params={"since": 1000}).json()
    assert tel["seq"] == [] and tel["more"] is False


def test_export_csv(client: TestClient) -> None:
    client.post("/api/run", json={"action": "step", "steps": 500})
    r = client.get("/api/export.csv", params={"seconds": 0.05})
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    rows = list(csv.reader(io.StringIO(r.text)))
    assert rows[0][:3] == ["seq", "t_s", "x_mm"] and "force_n" in rows[0]
    assert len(rows) == 1 + 250
    assert float(rows[-1][1]) == pytest.approx(500 * TS)


def test_nan_force_is_served_as_null(client: TestClient) -> None:
    loop = _loop(client)
    loop.inject_fault("dropout")
    client.post("/api/run", json={"action": "step", "steps": 5})
    r = client.get("/api/state")
    assert r.status_code == 200 and r.json()["force_n"] is None
    tel = client.get("/api/telemetry", params={"since": 0, "fields": "force_n"}).json()
    assert tel["force_n"][-1] is None
    json.loads(r.text)  # strict JSON: no NaN literal


# -- bad input --------------------------------------------------------------------------------------
BAD = [
    # (method, path, body, field named in the error)
    ("put", "/api/setpoint", {"force_n": "12"}, "force_n"),  # wrong type
    ("put", "/api/setpoint", {"force_n": True}, "force_n"),
    ("put", "/api/setpoint", {"force_n": 900}, "force_n"),  # out of range
    ("put", "/api/setpoint", {"force_n": -1}, "force_n"),
    ("put", "/api/setpoint", {}, "force_n"),  # missing
    ("put", "/api/setpoint", {"force_n": 12, "extra": 1}, "extra"),  # unknown field
    ("put", "/api/setpoint", [12], "body"),
    ("patch", "/api/tuning", {"wn_rad_s": 900}, "wn_rad_s"),
    ("patch", "/api/tuning", {"wn_rad_s": 60, "lam": 1.5}, "lam"),  # one bad field spoils all
    ("patch", "/api/tuning", {"xi": None}, "xi"),
    ("patch", "/api/tuning", {"reset_steps": 2.5}, "reset_steps"),
    ("patch", "/api/tuning", {"theta0": [1, 2, 3]}, "theta0"),
    ("patch", "/api/tuning", {"theta0": [1, 2, 3, "x"]}, "theta0[3]"),
    ("patch", "/api/tuning", {"omega": 3}, "omega"),
    ("put", "/api/controller", {"mode": "turbo"}, "mode"),  # unknown mode
    ("put", "/api/controller", {"mode": 1}, "mode"),
    ("put", "/api/scenario", {"name": "no-such-scenario"}, "name"),  # unknown scenario
    ("put", "/api/scenario", {"name": "/etc/passwd"}, "name"),  # no file paths from the network
    ("put", "/api/scenario", {}, "body"),
    ("put", "/api/scenario", {"name": "demo", "scenario": {"name": "x"}}, "body"),
    ("put", "/api/scenario", {"scenario": {"name": "x", "bogus": 1}}, "scenario"),
    ("put", "/api/scenario", {"scenario": {"name": "x", "tuning": {"wn_rad_s": 1e9}}}, "scenario"),
    ("put", "/api/scenario", {"scenario": {"name": "x", "workpiece": {"ap_mm": "deep"}}}, "scenario"),
    ("put", "/api/scenario", {"name": "demo", "seed": -1}, "seed"),
    (
        "put",
        "/api/scenario",
        {"scenario": {"name": "x", "machine": {"guide": {"model": "magnetic", "bias_current_a": 5.0}}}},
        "scenario",
    ),  # above the amplifier's limit (its message: test_a_guide_error_names_the_key)
    ("post", "/api/run", {"action": "fly"}, "action"),
    ("post", "/api/run", {"action": "step", "steps": 0}, "steps"),
    ("post", "/api/run", {"action": "step", "steps": 10**9}, "steps"),
    ("post", "/api/run", {"action": "step", "steps": 1.5}, "steps"),
    ("put", "/api/run/speed", {"factor": 20}, "factor"),
    ("put", "/api/run/speed", {"factor": 0}, "factor"),
    ("put", "/api/run/speed", {}, "factor"),
    ("put", "/api/run/speed", {"factor": "fast"}, "factor"),
]


@pytest.mark.parametrize(("method", "path", "body", "field"), BAD)
def test_bad_input_is_refused_and_changes_nothing(
    client: TestClient, method: str, path: str, body: Any, field: str
) -> None:
    client.post("/api/run", json={"action": "step", "steps": 5})
    before = _essentials(client.get("/api/state").json())
    n_events = len(client.get("/api/events").json()["events"])
    r = client.request(method.upper(), path, json=body)
    assert r.status_code == 422, r.text
    detail = r.json()["detail"]
    assert any(d["field"] == field for d in detail), detail
    assert all(d["message"] for d in detail)
    assert _essentials(client.get("/api/state").json()) == before
    assert len(client.get("/api/events").json()["events"]) == n_events


@pytest.mark.parametrize(
    ("path", "text", "field"),
    [
        ("/api/setpoint", '{"force_n": NaN}', "force_n"),
        ("/api/setpoint", '{"force_n": Infinity}', "force_n"),
        ("/api/tuning", '{"wn_rad_s": NaN}', "wn_rad_s"),
        ("/api/tuning", '{"theta0": [0.1, 0.1, NaN, 10]}', "theta0[2]"),
        ("/api/run/speed", '{"factor": NaN}', "factor"),
        ("/api/setpoint", '{"force_n": 12', "body"),  # not JSON: malformed, 400
        ("/api/tuning", '{"wn_rad_s": 55,}', "body"),
    ],
)
def test_nan_and_broken_json_are_refused(client: TestClient, path: str, text: str, field: str) -> None:
    before = _essentials(client.get("/api/state").json())
    method = "PATCH" if path.endswith("tuning") else "PUT"
    r = client.request(method, path, content=text, headers={"content-type": "application/json"})
    assert r.status_code == (400 if field == "body" else 422), r.text
    detail = r.json()["detail"]
    assert any(d["field"] == field for d in detail), detail
    json.loads(r.text)  # the echoed input is JSON-safe
    assert _essentials(client.get("/api/state").json()) == before


def test_a_guide_error_names_the_key(client: TestClient) -> None:
    body = {"scenario": {"name": "x", "machine": {"guide": {"model": "magnetic", "bias_current_a": 5.0}}}}
    d = client.put("/api/scenario", json=body).json()["detail"][0]
    assert d["field"] == "scenario" and "bias_current_a = 5.0 is not allowed" in d["message"], d


def test_error_messages_name_the_range(client: TestClient) -> None:
    d = client.patch("/api/tuning", json={"wn_rad_s": 900}).json()["detail"][0]
    assert d == d | {"field": "wn_rad_s", "message": "must lie in [1, 500]", "allowed": "[1, 500]"}
    d = client.put("/api/setpoint", json={"force_n": "x"}).json()["detail"][0]
    assert d["message"] == "must be a number in [0, 200]"
    d = client.patch("/api/tuning", json={"bogus": 1}).json()["detail"][0]
    assert d["message"].startswith("unknown field; allowed: ") and "wn_rad_s" in d["message"]
    d = client.put("/api/controller", json={"mode": "x"}).json()["detail"][0]
    assert "robust" in d["message"] and "paper" in d["message"]
    d = client.get("/api/telemetry", params={"fields": "t_s,nope"}).json()["detail"][0]
    assert d["field"] == "fields" and "force_n" in d["message"]
    # both bounds, whichever one was crossed, and whole numbers digit by digit
    for lag in (0, 900):
        d = client.post("/api/faults", json={"fault": "lag", "lag_ms": lag}).json()["detail"][0]
        assert d == d | {"field": "lag_ms", "message": "must lie in [1, 500]"}, d
    for seed in (-1, 2**32):
        d = client.put("/api/scenario", json={"name": "demo", "seed": seed}).json()["detail"][0]
        assert d == d | {"field": "seed", "allowed": "[0, 4294967295]"}, d


def test_bad_queries_are_refused(client: TestClient) -> None:
    for params in ({"every": 0}, {"since": -1}, {"limit": 0}, {"fields": "nope"}, {"every": "x"}):
        assert client.get("/api/telemetry", params=params).status_code == 422, params
    for params in ({"seconds": 0}, {"seconds": 61}, {"seconds": "nan"}):
        assert client.get("/api/export.csv", params=params).status_code == 422, params
    assert client.get("/api/events", params={"since": -5}).status_code == 422


def test_state_conflicts_are_409(client: TestClient) -> None:
    client.put("/api/scenario", json={"name": "paper-fig7"})
    st = client.post("/api/run", json={"action": "step", "steps": 50_000}).json()
    assert st["run"] == "finished" and math.isclose(st["t_s"], 1.2)
    r = client.post("/api/run", json={"action": "resume"})
    assert r.status_code == 409 and r.json()["detail"][0]["field"] == "action"
    assert client.get("/api/state").json()["run"] == "finished"
    st = client.post("/api/run", json={"action": "start"}).json()  # start from finished: from t = 0
    assert st["run"] == "running" and st["k"] < 6000
