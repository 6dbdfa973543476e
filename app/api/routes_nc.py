"""The hybrid axis and the NC blocks: the coordination switched live, the block records, the produced
surface against the plan, and the repeat pass (docs/hybrid.md). Reads of the simulator's records run in
the loop thread between steps (they are not thread-safe); the numerical work on what they copied runs in
the request's thread."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query

from app.api.deps import JSONText, LoopDep
from app.api.schemas.requests import CoordinationIn, RepeatIn
from app.api.schemas.responses import errors, json_body
from app.api.schemas.state import StateOut
from app.api.schemas.views import NcBlocksOut, NcSurfaceOut
from app.jsonvalues import jsonable
from app.live.surface import MAX_POINTS_RANGE, in_loop, read_surface
from controller.run.nc_blocks import nc_blocks

router = APIRouter(prefix="/api", tags=["hybrid axis"])


@router.patch(
    "/coordination",
    response_class=JSONText,
    summary="Change the coordination of the hybrid axis",
    responses={**json_body(StateOut, "The state the change produced"), **errors(503)},
)
def patch_coordination(body: CoordinationIn, loop: LoopDep) -> JSONText:
    """Any of mode (slide, hybrid, hybrid+feed), recentre_rad_s, feedforward, allowance_um,
    tolerance_um, feed_min, feed_max, feed_rate_1_s; applied from the next sample, the axis continues
    from its present command. Answers with the state it produced (``coordination`` in it)."""
    changes = body.changes()
    loop.sim.coordination.replace(**changes)  # validated as a whole here: CoordinationError → 422
    return JSONText(loop.call(lambda sim: sim.set_coordination(**changes)))


@router.get("/nc/blocks", response_class=JSONText, summary="The NC block records",
            responses={**json_body(NcBlocksOut), **errors(503)})  # fmt: skip
def get_nc_blocks(loop: LoopDep) -> JSONText:
    """Per NC block in path order: number, G-code line, x range, planned feed and radial position,
    largest stock left and overcut, time out of tolerance, within tolerance or why not, repeats and
    status (pending, cutting, in_tolerance, out_of_tolerance, repeated); the earlier passes' records."""
    return JSONText(jsonable(in_loop(loop, nc_blocks)))


@router.get("/nc/surface", response_class=JSONText, summary="The produced surface against the plan",
            responses={**json_body(NcSurfaceOut), **errors(503)})  # fmt: skip
def get_nc_surface(
    loop: LoopDep,
    max_points: Annotated[
        int, Query(ge=MAX_POINTS_RANGE[0], le=MAX_POINTS_RANGE[1], description="at most this many points")
    ] = 5000,
) -> JSONText:
    """The surface the machine produced along x (bin centres; the deepest radial position the tool
    reached, never shallower than the surface it cut; null where the stock is fresh) against the plan,
    over the bins from the first to the last one cut, and the tolerance. Positions in µm, + towards the
    material."""
    return JSONText(read_surface(loop, max_points))


@router.post("/nc/repeat", response_class=JSONText, summary="Repeat NC blocks along the plan",
             responses={**json_body(StateOut, "The state the repeat started from"), **errors(409, 503,
                        conflict="a repeat pass runs already (field: repeat)")})  # fmt: skip
def post_nc_repeat(body: RepeatIn, loop: LoopDep) -> JSONText:
    """Re-cut the listed blocks (or every block out of tolerance) along the planned path over the
    surface the pass left, then return under force control (docs/hybrid.md). An unknown block: 422
    naming it; a repeat while one runs: 409. Nothing changes on either. Answers with the state
    (``repeating``, ``repeat_blocks``)."""
    blocks = body.blocks
    return JSONText(loop.call(lambda sim: sim.repeat(blocks)))
