"""Request bodies. Units are in the field names; bounds come from ``controller.control.tuning.RANGES`` and
``controller.params.COORDINATION_RANGES`` (the one source of truth) and appear in the OpenAPI schema.
Every model forbids unknown fields and NaN/±inf, and numbers are strict (a string or a boolean is not a
number)."""

from __future__ import annotations

import dataclasses
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    Field,
    ValidationError,
    ValidatorFunctionWrapHandler,
    create_model,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from app.api.schemas.base import Strict
from app.api.schemas.state import RUN_STATES, Action, CoordinationMode, controller_enum
from app.api.schemas.tunables import COORDINATION_DESCRIPTIONS, DEPRECATED_DESCRIPTIONS, TUNABLE_DESCRIPTIONS
from app.live.loop import ACTIONS, MAX_STEP, SPEED_RANGE
from app.live.loop import RUN_STATES as LOOP_RUN_STATES
from controller import Tuning
from controller.control.tuning import ALIASES, RANGES, THETA_BOUND, canonical
from controller.params import COORDINATION_RANGES
from controller.process.teach import FACTOR_RANGE, REVOLUTIONS_RANGE
from controller.run.registry import controller_names
from controller.run.scenario import builtin_names
from controller.supervision.alarms import CLEAR, FAULTS

SEED_RANGE = (0, 2**32 - 1)  # numpy's seeds
LAG_MS_RANGE = (1.0, 500.0)  # the injected loop stall (POST /api/faults, fault "lag")

# name -> (min, max) of every bounded number a client can send: the tunables, plus the API's own
FIELD_RANGES: dict[str, tuple[float, float]] = {
    **RANGES,
    **{old: RANGES[new] for old, new in ALIASES.items()},
    "force_n": RANGES["reference_n"],
    "steps": (1, MAX_STEP),
    "factor": SPEED_RANGE,
    "theta0": (-THETA_BOUND, THETA_BOUND),  # each element
    "seed": SEED_RANGE,
    "lag_ms": LAG_MS_RANGE,
    **COORDINATION_RANGES,
}

# the response models name the run states and actions without importing the loop (app.client needs them)
assert set(Action.__args__) == set(ACTIONS)  # type: ignore[attr-defined]
assert tuple(RUN_STATES) == tuple(LOOP_RUN_STATES)


def _args(annotation: Any) -> tuple[Any, ...]:
    return getattr(annotation, "__args__", (annotation,))


class SetpointIn(Strict):
    force_n: Annotated[
        float,
        Field(ge=RANGES["reference_n"][0], le=RANGES["reference_n"][1], strict=True,
              description="reference force F_ref (N)"),
    ]  # fmt: skip


def _tuning_field(name: str, kind: str, *, deprecated: bool = False) -> tuple[Any, Any]:
    """(annotation, default) of one optional tunable, bounds from RANGES. The annotation is not
    Optional: a field left out keeps its value (the default is not validated), an explicit null is
    refused like any other non-number."""
    desc = (DEPRECATED_DESCRIPTIONS if deprecated else TUNABLE_DESCRIPTIONS)[name]
    extra: dict[str, Any] = {"deprecated": True} if deprecated else {}
    if name == "theta0":
        item = Annotated[float, Field(ge=-THETA_BOUND, le=THETA_BOUND, strict=True)]
        typ: Any = Annotated[list[item], Field(min_length=4, max_length=4)]
        return typ, Field(default=None, description=desc)
    rng = RANGES.get(ALIASES.get(name, name))
    if rng is not None:
        base: Any = int if kind == "int" else float
        return base, Field(default=None, ge=rng[0], le=rng[1], strict=True, description=desc, **extra)
    if kind == "bool":
        return bool, Field(default=None, strict=True, description=desc)
    raise TypeError(f"tunable {name} of type {kind} has no schema")


def _kind(f: dataclasses.Field[Any]) -> str:
    return f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")


class _TuningBase(Strict):
    def changes(self) -> dict[str, Any]:
        """The fields the client sent, deprecated names replaced by their current ones (TuningError when
        a deprecated name and its current one are both sent)."""
        return canonical({k: self.__dict__[k] for k in self.model_fields_set})


