"""The tool records beside the recorded runs (app.runs.tools): ``GET /api/tools`` — every tool's cut
length, the reference its first cut learned and its force growth. The live tool's record is at most
``app.runs.tools.KEEP_EVERY_S`` old (its monitor's state now: ``GET /api/state``, ``wear``)."""

from __future__ import annotations

from fastapi import APIRouter

from app.api.deps import JSONText
from app.api.schemas.responses import json_body
from app.api.schemas.tools import ToolsOut
from app.jsonvalues import jsonable
from app.runs.tools import ToolStore


def make_router(store: ToolStore | None) -> APIRouter:
    """The router around ``store`` (the runs directory's records); None: a server that keeps no runs
    directory, which has no records (an empty list and no path, so that the page need not ask first)."""
    r = APIRouter(prefix="/api", tags=["runs"])

    @r.get("/tools", response_class=JSONText, summary="How far each tool has worn",
           responses=json_body(ToolsOut))  # fmt: skip
    def get_tools() -> JSONText:
        """Every tool record of the runs directory, by tool id: ``cut_length_mm`` (mm of feed path in the
        material over every run), ``reference`` (what its first cut learned: the conditions, the edge
        coefficients in N/mm over the scenario's and the force in N), ``growth_pct`` and
        ``max_growth_pct`` (force growth at those conditions, %), ``level``, ``runs``, ``last_run`` and
        ``updated_at``. A damaged file is a 500 (logged); an unreadable record in it is left out. A
        server built without a runs directory (``create_app(runs=False)``) has none:
        ``{"tools": [], "path": null}``."""
        if store is None:
            return JSONText({"tools": [], "path": None})
        return JSONText(jsonable({"tools": store.entries(), "path": str(store.path)}))

    return r
