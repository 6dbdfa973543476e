"""Writes. Each one is validated by its schema (and by the core), applied by the loop thread between
steps, and answers with the state it produced. Bad input: 422 naming the field, nothing changes."""

from __future__ import annotations

from fastapi import APIRouter

from app.api.deps import JSONText, LoopDep
from app.api.schemas.requests import (
    AckIn,
    ControllerIn,
    RecoverIn,
    RunIn,
    ScenarioIn,
    SetpointIn,
    SpeedIn,
    TuningIn,
)
from app.api.schemas.responses import errors, json_body
from app.api.schemas.state import StateOut
from app.live.loop import resolve_scenario

router = APIRouter(prefix="/api", tags=["control"])

STATE = {**json_body(StateOut, "The state the command produced"), **errors(503)}
RUN_CONFLICT = errors(
    409,
    conflict="start, resume or step while the loop is in fault (reset first), resume "
    "or step once a finite scenario has finished (field: action)",
)
RECOVER_CONFLICT = errors(
    409,
    conflict="an alarm is unacknowledged, the loop is in fault, or nothing "
    "stopped the cut (no retract, no feed hold); field: alarms",
)


@router.put("/setpoint", response_class=JSONText, responses=STATE, summary="Set the reference force")
def put_setpoint(body: SetpointIn, loop: LoopDep) -> JSONText:
    return JSONText(loop.set_reference(body.force_n))


@router.patch("/tuning", response_class=JSONText, responses=STATE, summary="Change tunables")
def patch_tuning(body: TuningIn, loop: LoopDep) -> JSONText:
    return JSONText(loop.set_tuning(**body.changes()))


@router.put("/controller", response_class=JSONText, responses=STATE, summary="Switch the controller mode")
def put_controller(body: ControllerIn, loop: LoopDep) -> JSONText:
    return JSONText(loop.set_mode(body.mode))


@router.put(
    "/scenario", response_class=JSONText, responses=STATE, summary="Switch scenario (built-in or inline)"
)
def put_scenario(body: ScenarioIn, loop: LoopDep) -> JSONText:
    """A new run from t = 0 with the scenario's own tuning and mode (the product defaults for what it
    does not set); with ``keep_tuning`` the present tuning and mode stay except what the scenario sets."""
    spec = body.name if body.name is not None else body.scenario
    assert spec is not None  # the schema requires one of them
    sc, sets_tuning, explicit_mode = resolve_scenario(spec)
    explicit_tuning: frozenset[str] | None = sets_tuning  # None: all of the scenario's tuning
    if not body.keep_tuning:
        explicit_tuning, explicit_mode = None, True
    return JSONText(
        loop.set_scenario(
            sc, explicit_tuning=explicit_tuning, explicit_mode=explicit_mode, seed=body.seed, source=spec
        )
    )


@router.post(
    "/run",
    response_class=JSONText,
    responses={**STATE, **RUN_CONFLICT},
    summary="start | pause | resume | step | reset",
)
def post_run(body: RunIn, loop: LoopDep) -> JSONText:
    return JSONText(loop.run(body.action, body.steps))


@router.put(
    "/run/speed",
    response_class=JSONText,
    responses=STATE,
    summary="Real-time factor (null: as fast as possible)",
)
def put_speed(body: SpeedIn, loop: LoopDep) -> JSONText:
    return JSONText(loop.set_speed(body.factor))


@router.post(
    "/alarms/ack", response_class=JSONText, responses=STATE, summary="Acknowledge alarms (by id, or all)"
)
def post_alarms_ack(loop: LoopDep, body: AckIn | None = None) -> JSONText:
    """The alarms ``ids`` (no body or no ``ids``: every alarm) are acknowledged (an overload latch or a
    feed hold is released); a loop fault stays active until ``reset``. An unknown id: 422 naming it,
    nothing acknowledged."""
    return JSONText(loop.acknowledge_alarms(None if body is None else body.ids))


@router.post(
    "/alarms/recover",
    response_class=JSONText,
    responses={**STATE, **RECOVER_CONFLICT},
    summary="Resume the cut after an alarm",
)
def post_alarms_recover(body: RecoverIn, loop: LoopDep) -> JSONText:
    """After a retract or a feed hold: clears the injected faults, starts controller ``mode`` from the
    present command and restores what the reaction changed (the coordination a retract switched to
    ``slide``, the held feed; the state's ``recovery`` says what beforehand). 409 (``alarms``) while any
    alarm is unacknowledged, the loop is in fault, or when nothing stopped the cut."""
    return JSONText(loop.recover(body.mode))
