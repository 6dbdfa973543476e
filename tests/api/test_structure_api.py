"""GET /api/structure on a real server on loopback: no modes (and the reason GET /api/lobes gives) on a
scenario without [machine.structure], the scenario's modes as given (and the modal mass k/ω²) with one,
and the body against the schema the OpenAPI document publishes."""

from __future__ import annotations

import math
from typing import Any

import httpx
import jsonschema_rs
import pytest

from app.api.schemas.structure import StructureOut

BENCH = {"name": "two-modes", "machine": {
    "cutting": {"teeth": 3, "up_milling": False, "diameter_mm": 12.0},
    "structure": {"x": [{"frequency_hz": 922.0, "damping": 0.011, "mass_kg": 0.03993}],
                  "y": [{"frequency_hz": 1300.0, "damping": 0.02, "stiffness_n_m": 5e6}]}},
    "operating": {"ae0_mm": 0.6}}  # fmt: skip


def test_the_modes_of_the_present_scenario(make_live_server: Any) -> None:
    srv = make_live_server("demo", running=False)
    base = srv.url
    doc = httpx.get(f"{base}/openapi.json").json()
    ok = doc["paths"]["/api/structure"]["get"]["responses"]["200"]
    schema = ok["content"]["application/json"]["schema"]
    check = jsonschema_rs.validator_for({**schema, "components": doc["components"]})
    none = httpx.get(f"{base}/api/structure").json()
    assert check.is_valid(none) and StructureOut.model_validate(none)
    lobes = httpx.get(f"{base}/api/lobes").json()
    assert none["has_structure"] is False and none["modes"] == []
    assert none["reason"] == lobes["detail"][0]["message"]
    assert httpx.put(f"{base}/api/scenario", json={"scenario": BENCH}).status_code == 200
    body = httpx.get(f"{base}/api/structure").json()
    assert check.is_valid(body) and body["has_structure"] and body["reason"] == ""
    assert (body["teeth"], body["up_milling"], body["diameter_mm"], body["ae_mm"]) == (3, False, 12.0, 0.6)
    x, y = body["modes"]
    assert (x["direction"], x["frequency_hz"], x["damping"]) == ("x", 922.0, 0.011)
    assert x["mass_kg"] == pytest.approx(0.03993, rel=1e-12)
    assert x["stiffness_n_m"] == pytest.approx(0.03993 * (2 * math.pi * 922.0) ** 2, rel=1e-12)
    assert (y["direction"], y["stiffness_n_m"]) == ("y", 5e6)
    assert y["mass_kg"] == pytest.approx(5e6 / (2 * math.pi * 1300.0) ** 2, rel=1e-12)
