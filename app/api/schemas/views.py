"""The machine's other views: the NC block records and the produced surface (``GET /api/nc/blocks``,
``GET /api/nc/surface``), and where the 3D scene is (``GET /api/scene``)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel


class NcBlockOut(BaseModel):
    """One NC block's record of the present pass: x range (mm), planned radial position (µm, + towards
    the material) and feed (mm/min: the program's F, else the scenario's feed), its line in the G-code
    program (null: the scenario's own blocks), the largest stock left and overcut (µm), the time out of
    tolerance (s), when it first went out (s, null: never), whether it was cut, whether it is within
    tolerance and, if not, why, how often a repeat pass re-cut it, and its status: ``pending`` (not cut in
    this pass yet), ``cutting`` (the tool in it now, within tolerance so far), ``in_tolerance`` (cut and
    left within tolerance), ``repeated`` (the same after a repeat pass re-cut it), ``out_of_tolerance``
    (cut out of tolerance by the pass or the repeat that cut it last)."""

    number: int
    line: int | None
    x_from_mm: float
    x_to_mm: float
    planned_um: float
    feed_mm_min: float
    max_stock_um: float
    max_overcut_um: float
    out_of_tolerance_s: float
    first_out_t_s: float | None
    cut: bool
    within_tolerance: bool
    reason: str
    repeats: int
    status: Literal["pending", "cutting", "in_tolerance", "out_of_tolerance", "repeated"]


class NcBlocksOut(BaseModel):
    """The block records now, the blocks out of tolerance, the records of the earlier passes (kept when a
    repeat pass began, oldest first), the tolerance (µm), whether a repeat pass runs and what it still
    has to cut."""

    blocks: list[NcBlockOut]
    out_of_tolerance: list[int]
    history: list[list[NcBlockOut]]
    tolerance_um: float
    repeating: bool
    repeat_blocks: list[int]


class NcSurfaceOut(BaseModel):
    """The produced surface against the plan along x: bin centres (mm), the surface (µm, null: fresh
    stock) and the plan (µm), the tolerance (µm) and the width a point stands for (mm; when bins are
    grouped to at most ``max_points``, each point is the bin of its group farthest from the plan)."""

    x_mm: list[float]
    surface_um: list[float | None]
    planned_um: list[float]
    tolerance_um: float
    bin_mm: float


class SceneOut(BaseModel):
    """Where the dashboard finds the viser scene: ``url`` relayed through this server's own port (a path
    on this server, guarded like the rest of the data), ``direct_url`` on viser's own port (loopback
    only: ``loopback_only``)."""

    url: str
    direct_url: str
    port: int
    loopback_only: bool
