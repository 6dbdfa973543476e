"""The live loop as the modules that serve it see it (:class:`app.live.loop.LiveLoop`), as a protocol, so
that they need not import the class that imports them."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Protocol

from app.live.loop_alarms import LoopAlarms
from controller import Simulator, Tuning
from controller.process.teach import TaughtModel
from controller.process.tool_record import ToolRecord


class ToolKeeping(Protocol):
    """Where the live loop's tool records are kept (app.runs.tools.ToolKeeper): a new run's tool record,
    and the record of a run that ends (the live loop's run number ``run_id``)."""

    def load(self, tool: str) -> ToolRecord | None: ...

    def save_run(self, record: ToolRecord, run_id: int) -> None: ...


class LoopHost(Protocol):
    """The live loop as its commands see it (see :class:`app.live.loop.LiveLoop`)."""

    sim: Simulator
    run_state: str
    run_id: int
    speed: float | None
    scenario_source: str | Mapping[str, Any] | None
    model_source: Callable[[str, str], TaughtModel | None] | None
    tool_store: ToolKeeping | None
    _tuning: Tuning
    _alarms: LoopAlarms
    _max_write: int
    _fault_left: int

    def _install(self, sim: Simulator, *, log: bool) -> None: ...

    def _log(self, kind: str, detail: str) -> None: ...

    def _append_event(self, t_s: float, kind: str, detail: str) -> None: ...

    def _publish(self) -> None: ...

    def _restart_health(self) -> None: ...

    def _begin_run(self) -> None: ...

    def _advance(self, n: int) -> int: ...
