"""The tool wear: the live monitor's view in the state (``wear``: controller.process.wear_monitor) and the
tool records kept beside the recorded runs (``GET /api/tools``: app.runs.tools)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from app.api.schemas.base import Out
from controller.process.tool_record import LEVELS
from controller.process.wear_monitor_params import WEAR_ALARM_REACTIONS

Level = Literal[LEVELS]  # type: ignore[valid-type]
LEVEL_TEXT = ("how far the wear has come: learning (the first cut learns its force), ok, warning (growth ≥ "
              "warning_pct), alarm (growth ≥ alarm_pct)")  # fmt: skip


class WearReferenceOut(Out):
    """What the tool's first cut learned: its mean cutting conditions over the learning revolutions, the
    tool's edge coefficients there and the force they give."""

    ae_mm: float = Field(description="width of cut (mm)")
    ap_mm: float = Field(description="depth of cut (mm)")
    fz_mm: float = Field(description="feed per tooth (mm)")
    k_scale: float = Field(description="the material's coefficient scale (1: the scenario's material)")
    dkte_n_mm: float = Field(description="tangential edge coefficient over the scenario's K_te (N/mm)")
    dkre_n_mm: float = Field(description="radial edge coefficient over the scenario's K_re (N/mm)")
    force_n: float = Field(description="the revolution-mean force F at these conditions: what the growth is "
                                       "measured against (N)")  # fmt: skip


class WearOut(Out):
    """The wear monitor of the run (docs/tool-wear.md). Numbers not yet measured are null."""

    enabled: bool = Field(description="the scenario's [wear_monitor] enabled")
    tool: str = Field(description="the tool's id: T<n> of the NC program's T word, else the scenario's tool")
    material: str = Field(description="the scenario's material")
    level: Level = Field(description=LEVEL_TEXT)
    growth_pct: float | None = Field(description="force growth at the reference conditions, smoothed (%)")
    max_growth_pct: float | None = Field(description="the largest smoothed growth this run (%)")
    warning_pct: float = Field(description="the growth that raises the wear warning (%)")
    alarm_pct: float = Field(description="the growth that raises the wear alarm (%)")
    alarm_reaction: Literal[WEAR_ALARM_REACTIONS] = Field(description="what the wear alarm does")  # type: ignore[valid-type]
    cut_length_mm: float = Field(description="feed path the tool cut in the material, its record's and this "
                                             "run's (mm)")  # fmt: skip
    run_cut_length_mm: float = Field(description="of that, this run's (mm)")
    learned_revolutions: int | None = Field(description="revolutions learned so far; null: from a record")
    learn_revolutions: int = Field(description="revolutions the first cut learns over")
    from_record: bool = Field(description="the run started from the tool's stored record")
    reference: WearReferenceOut | None = Field(description="what the first cut learned; null: learning")
    dkte_n_mm: float | None = Field(description="the latest revolution's tangential edge coefficient over "
                                                "the scenario's (N/mm)")  # fmt: skip
    dkre_n_mm: float | None = Field(description="the latest revolution's radial one (N/mm)")
    revolutions: int = Field(description="revolutions evaluated since learning")
    skipped_revolutions: int = Field(description="revolutions not evaluated (not in a steady cut, changed "
                                                 "conditions, a fault detected, a step)")  # fmt: skip
    step_revolutions: int = Field(description="of those, revolutions skipped as a step, not wear")


class ToolOut(Out):
    """A tool's record as kept beside the recorded runs."""

    tool: str = Field(description="the tool's id")
    material: str = Field(description="the material of its latest run")
    cut_length_mm: float = Field(ge=0, description="feed path cut in the material over every run (mm)")
    reference: WearReferenceOut | None = Field(description="what its first cut learned; null: not yet")
    growth_pct: float | None = Field(description="the latest force growth at the reference conditions (%)")
    max_growth_pct: float | None = Field(description="the largest force growth measured (%)")
    level: Level = Field(description=LEVEL_TEXT + ", as its latest run left it")
    updated_at: str | None = Field(description="when the record was last written (UTC, ISO 8601)")
    runs: int = Field(ge=0, description="runs that cut with it")
    last_run: str | None = Field(description="the latest of them: a recorded run's id, or live-<start>-<n>")


class ToolsOut(Out):
    """Every tool record of the runs directory, by tool id."""

    tools: list[ToolOut]
    path: str | None = Field(description="the file that keeps them; null: the server keeps no runs directory")
