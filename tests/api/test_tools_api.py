"""``GET /api/tools`` and the state's ``wear``: the records beside the runs, the live monitor, a bad
[wear_monitor] table of an inline scenario refused naming its key."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from app.live.loop import LiveLoop
from app.main import create_app


@pytest.fixture
def worn(make_loop: Callable[..., LiveLoop], tmp_path: Path) -> Iterator[TestClient]:
    loop = make_loop("worn-tool")
    with TestClient(create_app(loop, runs_root=tmp_path, scene=False)) as c:
        yield c


def test_the_tools_endpoint_lists_the_records(worn: TestClient, tmp_path: Path) -> None:
    body = worn.get("/api/tools").json()
    assert body == {"tools": [], "path": str(tmp_path / "tools.json")}
    st = worn.post("/api/run", json={"action": "step", "steps": 1500}).json()
    w = st["wear"]
    assert w["tool"] == "D10 z2 end mill" and w["level"] == "ok" and w["growth_pct"] is not None
    assert w["cut_length_mm"] == pytest.approx(3.0) and w["reference"]["ap_mm"] == pytest.approx(2.0)
    worn.post("/api/run", json={"action": "reset"})
    (tool,) = worn.get("/api/tools").json()["tools"]
    assert tool["tool"] == "D10 z2 end mill" and tool["cut_length_mm"] == pytest.approx(3.0)
    assert tool["reference"] == w["reference"] and tool["runs"] == 1


def test_no_runs_directory_no_tools(client: TestClient) -> None:
    r = client.get("/api/tools")  # an empty answer, not a 404 the page would log as an error
    assert r.status_code == 200 and r.json() == {"tools": [], "path": None}
    assert client.get("/api/state").json()["wear"]["enabled"] is True


def test_a_bad_wear_monitor_table_is_refused_naming_the_key(client: TestClient) -> None:
    before = client.get("/api/state").json()
    r = client.put("/api/scenario", json={"scenario": {"name": "x", "wear_monitor": {"warning_pct": 40.0}}})
    assert r.status_code == 422, r.text
    assert "[wear_monitor] warning_pct = 40 is not allowed: below alarm_pct = 30" in r.text
    assert client.get("/api/state").json()["scenario"] == before["scenario"]
