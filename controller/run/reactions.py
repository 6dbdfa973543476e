"""Faults, alarms and the reactions to them, performed on a simulator: injecting a machine fault, raising
an alarm from the detectors, the overload monitor or outside (the live loop's health watch), the feed
hold and the retract it triggers, acknowledging, and the recovery that resumes the cut.

Positions in µm (+ towards the material: the retract goes to −travel), feeds in mm/s, time in s.
"""

# mypyc: compiled (the per-sample path; setup.py)

from __future__ import annotations

from collections.abc import Collection
from typing import Any, Final

from ..control.interface import ForceController
from ..supervision.alarms import (
    CLEAR,
    CONTROLLER_FAULT,
    FAULT_ALARMS,
    AlarmError,
    acknowledged_detail,
    check_fault,
    require_acknowledged,
)
from ..supervision.overload import Alarm
from .host import SimulatorHost
from .registry import check_controller

SPIKE_N: Final = 25.0  # size of an injected dynamometer spike
INCLUSION_K: Final = 1.8  # coefficient scale of an injected hard inclusion
RECOVER_SETTLE_S: Final = 0.5  # after a recovery: the force returns to the cut, no level alarms meanwhile


def inject_fault(sim: SimulatorHost, fault: str) -> None:
    """One of :data:`controller.supervision.alarms.FAULTS`, or ``clear`` (ends all); ValueError
    otherwise."""
    check_fault(fault)
    f = sim.machine.faults
    if fault == CLEAR:
        f.reset()
        sim.machine.guide.stuck = False
    elif fault == "dropout":
        f.dropout = True
    elif fault == "stale":
        f.stale = True
    elif fault == "spike":
        f.spike_n = SPIKE_N
    elif fault == "stuck":
        sim.machine.guide.stuck = True
    elif fault == "tool_breakage":
        f.force_scale = 0.0
    else:  # inclusion
        f.k_scale = INCLUSION_K
    f.refresh()
    sim.log("fault", fault)


def on_detected(sim: SimulatorHost, evs: list[tuple[str, str]]) -> None:
    """Log detector events, raise the alarms of FAULT_ALARMS, update the input hold."""
    active = sim.detectors.active
    t_s = sim.t_s
    for kind, detail in evs:
        sim.events.append((t_s, kind, detail))
        cond = detail.split(":", 1)[0]
        if kind == "fault_detected" and cond in FAULT_ALARMS:
            akind, reaction = FAULT_ALARMS[cond]
            raise_alarm(sim, Alarm(akind, f"{detail}; reaction: {reaction}", t_s, reaction), cond)
    sim._hold_input = "stale" in active or "stuck" in active


def raise_alarm(sim: SimulatorHost, alarm: Alarm, condition: str = "") -> bool:
    """Latch ``alarm`` in the book, log it and perform its reaction (a feed hold or a retract; the
    chatter watch performs its own, :mod:`controller.run.chatter`); a repeat of an alarm still
    unacknowledged only counts in it. ``condition``: the detector condition behind it ('' for
    overload and external alarms). True when the alarm is new."""
    entry = sim.alarm_book.raise_alarm(alarm.kind, alarm.message, alarm.t_s, alarm.reaction, condition)
    if entry is None:
        return False
    sim.events.append((sim.t_s, "alarm", alarm.message))
    if alarm.reaction == "feed_hold":
        hold_feed(sim)
    elif alarm.reaction == "retract":
        retract(sim)
    return True


def controller_events(sim: SimulatorHost, ctrl: ForceController) -> None:
    """Log the events ``ctrl`` reported (at machine time: its sample count is since its own start). A
    plugin's fault (:data:`controller.supervision.alarms.CONTROLLER_FAULT`, from :mod:`.guard`) raises
    the alarm ``controller_fault`` and switches to ``off``, which holds the command the faulty step left
    (the simulator held the last one) until the operator chooses a controller again."""
    fault = ""
    ts = sim.ts_s
    for k, kind, detail in ctrl.events:
        if kind == CONTROLLER_FAULT:
            fault = detail
            sim.events.append((sim.t_s, kind, detail))
        else:
            sim.events.append((k * ts, kind, detail))
    ctrl.events.clear()
    if fault:
        held = sim.radial_command_um
        message = (f"controller {fault}; switched off, holding {held:+.1f} µm: choose a controller to "
                   "go on")  # fmt: skip
        raise_alarm(sim, Alarm(CONTROLLER_FAULT, message, sim.t_s, "message"))
        sim.set_mode("off")


def hold_feed(sim: SimulatorHost) -> None:
    """Feed 0, keeping the programmed feed to restore (the override and a repeat pass set theirs)."""
    if sim._feed_held is None:
        sim._feed_held = sim._feed_base
        sim.machine.set_feed(0.0)
        sim.log("command", "feed hold (alarm)")


