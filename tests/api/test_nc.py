"""The hybrid axis through the API: the state and telemetry carry the axis, the coordination switched live,
the NC block records, the produced surface, the repeat pass of `recontour`, and bad input refused with
422 naming the field while nothing changes."""

from __future__ import annotations

import tomllib
from importlib import resources
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from controller import Simulator, scenario_from_dict
from controller.params import COORDINATION_RANGES
from controller.run.nc_blocks import nc_blocks

HYBRID_KEYS = {"axis_um", "axis_command_um", "radial_um", "radial_command_um", "planned_um", "deviation_um",
               "feed_override", "coordination", "nc_block", "repeating", "repeat_blocks"}  # fmt: skip


def _recontour_without_schedule() -> dict[str, Any]:
    """`recontour` as an inline table without its scheduled repeat: the repeat is the client's to ask."""
    raw = tomllib.loads((resources.files("controller") / "scenarios" / "recontour.toml").read_text("utf-8"))
    del raw["schedule"]
    return raw


def _step(c: TestClient, n: int) -> dict[str, Any]:
    st: dict[str, Any] = {}
    while n > 0:
        k = min(n, 50_000)
        st = c.post("/api/run", json={"action": "step", "steps": k}).json()
        n -= k
    return st


def test_state_and_telemetry_carry_the_axis(client: TestClient) -> None:
    client.put("/api/scenario", json={"name": "hybrid-fig8"})
    st = _step(client, 2500)  # 0.5 s: the axis has taken over part of the slide's offset
    assert set(st) >= HYBRID_KEYS
    assert st["coordination"]["mode"] == "hybrid"
    # the tool's radial position is axis + slide (interval means: the sample's mean vs its end, ~1 µm)
    assert st["radial_um"] == pytest.approx(st["axis_um"] + st["slide_um"], abs=2.0)
    assert st["axis_um"] > 10.0
    fields = "axis_um,radial_um,slide_um,deviation_um"
    tel = client.get("/api/telemetry", params={"since": 0, "fields": fields}).json()
    assert len(tel["axis_um"]) == 2500 and tel["axis_um"][-1] == pytest.approx(st["axis_um"])
    names = [ch["name"] for ch in client.get("/api/channels").json()["channels"]]
    assert set(names) >= HYBRID_KEYS - {"coordination", "nc_block", "repeating", "repeat_blocks"}


def test_coordination_switched_live(client: TestClient) -> None:
    st = client.patch("/api/coordination", json={"mode": "slide", "recentre_rad_s": 8.0}).json()
    assert st["coordination"]["mode"] == "slide" and st["coordination"]["recentre_rad_s"] == 8.0
    st = client.patch("/api/coordination", json={"mode": "hybrid+feed", "allowance_um": 50.0}).json()
    assert st["coordination"] == {**st["coordination"], "mode": "hybrid+feed", "allowance_um": 50.0,
                                  "recentre_rad_s": 8.0}  # fmt: skip


@pytest.mark.parametrize(("body", "field", "allowed"), [
    ({"allowance_um": -1.0}, "allowance_um", "[0, 100000]"),
    ({"recentre_rad_s": 50.0}, "recentre_rad_s", "[0.01, 40]"),
    ({"tolerance_um": 0.0}, "tolerance_um", "[0.1, 10000]"),
    ({"feed_max": 2.0}, "feed_max", "[1, 1.5]"),
    ({"mode": "fast"}, "mode", None),
    ({"feedforward": "yes"}, "feedforward", None),
    ({"travel_um": 10.0}, "travel_um", None),
])  # fmt: skip
def test_bad_coordination_is_refused_and_changes_nothing(client: TestClient, body: dict[str, Any], field: str,
                                                         allowed: str | None) -> None:  # fmt: skip
    before = client.get("/api/state").json()["coordination"]
    r = client.patch("/api/coordination", json=body)
    assert r.status_code == 422
    d = r.json()["detail"][0]
    assert d["field"] == field
    if allowed is not None:
        lo, hi = COORDINATION_RANGES[field]
        assert d["allowed"] == allowed and f"{lo:g}" in allowed and f"{hi:g}" in allowed
    assert client.get("/api/state").json()["coordination"] == before


