"""Writes. Each one is validated by its schema (and by the core), applied by the loop thread between
steps, and answers with the state it produced. Bad input: 422 naming the field, nothing changes."""

from __future__ import annotations

from fastapi import APIRouter

from app.api.deps import JSONText, LoopDep
from app.api.schemas import ControllerIn, RunIn, ScenarioIn, SetpointIn, SpeedIn, TuningIn
from app.live.loop import resolve_scenario

router = APIRouter(prefix="/api", tags=["control"])


@router.put("/setpoint", response_class=JSONText, summary="Set the reference force")
def put_setpoint(body: SetpointIn, loop: LoopDep) -> JSONText:
    return JSONText(loop.set_reference(body.force_n))


@router.patch("/tuning", response_class=JSONText, summary="Change tunables")
def patch_tuning(body: TuningIn, loop: LoopDep) -> JSONText:
    return JSONText(loop.set_tuning(**body.changes()))


@router.put("/controller", response_class=JSONText, summary="Switch the controller mode")
def put_controller(body: ControllerIn, loop: LoopDep) -> JSONText:
    return JSONText(loop.set_mode(body.mode.value))


@router.put("/scenario", response_class=JSONText, summary="Switch scenario (built-in or inline)")
def put_scenario(body: ScenarioIn, loop: LoopDep) -> JSONText:
    """A new run from t = 0. The user's tuning and mode are kept except what the scenario sets itself."""
    spec = body.name if body.name is not None else body.scenario
    assert spec is not None  # the schema requires one of them
    sc, explicit_tuning, explicit_mode = resolve_scenario(spec)
    return JSONText(
        loop.set_scenario(sc, explicit_tuning=explicit_tuning, explicit_mode=explicit_mode, seed=body.seed)
    )


@router.post("/run", response_class=JSONText, summary="start | pause | resume | step | reset")
def post_run(body: RunIn, loop: LoopDep) -> JSONText:
    return JSONText(loop.run(body.action, body.steps))


@router.put("/run/speed", response_class=JSONText, summary="Real-time factor (null: as fast as possible)")
def put_speed(body: SpeedIn, loop: LoopDep) -> JSONText:
    return JSONText(loop.set_speed(body.factor))


@router.post("/alarms/ack", response_class=JSONText, summary="Acknowledge every alarm")
def post_alarms_ack(loop: LoopDep) -> JSONText:
    """Latched alarms are acknowledged (an overload latch or a feed hold is released); a loop fault
    stays active until ``reset``."""
    return JSONText(loop.acknowledge_alarms())
