"""Parameter sweeps: a grid of tunables × seeds, simulated in parallel worker processes.

``millforce sweep SCENARIO --grid wn_rad_s=20,40,80 --grid xi=0.7,0.95 --seeds 5 --jobs 2`` writes

- ``sweep.csv``: one row per grid point: the grid values, the number of seeds and, per metric, the
  median, the 25th and 75th percentile, min and max over the seeds (a metric a run could not define,
  e.g. never settled, is left out of its statistics and counted in ``<metric>_n``)
- ``heatmap.png``: the median of one metric over two grid axes (the others aggregated by their median)
- ``points.csv``: every (point, seed) run's metrics, for your own statistics

A grid axis the running controller does not read (:func:`controller.control.tuning.unused_tunables`, e.g. λ
under ``robust`` on the known plant) gives identical runs along it: :func:`sweep_warnings` says so, the
CLI prints it before the runs, and the heatmap marks the axis; a heatmap whose cells are all equal is
drawn in one colour.

The runs go to worker processes by :func:`app.runs.tasks.run_local` (the benchmark's mechanism too).
"""

from __future__ import annotations

import csv
import itertools
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from app.runs.tasks import run_local, worker_count
from controller import MODES, Scenario, Tuning, TuningError, load_scenario, simulate
from controller.control.tuning import field_names, unused_tunables

# metrics summarised per grid point (numbers only; booleans as 0/1)
SWEEP_METRICS = ("rms_error_n", "post_step_rms_error_n", "max_abs_error_n", "step_peak_deviation_pct",
                 "overshoot_pct", "settling_5pct_s", "saturated_fraction", "mean_force_n",
                 "reachable_fraction")  # fmt: skip
STATS = ("median", "p25", "p75", "min", "max")
INTEGER_TUNABLES = ("reset_steps", "dead_time_samples")


class SweepError(ValueError):
    """A bad grid or option; the message names the flag."""


def parse_grid(specs: Sequence[str]) -> dict[str, list[float]]:
    """``["wn_rad_s=20,40,80", "xi=0.7,0.95"]`` → ``{"wn_rad_s": [20, 40, 80], "xi": [0.7, 0.95]}``,
    each value validated as a tunable."""
    grid: dict[str, list[float]] = {}
    names = [n for n in field_names() if n != "theta0"]
    for spec in specs:
        name, sep, vals = spec.partition("=")
        name = name.strip()
        if not sep or not vals.strip():
            raise SweepError(f"--grid {spec!r}: expected NAME=V1,V2,... (e.g. wn_rad_s=20,40,80)")
        if name not in names:
            raise SweepError(f"--grid {spec!r}: unknown tunable '{name}'; tunables: {', '.join(names)}")
        if name in grid:
            raise SweepError(f"--grid {spec!r}: '{name}' given twice")
        out: list[float] = []
        for v in vals.split(","):
            try:
                x: float = float(v)
            except ValueError:
                raise SweepError(f"--grid {spec!r}: '{v}' is not a number") from None
            if name in INTEGER_TUNABLES:
                if x != int(x):
                    raise SweepError(f"--grid {spec!r}: {name} takes whole numbers, got {v}")
                x = int(x)
            try:
                Tuning().replace(**{name: x})
            except TuningError as exc:
                raise SweepError(f"--grid {spec!r}: {exc}") from None
            out.append(x)
        grid[name] = out
    if not grid:
        raise SweepError("--grid: give at least one axis, e.g. --grid wn_rad_s=20,40,80")
    return grid


def ignored_axes(scenario: str | Scenario, grid: Mapping[str, Sequence[float]],
                 controller: str | None = None) -> dict[str, str]:  # fmt: skip
    """The grid axes that the controller of the sweep (``controller``, else the scenario's mode) reads at
    none of the grid's points: axis → whose tunable it is
    (:func:`controller.control.tuning.unused_tunables`)."""
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    mode = controller or sc.mode
    out: dict[str, str] = {}
    points = grid_points(grid)
    for name in grid:
        why = [unused_tunables(mode, sc.tuning.replace(**p)).get(name) for p in points]
        if all(why):
            out[name] = str(why[0])
    return out


def mode_label(scenario: str | Scenario, controller: str | None = None) -> str:
    """The sweep's controller as a reader would name it: ``robust (known plant)``, ``paper``, …"""
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    mode = controller or sc.mode
    if mode == "robust":
        return "robust (known plant)" if sc.tuning.known_plant else "robust (ARX)"
    return mode


def sweep_warnings(scenario: str | Scenario, grid: Mapping[str, Sequence[float]],
                   controller: str | None = None) -> list[str]:  # fmt: skip
    """One sentence per grid axis the controller ignores: its values give identical runs."""
    label = mode_label(scenario, controller)
    return [f"{name} is not used by {label} (it is a tunable of {why}): every value of it gives the same "
            f"runs; sweep it under a controller that reads it (--controller)"
            for name, why in ignored_axes(scenario, grid, controller).items()]  # fmt: skip


def grid_points(grid: Mapping[str, Sequence[float]]) -> list[dict[str, float]]:
    """The Cartesian product, first axis slowest."""
    keys = list(grid)
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*(grid[k] for k in keys))]


