"""The state of a simulator as one dict (docs/api.md "state", without the live loop's health, run state
and alarms) and the introspection behind it: the mode's label and the analysis of the loop in use.
Units as in the channels (controller.channels): forces in N, positions in µm, gains in N/µm, time in s."""

from __future__ import annotations

import math
from typing import Any

from ..analysis.loop_analysis import loop_analysis
from ..control.interface import ForceController
from ..control.tuning import MODE_LABELS, ranges
from ..plant.machine import Machine
from ..plant.magnetic_guide import MagnetPairGuide
from ..supervision.alarms import CHATTER
from .host import SimulatorHost
from .reach import reach_limit, reachable_range
from .reactions import recovery
from .registry import controller_label, is_builtin, params_of, unused_tunables
from .repeats import repeat_blocks


def mode_label(sim: SimulatorHost) -> str:
    """What the controller in use is, for the operator (a retract says how to leave it)."""
    if sim.retracted:
        return (f"off: retracted to {-sim.tuning.travel_um:+.0f} µm after an alarm; acknowledge it, "
                "then resume with a controller")  # fmt: skip
    if sim.mode == "robust" and sim.tuning.known_plant:
        label = MODE_LABELS["robust known-plant"]
        return label + (" (integral action)" if sim.tuning.integral else "")
    return controller_label(sim.mode)


def active_conditions(sim: SimulatorHost) -> set[str]:
    """The detector conditions present now: the fault detectors' and chatter while it is detected."""
    active = set(sim.detectors.active)
    if sim.chatter.detected:
        active.add(CHATTER)
    return active


def analyse_loop(controller: ForceController, ts_s: float, **kw: Any) -> dict[str, Any] | None:
    """:func:`controller.analysis.loop_analysis.loop_analysis` of the design ``controller`` uses, its
    active estimate as plant (None: a model-free mode)."""
    polys = controller.loop_polys()
    if polys is None:
        return None
    a, b, r, s, t, tf = polys
    return loop_analysis(a, b, r, s, t, ts_s, tf=tf, **kw)


def guide_state(m: Machine) -> dict[str, Any]:
    """The guide's model and, for the magnetic one, its coil currents (A), the amplifier's current limit,
    the bias and the loop's static stiffness (N/µm); None for the linear guide's (it has no coils)."""
    p = m.params.guide
    g = m.guide
    if not isinstance(g, MagnetPairGuide):
        return {"model": p.model, "coil_plus_a": None, "coil_minus_a": None, "bias_current_a": None,
                "max_current_a": None, "stiffness_n_per_um": None}  # fmt: skip
    return {"model": p.model, "coil_plus_a": g.coil_plus_a, "coil_minus_a": g.coil_minus_a,
            "bias_current_a": p.bias_current_a, "max_current_a": p.max_current_a,
            "stiffness_n_per_um": g.loop.stiffness_n_m * 1e-6}  # fmt: skip


def state_snapshot(sim: SimulatorHost) -> dict[str, Any]:
    """The state as docs/api.md describes it (without the live loop's health, run state, alarms)."""
    m = sim.machine
    ctrl = sim.controller
    travel = sim.tuning.travel_um
    axis_travel = sim.scenario.machine.axis.travel_um
    lo, hi = m.reachable_range(travel)  # the slide's travel alone, around the nominal path
    # what the coordination allows (the live loop's telemetry too)
    c_lo, c_hi = reachable_range(m, sim.monitor.planned_um, sim.coordination, travel, axis_travel)
    ref = sim.tuning.reference_n
    snap: dict[str, Any] = {
        "seq": sim.k, "t_s": sim.t_s, "x_mm": m.x_mm,
        "reference_n": ref, "force_n": sim.force_n, "ff_n": m.ff_n, "ffn_n": m.ffn_n,
        "command_um": sim.command_um, "slide_um": m.slide_um, "saturated": sim.saturated,
        "travel_um": travel, "air_gap_um": m.params.guide.air_gap_um, "guide": guide_state(m),
        "ap_mm": m.ap_mm, "ae_mm": m.ae_mm, "spindle_rpm": m.spindle_rpm, "feed_mm_s": m.feed_mm_s,
        "mode": sim.mode, "mode_label": mode_label(sim),
        "tuning": sim.tuning.as_dict(), "tuning_ranges": ranges(),
        "unused_tunables": unused_tunables(sim.mode, sim.tuning),
        # the running controller's own tunables (a plugin's; the built-ins read only the tuning above)
        "controller_tuning": {} if is_builtin(sim.mode) else params_of(sim.mode, sim.params),
        "reachable": {"min_n": c_lo, "max_n": c_hi, "ok": c_lo <= ref <= c_hi,
                      "limit": reach_limit(sim.coordination, travel, axis_travel)},
        "scenario": sim.scenario.name, "seed": sim.seed,
        "faults": m.faults.names() + (["stuck"] if m.guide.stuck else []),
        # what the detectors see (not the injected truth in "faults") and the alarms
        "faults_detected": sorted(sim.detectors.active),
        "alarms": sim.alarm_book.views(active_conditions(sim)),
        "feed_hold": sim._feed_held is not None, "retracted": sim.retracted,
        "recovery": recovery(sim),
        # the hybrid axis: axis offset and its command, total radial position and its command,
        # the produced-minus-planned deviation at the tool, the NC block
        "axis_um": m.axis_um, "axis_command_um": m.axis_command_um, "radial_um": m.radial_um,
        "radial_command_um": sim.radial_command_um, "planned_um": sim.monitor.planned_um,
        "deviation_um": sim.monitor.deviation_um, "feed_override": sim._override,
        "coordination": sim.coordination.as_dict(), "allowance_limited": sim.allowance_limited,
        "radial_limits_um": [sim.coordinator.lo_um, sim.coordinator.hi_um],
        "reachable_slide": {"min_n": lo, "max_n": hi, "ok": lo <= ref <= hi, "limit": "travel"},
        "nc_block": sim.monitor.numbers[sim.monitor.block] if sim.monitor.block >= 0 else None,
        "repeating": sim.repeat_pass.active,
        "repeat_blocks": repeat_blocks(sim),
    }  # fmt: skip
    snap["chatter"] = {"detect": sim.chatter.on, "detected": sim.chatter.detected,
                       "reaction": sim.chatter.reaction}  # fmt: skip
    # the tool point's vibration, also towards the material (+Y in up milling, −Y in down milling)
    side = 1.0 if m.params.cutting.up_milling else -1.0
    snap["vibration"] = {"structure": m.vibration is not None, "x_um": m.vibration_x_um,
                         "y_um": m.vibration_y_um,
                         "towards_material_um": side * m.vibration_y_um}  # fmt: skip
    snap["teach"] = {"teaching": sim.teach.left > 0, "taught_reference_n": sim.taught_reference_n,
                     "tool": sim.scenario.tool, "material": sim.scenario.material,
                     "start_model": None if sim.start_model is None else sim.start_model.as_dict(),
                     }  # fmt: skip
    snap["wear"] = sim.wear.state()
    model_wn, true_wn = sim.wn_gains.at_wn(m, ctrl, sim.tuning.wn_rad_s)
    rej = ctrl.rejections
    snap["estimate"] = {
        "model_gain_wn_n_per_um": model_wn, "true_gain_wn_n_per_um": true_wn,
        "ratio": model_wn / true_wn if true_wn > 0 else math.nan,
        "rejections": rej, "rejections_per_s": rej / sim.t_s if sim.t_s > 0 else 0.0,
    }  # fmt: skip
    snap.update(ctrl.estimates())
    return snap
