"""How far a tool has worn, as the wear monitor (:mod:`controller.process.wear_monitor`) knows it: what its
first cut learned and what the cuts since have measured. A record outlives a run: the product keeps one per
tool beside the recorded runs (``app.runs.tools``), and a run of the same tool starts from it instead of
learning anew.

Units: lengths in mm, forces in N, edge coefficients in N/mm, growth in %. A record read from a file is
validated here, each error naming the field (:class:`ToolRecordError`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

LEVELS = ("learning", "ok", "warning", "alarm")  # how far the wear has come, in order


class ToolRecordError(ValueError):
    """A tool record (or a tool id) that cannot be used; the message names the field."""


@dataclass(frozen=True)
class WearReference:
    """What a tool's first cut learned: its cutting conditions (means over the learning revolutions:
    width ae_mm, depth ap_mm, feed per tooth fz_mm, the material's coefficient scale k_scale) and the
    tool's edge coefficients there as increments over the scenario's K_te, K_re (dkte_n_mm, dkre_n_mm,
    N/mm; a new tool's are near 0), and the revolution-mean force F those give at those conditions
    (force_n, N): the force the growth is measured against."""

    ae_mm: float
    ap_mm: float
    fz_mm: float
    k_scale: float
    dkte_n_mm: float
    dkre_n_mm: float
    force_n: float

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ToolRecordError(f"reference.{f.name} = {v!r} is not allowed: a finite number")
            object.__setattr__(self, f.name, float(v))
        for name in ("ae_mm", "ap_mm", "k_scale", "force_n"):
            if not getattr(self, name) > 0.0:
                raise ToolRecordError(f"reference.{name} = {getattr(self, name)!r} is not allowed: > 0")
        if self.fz_mm < 0.0:
            raise ToolRecordError(f"reference.fz_mm = {self.fz_mm!r} is not allowed: ≥ 0")


@dataclass(frozen=True)
class ToolRecord:
    """tool: its id (the NC program's T word as ``T<n>``, else the scenario's tool name); material: the
    scenario's; cut_length_mm: feed path cut with it in the material, over every run (mm); reference:
    what its first cut learned (None: not yet); growth_pct, max_growth_pct: the force growth at the
    reference conditions, the latest and the largest measured (%, None before any); level: one of
    :data:`LEVELS` as the latest run left it."""

    tool: str
    material: str
    cut_length_mm: float = 0.0
    reference: WearReference | None = None
    growth_pct: float | None = None
    max_growth_pct: float | None = None
    level: str = "learning"

    def __post_init__(self) -> None:
        check_tool_id(self.tool)
        if not isinstance(self.material, str):
            raise ToolRecordError(f"material = {self.material!r} is not allowed: a name")
        v = self.cut_length_mm
        if isinstance(v, bool) or not isinstance(v, int | float) or not (math.isfinite(v) and v >= 0.0):
            raise ToolRecordError(f"cut_length_mm = {v!r} is not allowed: a finite length ≥ 0 (mm)")
        object.__setattr__(self, "cut_length_mm", float(v))
        for name in ("growth_pct", "max_growth_pct"):
            g = getattr(self, name)
            if g is not None and (
                isinstance(g, bool) or not isinstance(g, int | float) or not math.isfinite(g)
            ):
                raise ToolRecordError(f"{name} = {g!r} is not allowed: a finite number (%) or null")
        if self.level not in LEVELS:
            raise ToolRecordError(f"level = {self.level!r} is not allowed: one of {', '.join(LEVELS)}")
        if self.reference is not None and not isinstance(self.reference, WearReference):
            raise ToolRecordError("reference must be a WearReference")

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Any) -> ToolRecord:
        """A record from its :meth:`as_dict` form (a stored one); ToolRecordError naming a bad field."""
        if not isinstance(d, dict):
            raise ToolRecordError("a tool record must be an object")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ToolRecordError(f"unknown field '{unknown[0]}'; known: {', '.join(sorted(known))}")
        ref = d.get("reference")
        if ref is not None:
            ref_known = {f.name for f in fields(WearReference)}
            if not isinstance(ref, dict) or set(ref) != ref_known:
                raise ToolRecordError(f"reference must be an object with {', '.join(sorted(ref_known))}")
            d = {**d, "reference": WearReference(**ref)}
        for name in ("tool", "material"):
            if name not in d:
                raise ToolRecordError(f"{name}: missing")
        return cls(**d)


MAX_TOOL_ID = 100


def check_tool_id(tool: Any) -> str:
    """``tool`` if it is a tool id (a non-empty name of at most 100 characters, no line breaks)."""
    if not (isinstance(tool, str) and tool.strip() and len(tool) <= MAX_TOOL_ID and tool.isprintable()):
        raise ToolRecordError(f"tool = {tool!r} is not allowed: a non-empty printable name of at most "
                              f"{MAX_TOOL_ID} characters")  # fmt: skip
    return tool