def _number(v: Any) -> float:
    if v is None:
        return math.nan
    if isinstance(v, bool):
        return float(v)
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def run_point(scenario: str | Scenario, point: Mapping[str, float], seed: int, controller: str | None,
              duration_s: float | None) -> dict[str, Any]:  # fmt: skip
    """One simulation of a sweep (runs in a worker); returns the metrics and the worker's pid."""
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    res = simulate(sc.with_tuning(**point), controller=controller, seed=seed, duration_s=duration_s)
    m = res.metrics()
    return {"metrics": {k: _number(m.get(k)) for k in SWEEP_METRICS}, "pid": os.getpid()}


def summarise(values: Sequence[float]) -> dict[str, float]:
    """median, p25, p75, min, max of the finite values (NaN when there are none) and their count ``n``."""
    x = np.asarray([v for v in values if math.isfinite(v)], dtype=float)
    if len(x) == 0:
        return {**dict.fromkeys(STATS, math.nan), "n": 0}
    p25, med, p75 = np.percentile(x, [25, 50, 75])
    return {"median": float(med), "p25": float(p25), "p75": float(p75), "min": float(np.min(x)),
            "max": float(np.max(x)), "n": len(x)}  # fmt: skip


@dataclass
class SweepResult:
    scenario: str
    controller: str | None
    grid: dict[str, list[float]]
    seeds: list[int]
    points: list[dict[str, float]]
    # runs[(point index, seed)] = metrics
    runs: dict[tuple[int, int], dict[str, float]] = field(default_factory=dict)
    pids: set[int] = field(default_factory=set)
    wall_s: float = 0.0
    jobs: int = 1

    def table(self) -> tuple[list[str], list[list[Any]]]:
        """(header, rows) of sweep.csv: grid values, n_seeds, per metric its statistics and count."""
        header = [*self.grid, "n_seeds"]
        for m in SWEEP_METRICS:
            header += [f"{m}_{s}" for s in STATS] + [f"{m}_n"]
        rows = []
        for i, p in enumerate(self.points):
            row: list[Any] = [p[k] for k in self.grid] + [len(self.seeds)]
            for m in SWEEP_METRICS:
                st = summarise([self.runs[(i, s)][m] for s in self.seeds])
                row += [st[s] for s in STATS] + [st["n"]]
            rows.append(row)
        return header, rows

    def median(self, metric: str) -> np.ndarray:
        """Per-point median of ``metric`` (array in point order)."""
        return np.array([summarise([self.runs[(i, s)][metric] for s in self.seeds])["median"]
                         for i in range(len(self.points))])  # fmt: skip


