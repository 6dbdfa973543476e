"""The state: ``GET /api/state`` and the body every write answers with (``StateOut``), and its parts. Also
the names the state uses for the controller modes, the coordination modes, the run states and the
actions between them (the request bodies take the same names)."""

from __future__ import annotations

import dataclasses
from enum import StrEnum
from typing import Annotated, Any, Literal

from pydantic import Field, create_model

from app.api.schemas.adaptive import TaughtModelOut
from app.api.schemas.base import Out
from app.api.schemas.tools import WearOut
from app.api.schemas.tunables import TUNABLE_DESCRIPTIONS
from controller.control.tuning import RANGES, Tuning
from controller.params import COORDINATION_MODES
from controller.run.registry import controller_names


def controller_enum(schema: dict[str, Any]) -> None:
    """The controllers' names in the schema, as the registry knows them when the document is made (the
    built-ins and the plugins the server loaded at start)."""
    schema["enum"] = list(controller_names())


# a controller's name: the enum is filled in when the OpenAPI document is generated, after the plugins
ControllerName = Annotated[str, Field(json_schema_extra=controller_enum)]
CoordinationMode = StrEnum("CoordinationMode", {m: m for m in COORDINATION_MODES})  # type: ignore[misc]
# the live loop's run states and the actions of POST /api/run (app.api.schemas.requests checks them
# against app.live.loop's, which this module does not import)
RUN_STATES = ("running", "paused", "finished", "fault")
Action = Literal["start", "pause", "resume", "step", "reset"]


def _tuning_out_field(f: dataclasses.Field[Any]) -> tuple[Any, Any]:
    desc = TUNABLE_DESCRIPTIONS[f.name]
    if f.name == "theta0":
        return Annotated[list[float], Field(min_length=4, max_length=4)], Field(description=desc)
    if f.type in (bool, "bool"):
        return bool, Field(description=desc)
    return (int if f.type in (int, "int") else float), Field(description=desc)


TuningOut = create_model(  # type: ignore[call-overload]
    "TuningOut",
    __base__=Out,
    __doc__="Every tunable in force (controller.Tuning).",
    **{f.name: _tuning_out_field(f) for f in dataclasses.fields(Tuning)},
)
TuningRangesOut = create_model(  # type: ignore[call-overload]
    "TuningRangesOut",
    __base__=Out,
    __doc__="[min, max] of every scalar tunable (controller.control.tuning.RANGES), in its unit.",
    **{name: (Annotated[list[float], Field(min_length=2, max_length=2)],
              Field(description=f"[min, max] of: {TUNABLE_DESCRIPTIONS[name]}")) for name in RANGES},
)  # fmt: skip


class ReachableOut(Out):
    """The force range the slide can reach over its travel, here and now."""

    min_n: float = Field(description="lowest reachable mean force (N)")
    max_n: float = Field(description="highest reachable mean force (N)")
    ok: bool = Field(description="the set-point lies in [min_n, max_n]")
    limit: Literal["travel", "allowance", "axis"] = Field(
        description="what ends the range towards the material: the slide's travel, the planned contour + "
        "the allowance, or the axis's and the slide's travel together (hybrid modes)"
    )


class EstimatorOut(Out):
    theta: Annotated[list[float | None], Field(min_length=2, max_length=4)] = Field(
        description="estimated model: θ = [a1, a2, b0, b1] (b in N/µm) of an ARX estimator, or [ĝ (N/µm),"
        " ĉ (N)] of the known-plant loop (ĉ null before the first sample)"
    )
    trace_p: float = Field(description="trace of the covariance P")
    last_reset_step: int = Field(description="machine step k of the last covariance reset")


Complex = Annotated[list[float], Field(min_length=2, max_length=2, description="[real, imaginary]")]