_KINDS = {f.name: _kind(f) for f in dataclasses.fields(Tuning)}
# Generated from controller.Tuning, so a tunable added to the core is at once part of the API.
TuningIn = create_model(  # type: ignore[call-overload]
    "TuningIn",
    __base__=_TuningBase,
    __doc__="Any subset of the tunables; the rest stay as they are. Validated as a whole: one bad field "
            "and nothing changes.",
    **{name: _tuning_field(name, kind) for name, kind in _KINDS.items()},
    **{old: _tuning_field(old, _KINDS[new], deprecated=True) for old, new in ALIASES.items()},
)  # fmt: skip
INTEGER_FIELDS = frozenset({"steps", "since", "every", "limit", "seed", "max_points"}) | {
    n for n, f in TuningIn.model_fields.items() if int in _args(f.annotation)
}


def _known_controller(v: str) -> str:
    """A controller the server knows; a module path is refused (a request never imports code)."""
    known = controller_names()
    if ":" in v:
        raise PydanticCustomError(
            "module_path",
            "a module path names code to import, and a request never imports code: load the plugin when "
            "the server starts (millforce serve --plugin {path}), then select it by its name; known: {known}",
            {"path": v, "known": ", ".join(known)},
        )
    if v not in known:
        raise PydanticCustomError("enum", "must be one of {expected}", {"expected": ", ".join(known)})
    return v


# a controller the server knows (the built-ins and the plugins it loaded at start); the enum is the
# registry's when the document is generated
KnownController = Annotated[str, Field(strict=True, json_schema_extra=controller_enum),
                            AfterValidator(_known_controller)]  # fmt: skip


class ControllerIn(Strict):
    mode: KnownController = Field(description="controller: a built-in (robust, paper, fixed, off) or a "
                                              "plugin the server loaded (GET /api/controllers)")  # fmt: skip


class ScenarioIn(Strict):
    """Exactly one of ``name`` (a built-in) and ``scenario`` (an inline table, as in a TOML file)."""

    name: Annotated[str, Field(json_schema_extra={"enum": builtin_names()})] | None = Field(
        default=None, description="a built-in scenario (GET /api/scenarios lists them)"
    )
    scenario: dict[str, Any] | None = Field(
        default=None, description="inline scenario table, as in a TOML scenario file (docs/scenarios.md); "
                                  "the core validates it (422 on scenario naming the key)")  # fmt: skip
    seed: Annotated[int, Field(ge=SEED_RANGE[0], le=SEED_RANGE[1], strict=True)] | None = Field(
        default=None, description="noise seed (default: keep the present one)"
    )
    keep_tuning: bool = Field(default=False, strict=True, description=(
        "keep the present tuning and mode except what the scenario sets (default: the scenario's own "
        "tuning and mode, the product defaults for what it does not set)"))  # fmt: skip

    @model_validator(mode="after")
    def _one_of(self) -> ScenarioIn:
        if (self.name is None) == (self.scenario is None):
            raise ValueError("give exactly one of 'name' (built-in) and 'scenario' (an inline table)")
        return self


class AckIn(Strict):
    """The alarms to acknowledge, by the ids the state lists (machine and loop alarms alike)."""

    ids: list[Annotated[int, Field(ge=0, strict=True)]] | None = Field(
        default=None, max_length=1000, description="alarm ids (default: every alarm)")  # fmt: skip


class RecoverIn(Strict):
    mode: KnownController = Field(description="the controller to resume with (GET /api/controllers)")


class RunIn(Strict):
    action: Action = Field(description="start, pause, resume, step (pause, then advance steps samples) "
                                       "or reset")  # fmt: skip
    steps: Annotated[int, Field(ge=1, le=MAX_STEP, strict=True,
                                description="samples for 'step' (samples)")] = 1  # fmt: skip


