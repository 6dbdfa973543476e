"""Request schemas. Units are in the field names; bounds come from ``controller.tuning.RANGES`` (the one
source of truth) and appear in the OpenAPI schema. Every model forbids unknown fields and NaN/±inf, and
numbers are strict (a string or a boolean is not a number)."""

from __future__ import annotations

import dataclasses
from enum import StrEnum
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidatorFunctionWrapHandler,
    create_model,
    field_validator,
    model_validator,
)

from app.live.loop import ACTIONS, MAX_STEP, SPEED_RANGE
from controller import MODES, Tuning
from controller.params import COORDINATION_MODES, COORDINATION_RANGES
from controller.tuning import RANGES, THETA_BOUND, field_names

TUNABLES = tuple(field_names())


def _args(annotation: Any) -> tuple[Any, ...]:
    return getattr(annotation, "__args__", (annotation,))


SEED_RANGE = (0, 2**32 - 1)  # numpy's seeds
LAG_MS_RANGE = (1.0, 500.0)  # the injected loop stall (POST /api/faults, fault "lag")

# name -> (min, max) of every bounded number a client can send: the tunables, plus the API's own
FIELD_RANGES: dict[str, tuple[float, float]] = {
    **RANGES,
    "force_n": RANGES["reference_n"],
    "steps": (1, MAX_STEP),
    "factor": SPEED_RANGE,
    "theta0": (-THETA_BOUND, THETA_BOUND),  # each element
    "seed": SEED_RANGE,
    "lag_ms": LAG_MS_RANGE,
    **COORDINATION_RANGES,
}
INTEGER_FIELDS = frozenset({"steps", "since", "every", "limit", "seed"})

Mode = StrEnum("Mode", {m: m for m in MODES})  # type: ignore[misc]  # built from the core's list
Action = Literal["start", "pause", "resume", "step", "reset"]
assert set(Action.__args__) == set(ACTIONS)  # type: ignore[attr-defined]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class SetpointIn(Strict):
    force_n: Annotated[
        float,
        Field(ge=RANGES["reference_n"][0], le=RANGES["reference_n"][1], strict=True,
              description="reference force F_ref (N)"),
    ]


_DESCRIPTIONS = {
    "reference_n": "set-point F_ref (N)",
    "wn_rad_s": "desired closed-loop natural frequency ωn (rad/s)",
    "xi": "desired closed-loop damping ξ (1)",
    "lam": "forgetting factor λ of the RLS estimators (1)",
    "reset_steps": "covariance reset period per estimator (samples)",
    "p0": "initial / reset covariance P(0) = p0·I",
    "theta0": "initial estimate θ0 = [a1, a2, b0, b1]",
    "d": "dead time of the design (samples)",
    "travel_um": "command limit ± (µm)",
    "ki_um_per_ns": "integral gain of the fixed controller (µm per N·s)",
    "trace_p_max": "covariance bound of the robust controller (trace P)",
}


def _tuning_field(f: dataclasses.Field[Any]) -> tuple[Any, Any]:
    """(annotation, default) of one optional tunable, bounds from RANGES. The annotation is not
    Optional: a field left out keeps its value (the default is not validated), an explicit null is
    refused like any other non-number."""
    desc = _DESCRIPTIONS.get(f.name, f.name)
    if f.name == "theta0":
        item = Annotated[float, Field(ge=-THETA_BOUND, le=THETA_BOUND, strict=True)]
        typ: Any = Annotated[list[item], Field(min_length=4, max_length=4)]  # type: ignore[valid-type]
        return typ, Field(default=None, description=desc)
    kind = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
    if f.name in RANGES:
        lo, hi = RANGES[f.name]
        base: Any = int if kind == "int" else float
        return base, Field(default=None, ge=lo, le=hi, strict=True, description=desc)
    if kind == "bool":
        return bool, Field(default=None, strict=True, description=desc)
    return Any, Field(default=None, description=desc)  # the core validates it


class _TuningBase(Strict):
    def changes(self) -> dict[str, Any]:
        """The fields the client sent."""
        return {k: getattr(self, k) for k in self.model_fields_set}


# Generated from controller.Tuning, so a tunable added to the core is at once part of the API.
TuningIn = create_model(  # type: ignore[call-overload]
    "TuningIn",
    __base__=_TuningBase,
    __doc__="Any subset of the tunables; the rest stay as they are.",
    **{f.name: _tuning_field(f) for f in dataclasses.fields(Tuning)},
)
INTEGER_FIELDS = INTEGER_FIELDS | {n for n, f in TuningIn.model_fields.items() if int in _args(f.annotation)}


class ControllerIn(Strict):
    mode: Mode = Field(description="controller: " + ", ".join(MODES))


class ScenarioIn(Strict):
    """Exactly one of ``name`` (a built-in) and ``scenario`` (an inline table, as in a TOML file)."""

    name: str | None = Field(default=None, min_length=1, max_length=100, description="built-in scenario")
    scenario: dict[str, Any] | None = Field(default=None, description="inline scenario table")
    seed: Annotated[int, Field(ge=SEED_RANGE[0], le=SEED_RANGE[1], strict=True)] | None = Field(
        default=None, description="noise seed (default: keep the present one)"
    )

    @model_validator(mode="after")
    def _one_of(self) -> ScenarioIn:
        if (self.name is None) == (self.scenario is None):
            raise ValueError("give exactly one of 'name' (built-in) and 'scenario' (an inline table)")
        return self


