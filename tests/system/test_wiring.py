"""The one wiring root: ``create_app()`` with no arguments is the whole service, the runs API and the
3D scene included, as ``uvicorn --factory app.main:create_app`` serves it."""

from __future__ import annotations

from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from app.runs.writer import record_result
from controller import simulate


def test_create_app_alone_serves_runs_and_scene(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MILLFORCE_RUNS_DIR", str(tmp_path))
    run_id = record_result(simulate("demo", duration_s=0.01), tmp_path)
    app = create_app()
    with TestClient(app) as c:  # the lifespan starts the loop, the scene and the health watch
        runs = c.get("/api/runs").json()
        assert [r["id"] for r in runs["runs"]] == [run_id] and runs["runs_dir"] == str(tmp_path)
        scene = c.get("/api/scene").json()
        assert scene["port"] == app.state.scene.port and scene["loopback_only"] is True
        page = httpx.get(scene["url"], timeout=5)  # viser really serves its page there
        assert page.status_code == 200 and "<html" in page.text.lower()
        assert c.get("/api/state").json()["run"] == "running"  # the app made the loop and runs it
