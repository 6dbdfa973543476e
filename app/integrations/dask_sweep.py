"""Sweeps on an existing Dask cluster (extra ``cluster``): ``millforce sweep ... --scheduler ADDRESS``.

The same runs as :func:`app.runs.sweep.run_sweep` (every grid point × seeds 0..N−1, each one
:func:`app.runs.sweep.run_point`), submitted as one future each to the cluster at ``ADDRESS``
(:func:`app.integrations.dask_tasks.run_on_cluster`, the benchmark's mechanism too); the table
is the same as the local one, since each run depends only on its scenario, point and seed. Progress advances
as runs finish, in whatever order. A run that fails is reported (stderr, and ``failures``) with its
parameters and enters the table as a run without metrics (each metric's ``_n`` count shows it). Ctrl-C
cancels every pending future on the cluster and ends the sweep with :class:`SweepCancelledError`.

The workers import ``controller`` and ``app.runs.sweep``: install millforce on every worker.
"""

from __future__ import annotations

import functools
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, TextIO

from app.integrations.dask_tasks import ClusterError, RunsCancelledError, run_on_cluster
from app.runs.sweep import SWEEP_METRICS, SweepError, SweepResult, grid_points, run_point
from controller import MODES, load_scenario

if TYPE_CHECKING:
    from distributed import Client


class SweepCancelledError(SweepError):
    """The sweep was interrupted (Ctrl-C); its pending runs were cancelled on the cluster."""


@dataclass
class DaskSweepResult(SweepResult):
    """A :class:`SweepResult` with the runs that failed: ``{"point", "seed", "error"}`` each."""

    failures: list[dict[str, Any]] = field(default_factory=list)
    scheduler: str = ""


def _describe(point: Mapping[str, float], seed: int) -> str:
    return ", ".join(f"{k}={v:g}" for k, v in point.items()) + f", seed {seed}"


def run_sweep_dask(scenario: str, grid: Mapping[str, Sequence[float]], *, scheduler: str | Client,
                   seeds: int = 5, jobs: int | None = None, controller: str | None = None,
                   duration_s: float | None = None, progress: Callable[[int], None] | None = None,
                   point_fn: Callable[..., dict[str, Any]] = run_point,
                   stream: TextIO | None = None) -> DaskSweepResult:  # fmt: skip
    """:func:`app.runs.sweep.run_sweep` on the Dask cluster at ``scheduler`` (an address, or a connected
    :class:`distributed.Client`). ``jobs`` is ignored (the cluster has its workers); ``point_fn`` runs one
    (scenario, point, seed, controller, duration_s); ``stream`` gets the failure lines (default stderr)."""
    if controller is not None and controller not in MODES:
        raise SweepError(f"--controller must be one of {', '.join(MODES)}, got {controller!r}")
    if seeds < 1:
        raise SweepError(f"--seeds must be ≥ 1, got {seeds}")
    load_scenario(scenario)  # a bad name fails here, not in every worker
    out = stream if stream is not None else sys.stderr
    points = grid_points(grid)
    seed_list = list(range(seeds))
    res = DaskSweepResult(scenario, controller, {k: list(v) for k, v in grid.items()}, seed_list, points)
    keys = [(i, s) for i, _ in enumerate(points) for s in seed_list]

    def outcome(j: int, r: dict[str, Any] | None, err: str | None) -> None:
        i, s = keys[j]
        if r is not None:
            res.runs[(i, s)] = r["metrics"]
            res.pids.add(r["pid"])
        else:
            res.failures.append({"point": dict(points[i]), "seed": s, "error": err})
            res.runs[(i, s)] = dict.fromkeys(SWEEP_METRICS, math.nan)
            print(f"millforce sweep: run failed ({_describe(points[i], s)}): {err}", file=out, flush=True)
        if progress:
            progress(1)

    t0 = time.perf_counter()
    tasks = [(scenario, points[i], s, controller, duration_s) for i, s in keys]
    try:
        where = run_on_cluster(point_fn, tasks, scheduler=scheduler, on_outcome=outcome)
    except RunsCancelledError as exc:
        raise SweepCancelledError(str(exc)) from None
    except ClusterError as exc:
        raise SweepError(str(exc)) from None
    res.scheduler, res.jobs = where.scheduler, where.workers
    res.wall_s = time.perf_counter() - t0
    return res


def dask_runner(scheduler: str) -> Callable[..., SweepResult]:
    """``run_sweep``'s signature, running on the cluster at ``scheduler`` (the CLI's ``--scheduler``)."""
    return functools.partial(run_sweep_dask, scheduler=scheduler)
