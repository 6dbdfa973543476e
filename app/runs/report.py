"""Reports of recorded runs: PNG plots side by side (one column per run) and a metrics table.

``millforce report RUN [RUN ...] --out DIR`` writes

- ``force.png``     force F (mean per revolution) vs the reference, with the band reachable over ±travel
- ``slide.png``     slide command and position (µm) with the ±travel limits
- ``estimates.png`` the active estimate θ = [a1, a2, b0, b1] (two rows: a, b; the known-plant loop's
                    gain ĝ and offset ĉ)
- ``trace_p.png``   trace of the active covariance P (log scale)
- ``loop.png``      the design in use at the end of each run (``loop.json``): open-loop Bode plot with the
                    gain and phase margins, and the set-point step response the design promises
- ``spectrum.png``, ``lobes.png``   the force spectrum of each run's last whole revolutions and, where
                    the scenario has modes, the stability lobes with the run's operating points
                    (app/runs/report_physics.py)

Every axis label carries its unit; the magnitude axis of the loop's Bode plot shows what is informative
(down to 60 dB below the crossover, or to the gain margin's crossing), not the design's deep notches.
- ``metrics.csv``, ``metrics.md``, ``metrics.html``   one column per run (with the loop's margins and
                    peak sensitivity)
- ``blocks.csv``, ``blocks.md``   the NC program's blocks of each run as it ended
                    (:mod:`app.runs.report_blocks`: x range, planned feed and radial position, status,
                    stock left and overcut), also in ``metrics.html``

Runs are compared the way the paper's Fig. 7/8 compare controlled and uncontrolled cuts: same axes
limits across the columns, so one glance shows which controller holds the reference.
"""

from __future__ import annotations

import csv
import html
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from app.runs.report_blocks import blocks_html, write_blocks
from app.runs.report_physics import write_physics
from app.runs.store import RecordedRun, RunStore, read_run_folder
from controller.analysis.plotting import Band, draw, label_column, new_figure, y_labels
from controller.control.tuning import canonical

COLUMN_W_IN = 4.2
ROW_H_IN = 2.6
DPI = 110
TABLE_METRICS = ("scenario", "controller", "seed", "duration_s", "rms_error_n", "post_step_rms_error_n",
                 "step_peak_deviation_pct", "overshoot_pct", "settling_2pct_s", "settling_5pct_s",
                 "max_abs_error_n", "mean_force_n", "saturated_fraction", "max_abs_command_um",
                 "reachable", "reachable_fraction", "reachable_max_n", "nonfinite_force_samples")  # fmt: skip


def load_runs(refs: Sequence[str], runs_root: str | Path | None = None) -> list[RecordedRun]:
    """Runs by id, unique id prefix or ``latest`` (in the runs directory), or by path to a run folder."""
    store = RunStore(runs_root)
    out = []
    for r in refs:
        p = Path(r)
        if (p / "config.json").is_file():
            out.append(read_run_folder(p))
        else:
            out.append(store.read(store.resolve(r)))
    return out


def run_title(run: RecordedRun) -> str:
    c = run.config
    return f"{c.get('scenario', '?')} · {c.get('controller', '?')} · seed {c.get('seed', '?')}"