def test_bad_nc_program_and_axis_parameters_name_the_key(client: TestClient) -> None:
    before = client.get("/api/state").json()["scenario"]
    overlap = _recontour_without_schedule()
    overlap["nc"]["blocks"][1]["x_from_mm"] = 81.0  # block 20 starts inside block 10
    r = client.put("/api/scenario", json={"scenario": overlap})
    assert r.status_code == 422 and "nc.blocks" in r.json()["detail"][0]["message"]
    assert "overlaps" in r.json()["detail"][0]["message"]
    bad_axis = _recontour_without_schedule() | {"machine": {"axis": {"kv_1_s": -3.0}}}
    r = client.put("/api/scenario", json={"scenario": bad_axis})
    assert r.status_code == 422 and "kv_1_s" in r.json()["detail"][0]["message"]
    assert client.get("/api/state").json()["scenario"] == before


def test_recontour_blocks_repeat_and_surface(client: TestClient) -> None:
    """The first pass leaves stock on the build-up; the repeat of the blocks out of tolerance brings every
    block within tolerance. Block records and surface checked against a headless simulator of the same
    scenario, the same seed and the same requests (the API adds nothing and loses nothing)."""
    raw = _recontour_without_schedule()
    assert client.put("/api/scenario", json={"scenario": raw, "seed": 0}).status_code == 200
    _step(client, 6250)  # 1.25 s: the first pass is through block 60
    first = client.get("/api/nc/blocks").json()
    assert [b["number"] for b in first["blocks"]] == [10, 20, 30, 40, 50, 60]
    assert all(b["cut"] for b in first["blocks"])
    bad = first["out_of_tolerance"]
    assert {40, 50} <= set(bad) and bad == [b["number"] for b in first["blocks"] if not b["within_tolerance"]]
    # past the last block: every verdict is final, none repeated; the scenario's blocks have its feed
    assert [b["status"] for b in first["blocks"]] == [
        "out_of_tolerance" if b["number"] in bad else "in_tolerance" for b in first["blocks"]
    ]
    assert all(b["repeats"] == 0 and b["feed_mm_min"] == 600.0 and b["line"] is None for b in first["blocks"])
    for b in first["blocks"]:
        if not b["within_tolerance"]:  # stock left on the build-up, no overcut (allowance 10 < tolerance 20)
            assert b["max_stock_um"] > first["tolerance_um"] and b["max_overcut_um"] <= first["tolerance_um"]
            assert b["out_of_tolerance_s"] > 0 and "repeat the block" in b["reason"]
    # the surface against the plan: the stock it shows is the records' (which see each sample's cut before a
    # later sample of the same 10 µm bin, 5 samples, may cut deeper: never more, at most about 1 µm less)
    surf = client.get("/api/nc/surface").json()
    x, s, p = (np.array(surf[k], dtype=float) for k in ("x_mm", "surface_um", "planned_um"))
    assert surf["tolerance_um"] == 20.0 and surf["bin_mm"] == pytest.approx(0.01)
    for b in first["blocks"]:
        inside = (x >= b["x_from_mm"]) & (x < b["x_to_mm"]) & np.isfinite(s)
        stock = max(0.0, float(np.max(p[inside] - s[inside])))
        assert b["max_stock_um"] - 1.0 <= stock <= b["max_stock_um"] + 1e-9
    # a bad repeat changes nothing
    for body, field in (({"blocks": [20, 70]}, "blocks"), ({"blocks": []}, "blocks"),
                        ({"blocks": "all"}, "blocks"), ({"blocks": [True]}, "blocks")):  # fmt: skip
        r = client.post("/api/nc/repeat", json=body)
        assert r.status_code == 422 and r.json()["detail"][0]["field"] == field, r.json()
    assert "70" in client.post("/api/nc/repeat", json={"blocks": [20, 70]}).json()["detail"][0]["message"]
    assert client.get("/api/state").json()["repeating"] is False
    # the repeat
    st = client.post("/api/nc/repeat", json={"blocks": "out_of_tolerance"}).json()
    assert st["repeating"] is True and st["repeat_blocks"] == bad
    r = client.post("/api/nc/repeat", json={"blocks": [10]})
    assert r.status_code == 409 and r.json()["detail"][0]["field"] == "repeat"
    _step(client, 5000)  # 1.0 s: the repeat pass and the return
    after = client.get("/api/nc/blocks").json()
    assert after["repeating"] is False and after["out_of_tolerance"] == []
    assert all(b["within_tolerance"] for b in after["blocks"]), after["blocks"]
    assert after["history"] == [first["blocks"]]
    # the repeated blocks say so, once each; the others keep their verdict of the pass
    assert [(b["status"], b["repeats"]) for b in after["blocks"]] == [
        ("repeated", 1) if b["number"] in bad else ("in_tolerance", 0) for b in after["blocks"]
    ]
    # back where the pass left off, fed on at the programmed feed under force control
    st = client.get("/api/state").json()
    assert st["feed_mm_s"] == 10.0 and st["mode"] == "robust"
    _step(client, 500)  # 0.1 s
    assert client.get("/api/state").json()["x_mm"] == pytest.approx(st["x_mm"] + 1.0, abs=1e-9)
    # the same scenario, seed and requests headless
    sim = Simulator(scenario_from_dict(raw, name=raw["name"]), seed=0)
    for _ in range(6250):
        sim.step()
    assert nc_blocks(sim)["blocks"] == first["blocks"]
    sim.repeat("out_of_tolerance")
    for _ in range(5000):
        sim.step()
    assert nc_blocks(sim)["blocks"] == after["blocks"]


