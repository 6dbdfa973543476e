"""Reports of recorded runs: PNG plots side by side (one column per run) and a metrics table.

``millforce report RUN [RUN ...] --out DIR`` writes

- ``force.png``     force F (mean per revolution) vs the reference, with the band reachable over ±travel
- ``slide.png``     slide command and position (µm) with the ±travel limits
- ``estimates.png`` the active estimate θ = [a1, a2, b0, b1] (two rows: a, b)
- ``trace_p.png``   trace of the active covariance P (log scale)
- ``metrics.csv``, ``metrics.md``, ``metrics.html``   one column per run

Runs are compared the way the paper's Fig. 7/8 compare controlled and uncontrolled cuts: same axes
limits across the columns, so one glance shows which controller holds the reference.
"""

from __future__ import annotations

import csv
import html
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # headless: no display on servers / CI
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from app.runs.store import RecordedRun, RunStore, read_run_folder

MAX_POINTS = 20_000  # per line: plenty for a PNG, keeps a 60 s live run (300 k samples) fast
COLUMN_W_IN = 4.2
ROW_H_IN = 2.6
DPI = 110
TABLE_METRICS = ("scenario", "controller", "seed", "duration_s", "rms_error_n", "post_step_rms_error_n",
                 "step_peak_deviation_pct", "overshoot_pct", "settling_2pct_s", "settling_5pct_s",
                 "max_abs_error_n", "mean_force_n", "saturated_fraction", "max_abs_command_um",
                 "reachable", "reachable_fraction", "reachable_max_n", "nonfinite_force_samples")  # fmt: skip


def load_runs(refs: Sequence[str], runs_root: str | Path | None = None) -> list[RecordedRun]:
    """Runs by id (in the runs directory) or by path to a run folder."""
    store = RunStore(runs_root)
    out = []
    for r in refs:
        p = Path(r)
        if (p / "config.json").is_file():
            out.append(read_run_folder(p))
        else:
            out.append(store.read(r))
    return out


def run_title(run: RecordedRun) -> str:
    c = run.config
    return f"{c.get('scenario', '?')} · {c.get('controller', '?')} · seed {c.get('seed', '?')}"


def _stride(n: int) -> int:
    return max(1, math.ceil(n / MAX_POINTS))


def reach_band(run: RecordedRun) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(t_s, min_n, max_n) of the force reachable over ±travel: recorded columns (live runs) if present,
    else recomputed from the force model (controller.metrics.reachable_band) when the scenario is known."""
    d = run.data
    if "reach_min_n" in d and "reach_max_n" in d:
        return d["t_s"], d["reach_min_n"], d["reach_max_n"]
    needed = ("nominal_ae_mm", "ap_mm", "fz_mm", "k_scale")
    if not all(k in d for k in needed) or not len(run):
        return None
    try:
        from controller import load_scenario, scenario_from_dict
        from controller.metrics import reachable_band

        c = run.config
        sd = c.get("scenario_dict")
        sc = scenario_from_dict(sd, name=c.get("scenario")) if sd else load_scenario(c["scenario"])
        if isinstance(c.get("tuning"), dict):
            sc = sc.with_tuning(**{k: v for k, v in c["tuning"].items() if k in sc.tuning.as_dict()})
        every = max(25, len(run) // 2000)
        idx, lo, hi = reachable_band(sc, d, every=every)
        return d["t_s"][idx], lo, hi
    except Exception:  # an unknown or changed scenario just means no band on the plot
        return None


def _column(ax: Any, run: RecordedRun, which: str = "major") -> None:
    """Title, time axis and grid of one run's axes."""
    ax.set_title(run_title(run), fontsize=9)
    ax.set_xlabel("t (s)")
    ax.grid(alpha=0.3, which=which)


