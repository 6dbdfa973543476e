"""GET /api/structure: the modes of the present scenario's tool point, so that a client knows whether
GET /api/lobes has lobes to compute (and for what cut) before it asks."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from app.api.deps import JSONText, LoopDep
from app.api.routes_lobes import NO_STRUCTURE
from app.api.schemas.responses import json_body
from app.api.schemas.structure import StructureOut

router = APIRouter(prefix="/api", tags=["physics"])


@router.get("/structure", response_class=JSONText, summary="The modes of the scenario's tool point",
            responses=json_body(StructureOut))  # fmt: skip
def get_structure(loop: LoopDep) -> JSONText:
    """The present scenario's ``[machine.structure]`` modes (none: ``has_structure`` false and the reason
    GET /api/lobes would give), its cutter and nominal width of cut."""
    sc = loop.scenario
    cut = sc.machine.cutting
    modes: list[dict[str, Any]] = []
    if sc.structure is not None:
        modes = [{"direction": d, "frequency_hz": m.frequency_hz, "damping": m.damping,
                  "stiffness_n_m": m.stiffness_n_m, "mass_kg": m.mass_kg}
                 for d, m in sc.structure.modes()]  # fmt: skip
    return JSONText({"scenario": sc.name, "has_structure": bool(modes),
                     "reason": "" if modes else NO_STRUCTURE, "modes": modes, "teeth": cut.teeth,
                     "up_milling": cut.up_milling, "diameter_mm": cut.diameter_mm,
                     "ae_mm": sc.operating.ae0_mm})  # fmt: skip
