"""The wear monitor on a simulator (:mod:`controller.process.wear_monitor`): what a revolution's evaluation
reports becomes events and alarms — the learned reference and a step that is not wear are logged, the
wear warning (``tool_wear_warning``, reaction ``message``) and the wear alarm (``tool_wear``, the
scenario's ``alarm_reaction``) are latched in the alarm book and reacted to like every other alarm
(:mod:`controller.run.reactions`). Forces in N, lengths in mm, growth in %."""

# mypyc: compiled (the per-sample path; setup.py)

from __future__ import annotations

from ..process.tool_record import ToolRecord, ToolRecordError
from ..process.wear_monitor import ALARM, LEARNED, STEP, WARNING
from ..supervision.overload import Alarm
from .host import SimulatorHost
from .reactions import raise_alarm


def wear_tick(sim: SimulatorHost) -> None:
    """A spindle revolution is complete: evaluate it, log and raise what it reached."""
    wm = sim.wear
    out = wm.evaluate(sim.machine, bool(sim.detectors.active))
    if not out:
        return
    t_s = sim.t_s
    if out & LEARNED:
        sim.log("wear", f"tool {wm.tool}: first cut learned over {wm._learn_n} revolutions: "
                        f"F {wm.ref_force_n:.3f} N at a_e {wm.ref_ae_mm:.4g} mm, a_p {wm.ref_ap_mm:.4g} mm, "
                        f"f_z {wm.ref_fz_mm:.4g} mm (edge ΔK_te {wm.ref_dkte_n_mm:+.2f}, ΔK_re "
                        f"{wm.ref_dkre_n_mm:+.2f} N/mm)")  # fmt: skip
    if out & STEP:
        sim.log("wear_step", f"tool {wm.tool}: a revolution {wm.rev_growth_pct:+.1f} % against the "
                             f"smoothed {wm.growth_pct:+.1f} %: a step, not wear (not counted)")  # fmt: skip
    where = f"at {wm.cut_length_mm:.1f} mm of cut"
    if out & WARNING:
        raise_alarm(sim, Alarm("tool_wear_warning", f"tool {wm.tool} worn: force +{wm.growth_pct:.1f} % "
                                                    f"≥ warning {wm.warning_pct:g} % {where}; reaction: "
                                                    "message", t_s, "message"))  # fmt: skip
    if out & ALARM:
        reaction = wm.params.alarm_reaction
        raise_alarm(sim, Alarm("tool_wear", f"tool {wm.tool} worn out: force +{wm.growth_pct:.1f} % ≥ "
                                            f"alarm {wm.alarm_pct:g} % {where}; reaction: {reaction}",
                               t_s, reaction))  # fmt: skip


def use_tool_record(sim: SimulatorHost, record: ToolRecord) -> None:
    """Start the wear monitor from ``record`` (its reference, its cut length) at every reset, and now: a
    run not started yet starts from it, one under way adopts it (its cut so far counted on top).
    ToolRecordError when the record is of another tool."""
    if record.tool != sim.wear.tool:
        raise ToolRecordError(f"tool = {record.tool!r} is not allowed: the run's tool is {sim.wear.tool!r}")
    sim.wear_start = record
    if sim.k == 0:
        sim.wear.reset(record)
    else:
        sim.wear.adopt(record)
    sim.log(
        "wear",
        f"tool {record.tool}: from its record ({record.cut_length_mm:.1f} mm cut, "
        + ("learned" if record.reference is not None else "not yet learned")
        + ")",
    )
