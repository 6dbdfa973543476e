"""Machine + controller + schedule, stepped one sample at a time: the engine behind :func:`simulate`
and the live loop. Pure: no clock, no threads; time is the sample count times ts_s.

Sample convention: after :meth:`Simulator.step` number k (k = 1, 2, …), ``t_s = k·ts_s``, ``force_n`` is
F(k) (measured at the end of the interval), ``command_um`` the slide command applied during that
interval, ``radial_command_um`` the force controller's command of the total radial tool position
(axis + slide, :mod:`controller.process.coordination`) and ``slide_um`` the slide position at t_s.

An NC program (:mod:`controller.process.nc`) gives the planned radial position along x; the machine keeps the
surface it produced (:mod:`controller.plant.surface`), a :class:`DeviationMonitor` compares the two per block,
and :meth:`Simulator.repeat` re-cuts blocks along the plan over the surface the pass left.

Here: set-up, reset, live setters, the step with its channel values. The methods at the end call the
modules named for the rest: :mod:`.schedule` (the scenario's timed changes), :mod:`.reactions` (faults,
alarms), :mod:`.teaching`, :mod:`.repeats` (NC blocks), :mod:`.gains` (at ωn), :mod:`.reach` (reachable
force), :mod:`.snapshot` (the state).
"""

# mypyc: compiled (the per-sample path; setup.py)

from __future__ import annotations

import math
import operator
from collections.abc import Collection, Mapping
from typing import Any, Final, SupportsIndex

import numpy as np

from ..channels import POS
from ..control.design import RSTDesign
from ..control.tuning import Tuning
from ..params import Coordination
from ..plant.machine import Machine
from ..plant.surface import Surface
from ..process.coordination import MODE_HYBRID_FEED, Coordinator
from ..process.deviation import DeviationMonitor
from ..process.repeat import RepeatPass
from ..process.teach import TaughtModel
from ..process.teach_in import TeachIn
from ..process.tool_record import ToolRecord
from ..process.wear_monitor import WearMonitor
from ..supervision.alarms import AlarmBook, AlarmError
from ..supervision.faults import FaultDetectors
from ..supervision.overload import Alarm, OverloadMonitor
from ..supervision.safety import safe_command
from . import reach, reactions, repeats, snapshot, teaching, wear
from .chatter import on_chatter_change
from .chatter_watch import ChatterWatch
from .controllers import make_controller
from .gains import WnGains, known_plant_polys, true_gain_n_per_um
from .reactions import controller_events, on_detected, raise_alarm
from .registry import check_controller, check_params
from .repeats import repeat_tick
from .scenario import Scenario
from .schedule import apply_schedule
from .teaching import teach_step
from .wear import wear_tick

ALLOWANCE_HYST_UM: Final = 5.0
# positions in a sample of the channels the simulator writes (the controller writes its estimates)
_AT_T_S: Final = POS["t_s"]
_AT_X_MM: Final = POS["x_mm"]
_AT_REFERENCE_N: Final = POS["reference_n"]
_AT_FORCE_N: Final = POS["force_n"]
_AT_FF_N: Final = POS["ff_n"]
_AT_FFN_N: Final = POS["ffn_n"]
_AT_COMMAND_UM: Final = POS["command_um"]
_AT_SLIDE_UM: Final = POS["slide_um"]
_AT_SATURATED: Final = POS["saturated"]
_AT_AP_MM: Final = POS["ap_mm"]
_AT_NOMINAL_AE_MM: Final = POS["nominal_ae_mm"]
_AT_K_SCALE: Final = POS["k_scale"]
_AT_FZ_MM: Final = POS["fz_mm"]
_AT_SPINDLE_RPM: Final = POS["spindle_rpm"]
_AT_MODEL_GAIN_WN_N_PER_UM: Final = POS["model_gain_wn_n_per_um"]
_AT_TRUE_GAIN_WN_N_PER_UM: Final = POS["true_gain_wn_n_per_um"]
_AT_AXIS_UM: Final = POS["axis_um"]
_AT_AXIS_COMMAND_UM: Final = POS["axis_command_um"]
_AT_RADIAL_UM: Final = POS["radial_um"]
_AT_RADIAL_COMMAND_UM: Final = POS["radial_command_um"]
_AT_PLANNED_UM: Final = POS["planned_um"]
_AT_DEVIATION_UM: Final = POS["deviation_um"]
_AT_FEED_OVERRIDE: Final = POS["feed_override"]
_AT_REPEATING: Final = POS["repeating"]
_AT_VIBRATION_X_UM: Final = POS["vibration_x_um"]
_AT_VIBRATION_Y_UM: Final = POS["vibration_y_um"]
_AT_CHATTER: Final = POS["chatter"]
_AT_TOOL_WEAR_PCT: Final = POS["tool_wear_pct"]