class DesignOut(Out):
    """The RST design in force; polynomial coefficients in descending powers of z."""

    r: list[float] = Field(description="R (leading 1)")
    s: list[float] = Field(description="S")
    t: list[float] = Field(description="T")
    poles: list[Complex] = Field(description="closed-loop poles of the design")
    desired_poles: list[Complex] = Field(
        description="the two desired poles from ωn and ξ (the known-plant design: of its reference model, "
        "the set-point response)"
    )
    regulation_poles: list[Complex] | None = Field(
        default=None,
        description="the two closed-loop poles from ωn_reg and ξ_reg, how a disturbance is "
        "rejected (known-plant design)",
    )
    guard_ok: bool = Field(description="the design guard accepts the estimate")
    guard_reason: str = Field(description="why the guard refused ('' when it accepts)")
    structure: Literal["known plant"] | None = Field(
        default=None, description="'known plant': guide and revolution mean known, gain and offset estimated"
    )
    integral: bool | None = Field(default=None, description="R contains (z − 1) (known-plant design)")


class _AlarmOut(Out):
    id: int = Field(description="unique in the state's list: the machine's 1, 2, …; the loop's from 1000000")
    message: str
    t_s: float = Field(description="machine time it was raised (s)")
    last_t_s: float = Field(
        description="machine time it was last raised (s): a repeat while it is still "
        "unacknowledged counts in it"
    )
    count: int = Field(ge=1, description="how often it was raised while unacknowledged")
    acknowledged: bool
    active: bool = Field(description="its cause is still present")


class MachineAlarmOut(_AlarmOut):
    """A latched alarm of the machine (overload, a detected fault, tool wear, the loop-health watch)."""

    kind: str = Field(description="overload, overload_hard, sensor_fault, slide_stuck, tool_breakage, "
                                  "inclusion, tool_wear_warning, tool_wear, chatter, "
                                  "lagging_loop")  # fmt: skip
    severity: Literal["critical", "warning", "notice"]
    reaction: Literal["message", "feed_hold", "retract", "spindle_speed", "width_of_cut"]
    condition: str = Field(description="the detector condition behind it ('' for overload and external)")


class LoopAlarmOut(_AlarmOut):
    """An alarm of the live loop itself: a fault inside a step (active until reset)."""

    kind: Literal["fault"]
    severity: Literal["critical", "warning", "notice"]
    reaction: Literal["retract"]
    condition: Literal["fault"] = Field(description="always 'fault': the loop's fault state")
    source: Literal["loop"]


class RecoveryOut(Out):
    """What ``POST /api/alarms/recover`` would do now."""

    possible: bool = Field(description="a recovery would be accepted now")
    reason: str | None = Field(description="why not (null when possible)")
    stopped_by: Literal["retract", "feed hold"] | None = Field(
        description="the reaction that stopped the cut"
    )
    restores: dict[str, str | float] = Field(
        description="what the recovery brings back of what the reaction changed: 'coordination' (the mode "
        "a retract switched from) and 'feed_mm_s' (the programmed feed, mm/s)"
    )


class OverrunOut(Out):
    at: float = Field(description="wall-clock time of the late tick (Unix time, s)")
    t_s: float = Field(description="machine time then (s)")
    late_ms: float = Field(description="how late the tick woke (ms)")
    gc_ms: float = Field(description="of that, the garbage collector's runs (ms; they hold the GIL)")
    controller: str = Field(
        description="the controller that ran (a plugin whose step is too slow shows here)"
    )


class GcOut(Out):
    collections: list[int] = Field(description="the cyclic garbage collector's runs per generation 0, 1, 2")
    longest_ms: float = Field(description="its longest run (ms)")
    total_ms: float = Field(description="all its runs (ms)")


class HealthOut(Out):
    """The live loop's pacing health (docs/api.md, state)."""

    rtf: float = Field(description="machine time over wall time over the last 2 s (0 when not stepping)")
    busy: float = Field(description="fraction of wall time spent stepping over the last 2 s")
    speed: float | None = Field(description="requested real-time factor; null: as fast as possible")
    lateness_p50_ms: float | None = Field(description="median lateness of the paced ticks (ms); null: none")
    lateness_p99_ms: float | None = Field(description="99th percentile of the lateness (ms); null: none")
    overruns: int = Field(description="ticks that woke more than one tick (10 ms) late, since start")
    last_overruns: list[OverrunOut] = Field(description="the latest overruns, oldest first")
    gc: GcOut = Field(description="the garbage collector's runs in the server process since the loop started")
    thread_priority: Literal["fifo", "nice", "normal", "unchanged"] = Field(
        description="how the OS schedules the loop thread"
    )
    server_nice: int | None = Field(
        default=None,
        description="nice value of the serving process's other threads (millforce serve, where "
        "allowed); null: the default scheduling",
    )
    dropped_s: float = Field(description="machine time never simulated because the loop was starved (s)")
    ticks: int = Field(description="ticks run since start")
    step_us: float | None = Field(description="wall cost of one sample with its telemetry (µs); null: none")


