"""The per-sample recording of a headless run: steps a Simulator and keeps one value per channel and
sample (the loop behind :func:`controller.simulate`). :func:`fill` is the one computation of a sample's
channel values; the live loop calls it too."""

from __future__ import annotations

import math

from .adaptive import AdaptiveController
from .channels import FIELDS, NO_ESTIMATOR
from .gain_adaptive import GainAdaptiveController
from .simulator import Simulator

N_CHANNELS = len(FIELDS)


def fill(sim: Simulator, out: list[float], at: int) -> None:
    """Write the channel values of ``sim``'s present sample into ``out[at : at + N_CHANNELS]``, in the
    order of :data:`controller.channels.CHANNELS`. Booleans are 0.0/1.0; without an estimator ``active``
    is NO_ESTIMATOR, θ and trace P are NaN, ``guard_ok`` is 1.0 and ``rejections`` 0. The known-plant
    controller's θ = [ĝ, ĉ] goes to ``theta_a1``, ``theta_a2`` (``theta_b0``, ``theta_b1`` NaN)."""
    m = sim.machine
    ctrl = sim.controller
    out[at] = sim.t_s
    out[at + 1] = m.x_mm
    out[at + 2] = sim.reference_n
    out[at + 3] = sim.force_n
    out[at + 4] = m.ff_n
    out[at + 5] = m.ffn_n
    out[at + 6] = sim.command_um
    out[at + 7] = m.guide.position_um
    out[at + 8] = 1.0 if sim.saturated else 0.0
    if isinstance(ctrl, AdaptiveController):
        est = ctrl.estimators[ctrl.active]
        th = est.theta
        out[at + 9] = float(ctrl.active)
        out[at + 10] = th[0]
        out[at + 11] = th[1]
        out[at + 12] = th[2]
        out[at + 13] = th[3]
        out[at + 14] = est.trace_p()
        out[at + 15] = 1.0 if ctrl.guard_ok else 0.0
        out[at + 22] = float(ctrl.rejections)
    elif isinstance(ctrl, GainAdaptiveController):
        out[at + 9] = 0.0
        out[at + 10] = ctrl.g
        out[at + 11] = ctrl.c
        out[at + 12] = out[at + 13] = math.nan
        out[at + 14] = ctrl.p00 + ctrl.p11
        out[at + 15] = 1.0 if ctrl.guard_ok else 0.0
        out[at + 22] = float(ctrl.rejections)
    else:
        out[at + 9] = float(NO_ESTIMATOR)
        out[at + 10] = out[at + 11] = out[at + 12] = out[at + 13] = out[at + 14] = math.nan
        out[at + 15] = 1.0
        out[at + 22] = 0.0
    out[at + 16] = m.ap_mm
    out[at + 17] = m.nominal_ae_mm
    out[at + 18] = m.k_scale
    out[at + 19] = m.fz_mm
    out[at + 20], out[at + 21] = sim.held_gains_at_wn()
    out[at + 23] = m.axis.position_um
    out[at + 24] = m.axis.command_um
    out[at + 25] = m.radial_um
    out[at + 26] = sim.radial_command_um
    mon = sim.monitor
    out[at + 27] = mon.planned_um
    out[at + 28] = mon.deviation_um
    out[at + 29] = sim.feed_override


def record(sim: Simulator, n: int) -> dict[str, list[float]]:
    """Step ``sim`` n times; returns a column (list of n floats) per name of FIELDS, stored as floats
    (booleans 0.0/1.0, ``active`` a whole number) for the caller to cast."""
    width = N_CHANNELS
    flat: list[float] = [0.0] * (n * width)
    for i in range(n):
        sim.step()
        fill(sim, flat, i * width)
    return {name: flat[j::width] for j, name in enumerate(FIELDS)}