class SpeedIn(Strict):
    factor: Annotated[float, Field(ge=SPEED_RANGE[0], le=SPEED_RANGE[1], strict=True)] | None = Field(
        description="real-time factor: machine time over wall time (1), or null for as fast as possible"
    )


def _coordination_field(name: str) -> tuple[Any, Any]:
    lo, hi = COORDINATION_RANGES[name]
    return float, Field(default=None, ge=lo, le=hi, strict=True, description=COORDINATION_DESCRIPTIONS[name])


class _CoordinationBase(Strict):
    def changes(self) -> dict[str, Any]:
        """The fields the client sent (the mode as its plain string)."""
        out = {k: getattr(self, k) for k in self.model_fields_set}
        if "mode" in out:
            out["mode"] = out["mode"].value
        return out


# Bounds from controller.params.COORDINATION_RANGES (the one source of truth). Like the tunables, every
# field may be left out but is never null: its annotation is not Optional, its default None is not
# validated and only says "not sent" (changes() reads the fields sent)
CoordinationIn = create_model(  # type: ignore[call-overload]
    "CoordinationIn",
    __base__=_CoordinationBase,
    __doc__="Any subset of the coordination of the hybrid axis; the rest stay as they are.",
    mode=(CoordinationMode, Field(default=None, description=COORDINATION_DESCRIPTIONS["mode"])),
    feedforward=(
        bool,
        Field(default=None, strict=True, description=COORDINATION_DESCRIPTIONS["feedforward"]),
    ),
    **{n: _coordination_field(n) for n in COORDINATION_RANGES},
)


class RepeatIn(Strict):
    """NC blocks to re-cut along the plan: a list of block numbers, or "out_of_tolerance"."""

    blocks: (
        Annotated[list[Annotated[int, Field(strict=True, ge=0)]], Field(min_length=1)]
        | Literal["out_of_tolerance"]
    ) = Field(description='block numbers, or "out_of_tolerance" (every block the trigger named)')

    @field_validator("blocks", mode="wrap")
    @classmethod
    def _one_message(cls, v: Any, handler: ValidatorFunctionWrapHandler) -> Any:
        try:
            return handler(v)
        except ValidationError:  # say what is allowed once, not once per member of the union
            allowed = '"out_of_tolerance" or a non-empty list of block numbers (whole numbers ≥ 0)'
            raise ValueError(allowed) from None


class TeachInIn(Strict):
    """A teach-in cut: hold the slide for ``revolutions`` spindle revolutions, then F_ref = ``factor`` × their
    mean force (controller.process.teach)."""

    factor: float = Field(default=1.0, ge=FACTOR_RANGE[0], le=FACTOR_RANGE[1], strict=True,
                          description="the reference over the taught mean force (1)")  # fmt: skip
    revolutions: int = Field(default=3, ge=REVOLUTIONS_RANGE[0], le=REVOLUTIONS_RANGE[1], strict=True,
                             description="spindle revolutions the slide is held (revolutions)")  # fmt: skip


# the machine faults (controller.supervision.alarms.FAULTS), "clear", and the loop's own "lag"
FaultName = Literal[(*FAULTS, CLEAR, "lag")]  # type: ignore[valid-type]


class FaultIn(Strict):
    """A fault to inject now. ``lag_ms`` only applies to ``lag``."""

    fault: FaultName = Field(description="machine fault, 'clear' (ends all), or 'lag' (stall the loop once)")
    lag_ms: float = Field(100.0, ge=LAG_MS_RANGE[0], le=LAG_MS_RANGE[1], strict=True,
                          description="stall of the loop thread for 'lag' (ms)")  # fmt: skip


class RecordingIn(Strict):
    """Start or stop recording the live run."""

    action: Literal["start", "stop"] = Field(description="start or stop recording the live run")
    label: str | None = Field(default=None, max_length=200, description="a free label stored with the run")


class VerdictIn(Strict):
    """A session's verdict, stored with its run."""

    verdict: Literal["pass", "fail"] = Field(description="whether every expectation of the session held")
    outcomes: list[dict[str, Any]] | None = Field(
        default=None, max_length=1000, description="the expectations and what was measured")  # fmt: skip