class CoordinationOut(Out):
    """The coordination of the hybrid axis (controller.params.Coordination)."""

    mode: Literal[COORDINATION_MODES] = Field(description="slide, hybrid or hybrid+feed")  # type: ignore[valid-type]
    recentre_rad_s: float = Field(description="re-centring bandwidth of the Y axis (rad/s)")
    feedforward: bool = Field(description="the known axis motion is taken out of the slide command")
    allowance_um: float = Field(description="how far beyond the planned contour the tool may go (µm)")
    tolerance_um: float = Field(description="|produced − planned| beyond this is out of tolerance (µm)")
    feed_min: float = Field(description="lowest feed override (fraction)")
    feed_max: float = Field(description="highest feed override (fraction)")
    feed_rate_1_s: float = Field(description="rate of the feed override lever (1/s)")


class TeachOut(Out):
    teaching: bool = Field(description="a teach-in cut is running")
    taught_reference_n: float | None = Field(description="the reference the last teach-in learned (N)")
    tool: str = Field(description="the scenario's tool name")
    material: str = Field(description="the scenario's material name")
    start_model: TaughtModelOut | None = Field(description="the taught model the estimator started from")


class ChatterOut(Out):
    """Chatter detection in the measured force and its reaction (scenario table [chatter])."""

    detect: bool = Field(description="the detector runs (on by default with [machine.structure])")
    detected: bool = Field(description="chatter is detected now")
    reaction: Literal["message", "spindle_speed", "width_of_cut"] = Field(
        description="what a new chatter alarm does besides the message: move the spindle speed to the "
        "nearest stable pocket of the lobes, or reduce the width of cut through the slide"
    )


class VibrationOut(Out):
    """The tool point's displacement from its modes ([machine.structure]; docs/physics.md), at the end of
    the newest sample; all 0 with a rigid tool."""

    structure: bool = Field(description="the scenario has [machine.structure]: the tool vibrates")
    x_um: float = Field(description="along the feed (force frame X, µm)")
    y_um: float = Field(description="feed-normal (force frame Y, µm)")
    towards_material_um: float = Field(description="of y, towards the material (+Y up milling, −Y down; µm)")


class GuideOut(Out):
    """The slide's guide (docs/magnetic-guide.md): the model and, for the magnetic one, its coils."""

    model: Literal["linear", "magnetic"] = Field(description="the guide's model ([machine.guide] model)")
    coil_plus_a: float | None = Field(
        description="coil current of the magnets on the +y side (A); null: linear"
    )
    coil_minus_a: float | None = Field(
        description="coil current of the magnets on the −y side (A); null: linear"
    )
    bias_current_a: float | None = Field(
        description="every coil's current with the slide centred (A); null: linear"
    )
    max_current_a: float | None = Field(
        description="the amplifier's current limit per coil (A); null: linear"
    )
    stiffness_n_per_um: float | None = Field(
        description="the guide's position loop against a static load (N/µm); null: linear (it does not yield)"
    )


class EstimateOut(Out):
    model_gain_wn_n_per_um: float | None = Field(description="|G| of the active model at ωn (N/µm)")
    true_gain_wn_n_per_um: float | None = Field(description="|G| of the linearised true plant at ωn (N/µm)")
    ratio: float | None = Field(description="model over true gain at ωn")
    rejections: int = Field(description="estimates the guard rejected (or gains projected) so far")
    rejections_per_s: float = Field(description="rejections per second of machine time")


