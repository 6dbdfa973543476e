"""Chatter in a run: the detector on the measured forces every sample, its event and alarm, and the reaction
the scenario's ``[chatter]`` table chooses (:class:`controller.supervision.chatter_params.ChatterSettings`).

Every sample the measured feed and feed-normal forces go to a :class:`ChatterDetector` each (the method:
:mod:`controller.supervision.chatter`); chatter is detected while either detects it. At its onset the
simulator logs ``chatter_detected`` (a warning) and raises a ``chatter`` alarm (severity warning, latched
until acknowledged, condition ``chatter``: active while detected); a new alarm (not a repeat of one still
unacknowledged) performs the reaction:

- ``message``: nothing more;
- ``spindle_speed``: the spindle moves to the nearest stable pocket of the lobes at the present depth
  (:func:`controller.analysis.pockets.nearest_stable_speed`: the zero-order solution proposes, the
  semi-discretisation checks the cut the force loop will have at that speed), as a scheduled speed change
  does (:func:`controller.run.schedule.change_spindle`: the feed velocity kept, the controller's
  revolution window and the fault detectors follow, so the force loop keeps control through it);
- ``width_of_cut``: the force reference is lowered to the steady force at ``width_factor`` × the present
  width of cut, so that the force loop takes the slide back by that much.

The detectors restart after a reaction (the cut was changed on purpose); the end of the chatter
(``chatter_cleared``) is when the detectors clear (their hysteresis). Forces in N, speeds in 1/min,
widths in mm.
"""

# mypyc: compiled (the per-sample path; setup.py)

from __future__ import annotations

from ..analysis.lobes import Cut, cut_of, spectral_radius
from ..analysis.pockets import nearest_stable_speed
from ..control.tuning import TuningError
from ..plant.cutting import mean_force_per_rev
from ..supervision.alarms import CHATTER
from ..supervision.overload import Alarm
from .host import SimulatorHost
from .reactions import raise_alarm
from .schedule import change_spindle

CHATTER_DETECTED = "chatter_detected"
CHATTER_CLEARED = "chatter_cleared"


def on_chatter_change(sim: SimulatorHost, change: int) -> None:
    """What the watch's sample found (:meth:`ChatterWatch.update`, after the machine's sample): at the
    onset (+1) the event, the alarm and the reaction, at the end (−1) the event."""
    if change > 0:
        on_chatter(sim)
    else:
        sim.log(CHATTER_CLEARED, f"chatter cleared at {sim.machine.spindle_rpm:g} 1/min")


def on_chatter(sim: SimulatorHost) -> None:
    """The onset: event, alarm, and the reaction when the alarm is new."""
    w = sim.chatter
    m = sim.machine
    what = f"chatter at {m.spindle_rpm:g} 1/min, a_p {m.ap_mm:.3f} mm, a_e {m.ae_mm:.3f} mm: {w.describe()}"
    sim.log(CHATTER_DETECTED, what)
    reaction = w.reaction
    if not raise_alarm(sim, Alarm(CHATTER, f"{what}; reaction: {reaction}", sim.t_s, reaction), CHATTER):
        return
    if reaction == "spindle_speed":
        move_spindle(sim)
    elif reaction == "width_of_cut":
        reduce_width(sim)