class Progress:
    """A plain one-line progress display on stderr (``\\r`` redraws; a newline at the end)."""

    def __init__(self, total: int, stream: TextIO | None = None, label: str = "sweep") -> None:
        self.total = total
        self.done = 0
        self.t0 = time.perf_counter()
        self.stream = stream if stream is not None else sys.stderr
        self.label = label
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def update(self, n: int = 1) -> None:
        self.done += n
        el = time.perf_counter() - self.t0
        eta = el / self.done * (self.total - self.done) if self.done else math.nan
        width = 24
        fill = int(width * self.done / max(1, self.total))
        line = (f"{self.label} [{'#' * fill}{'.' * (width - fill)}] {self.done}/{self.total} "
                f"{el:5.1f} s elapsed, ~{eta:4.1f} s left")  # fmt: skip
        if self.tty:
            self.stream.write("\r" + line)
        elif self.done == self.total or self.done % max(1, self.total // 10) == 0:
            self.stream.write(line + "\n")  # not a terminal (CI logs): a line per 10 %
        if self.tty and self.done == self.total:
            self.stream.write("\n")
        self.stream.flush()


def run_sweep(scenario: str, grid: Mapping[str, Sequence[float]], *, seeds: int = 5, jobs: int | None = None,
              controller: str | None = None, duration_s: float | None = None,
              progress: Callable[[int], None] | None = None) -> SweepResult:  # fmt: skip
    """Run every grid point × seeds 0..seeds-1 in ``jobs`` worker processes (default: CPU count;
    :func:`app.runs.tasks.run_local`). ``jobs = 1`` runs in this process (no pool) — handy for profiling
    and as the reference."""
    if controller is not None and controller not in MODES:
        raise SweepError(f"--controller must be one of {', '.join(MODES)}, got {controller!r}")
    if seeds < 1:
        raise SweepError(f"--seeds must be ≥ 1, got {seeds}")
    load_scenario(scenario)  # fail here with a clear message rather than in every worker
    points = grid_points(grid)
    seed_list = list(range(seeds))
    res = SweepResult(scenario, controller, {k: list(v) for k, v in grid.items()}, seed_list, points)
    keys = [(i, s) for i in range(len(points)) for s in seed_list]
    res.jobs = worker_count(jobs)
    t0 = time.perf_counter()

    def done(j: int, out: dict[str, Any]) -> None:
        res.runs[keys[j]] = out["metrics"]
        res.pids.add(out["pid"])
        if progress:
            progress(1)

    tasks = [(scenario, points[i], s, controller, duration_s) for i, s in keys]
    run_local(run_point, tasks, jobs=res.jobs, on_done=done)
    res.wall_s = time.perf_counter() - t0
    return res


def write_csv(res: SweepResult, path: str | Path) -> Path:
    p = Path(path)
    header, rows = res.table()
    with open(p, "w", encoding="utf-8", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows([[repr(v) if isinstance(v, float) else v for v in row] for row in rows])
    return p


def write_points_csv(res: SweepResult, path: str | Path) -> Path:
    p = Path(path)
    with open(p, "w", encoding="utf-8", newline="") as f:
        w = csv.writer(f)
        w.writerow([*res.grid, "seed", *SWEEP_METRICS])
        for (i, s), m in sorted(res.runs.items()):
            w.writerow([*[res.points[i][k] for k in res.grid], s, *[repr(m[k]) for k in SWEEP_METRICS]])
    return p


def heatmap_matrix(res: SweepResult, metric: str, x: str, y: str | None) -> np.ndarray:
    """Median of ``metric`` on the (y, x) grid; other axes aggregated by the median of their points."""
    med = res.median(metric)
    xs = res.grid[x]
    ys = res.grid[y] if y else [None]
    mat = np.full((len(ys), len(xs)), np.nan)
    for iy, yv in enumerate(ys):
        for ix, xv in enumerate(xs):
            sel = [i for i, p in enumerate(res.points) if p[x] == xv and (y is None or p[y] == yv)]
            vals = med[sel]
            vals = vals[np.isfinite(vals)]
            if len(vals):
                mat[iy, ix] = float(np.median(vals))
    return mat


def heatmap_figure(res: SweepResult, metric: str, x: str, y: str | None) -> Any:
    """The heatmap as a matplotlib Figure (cells annotated with their value)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mat = heatmap_matrix(res, metric, x, y)
    ignored = ignored_axes(res.scenario, res.grid, res.controller)
    size = (1.3 * len(res.grid[x]) + 2.5, 1.0 * mat.shape[0] + 2.0)
    fig, ax = plt.subplots(figsize=size, layout="constrained")
    finite = mat[np.isfinite(mat)]
    lo, hi = (float(finite.min()), float(finite.max())) if len(finite) else (0.0, 1.0)
    flat = hi - lo <= 1e-12 * max(1.0, abs(hi))  # every cell equal: one colour, not a stretched scale
    if flat:
        lo, hi = lo - max(1e-3, 0.05 * abs(lo)), hi + max(1e-3, 0.05 * abs(hi))
    im = ax.imshow(mat, origin="lower", aspect="auto", cmap="viridis_r", vmin=lo, vmax=hi)

    def axis_label(name: str) -> str:
        return f"{name} (not used by {mode_label(res.scenario, res.controller)})" if name in ignored else name

    ax.set_xticks(range(len(res.grid[x])), [f"{v:g}" for v in res.grid[x]])
    ax.set_xlabel(axis_label(x))
    if y:
        ax.set_yticks(range(len(res.grid[y])), [f"{v:g}" for v in res.grid[y]])
        ax.set_ylabel(axis_label(y))
    else:
        ax.set_yticks([])
    # viridis_r is dark at the top of the range: white text on the upper half of the colour scale
    mid = (lo + hi) / 2
    for (iy, ix), v in np.ndenumerate(mat):
        ax.text(ix, iy, "–" if not math.isfinite(v) else f"{v:.3g}", ha="center", va="center", fontsize=8,
                color="white" if math.isfinite(v) and v > mid else "black")  # fmt: skip
    others = [k for k in res.grid if k not in (x, y)]
    agg = f"; median over {', '.join(others)}" if others else ""
    title = (f"{res.scenario} · {res.controller or 'scenario mode'} · median {metric} over "
             f"{len(res.seeds)} seeds{agg}")  # fmt: skip
    notes = [f"{a} is not used by {mode_label(res.scenario, res.controller)}: identical runs along it"
             for a in (x, y) if a in ignored]  # fmt: skip
    if flat:
        notes.append("every cell equal")
    ax.set_title("\n".join([title, *notes]), fontsize=9)
    fig.colorbar(im, ax=ax, label=f"{metric} ({_unit(metric)})")
    return fig


def _unit(metric: str) -> str:
    """The unit in a metric's name (rms_error_n → N)."""
    for suffix, unit in (("_n", "N"), ("_pct", "%"), ("_s", "s"), ("_fraction", "fraction")):
        if metric.endswith(suffix):
            return unit
    return "1"


def write_heatmap(res: SweepResult, path: str | Path, metric: str, x: str, y: str | None) -> Path:
    import matplotlib.pyplot as plt

    fig = heatmap_figure(res, metric, x, y)
    p = Path(path)
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def default_metric(scenario: str) -> str:
    """post-step RMS error when the scenario has a step, else the RMS error after the transient."""
    return "post_step_rms_error_n" if load_scenario(scenario).metrics.step_x_mm is not None else "rms_error_n"