class StateOut(Out):
    """The latest snapshot of the live machine (docs/api.md, state); every write answers with it.
    Non-finite numbers are sent as null."""

    seq: int = Field(description="newest sample in the ring buffer (never decreases)")
    k: int = Field(description="machine steps since the last reset or scenario switch")
    run_id: int = Field(description="+1 at every reset and scenario switch")
    t_s: float = Field(description="machine time (s), k · ts_s")
    ts_s: float = Field(description="controller sample time (s)")
    x_mm: float = Field(description="tool position along the feed (mm)")
    reference_n: float = Field(description="set-point F_ref (N)")
    force_n: float | None = Field(description="measured mean force per revolution (N); null: no signal")
    ff_n: float | None = Field(description="raw dynamometer feed force (N); null: no signal")
    ffn_n: float | None = Field(description="raw dynamometer feed-normal force (N); null: no signal")
    command_um: float = Field(description="slide command (µm, + towards the material)")
    slide_um: float = Field(description="slide position (µm, + towards the material)")
    saturated: bool = Field(description="command at the travel limit")
    travel_um: float = Field(description="command limit ± (µm)")
    air_gap_um: float = Field(description="air gap of the magnetic guide (µm)")
    guide: GuideOut
    ap_mm: float = Field(description="depth of cut (mm)")
    ae_mm: float = Field(description="width of cut (mm)")
    spindle_rpm: float = Field(description="spindle speed (1/min)")
    feed_mm_s: float = Field(description="feed rate (mm/s)")
    mode: ControllerName = Field(description="controller: a built-in (robust, paper, fixed, off) or a plugin "
                                             "(GET /api/controllers)")  # fmt: skip
    mode_label: str = Field(description="what the controller does, for people")
    tuning: TuningOut  # type: ignore[valid-type]
    tuning_ranges: TuningRangesOut  # type: ignore[valid-type]
    controller_tuning: dict[str, float] = Field(
        description="the running controller's own tunables in force (a plugin's, PATCH "
        "/api/controllers/{name}/tuning); {} for a built-in, which reads tuning"
    )
    unused_tunables: dict[str, str] = Field(
        description="the tunables the controller in use does not read (changing one changes nothing), each "
        "with the reason (controller.control.tuning.unused_tunables)"
    )
    reachable: ReachableOut
    scenario: str = Field(description="scenario name")
    seed: int = Field(description="noise seed")
    duration_s: float | None = Field(description="the scenario's length (s); null: endless")
    run: Literal[RUN_STATES] = Field(description="run state")  # type: ignore[valid-type]
    faults: list[str] = Field(description="machine faults injected now")
    faults_detected: list[str] = Field(description="fault conditions the detectors see now")
    estimators: list[EstimatorOut] | None = Field(description="the two RLS estimators; null: fixed, off")
    active: int | None = Field(description="index of the estimator feeding the design; null: fixed, off")
    design: DesignOut | None = Field(description="the RST design; null: fixed, off")
    alarms: list[MachineAlarmOut | LoopAlarmOut] = Field(description="the machine's alarms, then the loop's")
    feed_hold: bool = Field(description="an alarm holds the feed")
    retracted: bool = Field(description="an alarm retracted the slide (mode off at −travel, feed held)")
    recovery: RecoveryOut
    axis_um: float = Field(description="Y axis offset (µm, + towards the material, 0 on the path)")
    axis_command_um: float = Field(description="Y axis offset command (µm)")
    radial_um: float = Field(description="radial tool position: axis + slide (µm)")
    radial_command_um: float = Field(description="radial position command of the force controller (µm)")
    planned_um: float | None = Field(description="planned radial position of the NC block at the tool (µm)")
    deviation_um: float | None = Field(description="produced − planned surface at the tool (µm)")
    feed_override: float = Field(description="feed override (fraction of the programmed feed)")
    coordination: CoordinationOut
    allowance_limited: bool = Field(description="the allowance, not the travel, limits the force now")
    radial_limits_um: list[float | None] = Field(
        description="[lo, hi] of the force controller's command (µm); null: not yet set"
    )
    reachable_slide: ReachableOut = Field(description="the force range of the slide's travel alone")
    nc_block: int | None = Field(description="number of the NC block at the tool")
    repeating: bool = Field(description="a repeat pass runs")
    repeat_blocks: list[int] = Field(description="blocks the running repeat still has to cut")
    teach: TeachOut
    chatter: ChatterOut
    vibration: VibrationOut
    estimate: EstimateOut
    wear: WearOut = Field(description="the tool's wear as its monitor measures it (docs/tool-wear.md)")
    health: HealthOut
