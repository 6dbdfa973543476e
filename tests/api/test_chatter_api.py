"""Chatter over the API: the alarm, the state's chatter and the channel of a run that chatters, checked
against a headless simulator of the same scenario and seed; a bad tool point or [chatter] table is a 422
naming the key and changes nothing."""

from __future__ import annotations

from typing import Any

import pytest
from fastapi.testclient import TestClient

from controller import Simulator, load_scenario

MODE = {"frequency_hz": 922.0, "damping": 0.011, "mass_kg": 0.03993}


def _step(c: TestClient, n: int) -> dict[str, Any]:
    return c.post("/api/run", json={"action": "step", "steps": n}).json()


def test_the_chatter_alarm_and_state_are_those_of_the_headless_run(client: TestClient) -> None:
    assert client.put("/api/scenario", json={"name": "chatter-onset", "seed": 3}).status_code == 200
    st = client.get("/api/state").json()
    assert st["chatter"] == {"detect": True, "detected": False, "reaction": "message"}
    # the truth: the same scenario and seed stepped headless until the detector trips
    sim = Simulator(load_scenario("chatter-onset"), seed=3)
    n = 0
    while not sim.chatter.detected:
        sim.step()
        n += 1
    _step(client, n - 1)
    assert not client.get("/api/state").json()["chatter"]["detected"]
    _step(client, 1)
    st = client.get("/api/state").json()
    assert st["chatter"]["detected"]
    (alarm,) = [a for a in st["alarms"] if a["kind"] == "chatter"]
    assert alarm["severity"] == "warning" and alarm["reaction"] == "message" and alarm["active"]
    assert alarm["condition"] == "chatter" and not alarm["acknowledged"]
    events = client.get("/api/events", params={"collapse": "false"}).json()["events"]
    onsets = [e for e in events if e["kind"] == "chatter_detected"]
    assert len(onsets) == 1 and onsets[0]["t_s"] == pytest.approx(sim.t_s, abs=1e-9)
    newest = client.get("/api/telemetry", params={"fields": "t_s", "limit": 1}).json()["newest_seq"]
    rows = client.get("/api/telemetry", params={"fields": "t_s,chatter", "since": newest - 2}).json()
    assert rows["chatter"] == [False, True]  # the channel from the sample the detector trips in
    assert client.post("/api/alarms/ack", json={"ids": [alarm["id"]]}).status_code == 200
    (alarm,) = [a for a in client.get("/api/state").json()["alarms"] if a["kind"] == "chatter"]
    assert alarm["acknowledged"] and alarm["active"]  # acknowledged while the chatter goes on


@pytest.mark.parametrize(("change", "named"), [
    ({"machine": {"structure": {"x": [{**MODE, "damping": -0.011}]}}}, "machine.structure.x[0].damping"),
    ({"machine": {"structure": {"x": [{**MODE, "frequency_hz": 3000.0}], "substeps": 1}}},
     "machine.structure.x[0].frequency_hz"),
    ({"machine": {"structure": {"x": [MODE]}}, "chatter": {"reaction": "spindle_speed", "rpm_max": 40000.0}},
     "chatter.rpm_max"),
])  # fmt: skip
def test_a_bad_tool_point_or_chatter_table_is_a_422_naming_the_key(client: TestClient, change: dict[str, Any],
                                                                   named: str) -> None:  # fmt: skip
    before = client.get("/api/state").json()["scenario"]
    r = client.put("/api/scenario", json={"scenario": {"name": "bad", **change}})
    assert r.status_code == 422
    assert named in r.json()["detail"][0]["message"]
    assert client.get("/api/state").json()["scenario"] == before