def settled_width_mm(sim: SimulatorHost, rpm: float) -> float:
    """The width of cut (mm) the force loop settles to at rpm (1/min), the feed velocity kept: where the
    steady mean force is the reference, within the radial travel (the present width in mode "off")."""
    m = sim.machine
    ae = m.ae_mm
    if sim.mode == "off" or ae <= 0.0:
        return ae
    p = m.params.cutting
    fz = m.feed_mm_s * 60.0 / (p.teeth * rpm)
    k = m.k_scale * m.faults.k_scale * m.faults.force_scale
    edge = m.edge_n_mm
    ref = sim.tuning.reference_n
    travel_mm = 2.0 * sim.tuning.travel_um * 1e-3
    lo = max(1e-6, ae - travel_mm)
    hi = min(p.diameter_mm, ae + travel_mm)
    if mean_force_per_rev(p, ae_mm=hi, ap_mm=m.ap_mm, fz_mm=fz, k_scale=k, edge_n_mm=edge)[2] <= ref:
        return hi
    if mean_force_per_rev(p, ae_mm=lo, ap_mm=m.ap_mm, fz_mm=fz, k_scale=k, edge_n_mm=edge)[2] >= ref:
        return lo
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if mean_force_per_rev(p, ae_mm=mid, ap_mm=m.ap_mm, fz_mm=fz, k_scale=k, edge_n_mm=edge)[2] < ref:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def move_spindle(sim: SimulatorHost) -> None:
    """The ``spindle_speed`` reaction (see the module docstring)."""
    w = sim.chatter
    m = sim.machine
    structure = sim.scenario.structure
    s = w.settings
    old = m.spindle_rpm
    if structure is None or m.ap_mm <= 0.0 or m.ae_mm <= 0.0:
        sim.log("command", "chatter: no lobes to move the spindle speed by (no structure or no cut)")
        return
    cutting = m.params.cutting

    def cut_at(rpm: float) -> Cut:
        return cut_of(cutting, settled_width_mm(sim, rpm))

    pocket = nearest_stable_speed(structure, cut_at, old, m.ap_mm * 1e-3, s.rpm_min, s.rpm_max,
                                  margin=s.margin)  # fmt: skip
    if pocket is None:
        where = f"[{s.rpm_min:g}, {s.rpm_max:g}] 1/min at {s.margin:g} × a_p = {s.margin * m.ap_mm:.3f} mm"
        sim.log("command", f"chatter: no stable pocket of the lobes in {where}: the speed stays")
        return
    change_spindle(sim, pocket.rpm)
    w.restart()
    refused = f"; refused first: {', '.join(f'{r:.0f}' for r in pocket.refused)}" if pocket.refused else ""
    sim.log("command", f"spindle {old:g} → {pocket.rpm:.0f} 1/min (chatter): the nearest stable pocket of "
                       f"the lobes at {s.margin:g} × a_p = {s.margin * m.ap_mm:.3f} mm, spectral radius "
                       f"{pocket.spectral_radius:.3f}{refused}")  # fmt: skip


def reduce_width(sim: SimulatorHost, tries: int = 4) -> None:
    """The ``width_of_cut`` reaction (see the module docstring): with the structure, the width is
    reduced by ``width_factor`` as often as it takes (at most ``tries`` times) for the
    semi-discretisation to call the cut stable at margin × the present depth."""
    w = sim.chatter
    m = sim.machine
    ae = m.ae_mm
    if ae <= 0.0:
        sim.log("command", "chatter: no cut to reduce the width of")
        return
    s = w.settings
    structure = sim.scenario.structure
    target = s.width_factor * ae
    why = ""
    if structure is not None and m.ap_mm > 0.0:
        cutting = m.params.cutting
        depth = s.margin * m.ap_mm * 1e-3
        for _ in range(tries):
            rho = spectral_radius(structure, cut_of(cutting, target), m.spindle_rpm, depth)
            if rho < 1.0:
                why = f" (the lobes: spectral radius {rho:.3f} at {s.margin:g} × a_p)"
                break
            target *= s.width_factor
        else:
            why = f" (the lobes find no stable width within {tries} reductions)"
    # the steady force with the tool where the narrower cut puts it (the slide relative to the stock)
    slide_um = (target - m.nominal_ae_mm) * 1e3
    force = m.steady_force(slide_um)[2]
    old = sim.tuning.reference_n
    try:
        sim.set_tuning(reference_n=force)
    except TuningError as exc:
        sim.log("command", f"chatter: the reference for a width of cut of {target:.3f} mm is refused ({exc})")
        return
    w.restart()
    sim.log("command", f"reference {old:.2f} → {force:.2f} N (chatter): the width of cut {ae:.3f} → "
                       f"{target:.3f} mm through the slide{why}")  # fmt: skip
