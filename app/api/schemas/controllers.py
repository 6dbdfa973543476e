"""The controllers the server knows (``GET /api/controllers``) and the body that tunes a plugin's own
tunables (``PATCH /api/controllers/{name}/tuning``), built from what each controller declares
(:mod:`controller.run.registry`)."""

from __future__ import annotations

import dataclasses
import re
from typing import Any, Literal

from pydantic import BaseModel, Field, create_model

from app.api.schemas.base import Out, Strict
from app.api.schemas.tunables import TUNABLE_DESCRIPTIONS
from controller.control.tuning import MACHINE_TUNABLES, RANGES, Tuning, field_names
from controller.run.registry import ControllerSpec

_UNIT = re.compile(r"\(([^()]*)\)\s*$")  # a description ends with its unit in parentheses


class TunableOut(Out):
    name: str = Field(description="the tunable's name (its unit's suffix last, like wn_rad_s)")
    unit: str = Field(description="its unit ('1': a plain number, 'true/false': a switch)")
    kind: Literal["number", "integer", "bool", "list"] = Field(description="what values it takes")
    min: float | None = Field(description="the lowest value allowed; null: no range (a switch, a list)")
    max: float | None = Field(description="the highest value allowed; null: no range")
    default: float | bool | list[float] = Field(description="its value at start")
    description: str = Field(description="what it does, for people")


class ControllerOut(Out):
    name: str = Field(description="what PUT /api/controller selects it by")
    label: str = Field(description="what it does, for people")
    builtin: bool = Field(description="one of the four built-ins; false: a plugin")
    origin: str = Field(description="built-in, or where the plugin came from: its entry point and "
                                    "distribution, or the module path given at start")  # fmt: skip
    tunables: list[TunableOut] = Field(description="its own tunables (a plugin's), set at tuning_path")
    shared_tunables: list[TunableOut] = Field(
        description="the shared tunables it reads (PATCH /api/tuning), the set-point and the travel included"
    )
    tuning_path: str | None = Field(description="where its own tunables are set; null: it has none")


class RefusedOut(Out):
    name: str = Field(description="the entry point's name")
    origin: str = Field(description="the entry point and its distribution")
    reason: str = Field(description="why it was not loaded")


class ControllersOut(Out):
    """Every controller PUT /api/controller can select, and the plugins refused at load."""

    controllers: list[ControllerOut]
    refused: list[RefusedOut] = Field(description="installed plugins that could not be loaded, and why")


def tuning_path(name: str) -> str:
    return f"/api/controllers/{name}/tuning"


def _shared(name: str) -> dict[str, Any]:
    desc = TUNABLE_DESCRIPTIONS[name]
    m = _UNIT.search(desc)
    f = Tuning.__dataclass_fields__[name]
    default = getattr(Tuning(), name)
    kind = "list" if name == "theta0" else "bool" if isinstance(default, bool) else "number"
    if kind == "number" and f.type in (int, "int"):
        kind = "integer"
    lo, hi = RANGES.get(name, (None, None))
    value: Any = list(default) if kind == "list" else default
    return {"name": name, "unit": m.group(1) if m else "1", "kind": kind, "min": lo, "max": hi,
            "default": value, "description": desc[: m.start()].rstrip() if m else desc}  # fmt: skip


def controller_info(spec: ControllerSpec) -> dict[str, Any]:
    """One entry of ControllersOut for ``spec``."""
    reads = set(MACHINE_TUNABLES) | spec.uses
    own = [{"name": t.name, "unit": t.unit, "kind": "integer" if t.integer else "number", "min": t.lo,
            "max": t.hi, "default": t.default, "description": t.description}
           for t in spec.tunables]  # fmt: skip
    return {"name": spec.name, "label": spec.label, "builtin": spec.builtin, "origin": spec.origin,
            "tunables": own, "shared_tunables": [_shared(n) for n in field_names() if n in reads],
            "tuning_path": tuning_path(spec.name) if spec.tunables else None}  # fmt: skip


def _ident(name: str) -> str:
    return re.sub(r"\W", "_", name)


class _ParamsBase(Strict):
    def changes(self) -> dict[str, Any]:
        """The fields the client sent."""
        return {k: self.__dict__[k] for k in self.model_fields_set}


def params_model(spec: ControllerSpec) -> type[BaseModel]:
    """The body of PATCH tuning_path(spec.name): any subset of its own tunables, each bounded by its
    declared range (a field left out keeps its value; null is refused like any non-number)."""
    fields: dict[str, Any] = {}
    for t in spec.tunables:
        typ: Any = int if t.integer else float
        desc = f"{t.description} ({t.unit})" if t.description else f"({t.unit})"
        fields[t.name] = (typ, Field(default=None, ge=t.lo, le=t.hi, strict=True, description=desc))
    model: type[BaseModel] = create_model(
        f"TuningOf_{_ident(spec.name)}",
        __base__=_ParamsBase,
        __doc__=f"Any subset of {spec.name}'s own tunables; the rest stay as they are. Validated as a whole.",
        **fields,
    )
    return model


assert {f.name for f in dataclasses.fields(Tuning)} == set(TUNABLE_DESCRIPTIONS)
