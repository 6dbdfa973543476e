"""The per-sample recording of a headless run: steps a Simulator and keeps one value per field and
sample (the loop behind :func:`controller.simulate`)."""

from __future__ import annotations

import math

from .adaptive import AdaptiveController
from .simulator import Simulator

# per-sample arrays of a result, in this order (units in the names; theta is [a1, a2, b0, b1])
FIELDS = ("t_s", "x_mm", "reference_n", "force_n", "ff_n", "ffn_n", "command_um", "slide_um",
          "saturated", "active", "theta_a1", "theta_a2", "theta_b0", "theta_b1", "trace_p", "guard_ok",
          "ap_mm", "nominal_ae_mm", "k_scale", "fz_mm",
          # the hybrid axis: Y axis offset and its command, total radial tool position (axis + slide,
          # interval mean) and the force controller's command of it, the planned radial position of the
          # NC block, produced surface − planned at the tool, feed override (fraction)
          "axis_um", "axis_command_um", "radial_um", "radial_command_um", "planned_um", "deviation_um",
          "feed_override")  # fmt: skip


def record(sim: Simulator, n: int) -> dict[str, list[float]]:
    """Step ``sim`` n times; returns a column (list of n floats) per name of FIELDS. Booleans and the
    active estimator index are stored as floats (−1: no estimator) for the caller to cast."""
    cols: dict[str, list[float]] = {f: [0.0] * n for f in FIELDS}
    c_t, c_x, c_ref, c_f = cols["t_s"], cols["x_mm"], cols["reference_n"], cols["force_n"]
    c_ff, c_ffn, c_u, c_y = cols["ff_n"], cols["ffn_n"], cols["command_um"], cols["slide_um"]
    c_sat, c_act = cols["saturated"], cols["active"]
    c_a1, c_a2, c_b0, c_b1 = cols["theta_a1"], cols["theta_a2"], cols["theta_b0"], cols["theta_b1"]
    c_tr, c_g = cols["trace_p"], cols["guard_ok"]
    c_ap, c_ae, c_k, c_fz = cols["ap_mm"], cols["nominal_ae_mm"], cols["k_scale"], cols["fz_mm"]
    c_ax, c_axc = cols["axis_um"], cols["axis_command_um"]
    c_r, c_rc = cols["radial_um"], cols["radial_command_um"]
    c_pl, c_dev, c_fo = cols["planned_um"], cols["deviation_um"], cols["feed_override"]
    m = sim.machine
    axis = m.axis
    mon = sim.monitor
    guide = m.guide
    for i in range(n):
        sim.step()
        ctrl = sim.controller
        c_t[i] = sim.t_s
        c_x[i] = m.x_mm
        c_ref[i] = sim.reference_n
        c_f[i] = sim.force_n
        c_ff[i] = m.ff_n
        c_ffn[i] = m.ffn_n
        c_u[i] = sim.command_um
        c_y[i] = guide.position_um
        c_sat[i] = 1.0 if sim.saturated else 0.0
        c_ap[i] = m.ap_mm
        c_ae[i] = m.nominal_ae_mm
        c_k[i] = m.k_scale
        c_fz[i] = m.fz_mm
        c_ax[i] = axis.position_um
        c_axc[i] = axis.command_um
        c_r[i] = m.radial_um
        c_rc[i] = sim.radial_command_um
        c_pl[i] = mon.planned_um
        c_dev[i] = mon.deviation_um
        c_fo[i] = sim.feed_override
        if isinstance(ctrl, AdaptiveController):
            est = ctrl.estimators[ctrl.active]
            th = est.theta
            c_act[i] = ctrl.active
            c_a1[i] = th[0]
            c_a2[i] = th[1]
            c_b0[i] = th[2]
            c_b1[i] = th[3]
            c_tr[i] = est.trace_p()
            c_g[i] = 1.0 if ctrl.guard_ok else 0.0
        else:
            c_a1[i] = c_a2[i] = c_b0[i] = c_b1[i] = c_tr[i] = math.nan
            c_act[i] = -1.0
            c_g[i] = 1.0
    return cols