class RunIn(Strict):
    action: Action
    steps: Annotated[int, Field(ge=1, le=MAX_STEP, strict=True, description="samples for 'step'")] = 1


class SpeedIn(Strict):
    factor: Annotated[float, Field(ge=SPEED_RANGE[0], le=SPEED_RANGE[1], strict=True)] | None = Field(
        description="real-time factor, or null for as fast as possible"
    )


CoordinationMode = StrEnum("CoordinationMode", {m: m for m in COORDINATION_MODES})  # type: ignore[misc]
_COORDINATION_DESCRIPTIONS = {
    "recentre_rad_s": "bandwidth of the axis's re-centring law: Y velocity = recentre_rad_s · slide (rad/s)",
    "allowance_um": "how far beyond the planned contour the tool may go (µm)",
    "tolerance_um": "|produced − planned| above this puts an NC block out of tolerance (µm)",
    "feed_min": "lowest feed override (fraction of the programmed feed)",
    "feed_max": "highest feed override (fraction of the programmed feed)",
    "feed_rate_1_s": "rate of change of the feed override (fraction per s)",
}


def _coordination_field(name: str) -> tuple[Any, Any]:
    lo, hi = COORDINATION_RANGES[name]
    return float, Field(default=None, ge=lo, le=hi, strict=True, description=_COORDINATION_DESCRIPTIONS[name])


class _CoordinationBase(Strict):
    mode: CoordinationMode = Field(default=None, description="slide | hybrid | hybrid+feed")
    feedforward: bool = Field(default=None, strict=True,
                              description="subtract the axis motion, as it arrives, from the slide command")

    def changes(self) -> dict[str, Any]:
        """The fields the client sent (the mode as its plain string)."""
        out = {k: getattr(self, k) for k in self.model_fields_set}
        if "mode" in out:
            out["mode"] = out["mode"].value
        return out


# Bounds from controller.params.COORDINATION_RANGES (the one source of truth).
CoordinationIn = create_model(  # type: ignore[call-overload]
    "CoordinationIn",
    __base__=_CoordinationBase,
    __doc__="Any subset of the coordination of the hybrid axis; the rest stay as they are.",
    **{n: _coordination_field(n) for n in COORDINATION_RANGES},
)


class RepeatIn(Strict):
    """NC blocks to re-cut along the plan: a list of block numbers, or "out_of_tolerance"."""

    blocks: Annotated[list[Annotated[int, Field(strict=True, ge=0)]], Field(min_length=1)] | Literal[
        "out_of_tolerance"
    ] = Field(description='block numbers, or "out_of_tolerance" (every block the trigger named)')

    @field_validator("blocks", mode="wrap")
    @classmethod
    def _one_message(cls, v: Any, handler: ValidatorFunctionWrapHandler) -> Any:
        try:
            return handler(v)
        except ValidationError:  # say what is allowed once, not once per member of the union
            allowed = '"out_of_tolerance" or a non-empty list of block numbers (whole numbers ≥ 0)'
            raise ValueError(allowed) from None


# -- responses: the documented shapes (OpenAPI), which the client's types follow -------------------------
class ErrorItem(BaseModel):
    """One refusal: the field it concerns (None: the request as a whole), a message for people, the
    allowed range or values where there is one, pydantic's location and error type, the input given."""

    field: str | None
    message: str
    type: str
    allowed: str | None = None
    loc: list[str | int] | None = None
    input: Any = None


class ErrorBody(BaseModel):
    """Every 4xx/5xx body of the API (app/api/errors.py)."""

    detail: list[ErrorItem]


class ChannelOut(BaseModel):
    name: str
    unit: str
    dtype: Literal["float", "bool", "int"]
    no_value: float | None
    label: str


class ChannelsOut(BaseModel):
    """The channels of a sample in telemetry order and the controller's sample time ``ts_s`` (s)."""

    ts_s: float
    channels: list[ChannelOut]


class EventOut(BaseModel):
    id: int
    t_s: float
    kind: str
    detail: str
    run_id: int


class EventsOut(BaseModel):
    events: list[EventOut]
    oldest_id: int
    newest_id: int


class ScenarioInfo(BaseModel):
    name: str
    description: str


class ScenariosOut(BaseModel):
    scenarios: list[ScenarioInfo]


class SceneOut(BaseModel):
    """Where the dashboard finds the viser scene (its own port, loopback only)."""

    url: str
    port: int
    loopback_only: bool


class TelemetryOut(BaseModel):
    """Columnar samples: ``seq`` and one list per asked field (docs/api.md), plus the ring's bounds."""

    model_config = ConfigDict(extra="allow")

    seq: list[int]
    oldest_seq: int
    newest_seq: int
    more: bool


class NcBlockOut(BaseModel):
    """One NC block's record of the present pass: x range (mm), planned radial position (µm, + towards
    the material), the largest stock left and overcut (µm), the time out of tolerance (s), when it first
    went out (s, null: never), whether it was cut, whether it is within tolerance and, if not, why."""

    number: int
    x_from_mm: float
    x_to_mm: float
    planned_um: float
    max_stock_um: float
    max_overcut_um: float
    out_of_tolerance_s: float
    first_out_t_s: float | None
    cut: bool
    within_tolerance: bool
    reason: str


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


ERROR_RESPONSES: dict[int | str, dict[str, Any]] = {
    422: {"model": ErrorBody, "description": "Invalid input: the field, a message and the allowed range"},
}
