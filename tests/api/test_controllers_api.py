"""The controllers over HTTP: the listing (units, ranges, defaults: the core's), selecting a plugin by name
and never by a module path, its own tunables set at its route and validated by its declared ranges (the
OpenAPI document carries them), and a plugin's fault as an alarm while the loop keeps running."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from controller import Tuning
from controller.control.tuning import RANGES
from controller.run import registry


@pytest.fixture
def api(plugins, make_loop) -> Iterator[TestClient]:
    """A paused demo loop, the plugins Tuned, Raises and CtorFails loaded before the app is made (as serve
    does)."""
    plugins.load("faulty_plugins:Tuned")
    plugins.load("faulty_plugins:Raises")
    plugins.load("faulty_plugins:CtorFails")
    loop = make_loop("demo")
    with TestClient(create_app(loop, runs=False, scene=False)) as c:
        c.loop = loop  # type: ignore[attr-defined]
        yield c


def entry(listing: dict[str, Any], name: str) -> dict[str, Any]:
    return next(c for c in listing["controllers"] if c["name"] == name)


def test_the_listing_names_every_controller_with_its_tunables(api: TestClient) -> None:
    got = api.get("/api/controllers").json()
    names = [c["name"] for c in got["controllers"]]
    assert names[:4] == ["robust", "paper", "fixed", "off"]
    assert {"tuned", "raises", "ctor-fails"} <= set(names)
    assert names == list(registry.controller_names())
    fixed = entry(got, "fixed")
    assert fixed["builtin"] and fixed["tunables"] == [] and fixed["tuning_path"] is None
    shared = {t["name"]: t for t in fixed["shared_tunables"]}
    assert set(shared) == {"reference_n", "travel_um", "ki_um_per_ns"}
    ki = shared["ki_um_per_ns"]
    assert (ki["min"], ki["max"], ki["default"]) == (*RANGES["ki_um_per_ns"], Tuning().ki_um_per_ns)
    assert ki["unit"] == "µm per N·s" and ki["kind"] == "number"
    robust = {t["name"]: t for t in entry(got, "robust")["shared_tunables"]}
    assert robust["known_plant"]["kind"] == "bool" and robust["known_plant"]["min"] is None
    assert robust["theta0"]["kind"] == "list" and robust["reset_steps"]["kind"] == "integer"
    tuned = entry(got, "tuned")
    assert not tuned["builtin"] and tuned["origin"] == "module path faulty_plugins:Tuned"
    assert tuned["label"] == "tuned: a holder with two tunables"
    assert tuned["tuning_path"] == "/api/controllers/tuned/tuning"
    assert tuned["tunables"] == [
        {"name": "gain_um_per_n", "unit": "µm/N", "kind": "number", "min": 0.0, "max": 1.0, "default": 0.02,
         "description": "integral gain"},
        {"name": "window_samples", "unit": "samples", "kind": "integer", "min": 1, "max": 100, "default": 5,
         "description": "a count"},
    ]  # fmt: skip
    assert {t["name"] for t in tuned["shared_tunables"]} == {"reference_n", "travel_um", "wn_rad_s"}
    assert entry(got, "raises")["tuning_path"] is None


def test_the_openapi_document_carries_the_plugins_and_their_ranges(api: TestClient) -> None:
    doc = api.get("/openapi.json").json()
    put = doc["paths"]["/api/controller"]["put"]["requestBody"]["content"]["application/json"]["schema"]
    body = doc["components"]["schemas"][put["$ref"].rsplit("/", 1)[1]]
    assert body["properties"]["mode"]["enum"] == list(registry.controller_names())
    patch = doc["paths"]["/api/controllers/tuned/tuning"]["patch"]
    ref = patch["requestBody"]["content"]["application/json"]["schema"]["$ref"]
    props = doc["components"]["schemas"][ref.rsplit("/", 1)[1]]["properties"]
    assert props["gain_um_per_n"]["minimum"] == 0.0 and props["gain_um_per_n"]["maximum"] == 1.0
    assert props["gain_um_per_n"]["description"] == "integral gain (µm/N)"
    assert props["window_samples"]["type"] == "integer"
    assert "/api/controllers/raises/tuning" not in doc["paths"]  # it has no tunables of its own


def test_select_a_plugin_by_name_and_tune_it(api: TestClient) -> None:
    st = api.put("/api/controller", json={"mode": "tuned"}).json()
    assert st["mode"] == "tuned" and st["controller_tuning"] == {"gain_um_per_n": 0.02, "window_samples": 5}
    assert "lam" in st["unused_tunables"] and "wn_rad_s" not in st["unused_tunables"]
    st = api.patch("/api/controllers/tuned/tuning", json={"gain_um_per_n": 0.5}).json()
    assert st["controller_tuning"]["gain_um_per_n"] == 0.5
    loop = api.loop  # type: ignore[attr-defined]
    assert loop.sim.controller.inner.given == {"gain_um_per_n": 0.5, "window_samples": 5.0}
    assert any("tuning of tuned gain_um_per_n=0.5" in e["detail"] for e in loop.events())


@pytest.mark.parametrize(
    ("body", "field", "allowed"),
    [
        ({"gain_um_per_n": 1.5}, "gain_um_per_n", "[0, 1]"),
        ({"gain_um_per_n": 0.1, "window_samples": 2.5}, "window_samples", "[1, 100]"),
        ({"window_samples": 0}, "window_samples", "[1, 100]"),
        ({"gain_um_per_n": "0.1"}, "gain_um_per_n", "[0, 1]"),
        ({"lam": 0.9}, "lam", None),
    ],
)
def test_a_bad_tunable_is_refused_naming_it_and_nothing_changes(
    api: TestClient, body: dict[str, Any], field: str, allowed: str | None
) -> None:
    api.put("/api/controller", json={"mode": "tuned"})
    before = api.get("/api/state").json()["controller_tuning"]
    r = api.patch("/api/controllers/tuned/tuning", json=body)
    assert r.status_code == 422
    (item,) = r.json()["detail"]
    assert item["field"] == field and item.get("allowed") == allowed
    if allowed is None:
        assert item["message"] == "unknown field; allowed: gain_um_per_n, window_samples"
    assert api.get("/api/state").json()["controller_tuning"] == before


def test_a_request_never_imports_code(api: TestClient) -> None:
    before = registry.controller_names()
    assert "never_imported_plugin" not in sys.modules
    for path in ("never_imported_plugin:Controller", "faulty_plugins:ReturnsNan"):
        r = api.put("/api/controller", json={"mode": path})
        assert r.status_code == 422
        (item,) = r.json()["detail"]
        assert item["field"] == "mode" and "a request never imports code" in item["message"]
        assert "millforce serve --plugin" in item["message"]
    r = api.put("/api/scenario", json={"scenario": {"name": "x", "mode": "never_imported_plugin:C"}})
    assert r.status_code == 422 and "module path" in r.json()["detail"][0]["message"]
    r = api.post("/api/alarms/recover", json={"mode": "never_imported_plugin:C"})
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "mode"
    assert "never_imported_plugin" not in sys.modules and registry.controller_names() == before
    r = api.put("/api/controller", json={"mode": "no-such-controller"})
    assert r.status_code == 422
    assert r.json()["detail"][0]["message"] == "must be one of " + ", ".join(before)
    assert api.get("/api/state").json()["mode"] == "robust"


def test_a_plugin_that_raises_is_an_alarm_and_the_loop_goes_on(api: TestClient) -> None:
    api.put("/api/controller", json={"mode": "raises"})
    st = api.post("/api/run", json={"action": "step", "steps": 400}).json()
    assert st["run"] == "paused" and st["k"] == 400  # stepped through: no loop fault
    assert st["mode"] == "off"
    (alarm,) = [a for a in st["alarms"] if a["kind"] == "controller_fault"]
    assert alarm["severity"] == "warning" and "raises: step raised ZeroDivisionError" in alarm["message"]
    assert abs(st["slide_um"]) <= st["travel_um"]
    st = api.put("/api/controller", json={"mode": "fixed"}).json()
    st = api.post("/api/run", json={"action": "step", "steps": 100}).json()
    assert st["mode"] == "fixed" and st["k"] == 500


def test_a_plugin_whose_constructor_fails_is_a_422_and_nothing_changes(api: TestClient) -> None:
    before = api.get("/api/state").json()
    r = api.put("/api/controller", json={"mode": "ctor-fails"})
    assert r.status_code == 422
    (item,) = r.json()["detail"]
    assert item["field"] == "mode" and "ctor-fails raised RuntimeError: no hardware found" in item["message"]
    after = api.get("/api/state").json()
    assert after["mode"] == before["mode"] == "robust" and after["k"] == before["k"]
    st = api.post("/api/run", json={"action": "step", "steps": 50}).json()
    assert st["mode"] == "robust" and st["k"] == before["k"] + 50
