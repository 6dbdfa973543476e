"""The body of GET /api/structure."""

from __future__ import annotations

from pydantic import Field

from app.api.schemas.base import Out


class ModeOut(Out):
    """One mode of the tool point."""

    direction: str = Field(description="x (along the feed) or y (radial, the width of cut)")
    frequency_hz: float = Field(description="natural frequency (Hz)")
    damping: float = Field(description="damping ratio (1)")
    stiffness_n_m: float = Field(description="modal stiffness (N/m)")
    mass_kg: float = Field(description="modal mass k/ω_n² (kg)")


class StructureOut(Out):
    """The modes of the present scenario's tool point ([machine.structure]), for the stability lobes
    (GET /api/lobes), and the cut they are computed for."""

    scenario: str = Field(description="the present scenario")
    has_structure: bool = Field(description="the scenario has modes: GET /api/lobes computes its lobes")
    reason: str = Field(description="why there are no lobes (empty when has_structure)")
    modes: list[ModeOut] = Field(description="the modes, x first (empty without a structure)")
    teeth: int = Field(description="teeth of the cutter (1)")
    up_milling: bool = Field(description="true: up milling, false: down milling")
    diameter_mm: float = Field(description="cutter diameter (mm)")
    ae_mm: float = Field(description="the scenario's nominal width of cut, operating.ae0_mm (mm)")
