"""The simulator as the modules that serve it see it: what they read and change of a
:class:`controller.run.simulator.Simulator`, as a protocol, so that they need not import the class that
imports them. Units as on the simulator: forces in N, positions in µm (+ towards the material), time in s."""

from __future__ import annotations

from typing import Any, Protocol

from ..control.interface import ForceController
from ..control.tuning import Tuning
from ..params import Coordination
from ..plant.machine import Machine
from ..process.coordination import Coordinator
from ..process.deviation import DeviationMonitor
from ..process.repeat import RepeatPass
from ..process.teach import TaughtModel
from ..process.teach_in import TeachIn
from ..process.tool_record import ToolRecord
from ..process.wear_monitor import WearMonitor
from ..supervision.alarms import AlarmBook
from ..supervision.faults import FaultDetectors
from ..supervision.overload import OverloadMonitor
from .chatter_watch import ChatterWatch
from .gains import WnGains
from .scenario import Scenario


class SimulatorHost(Protocol):
    """The simulator's state and the setters its helpers call back (see the Simulator for each)."""

    scenario: Scenario
    seed: int
    mode: str
    tuning: Tuning
    coordination: Coordination
    ts_s: float
    k: int
    t_s: float
    force_n: float
    command_um: float
    radial_command_um: float
    saturated: bool
    allowance_limited: bool
    retracted: bool
    machine: Machine
    controller: ForceController
    params: dict[str, dict[str, float]]  # per controller name: its own tunables set (a plugin's)
    coordinator: Coordinator
    monitor: DeviationMonitor
    repeat_pass: RepeatPass
    teach: TeachIn
    start_model: TaughtModel | None
    taught_reference_n: float | None
    nc_history: list[list[dict[str, Any]]]
    events: list[tuple[float, str, str]]
    overload: OverloadMonitor
    detectors: FaultDetectors
    alarm_book: AlarmBook
    wn_gains: WnGains
    chatter: ChatterWatch
    wear: WearMonitor
    wear_start: ToolRecord | None  # the tool record the wear monitor starts from at a reset
    # the reactions' state: the feed a hold keeps (mm/s), the coordination a retract left, the input hold
    _feed_held: float | None
    _feed_base: float
    _override: float
    _resume_coordination: str | None
    _hold_input: bool
    _reference_n: float
    # the schedule's progress: the next entry's index and its time (s)
    _sched_i: int
    _next_at: float

    def log(self, kind: str, detail: str) -> None: ...

    def set_tuning(self, **changes: Any) -> Tuning: ...

    def set_mode(self, mode: str) -> None: ...

    def set_coordination(self, **changes: Any) -> Coordination: ...