def test_surface_points_are_grouped_to_the_worst_bin(client: TestClient) -> None:
    client.put("/api/scenario", json={"scenario": _recontour_without_schedule(), "seed": 0})
    _step(client, 6250)
    full = client.get("/api/nc/surface").json()
    few = client.get("/api/nc/surface", params={"max_points": 100}).json()
    assert len(few["x_mm"]) <= 100 and few["bin_mm"] > full["bin_mm"]
    dev_full = np.array(full["surface_um"], dtype=float) - np.array(full["planned_um"])
    dev_few = np.array(few["surface_um"], dtype=float) - np.array(few["planned_um"])
    # the worst deviation survives the grouping
    assert np.nanmax(np.abs(dev_few)) == pytest.approx(np.nanmax(np.abs(dev_full)))
    assert client.get("/api/nc/surface", params={"max_points": 5}).status_code == 422


def test_a_repeat_in_the_running_endless_demo_gives_the_feed_back(make_live_server: Any) -> None:
    """Live, on a real server: the endless `demo` runs (10× real time), the operator repeats two blocks
    behind the tool; the pass ends, the feed is the programmed 10 mm/s again and x moves on."""
    import httpx

    from conftest import wait_for

    srv = make_live_server("demo", speed=10.0, running=True)
    with httpx.Client(base_url=srv.url, timeout=10.0) as c:
        assert wait_for(lambda: c.get("/api/state").json()["x_mm"] > 32.0, 30.0)
        r = c.post("/api/nc/repeat", json={"blocks": [20, 30]})
        assert r.status_code == 200 and r.json()["repeating"] is True
        assert wait_for(lambda: c.get("/api/state").json()["repeating"] is False, 60.0)
        st = c.get("/api/state").json()
        assert st["feed_mm_s"] == 10.0 and st["run"] == "running"
        x0, t0 = st["x_mm"], st["t_s"]
        assert wait_for(lambda: c.get("/api/state").json()["t_s"] > t0 + 0.5, 30.0)
        st = c.get("/api/state").json()
        # the path goes on at the feed (an endless pass may wrap back by its 60 mm meanwhile)
        assert (st["x_mm"] - x0) % 60.0 == pytest.approx(10.0 * (st["t_s"] - t0), abs=0.01)
        # no fault alarm on the way in or out (a loop that cannot keep 10× on a loaded host may say so)
        assert [a for a in st["alarms"] if a["kind"] != "lagging_loop"] == []