class Simulator:
    """One scenario under one controller (built-in or plugin: :mod:`.registry`). ``seed`` (a whole number,
    numpy's too) seeds the noise; ``params``: plugins' own tunables by name (controllers.set_params)."""

    def __init__(self, scenario: Scenario, *, mode: str | None = None, seed: SupportsIndex = 0,
                 tuning: Tuning | None = None,
                 params: Mapping[str, Mapping[str, Any]] | None = None) -> None:  # fmt: skip
        self.scenario = scenario
        self.seed = operator.index(seed)  # np.int64 too: the compiled class stores a Python int
        self.mode = check_controller(mode or scenario.mode)
        self.params = {name: check_params(name, p) for name, p in (params or {}).items()}
        self.tuning = tuning or scenario.tuning
        self.coordination = scenario.coordination
        self._travel_um = self.tuning.travel_um  # per-sample copies (see set_tuning)
        self._reference_n = self.tuning.reference_n
        self._wn_rad_s = self.tuning.wn_rad_s
        self.ts_s = scenario.machine.ts_s
        self.rng = np.random.default_rng(self.seed)
        self.program = scenario.program()
        prog = self.program
        n_bins = round((prog.x_to_mm - prog.x_from_mm) / 0.01)
        surface = Surface(prog.x_from_mm, n_bins)
        self.machine = Machine(scenario.machine, scenario.workpiece, scenario.operating, self.rng, surface,
                               scenario.structure)  # fmt: skip
        self.coordinator = Coordinator(self.coordination, scenario.machine.axis, scenario.machine.guide,
                                       self.ts_s)  # fmt: skip
        self.monitor = DeviationMonitor(prog, self.coordination.tolerance_um, self.ts_s)
        self.repeat_pass = RepeatPass(self.ts_s)
        self.teach = TeachIn()
        self.start_model: TaughtModel | None = None  # the taught model the estimator starts from
        self.controller = make_controller(self.mode, self.tuning, self.ts_s, self.machine, self.params)
        self.events: list[tuple[float, str, str]] = []
        # overload monitor and fault detectors (thresholds from the scenario's [safety] table)
        self.safety = scenario.safety
        self.overload = OverloadMonitor.from_params(self.safety)
        self.detectors = FaultDetectors(self.safety, self.ts_s, self.machine.samples_per_rev)
        self.alarm_book = AlarmBook()
        self._resume_coordination: str | None = None  # what a retract switched from (recover restores it)
        self.wn_gains = WnGains(self.ts_s)
        self.wear = WearMonitor(scenario.wear_monitor, scenario.machine.cutting, scenario.tool_id,
                                scenario.material, self.ts_s)  # fmt: skip
        self.wear_start: ToolRecord | None = None  # the tool record the monitor starts from
        self.chatter = ChatterWatch(scenario.chatter, self.ts_s)  # [chatter] (controller.run.chatter)
        self.reset()

    # -- state ---------------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to t = 0 with the scenario's tuning and mode kept as they are now; same seed → same run."""
        self.rng = np.random.default_rng(self.seed)
        self.machine.dynamometer.rng = self.rng
        self.force_n = self.machine.reset()
        # a new controller: the one in use may carry what the run taught it (a repeat pass hands the
        # gain it estimated to the controller after it); only the run's start model is kept
        self.controller = make_controller(self.mode, self.tuning, self.ts_s, self.machine, self.params)
        if self.start_model is not None:
            self.controller.start_from_gain(self.start_model.gain_n_per_um)
        self.controller.reset()
        self.k = 0
        self.t_s = 0.0
        self.command_um = 0.0
        self.radial_command_um = 0.0
        self.saturated = False
        self.allowance_limited = False
        self.coordinator.reset(0.0)
        self.monitor.reset()
        self._feed_base = self.machine.feed_mm_s  # the programmed feed, before the override
        self._override = 1.0
        self.repeat_pass.reset()
        self._passes = 0
        self.nc_history: list[list[dict[str, Any]]] = []  # the block records as each repeat began
        self._sched_i = 0
        sched = self.scenario.schedule
        self._next_at = sched[0].at_s if sched else math.inf
        self.events.clear()
        # a new run forgets alarms and reactions
        self.overload.reset()
        self.detectors.set_revolution(self.machine.samples_per_rev)
        self.detectors.reset(self.force_n)
        self.alarm_book.reset()
        self._resume_coordination = None
        self._prev_slide_um = self.machine.slide_um
        self._hold_input = False  # stale signal or stuck slide: the controller gets NaN, i.e. holds
        self._feed_held: float | None = None  # the programmed feed (mm/s) a feed hold keeps to restore
        self.retracted = False  # retract reaction: mode "off" at −travel, feed held, until a recovery
        self.teach.reset()
        self.taught_reference_n: float | None = None
        self.wn_gains.reset()
        self.chatter.reset()
        self.wear.set_revolution(self.machine.samples_per_rev)
        self.wear.reset(self.wear_start)

    @property
    def reference_n(self) -> float:
        return self._reference_n

    def set_tuning(self, **changes: Any) -> Tuning:
        """Validated change of tunables (TuningError names the field); applied from the next sample."""
        new = self.tuning.replace(**changes)
        old = self.tuning
        self.tuning = new
        self._travel_um = new.travel_um
        self._reference_n = new.reference_n
        self._wn_rad_s = new.wn_rad_s
        if self.mode == "robust" and new.known_plant != old.known_plant:  # another controller class
            self._new_controller(self.mode)
        else:
            self.controller.set_tuning(new)
        return new

    def _new_controller(self, mode: str) -> None:
        """A controller for ``mode`` from the present radial command (bumpless); TuningError: none made."""
        ctrl = make_controller(mode, self.tuning, self.ts_s, self.machine, self.params)
        ctrl.reset(start_um=self.radial_command_um)
        self.controller = ctrl
        self.start_model = None  # a new controller starts from θ0

    def set_mode(self, mode: str) -> None:
        """Switch controller; the new one starts from the slide's present command (bumpless)."""
        check_controller(mode)
        if mode != self.mode:
            self._new_controller(mode)
            self.mode = mode
            self.log("command", f"controller mode {mode}")
        self.retracted = False  # an explicit mode choice ends a retract

    def set_coordination(self, **changes: Any) -> Coordination:
        """Validated change of the coordination (mode, recentre_rad_s, feedforward, allowance_um,
        tolerance_um, feed_min, feed_max, feed_rate_1_s; CoordinationError names the field and range),
        applied from the next sample; the axis continues from its present command."""
        new = self.coordination.replace(**changes)
        self.coordination = new
        self.coordinator.set_params(new)
        self.monitor.tolerance_um = new.tolerance_um
        if self.coordinator.mode != MODE_HYBRID_FEED:
            self._apply_override(1.0)
        self.log("command", "coordination " + ", ".join(f"{k}={v}" for k, v in changes.items()))
        return new

    def _apply_override(self, override: float) -> None:
        """Feed = programmed feed × override (not while a feed hold or a repeat pass owns the feed)."""
        self._override = override
        if self._feed_held is None and not self.repeat_pass.active:
            self.machine.set_feed(self._feed_base * override)

    def log(self, kind: str, detail: str) -> None:
        self.events.append((self.t_s, kind, detail))

    # -- the step ------------------------------------------------------------------------------
    def step(self) -> None:
        if self.t_s >= self._next_at - 1e-12:
            apply_schedule(self)
        m = self.machine
        rp = self.repeat_pass
        if rp.phase:
            cut_feed = self._feed_base if self._feed_held is None else 0.0  # a feed hold holds the pass too
            repeat_tick(self, rp.tick(m, self.monitor, self.k, cut_feed))
        ctrl = self.controller
        travel = self._travel_um
        coord = self.coordinator
        mon = self.monitor
        planned = mon.locate(m.x_mm)
        coord.limits(planned, travel)
        lo = coord.lo_um
        hi = coord.hi_um
        if rp.phase:  # position control along the plan (or back to where the pass left off)
            u = rp.target_um
            u = hi if u > hi else lo if u < lo else u
        else:
            ctrl.set_limits(lo, hi)
            f_in = math.nan if self._hold_input else self.force_n  # NaN: the controller holds its command
            u = teach_step(self, f_in) if self.teach.left else ctrl.step(f_in, self._reference_n)
            if u - u != 0.0:
                u = self.radial_command_um
            u = hi if u > hi else lo if u < lo else u
            if ctrl.events:  # a plugin's fault among them: alarm, switched off (reactions.py)
                controller_events(self, ctrl)
        sat = u >= hi or u <= lo
        if sat != self.saturated:
            self.saturated = sat
            self.events.append((self.t_s, "saturation_on" if sat else "saturation_off", f"{u:+.1f} µm"))
        # on at the allowance; off once the tool has left it by ALLOWANCE_HYST_UM (noise would flicker it)
        if self.allowance_limited:
            by_allowance = coord.allowance_bound and u > hi - ALLOWANCE_HYST_UM
        else:
            by_allowance = sat and u >= hi and coord.allowance_bound
        if by_allowance != self.allowance_limited:
            self.allowance_limited = by_allowance
            if by_allowance:
                self.events.append((self.t_s, "allowance_limit", f"the allowance, not the travel, limits the "
                                    f"force: tool at {u:+.1f} µm = planned {planned:+.1f} + "
                                    f"{self.coordination.allowance_um:g} µm"))  # fmt: skip
            else:
                self.events.append((self.t_s, "allowance_limit_off", f"{u:+.1f} µm"))
        c = safe_command(coord.slide_command(u), self.command_um, travel)
        a = coord.axis_command(u, m.guide.position_um, planned, self.force_n, self._reference_n)
        if coord.feed_override != self._override and not rp.phase:
            self._apply_override(coord.feed_override)
        self.command_um = c
        self.radial_command_um = u
        f = self.force_n = m.step(c, a)
        self.k += 1
        self.t_s = self.k * self.ts_s
        if m.passes != self._passes:  # an endless path wrapped: a new part, its records start over
            self._passes = m.passes
            mon.reset()
            self.log("nc_pass", f"pass {m.passes + 1}: a new part, block records start over")
        elif m.engaged:
            mon.record(m.produced_um, self.t_s)
            if mon.events:
                self.events.extend(mon.events)
                mon.events.clear()
        # supervision, a few comparisons per sample (controller/supervision/faults.py, overload.py)
        y = m.guide.position_um
        evs = self.detectors.update(f, m.ff_n, m.ffn_n, c, y, self._prev_slide_um, m.ae_mm)
        self._prev_slide_um = y
        if evs:
            on_detected(self, evs)
        alarm = self.overload.update(self.t_s, f)
        if alarm is not None:
            raise_alarm(self, alarm)
        ch = self.chatter
        if ch.on:
            change = ch.update(m.ff_n, m.ffn_n, m.spindle_rpm)
            if change:
                on_chatter_change(self, change)
        wm = self.wear
        if wm.on and wm.sample(m):  # once per revolution: the wear estimate (controller.process.wear_monitor)
            wear_tick(self)

    def fill_sample(self, out: list[float], at: int) -> None:
        """Write the channel values of the present sample into ``out[at : at + len(CHANNELS)]``, in the
        order of :data:`controller.channels.CHANNELS` (the one computation of a sample, headless and
        live). Booleans are 0.0/1.0. The controller writes its own estimate channels
        (:meth:`controller.control.interface.ForceController.fill_estimates`)."""
        m = self.machine
        out[at + _AT_T_S] = self.t_s
        out[at + _AT_X_MM] = m.x_mm
        out[at + _AT_REFERENCE_N] = self.reference_n
        out[at + _AT_FORCE_N] = self.force_n
        out[at + _AT_FF_N] = m.ff_n
        out[at + _AT_FFN_N] = m.ffn_n
        out[at + _AT_COMMAND_UM] = self.command_um
        out[at + _AT_SLIDE_UM] = m.guide.position_um
        out[at + _AT_SATURATED] = 1.0 if self.saturated else 0.0
        self.controller.fill_estimates(out, at)
        out[at + _AT_AP_MM] = m.ap_mm
        out[at + _AT_NOMINAL_AE_MM] = m.nominal_ae_mm
        out[at + _AT_K_SCALE] = m.k_scale
        out[at + _AT_FZ_MM], out[at + _AT_SPINDLE_RPM] = m.fz_mm, m.spindle_rpm
        held = self.wn_gains.held(self.k, m, self.controller, self._wn_rad_s)
        out[at + _AT_MODEL_GAIN_WN_N_PER_UM], out[at + _AT_TRUE_GAIN_WN_N_PER_UM] = held
        out[at + _AT_AXIS_UM] = m.axis.position_um
        out[at + _AT_AXIS_COMMAND_UM] = m.axis.command_um
        out[at + _AT_RADIAL_UM] = m.radial_um
        out[at + _AT_RADIAL_COMMAND_UM] = self.radial_command_um
        out[at + _AT_PLANNED_UM] = self.monitor.planned_um
        out[at + _AT_DEVIATION_UM] = self.monitor.deviation_um
        out[at + _AT_FEED_OVERRIDE] = self._override
        out[at + _AT_REPEATING] = 1.0 if self.repeat_pass.phase else 0.0
        out[at + _AT_VIBRATION_X_UM] = m.vibration_x_um
        out[at + _AT_VIBRATION_Y_UM] = m.vibration_y_um
        out[at + _AT_CHATTER] = 1.0 if self.chatter.detected else 0.0
        out[at + _AT_TOOL_WEAR_PCT] = self.wear.growth_pct
        m.guide.fill_sample(out, at)

    def step_retracted(self) -> None:
        """One sample of the machine alone with the slide commanded to −travel: no controller, schedule
        or supervision (the live loop's fault state, where the controller may be what failed)."""
        u = -self.tuning.travel_um
        self.force_n = self.machine.step(u)
        self.command_um = u
        self.saturated = True
        self.k += 1
        self.t_s = self.k * self.ts_s

    # -- what the modules named for it do (see each function for units and conventions) -----------
    def teach_in(self, factor: Any = 1.0, revolutions: Any = 3) -> None:
        """Start a teach-in cut (:func:`controller.run.teaching.teach_in`)."""
        teaching.teach_in(self, factor, revolutions)

    @property
    def teaching(self) -> bool:
        return self.teach.left > 0

    def taught_model(self) -> TaughtModel:
        """The model the known-plant estimator has now (:func:`controller.run.teaching.taught_model`)."""
        return teaching.taught_model(self)

    def use_model(self, model: TaughtModel) -> None:
        """Start the known-plant estimator from ``model`` (:func:`controller.run.teaching.use_model`)."""
        teaching.use_model(self, model)

    def use_tool_record(self, record: ToolRecord) -> None:
        """Start the wear monitor from the tool's record (:func:`controller.run.wear.use_tool_record`)."""
        wear.use_tool_record(self, record)

    def nc_report(self) -> list[dict[str, Any]]:
        """Per NC block in path order: number, x range, planned_um, max_stock_um, max_overcut_um,
        out_of_tolerance_s, first_out_t_s, cut, within_tolerance and, when not, the reason."""
        return self.monitor.report()

    def out_of_tolerance(self) -> list[int]:
        """Numbers of the blocks cut out of tolerance."""
        return repeats.out_of_tolerance(self)

    def repeat(self, blocks: list[int] | str) -> list[int]:
        """Re-cut NC blocks along the plan (:func:`controller.run.repeats.repeat`)."""
        return repeats.repeat(self, blocks)

    @property
    def feed_override(self) -> float:
        return self._override

    @property
    def repeating(self) -> bool:
        return self.repeat_pass.active

    @property
    def repeat_blocks(self) -> list[int]:
        """Numbers of the blocks the running repeat pass has still to cut (the present one first)."""
        return repeats.repeat_blocks(self)

    def surface_profile(self) -> dict[str, Any]:
        """The produced surface and the plan along x (:func:`controller.run.repeats.surface_profile`)."""
        return repeats.surface_profile(self)

    def inject_fault(self, fault: str) -> None:
        """A machine fault or ``clear`` (:func:`controller.run.reactions.inject_fault`)."""
        reactions.inject_fault(self, fault)

    @property
    def alarms(self) -> list[dict[str, Any]]:
        """The alarm book's entries (:class:`controller.supervision.alarms.AlarmBook`), oldest first."""
        return self.alarm_book.entries

    def raise_alarm(self, kind: str, message: str, reaction: str = "message") -> None:
        """Raise an alarm from outside the machine (the live loop's health watch: ``lagging_loop``);
        latched and reacted to like the machine's own."""
        reactions.raise_alarm(self, Alarm(kind, message, self.t_s, reaction))

    def acknowledge_alarms(self, ids: Collection[int] | None = None) -> int:
        """Acknowledge alarms (:func:`controller.run.reactions.acknowledge_alarms`); how many were not."""
        return reactions.acknowledge_alarms(self, ids)

    def recovery(self) -> dict[str, Any]:
        """What :meth:`recover` would do now (:func:`controller.run.reactions.recovery`)."""
        return reactions.recovery(self)

    def recover(self, mode: str) -> None:
        """Resume the cut after an alarm stopped it (:func:`controller.run.reactions.recover`)."""
        reactions.recover(self, mode)

    def design(self) -> RSTDesign | None:
        """The RST design of the paper's structure in use (None for any other controller)."""
        return self.controller.rst_design()

    def known_plant_polys(self) -> tuple[np.ndarray, np.ndarray]:
        """(A1, B1) of the known guide and revolution mean now (:mod:`controller.run.gains`)."""
        return known_plant_polys(self.machine, self.ts_s)

    def true_gain_n_per_um(self) -> float:
        """The plant's small-signal gain dF/dy here and now (N/µm; :mod:`controller.run.gains`)."""
        return true_gain_n_per_um(self.machine)

    def gains_at_wn(self) -> tuple[float, float]:
        """(model, true) gain at ωn (N/µm; :meth:`controller.run.gains.WnGains.at_wn`)."""
        return self.wn_gains.at_wn(self.machine, self.controller, self.tuning.wn_rad_s)

    def held_gains_at_wn(self) -> tuple[float, float]:
        """:meth:`gains_at_wn` as the recorded channels carry it, held over GAIN_EVERY samples."""
        return self.wn_gains.held(self.k, self.machine, self.controller, self._wn_rad_s)

    def loop_polys(self) -> tuple[np.ndarray, ...] | None:
        """(A, B, R, S, T, Tf) of the loop in use with the active estimate as plant, ascending powers of
        q⁻¹, T/Tf the set-point path (controller.analysis.loop_analysis); None for a model-free mode."""
        return self.controller.loop_polys()

    def loop_analysis(self, **kw: Any) -> dict[str, Any] | None:
        """:func:`controller.analysis.loop_analysis.loop_analysis` of the design in use (None: no model)."""
        return snapshot.analyse_loop(self.controller, self.ts_s, **kw)

    def reachable_range(self) -> tuple[float, float]:
        """(min, max) steady mean force the coordination allows here and now (N;
        :func:`controller.run.reach.reachable_range`)."""
        return reach.reachable_range(self.machine, self.monitor.planned_um, self.coordination,
                                     self.tuning.travel_um, self.scenario.machine.axis.travel_um)  # fmt: skip

    def reach_limit(self) -> str:
        """What ends :meth:`reachable_range` towards the material (:func:`controller.run.reach.reach_limit`):
        "allowance", "travel" or "axis"."""
        axis_travel = self.scenario.machine.axis.travel_um
        return reach.reach_limit(self.coordination, self.tuning.travel_um, axis_travel)

    def snapshot(self) -> dict[str, Any]:
        """The state as docs/api.md describes it (:func:`controller.run.snapshot.state_snapshot`)."""
        return snapshot.state_snapshot(self)


__all__ = ["AlarmError", "Simulator", "make_controller"]