def _grid(n_runs: int, rows: int, title: str) -> tuple[Figure, np.ndarray]:
    fig, axes = plt.subplots(rows, n_runs, figsize=(COLUMN_W_IN * n_runs, ROW_H_IN * rows + 0.6),
                             sharex="col", sharey="row", squeeze=False, layout="constrained")  # fmt: skip
    fig.suptitle(title)
    return fig, axes


def force_figure(runs: Sequence[RecordedRun]) -> Figure:
    """Force vs reference per run (N over s), reachable band shaded."""
    fig, axes = _grid(len(runs), 1, "Cutting force F (mean per revolution) vs reference")
    for ax, run in zip(axes[0], runs, strict=True):
        d = run.data
        k = _stride(len(run))
        band = reach_band(run)
        if band is not None:
            bt, lo, hi = band
            kb = _stride(len(bt))
            ax.fill_between(bt[::kb], lo[::kb], hi[::kb], color="tab:green", alpha=0.15, step="post",
                            label="reachable over ±travel", gid="reachable")  # fmt: skip
        ax.plot(d["t_s"][::k], d["force_n"][::k], color="tab:blue", lw=0.8, label="force F", gid="force")
        ax.plot(d["t_s"][::k], d["reference_n"][::k], color="k", ls="--", lw=1.0, label="reference",
                gid="reference")  # fmt: skip
        _column(ax, run)
    axes[0][0].set_ylabel("force (N)")
    axes[0][0].legend(fontsize=7, loc="lower right")
    return fig


def slide_figure(runs: Sequence[RecordedRun]) -> Figure:
    """Commanded and actual slide position per run (µm over s), ±travel dotted."""
    fig, axes = _grid(len(runs), 1, "Slide: command u and position y (+ towards the material)")
    for ax, run in zip(axes[0], runs, strict=True):
        d = run.data
        k = _stride(len(run))
        t = d["t_s"][::k]
        ax.plot(t, d["command_um"][::k], color="tab:orange", lw=0.8, label="command u", gid="command")
        ax.plot(t, d["slide_um"][::k], color="tab:purple", lw=0.8, label="position y", gid="slide")
        travel = float((run.config.get("tuning") or {}).get("travel_um", 200.0))
        for sgn in (1, -1):
            ax.axhline(sgn * travel, color="tab:red", ls=":", lw=1.0, gid="travel")
        _column(ax, run)
    axes[0][0].set_ylabel("slide (µm)")
    axes[0][0].legend(fontsize=7, loc="lower right")
    return fig


def axis_figure(runs: Sequence[RecordedRun]) -> Figure:
    """The hybrid axis per run (µm over s, + towards the material): slide, Y axis offset, the tool's
    radial position (axis + slide), the plan, and the produced surface − plan at the tool."""
    fig, axes = _grid(len(runs), 1, "Hybrid axis: slide, Y axis and the tool; deviation from the plan")
    for ax, run in zip(axes[0], runs, strict=True):
        d = run.data
        if "axis_um" not in d:  # recorded before the runs carried the axis
            ax.text(0.5, 0.5, "no axis channels in this run", ha="center", va="center",
                    transform=ax.transAxes, color="0.4", gid="no_axis")  # fmt: skip
            _column(ax, run)
            continue
        k = _stride(len(run))
        t = d["t_s"][::k]
        ax.plot(t, d["slide_um"][::k], color="tab:purple", lw=0.8, label="slide y", gid="slide")
        ax.plot(t, d["axis_um"][::k], color="tab:olive", lw=1.0, label="Y axis", gid="axis")
        ax.plot(t, d["radial_um"][::k], color="tab:blue", lw=0.8, ls="--", label="tool (axis + slide)",
                gid="radial")  # fmt: skip
        ax.plot(t, d["planned_um"][::k], color="k", lw=0.8, ls=":", label="planned", gid="planned")
        ax.plot(t, d["deviation_um"][::k], color="tab:red", lw=0.7, label="produced − planned",
                gid="deviation")  # fmt: skip
        _column(ax, run)
    axes[0][0].set_ylabel("radial position (µm)")
    axes[0][0].legend(fontsize=7, loc="lower right")
    return fig


