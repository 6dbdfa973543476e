"""Figures of merit of a run, from its per-sample arrays."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..plant.cutting import mean_force_per_rev
from .step_response import centred_mean, rms

if TYPE_CHECKING:
    from ..run.scenario import Scenario

SMOOTH_S = 0.01  # the smoothed force for overshoot and settling: a further 10 ms centred mean


def reachable_band(sc: Scenario, d: Mapping[str, np.ndarray],
                   every: int = 25) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """(index, min_n, max_n): steady force range over the travel of scenario ``sc``, from the force model,
    every N-th sample of the per-sample arrays ``d`` (the workpiece, operating point and travel as they
    were at that sample: ``nominal_ae_mm``, ``ap_mm``, ``fz_mm``, ``k_scale``)."""
    cut = sc.machine.cutting
    travel = sc.tuning.travel_um
    idx = np.arange(0, len(d["t_s"]), every)
    lo = np.empty(len(idx))
    hi = np.empty(len(idx))
    # the radial range: the slide's travel around the axis (slide mode: the axis on the path), never
    # beyond the planned contour + allowance
    reach_um = travel if sc.coordination.mode == "slide" else travel + sc.machine.axis.travel_um
    allowance = sc.coordination.allowance_um
    base = np.linspace(-1.0, 1.0, 9)
    # the inputs of each evaluated sample; a band is computed once per distinct input (keyed by the bits
    # of the values: they stay constant along most of a path)
    names = ("planned_um", "nominal_ae_mm", "ap_mm", "fz_mm", "k_scale")
    inputs = np.column_stack([np.asarray(d[c], dtype=float)[idx] for c in names])
    bands: dict[bytes, tuple[float, float]] = {}
    for j, row in enumerate(inputs):
        key = row.tobytes()
        band = bands.get(key)
        if band is None:
            p, ae, ap, fz, k = row
            top = min(p + reach_um, p + allowance)
            ys = np.unique(np.clip(p + base * reach_um, None, top)) * 1e-3
            vals = [mean_force_per_rev(cut, ae_mm=ae + y, ap_mm=ap, fz_mm=fz, k_scale=k)[2] for y in ys]
            band = bands[key] = (min(vals), max(vals))
        lo[j], hi[j] = band
    return idx, lo, hi


def compute_metrics(sc: Scenario, d: Mapping[str, np.ndarray], *, controller: str,
                    seed: int) -> dict[str, Any]:  # fmt: skip
    """Figures of merit of the per-sample arrays ``d`` of a run of scenario ``sc``: RMS error after the
    transient (and after the step), step peak deviation %, overshoot %, 2 % and 5 % settling time of the
    smoothed force, fraction of time saturated, mean force, reachability; in the steady window (from
    steady_s): RMS error, saturated fraction, mean slide position; the largest axis offset, overcut and
    stock left at the tool."""
    t = d["t_s"]
    f = d["force_n"]
    ref = d["reference_n"]
    err = f - ref
    ts = sc.machine.ts_s
    after = force_controlled(d, sc.metrics.transient_s)
    finite = np.isfinite(f)
    out: dict[str, Any] = {
        "scenario": sc.name,
        "controller": controller,
        "seed": seed,
        "duration_s": float(t[-1]) if len(t) else 0.0,
        "rms_error_n": rms(err[after & finite]),
        "mean_force_n": float(np.mean(f[after & finite])) if np.any(after & finite) else math.nan,
        "max_abs_error_n": float(np.max(np.abs(err[after & finite]))) if np.any(after & finite) else math.nan,
        "saturated_fraction": float(np.mean(d["saturated"])),
        "max_abs_command_um": float(np.max(np.abs(d["command_um"]))),
        "nonfinite_force_samples": int(np.sum(~finite)),
    }
    # step: first sample at or past step_x_mm (path position)
    step_x = sc.metrics.step_x_mm
    if step_x is not None and np.any(d["x_mm"] >= step_x):
        i0 = int(np.argmax(d["x_mm"] >= step_x))
        post = np.zeros(len(t), dtype=bool)
        post[i0:] = True
        r0 = ref[i0]
        out["step_t_s"] = float(t[i0])
        out["post_step_rms_error_n"] = rms(err[post & finite])
        out["step_peak_deviation_pct"] = (
            float(np.max(np.abs(err[post & finite])) / r0 * 100.0) if r0 > 0 else math.nan
        )
    else:
        i0 = len(t)
        out["step_t_s"] = None
        out["post_step_rms_error_n"] = None
        out["step_peak_deviation_pct"] = None
    # approach from the start to the reference: overshoot and settling on the smoothed force
    fs = centred_mean(np.where(finite, f, np.nan), max(1, round(SMOOTH_S / ts)))
    seg = slice(0, i0)
    f0 = f[0]
    r = ref[0]
    span = r - f0
    if i0 > 1 and abs(span) > 1e-9:
        over = (fs[seg] - r) / span
        out["overshoot_pct"] = float(max(0.0, np.nanmax(over)) * 100.0)
    else:
        out["overshoot_pct"] = None
    for pct in (2, 5):
        out[f"settling_{pct}pct_s"] = _settling(t[seg], fs[seg], ref[seg], pct / 100.0)
    steady_s = sc.metrics.steady_s if sc.metrics.steady_s is not None else sc.metrics.transient_s
    steady = force_controlled(d, steady_s) & finite
    out["steady_s"] = steady_s
    out["steady_rms_error_n"] = rms(err[steady])
    out["steady_saturated_fraction"] = float(np.mean(d["saturated"][steady])) if np.any(steady) else math.nan
    out["steady_slide_mean_um"] = float(np.mean(d["slide_um"][steady])) if np.any(steady) else math.nan
    out["max_axis_um"] = float(np.max(np.abs(d["axis_um"])))
    dev = d["deviation_um"]
    out["max_overcut_um"] = float(max(0.0, np.max(dev)))
    out["max_stock_um"] = float(max(0.0, -np.min(dev)))
    idx, lo, hi = reachable_band(sc, d)
    refs = ref[idx]
    ok = (refs >= lo) & (refs <= hi)
    consider = t[idx] >= sc.metrics.transient_s
    if not np.any(consider):
        consider = np.ones(len(idx), dtype=bool)
    out["reachable"] = bool(np.all(ok[consider]))
    out["reachable_fraction"] = float(np.mean(ok[consider]))
    out["reachable_max_n"] = float(np.min(hi[consider]))
    return out


def force_controlled(d: Mapping[str, np.ndarray], transient_s: float) -> np.ndarray:
    """The samples the force error is judged on: not in a repeat pass (position control along the plan,
    channel ``repeating``), and ``transient_s`` or more after the force loop took the tool (machine time
    ≥ transient_s in the first stretch, as ever; after a repeat pass, from its end). A run without that
    channel has no repeat pass."""
    t = d["t_s"]
    n = len(t)
    rep = np.asarray(d["repeating"], dtype=bool) if "repeating" in d else np.zeros(n, dtype=bool)
    first = np.zeros(n, dtype=int)  # the first sample of the present stretch (0: the run's first)
    ends = np.flatnonzero(rep[:-1] & ~rep[1:]) + 1
    first[ends] = ends
    first = np.maximum.accumulate(first)
    since = t - np.where(first == 0, 0.0, t[first])
    mask: np.ndarray = ~rep & (since >= transient_s)
    return mask


def _settling(t: np.ndarray, fs: np.ndarray, ref: np.ndarray, tol: float) -> float | None:
    """First time after which the smoothed force stays within ±tol·F_ref (None: never settles)."""
    if len(t) == 0:
        return None
    outside = ~(np.abs(fs - ref) <= tol * np.abs(ref))
    if not outside.any():
        return 0.0
    last = int(np.nonzero(outside)[0][-1])
    return None if last >= len(t) - 1 else float(t[last + 1])
