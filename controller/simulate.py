"""Headless simulation: run a scenario as fast as the machine allows and keep every sample."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .adaptive import AdaptiveController
from .metrics import compute_metrics
from .scenario import Scenario, load_scenario
from .simulator import Simulator
from .tuning import field_names

# per-sample arrays of a result, in this order (units in the names; theta is [a1, a2, b0, b1])
FIELDS = ("t_s", "x_mm", "reference_n", "force_n", "ff_n", "ffn_n", "command_um", "slide_um",
          "saturated", "active", "theta_a1", "theta_a2", "theta_b0", "theta_b1", "trace_p", "guard_ok",
          "ap_mm", "nominal_ae_mm", "k_scale", "fz_mm")  # fmt: skip


@dataclass
class SimulationResult:
    """Per-sample arrays (``result.data[name]`` or ``result.name``), the event log (t_s, kind,
    detail) and the configuration that made them."""

    scenario: Scenario
    mode: str
    seed: int
    data: dict[str, np.ndarray]
    events: list[tuple[float, str, str]] = field(default_factory=list)

    def __getattr__(self, name: str) -> np.ndarray:
        data = self.__dict__.get("data", {})
        if name in data:
            return data[name]
        raise AttributeError(name)

    def metrics(self) -> dict[str, Any]:
        return compute_metrics(self)

    def __len__(self) -> int:
        return len(self.data["t_s"])


def simulate(
    scenario: Scenario | str,
    *,
    controller: str | None = None,
    seed: int = 0,
    duration_s: float | None = None,
    **overrides: Any,
) -> SimulationResult:
    """Run ``scenario`` (object, built-in name or TOML path) under ``controller`` ("robust" by
    default, else the scenario's mode) for ``duration_s`` (default: the scenario's). ``overrides`` are
    tunables (``wn_rad_s=60``, ``lam=0.99`` …) applied on top of the scenario's tuning."""
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    unknown = set(overrides) - set(field_names())
    if unknown:
        raise TypeError(f"unknown override '{sorted(unknown)[0]}'; tunables: {', '.join(field_names())}")
    tuning = sc.tuning.replace(**overrides)
    dur = duration_s if duration_s is not None else (sc.duration_s or sc.default_duration_s)
    if not (isinstance(dur, int | float) and 0 < dur <= 3600):
        raise ValueError(f"duration_s must lie in (0, 3600] s, got {dur!r}")
    sim = Simulator(sc, mode=controller or sc.mode, seed=seed, tuning=tuning)
    n = round(dur / sim.ts_s)
    cols: dict[str, list[float]] = {f: [0.0] * n for f in FIELDS}
    c_t, c_x, c_ref, c_f = cols["t_s"], cols["x_mm"], cols["reference_n"], cols["force_n"]
    c_ff, c_ffn, c_u, c_y = cols["ff_n"], cols["ffn_n"], cols["command_um"], cols["slide_um"]
    c_sat, c_act = cols["saturated"], cols["active"]
    c_a1, c_a2, c_b0, c_b1 = cols["theta_a1"], cols["theta_a2"], cols["theta_b0"], cols["theta_b1"]
    c_tr, c_g = cols["trace_p"], cols["guard_ok"]
    c_ap, c_ae, c_k, c_fz = cols["ap_mm"], cols["nominal_ae_mm"], cols["k_scale"], cols["fz_mm"]
    m = sim.machine
    guide = m.guide
    for i in range(n):
        sim.step()
        ctrl = sim.controller
        c_t[i] = sim.t_s
        c_x[i] = m.x_mm
        c_ref[i] = sim.tuning.reference_n
        c_f[i] = sim.force_n
        c_ff[i] = m.ff_n
        c_ffn[i] = m.ffn_n
        c_u[i] = sim.command_um
        c_y[i] = guide.position_um
        c_sat[i] = sim.saturated
        seg = m._seg
        x = m.x_mm
        c_ap[i] = seg.ap0 + seg.ap1 * x
        c_ae[i] = m.ae0_mm + seg.off0 + seg.off1 * x
        c_k[i] = seg.k_scale
        c_fz[i] = m.fz_mm
        if isinstance(ctrl, AdaptiveController):
            c_act[i] = ctrl.active
            th = ctrl.estimators[ctrl.active].theta
            c_a1[i], c_a2[i], c_b0[i], c_b1[i] = th
            c_tr[i] = ctrl.estimators[ctrl.active].trace_p()
            c_g[i] = ctrl.guard_ok
        else:
            c_a1[i] = c_a2[i] = c_b0[i] = c_b1[i] = c_tr[i] = math.nan
            c_act[i] = -1
            c_g[i] = True
    data = {f: np.asarray(cols[f], dtype=float) for f in FIELDS}
    data["saturated"] = data["saturated"].astype(bool)
    data["guard_ok"] = data["guard_ok"].astype(bool)
    data["active"] = data["active"].astype(int)
    return SimulationResult(sc, sim.mode, seed, data, list(sim.events))
