"""Recorded runs over HTTP, and recording the live run.

- ``GET /api/runs?kind=&scenario=&controller=&limit=`` — ``{"runs": [index rows, newest first]}``
- ``GET /api/runs/{id}`` — ``{"run": row, "config": {...}, "metrics": {...}, "events": [...]}``
- ``GET /api/runs/{id}/data.csv`` (and ``events.csv``) — the files as recorded
- ``GET /api/recording`` — ``{"recording": bool, "run_id": ..., "n_samples": ..., ...}``
- ``POST /api/recording`` ``{"action": "start" | "stop", "label": "optional"}`` — start/stop recording
  the live run: every sample from the loop's ring buffer (not the decimated UI stream) goes to the runs
  directory as a run of kind ``live``. 409 when already recording / not recording.

Include with ``app.include_router(make_router(loop))`` (``loop``: the :class:`app.live.loop.LiveLoop` or a
callable returning it; None: ``request.app.state.loop``). ``router.service.shutdown()`` ends a recording
cleanly; without it the data recorded so far is still on disk and indexed (crash-safe by design).
"""

from __future__ import annotations

import os
import threading
from pathlib import Path
from typing import Any, Literal

from fastapi import APIRouter, HTTPException, Query, Request
from fastapi.responses import FileResponse
from pydantic import BaseModel, Field

from app.runs.live_recorder import LiveRecorder
from app.runs.store import RunNotFoundError, RunStore, runs_dir


class RecordingCommand(BaseModel):
    action: Literal["start", "stop"] = Field(description="start or stop recording the live run")
    label: str | None = Field(default=None, max_length=200, description="a free label stored with the run")


class RunsService:
    """Holds the runs directory and the (at most one) live recording."""

    def __init__(self, loop: Any = None, root: str | os.PathLike[str] | None = None) -> None:
        self._loop = loop
        self.root = runs_dir(root)
        self.store = RunStore(self.root)
        self.recorder: LiveRecorder | None = None
        self._lock = threading.Lock()

    def loop(self, request: Request) -> Any:
        lp = self._loop
        if lp is None:
            lp = getattr(request.app.state, "loop", None)
        elif callable(lp) and not hasattr(lp, "ring"):
            lp = lp()
        if lp is None:
            raise HTTPException(503, "no live loop to record")
        return lp

    def status(self) -> dict[str, Any]:
        rec = self.recorder
        if rec is None:
            return {"recording": False, "run_id": None, "n_samples": 0, "duration_s": None, "lost_samples": 0}
        return rec.status()

    def shutdown(self) -> None:
        with self._lock:
            if self.recorder is not None:
                self.recorder.stop()
                self.recorder = None


def make_router(loop: Any = None, root: str | os.PathLike[str] | None = None) -> APIRouter:
    """The runs/recording router; ``root`` defaults to ``$MILLFORCE_RUNS_DIR`` or ``./runs``."""
    svc = RunsService(loop, root)
    router = APIRouter(tags=["runs"])
    router.service = svc  # type: ignore[attr-defined]  # for the composition root's shutdown

    def _path(run_id: str) -> Path:
        try:
            return svc.store.path(run_id)
        except RunNotFoundError:
            raise HTTPException(404, f"no run '{run_id}' in {svc.root}") from None

    @router.get("/api/runs")
    def list_runs(kind: Literal["headless", "session", "live"] | None = None, scenario: str | None = None,
                  controller: str | None = None,
                  limit: int | None = Query(default=None, ge=1, le=10_000)) -> dict[str, Any]:  # fmt: skip
        runs = svc.store.list(kind=kind, scenario=scenario, controller=controller, limit=limit)
        return {"runs": [r.as_dict() for r in runs], "runs_dir": str(svc.root)}

    @router.get("/api/runs/{run_id}")
    def get_run(run_id: str) -> dict[str, Any]:
        from app.jsonvalues import jsonable

        _path(run_id)
        r = svc.store.read(run_id)
        return jsonable({"run": r.info.as_dict(), "config": r.config, "metrics": r.metrics,
                         "events": [{"t_s": t, "kind": k, "detail": d} for t, k, d in r.events],
                         "n_samples": len(r)})  # fmt: skip

    @router.get("/api/runs/{run_id}/data.csv")
    def get_run_data(run_id: str) -> FileResponse:
        return FileResponse(_path(run_id) / "data.csv", media_type="text/csv", filename=f"{run_id}.csv")

    @router.get("/api/runs/{run_id}/events.csv")
    def get_run_events(run_id: str) -> FileResponse:
        return FileResponse(_path(run_id) / "events.csv", media_type="text/csv",
                            filename=f"{run_id}-events.csv")  # fmt: skip

    @router.get("/api/recording")
    def recording_status() -> dict[str, Any]:
        return svc.status()

    @router.post("/api/recording")
    def recording(cmd: RecordingCommand, request: Request) -> dict[str, Any]:
        with svc._lock:
            if cmd.action == "start":
                if svc.recorder is not None:
                    raise HTTPException(409, f"already recording (run {svc.recorder.id}); stop it first")
                svc.recorder = LiveRecorder(svc.loop(request), svc.root, label=cmd.label)
                return svc.status()
            if svc.recorder is None:
                raise HTTPException(409, "not recording; start a recording first")
            rec = svc.recorder
            svc.recorder = None
            run_id = rec.stop()
            return {**rec.status(), "recording": False, "run": svc.store.get(run_id).as_dict()}

    return router


__all__ = ["RecordingCommand", "RunsService", "make_router"]