def reach_band(run: RecordedRun) -> Band | None:
    """(t_s, min_n, max_n) of the force reachable over ±travel: recorded columns (live runs) if present,
    else recomputed from the force model (controller.analysis.metrics.reachable_band) when the scenario is
    known."""
    d = run.data
    if "reach_min_n" in d and "reach_max_n" in d:
        return d["t_s"], d["reach_min_n"], d["reach_max_n"]
    needed = ("nominal_ae_mm", "ap_mm", "fz_mm", "k_scale")
    if not all(k in d for k in needed) or not len(run):
        return None
    try:
        from controller import load_scenario, scenario_from_dict
        from controller.analysis.metrics import reachable_band

        c = run.config
        sd = c.get("scenario_dict")
        sc = scenario_from_dict(sd, name=c.get("scenario")) if sd else load_scenario(c["scenario"])
        if isinstance(c.get("tuning"), dict):
            given = canonical(c["tuning"])  # a run recorded before a tunable was renamed
            sc = sc.with_tuning(**{k: v for k, v in given.items() if k in sc.tuning.as_dict()})
        every = max(25, len(run) // 2000)
        idx, lo, hi = reachable_band(sc, d, every=every)
        return d["t_s"][idx], lo, hi
    except Exception:  # an unknown or changed scenario just means no band on the plot
        return None


# name → (title, panels of controller.analysis.plotting, top to bottom); one PNG each, one column per run
FIGURES: dict[str, tuple[str, tuple[str, ...]]] = {
    "force": ("Cutting force F (mean per revolution) vs reference", ("force",)),
    "slide": ("Slide: command u and position y (+ towards the material)", ("slide",)),
    "axis": ("Hybrid axis: slide, Y axis and the tool; deviation from the plan", ("axis",)),
    "estimates": (
        "Active estimate θ: [a1, a2, b0, b1] (ARX) or [ĝ, ĉ] (known plant)",
        ("theta_a", "theta_b"),
    ),
    "trace_p": ("Trace of the active covariance P", ("trace_p",)),
}


def runs_figure(runs: Sequence[RecordedRun], name: str) -> Any:
    """Figure ``name`` of :data:`FIGURES` for ``runs`` side by side, axes shared across the columns;
    the matplotlib Figure."""
    title, panels = FIGURES[name]
    fig, axes = new_figure(len(panels), len(runs), width_in=COLUMN_W_IN, row_height_in=ROW_H_IN, title=title)
    first_labels = y_labels(runs[0].data) if runs else {}
    for j, run in enumerate(runs):
        col = list(axes[:, j])
        travel = float((run.config.get("tuning") or {}).get("travel_um", 200.0))
        band = reach_band(run) if "force" in panels else None
        draw(col, run.data, panels, band=band, travel_um=travel, mode=str(run.config.get("controller")))
        # a column whose estimator has other units than the first column's says so
        label_column(col, panels, run_title(run), first=j == 0 or y_labels(run.data) != first_labels,
                     data=run.data)  # fmt: skip
    return fig


def metrics_table(runs: Sequence[RecordedRun]) -> tuple[list[str], list[list[Any]]]:
    """(header, rows): one row per metric, one column per run (id)."""
    keys = list(TABLE_METRICS)
    for r in runs:  # keep metrics a future core adds, after the known ones
        keys += [k for k in r.metrics if k not in keys]
    header = ["metric", *[r.info.id for r in runs]]
    rows = [[k, *[r.metrics.get(k, r.config.get(k)) for r in runs]] for k in keys]
    quality = [estimate_quality(r) for r in runs]
    rows += [[k, *[q[k] for q in quality]] for k in ESTIMATE_QUALITY]
    loops = [loop_analysis_of(r) for r in runs]
    rows += [[k, *[None if an is None else an[k] for an in loops]] for k in LOOP_FIGURES]
    return header, rows


ESTIMATE_QUALITY = ("model_over_true_gain_wn", "guard_rejections_per_s")
LOOP_FIGURES = ("gain_margin", "gain_margin_w_rad_s", "phase_margin_deg", "phase_margin_w_rad_s",
                "sensitivity_peak")  # fmt: skip


def loop_analysis_of(run: RecordedRun) -> dict[str, Any] | None:
    """controller.analysis.loop_analysis of the design the run ended with (its ``loop.json``); None without
    one."""
    from controller.analysis.loop_analysis import loop_of_record

    if not run.loop:
        return None
    try:
        return loop_of_record(run.loop)
    except (KeyError, TypeError, ValueError):  # a damaged or foreign loop.json: no analysis, the rest stays
        return None


def loop_figure(runs: Sequence[RecordedRun]) -> Any:
    """Open-loop magnitude (dB) and phase (°) against frequency with the margins marked, and the promised
    set-point step, one column per run; the matplotlib Figure."""
    from matplotlib.figure import Figure  # type: ignore[import-not-found, unused-ignore]

    fig = Figure(figsize=(COLUMN_W_IN * len(runs), ROW_H_IN * 3 + 0.6), layout="constrained")
    axes = fig.subplots(3, len(runs), sharey="row", squeeze=False)
    fig.suptitle("The design in use at the end of the run: open loop L = B·S/(A·R) and the promised step")
    for j, run in enumerate(runs):
        mag_ax, ph_ax, step_ax = axes[:, j]
        mag_ax.set_title(run_title(run), fontsize=9)
        an = loop_analysis_of(run)
        if an is None:
            for ax in (mag_ax, ph_ax, step_ax):
                ax.text(0.5, 0.5, f"no model\n(mode {run.config.get('controller')})", ha="center",
                        va="center", transform=ax.transAxes, color="0.4")  # fmt: skip
            continue
        w = an["w_rad_s"]
        with np.errstate(divide="ignore"):
            mag_db = 20.0 * np.log10(an["open_loop_mag"])
        mag_ax.semilogx(w, mag_db, lw=1, gid="open_loop_mag_db")
        mag_ax.set_ylim(*magnitude_limits_db(mag_db, an["gain_margin"]))
        mag_ax.axhline(0.0, color="0.6", lw=0.6)
        ph_ax.semilogx(w, an["open_loop_phase_deg"], lw=1)
        ph_ax.axhline(-180.0, color="0.6", lw=0.6)
        if np.isfinite(an["phase_margin_w_rad_s"]):
            for ax in (mag_ax, ph_ax):
                ax.axvline(an["phase_margin_w_rad_s"], color="tab:green", lw=0.6, ls="--")
        if np.isfinite(an["gain_margin_w_rad_s"]):
            for ax in (mag_ax, ph_ax):
                ax.axvline(an["gain_margin_w_rad_s"], color="tab:red", lw=0.6, ls="--")
        note = margins_note(an)
        mag_ax.text(0.02, 0.04, note, transform=mag_ax.transAxes, fontsize=7)
        step_ax.plot(an["step_t_s"] * 1e3, an["step"], lw=1)
        step_ax.axhline(1.0, color="0.6", lw=0.6)
        ph_ax.set_xlabel("ω (rad/s)")
        step_ax.set_xlabel("t (ms)")
        if j == 0:
            mag_ax.set_ylabel("|L| (dB)")
            ph_ax.set_ylabel("∠L (°)")
            step_ax.set_ylabel("F / F_ref step (1)")
    return fig


MAG_SPAN_DB = 60.0  # the Bode magnitude shows at most this far below 0 dB (unless the margin lies lower)


def magnitude_limits_db(mag_db: np.ndarray, gain_margin: float) -> tuple[float, float]:
    """(bottom, top) of the magnitude axis (dB): the curve's top plus 5 dB, and its bottom, but not
    below −MAG_SPAN_DB, nor below the gain margin's crossing less 10 dB (a design's notches reach −400
    dB: nothing to read there)."""
    finite = mag_db[np.isfinite(mag_db)]
    if not finite.size:
        return -MAG_SPAN_DB, 10.0
    top = float(finite.max()) + 5.0
    floor = -MAG_SPAN_DB
    if np.isfinite(gain_margin) and gain_margin > 0:
        floor = min(floor, -20.0 * float(np.log10(gain_margin)) - 10.0)
    return max(float(finite.min()) - 5.0, floor), max(top, 5.0)


def margins_note(an: dict[str, Any]) -> str:
    """The margins with their units: the gain margin as a factor and in dB at its frequency, the phase
    margin in degrees at the crossover, the peak of |S|."""
    gm, w_gm = an["gain_margin"], an["gain_margin_w_rad_s"]
    if np.isfinite(gm) and gm > 0:
        gm_txt = f"GM ×{gm:.3g} ({20.0 * np.log10(gm):.1f} dB at {w_gm:.3g} rad/s)"
    else:
        gm_txt = "GM ∞ (no −180° crossing)"
    pm, w_pm = an["phase_margin_deg"], an["phase_margin_w_rad_s"]
    pm_txt = f"PM {pm:.0f}° at {w_pm:.3g} rad/s" if np.isfinite(pm) else "PM – (no 0 dB crossing)"
    return f"{gm_txt} · {pm_txt} · max|S| {an['sensitivity_peak']:.2f}"


def estimate_quality(run: RecordedRun) -> dict[str, float | None]:
    """How good the estimate was, from the recorded channels: the median of the model's gain at ωn over
    the linearised plant's (1: the model is the plant at the loop's frequency), and the guard's rejections
    per second of the run. None where the run has no model (fixed, off) or no such channels."""
    d = run.data
    out: dict[str, float | None] = dict.fromkeys(ESTIMATE_QUALITY)
    if "model_gain_wn_n_per_um" in d and "true_gain_wn_n_per_um" in d:
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = d["model_gain_wn_n_per_um"] / d["true_gain_wn_n_per_um"]
        ratio = ratio[np.isfinite(ratio)]
        out["model_over_true_gain_wn"] = float(np.median(ratio)) if ratio.size else None
    t = d.get("t_s")
    if "rejections" in d and t is not None and len(t) and t[-1] > 0 and np.isfinite(d["rejections"][-1]):
        out["guard_rejections_per_s"] = float(d["rejections"][-1] / t[-1])
    return out


def format_value(v: Any, missing: str = "–") -> str:
    """A metric for a table: 4 significant digits, yes/no for flags, ``missing`` for None."""
    if v is None:
        return missing
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def write_report(runs: Sequence[RecordedRun], out: str | Path) -> list[Path]:
    """Write the PNGs and the metrics tables into ``out``; returns the files written."""
    if not runs:
        raise ValueError("a report needs at least one run")
    outdir = Path(out)
    outdir.mkdir(parents=True, exist_ok=True)
    written = []
    for name in FIGURES:
        p = outdir / f"{name}.png"
        runs_figure(runs, name).savefig(p, dpi=DPI)
        written.append(p)
    p = outdir / "loop.png"
    loop_figure(runs).savefig(p, dpi=DPI)
    written.append(p)
    physics, physics_notes = write_physics(runs, outdir, DPI)
    written += physics
    header, rows = metrics_table(runs)
    p = outdir / "metrics.csv"
    with open(p, "w", encoding="utf-8", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows([[("" if v is None else v) for v in row] for row in rows])
    written.append(p)
    md = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    md += ["| " + " | ".join(format_value(v) for v in row) + " |" for row in rows]
    p = outdir / "metrics.md"
    p.write_text("\n".join(md) + "\n", encoding="utf-8")
    written.append(p)
    th = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    cell = "<td>{}</td>".format
    trs = "".join("<tr>" + "".join(cell(html.escape(format_value(v))) for v in row) + "</tr>" for row in rows)
    imgs = "".join(
        f'<h2>{n}</h2><img src="{n}.png" alt="{n}">' for n in (*FIGURES, "loop", *(p.stem for p in physics))
    )
    imgs += "".join(f"<p>{html.escape(n)}</p>" for n in physics_notes)
    imgs += blocks_html(runs)
    written += write_blocks(runs, outdir)
    p = outdir / "metrics.html"
    p.write_text(f"<!doctype html><meta charset='utf-8'><title>millforce report</title>"
                 f"<style>td,th{{padding:2px 8px;border-bottom:1px solid #ddd;font:13px sans-serif}}"
                 f"img{{max-width:100%}}</style><h1>millforce report</h1>"
                 f"<table><tr>{th}</tr>{trs}</table>{imgs}\n", encoding="utf-8")  # fmt: skip
    written.append(p)
    return written