def retract(sim: SimulatorHost) -> None:
    """Slide to −travel (the tool leaves the cut), no adaptation (mode "off" holding −travel), the axis
    back on the NC path (coordination ``slide``) and the feed held: the path stops while the tool is
    out. :func:`recover` restores the coordination and the feed."""
    travel = sim.tuning.travel_um
    if not sim.retracted:
        sim._resume_coordination = sim.coordination.mode
    sim.set_mode("off")
    sim.controller.reset(start_um=-travel)
    if sim.coordination.mode != "slide":
        sim.set_coordination(mode="slide")  # the axis returns to the NC path, the slide to −travel
    hold_feed(sim)
    sim.retracted = True
    sim.log("command", f"retract to {-travel:+.1f} µm, adaptation stopped, feed held (alarm)")


def acknowledge_alarms(sim: SimulatorHost, ids: Collection[int] | None = None) -> int:
    """Acknowledge the alarms ``ids`` (every alarm when None); returns how many were unacknowledged.
    An unknown id raises :class:`AlarmError` and acknowledges nothing. Acknowledging an overload
    alarm releases the overload latch. A feed hold is released once no feed-hold alarm is left
    unacknowledged and the slide is no longer detected stuck. An acknowledged condition that persists
    unchanged is not alarmed again (only a new onset is). A retract stays, with its feed hold: the
    slide holds −travel in mode "off" until :func:`recover`."""
    done = sim.alarm_book.acknowledge(ids)
    for a in done:
        sim.log("alarm", acknowledged_detail(a))
        if a["kind"] in ("overload", "overload_hard"):
            sim.overload.acknowledge()
    held = sim._feed_held
    if held is not None and not sim.retracted:
        entries = sim.alarm_book.entries
        waiting = any(a["reaction"] == "feed_hold" and not a["acknowledged"] for a in entries)
        if "stuck" in sim.detectors.active:
            if done:
                sim.log("command", "feed stays held: the slide is still detected stuck")
        elif not waiting:
            release_feed(sim, held)
    return len(done)


def release_feed(sim: SimulatorHost, held: float) -> None:
    """End a feed hold: the programmed feed ``held`` again (times the override; a repeat pass cuts
    at the programmed feed and keeps 0 while it positions the tool)."""
    sim._feed_held = None
    sim._feed_base = held
    if not sim.repeat_pass.active:
        sim.machine.set_feed(held * sim._override)
    elif sim.repeat_pass.cutting:
        sim.machine.set_feed(held)
    sim.detectors.rebase(sim.force_n)
    sim.log("command", f"feed {held:g} mm/s restored")


def recovery(sim: SimulatorHost) -> dict[str, Any]:
    """What :func:`recover` would do now: ``possible``; ``reason`` when it is not; ``stopped_by``
    ("retract", "feed hold" or None); ``restores``: the coordination mode and the programmed feed
    (mm/s) it brings back (only what the reaction changed: empty keys are left out)."""
    pending = sim.alarm_book.unacknowledged()
    stopped = "retract" if sim.retracted else "feed hold" if sim._feed_held is not None else None
    restores: dict[str, Any] = {}
    coord = sim._resume_coordination
    if coord is not None and coord != sim.coordination.mode == "slide":  # unless changed meanwhile
        restores["coordination"] = coord
    if sim._feed_held is not None:
        restores["feed_mm_s"] = sim._feed_held
    reason = None
    if stopped is None:
        reason = "nothing to recover: no retract and no feed hold stopped the cut"
    elif pending:
        ids = ", ".join(map(str, pending))
        reason = f"acknowledge every alarm before resuming (unacknowledged: {ids})"
    return {"possible": reason is None, "reason": reason, "stopped_by": stopped, "restores": restores}


def recover(sim: SimulatorHost, mode: str) -> None:
    """Resume the cut after an alarm stopped it (retract or feed hold) with controller ``mode``, once
    the operator has removed the cause: every alarm must be acknowledged, and a reaction must have
    stopped the cut (else :class:`AlarmError` saying which; nothing changes). Clears the injected
    machine faults (the stand-in for a new tool or a repaired sensor), restarts the fault detectors at
    the present force, starts ``mode`` from the present command (bumpless: from −travel after a
    retract), and restores what the reaction changed: the coordination mode a retract left and the
    programmed feed (:func:`recovery` says what)."""
    check_controller(mode)
    require_acknowledged([sim.alarm_book])
    plan = recovery(sim)
    if not plan["possible"]:
        raise AlarmError(plan["reason"])
    inject_fault(sim, CLEAR)
    sim.detectors.reset(sim.force_n)
    sim.detectors.hold_level(round(RECOVER_SETTLE_S / sim.ts_s))
    sim._hold_input = False
    sim.set_mode(mode)
    restores = plan["restores"]
    if "coordination" in restores:
        sim.set_coordination(mode=restores["coordination"])
    sim._resume_coordination = None
    if sim._feed_held is not None:
        release_feed(sim, sim._feed_held)
    back = ", ".join(
        ([f"coordination {restores['coordination']}"] if "coordination" in restores else [])
        + ([f"feed {restores['feed_mm_s']:g} mm/s"] if "feed_mm_s" in restores else [])
    )
    sim.log(
        "command",
        f"resumed after {plan['stopped_by']} with controller {mode} from "
        f"{sim.command_um:+.1f} µm" + (f"; restored {back}" if back else ""),
    )