def _no_estimator(ax: Any, run: RecordedRun) -> None:
    ax.text(0.5, 0.5, f"no estimator\n(mode {run.config.get('controller')})", ha="center", va="center",
            transform=ax.transAxes, color="0.4", gid="no_estimator")  # fmt: skip


def estimates_figure(runs: Sequence[RecordedRun]) -> Figure:
    """The active estimate θ per run: a1, a2 on top, b0, b1 below."""
    fig, axes = _grid(len(runs), 2, "Active estimate θ = [a1, a2, b0, b1]")
    for j, run in enumerate(runs):
        d = run.data
        k = _stride(len(run))
        has = "theta_a1" in d and np.any(np.isfinite(d["theta_a1"]))
        for i, names in enumerate((("theta_a1", "theta_a2"), ("theta_b0", "theta_b1"))):
            ax = axes[i][j]
            if has:
                for nm in names:
                    ax.plot(d["t_s"][::k], d[nm][::k], lw=0.8, label=nm.removeprefix("theta_"), gid=nm)
                ax.legend(fontsize=7, loc="upper right")
            else:
                _no_estimator(ax, run)
            ax.grid(alpha=0.3)
        axes[0][j].set_title(run_title(run), fontsize=9)
        axes[1][j].set_xlabel("t (s)")
    axes[0][0].set_ylabel("a1, a2")
    axes[1][0].set_ylabel("b0, b1 (N/µm)")
    return fig


def trace_p_figure(runs: Sequence[RecordedRun]) -> Figure:
    """Trace of the active covariance P per run, log scale (resets show as jumps to 4·p0)."""
    fig, axes = _grid(len(runs), 1, "Trace of the active covariance P")
    for ax, run in zip(axes[0], runs, strict=True):
        d = run.data
        k = _stride(len(run))
        tr = d.get("trace_p")
        if tr is not None and np.any(np.isfinite(tr) & (tr > 0)):
            ax.semilogy(d["t_s"][::k], tr[::k], color="tab:brown", lw=0.8, gid="trace_p")
        else:
            _no_estimator(ax, run)
        _column(ax, run, which="both")
    axes[0][0].set_ylabel("trace P")
    return fig


FIGURES = {"force": force_figure, "slide": slide_figure, "axis": axis_figure, "estimates": estimates_figure,
           "trace_p": trace_p_figure}  # fmt: skip


def metrics_table(runs: Sequence[RecordedRun]) -> tuple[list[str], list[list[Any]]]:
    """(header, rows): one row per metric, one column per run (id)."""
    keys = list(TABLE_METRICS)
    for r in runs:  # keep metrics a future core adds, after the known ones
        keys += [k for k in r.metrics if k not in keys]
    header = ["metric", *[r.info.id for r in runs]]
    rows = [[k, *[r.metrics.get(k, r.config.get(k)) for r in runs]] for k in keys]
    return header, rows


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
    for name, make in FIGURES.items():
        fig = make(runs)
        p = outdir / f"{name}.png"
        fig.savefig(p, dpi=DPI)
        plt.close(fig)
        written.append(p)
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
    imgs = "".join(f'<h2>{n}</h2><img src="{n}.png" alt="{n}">' for n in FIGURES)
    p = outdir / "metrics.html"
    p.write_text(f"<!doctype html><meta charset='utf-8'><title>millforce report</title>"
                 f"<style>td,th{{padding:2px 8px;border-bottom:1px solid #ddd;font:13px sans-serif}}"
                 f"img{{max-width:100%}}</style><h1>millforce report</h1>"
                 f"<table><tr>{th}</tr>{trs}</table>{imgs}\n", encoding="utf-8")  # fmt: skip
    written.append(p)
    return written
