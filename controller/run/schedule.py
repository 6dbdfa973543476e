"""A scenario's schedule on a simulator: the timed changes (tunables, the controller, the spindle speed and
the feed, faults, the coordination, repeat passes, teach-in cuts) applied when the machine time reaches
them, each logged as a ``scenario`` event, and the spindle speed change that the schedule and the chatter
reaction share (:func:`change_spindle`). Time in s, feeds in mm/s, speeds in rpm."""

# mypyc: compiled (the per-sample path; setup.py)

from __future__ import annotations

import math

from ..control.tuning import Tuning
from ..process.nc import NcError
from .host import SimulatorHost
from .reactions import inject_fault
from .repeats import repeat
from .teaching import teach_in


def change_spindle(sim: SimulatorHost, rpm: float) -> None:
    """The spindle at rpm (1/min) from the next sample, the feed velocity kept: the machine, the
    controller's revolution window, the fault detectors' revolution and level, the wear monitor's
    revolution. ValueError (nothing changed) for a speed the machine cannot run."""
    sim.machine.set_spindle(rpm)
    spr = sim.machine.samples_per_rev
    sim.controller.set_revolution(spr)
    sim.detectors.set_revolution(spr)
    sim.wear.set_revolution(spr)
    sim.detectors.rebase(sim.force_n)


def apply_schedule(sim: SimulatorHost) -> None:
    """Apply every schedule entry due at ``sim.t_s`` (a retract holds the mode and the coordination until
    the operator acts), and set the time of the next one."""
    sched = sim.scenario.schedule
    while sim._sched_i < len(sched) and sched[sim._sched_i].at_s <= sim.t_s + 1e-12:
        ev = sched[sim._sched_i]
        sim._sched_i += 1
        changes = dict(ev.changes)
        tun = {k: v for k, v in changes.items() if k in Tuning.__dataclass_fields__}
        if tun:
            sim.set_tuning(**tun)
        if "mode" in changes and not sim.retracted:  # a retract holds until the operator acts
            sim.set_mode(changes["mode"])
        if "spindle_rpm" in changes:
            change_spindle(sim, changes["spindle_rpm"])
        if "feed_mm_s" in changes:
            sim._feed_base = float(changes["feed_mm_s"])
            if sim._feed_held is not None:  # under feed hold: the new feed applies on acknowledgement
                sim._feed_held = sim._feed_base
            elif not sim.repeat_pass.active:
                sim.machine.set_feed(sim._feed_base * sim._override)
                sim.detectors.rebase(sim.force_n)
        if "fault" in changes:
            inject_fault(sim, changes["fault"])
        coord = {k: changes[k] for k in ("recentre_rad_s",) if k in changes}
        if "coordination" in changes:
            if sim.retracted:  # the retract keeps the axis on the path: the recovery brings this one
                sim._resume_coordination = sim.coordination.replace(mode=changes["coordination"]).mode
            else:
                coord["mode"] = changes["coordination"]
        if coord:
            sim.set_coordination(**coord)
        if "repeat" in changes:
            try:
                repeat(sim, changes["repeat"])
            except NcError as exc:
                sim.log("nc_repeat_refused", str(exc))
        if "teach_in" in changes:
            teach_in(sim, changes["teach_in"])
        sim.log("scenario", ", ".join(f"{k}={v}" for k, v in changes.items()))
    sim._next_at = sched[sim._sched_i].at_s if sim._sched_i < len(sched) else math.inf
