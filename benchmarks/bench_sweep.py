"""Sweep throughput: runs per minute of a parameter sweep, in this process, in local worker processes and
on a local Dask cluster.

    python benchmarks/bench_sweep.py [--seeds 10] [--jobs 2] [--no-dask]

The sweep is ``paper-fig7`` over wn_rad_s = 20, 40, 80 × xi = 0.7, 0.95 with ``--seeds`` seeds, under
the scenario's controller (robust, known plant). Every run simulates the whole scenario and computes its
metrics (:func:`app.runs.sweep.run_point`). Wall time from the first submission to the last result:
``jobs = 1`` runs in this process; ``--jobs N`` in N forkserver workers (their start-up included); the
Dask figure on a ``distributed.LocalCluster`` of ``--jobs`` single-threaded worker processes, started
and warmed up before the clock starts (it needs the ``cluster`` extra; ``--no-dask`` skips it). Run it
from outside the checkout to measure the installed (compiled) core; the header says which core ran.
"""

from __future__ import annotations

import argparse
import platform

from app.runs.sweep import run_point, run_sweep
from controller import native_core

SCENARIO = "paper-fig7"
GRID = {"wn_rad_s": [20.0, 40.0, 80.0], "xi": [0.7, 0.95]}


def line(label: str, runs: int, wall_s: float, workers: int) -> None:
    print(f"{label:28s} {runs:5d} runs {wall_s:7.2f} s {runs / wall_s * 60.0:8.0f} runs/min"
          f"  ({workers} worker process{'es' if workers != 1 else ''})")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--no-dask", action="store_true")
    args = ap.parse_args()
    core = "compiled (mypyc)" if native_core() else "plain Python"
    print(f"python {platform.python_version()}, core {core}, sweep {SCENARIO} "
          f"{' × '.join(f'{k}={len(v)}' for k, v in GRID.items())} × {args.seeds} seeds")  # fmt: skip
    run_point(SCENARIO, {}, 0, None, None)  # imports and first-call caches, outside the clock
    res = run_sweep(SCENARIO, GRID, seeds=args.seeds, jobs=1)
    line("in this process", len(res.runs), res.wall_s, 1)
    res = run_sweep(SCENARIO, GRID, seeds=args.seeds, jobs=args.jobs)
    line(f"local, --jobs {args.jobs}", len(res.runs), res.wall_s, len(res.pids))
    if args.no_dask:
        return
    from distributed import Client, LocalCluster

    from app.integrations.dask_sweep import run_sweep_dask

    cluster = LocalCluster(n_workers=args.jobs, threads_per_worker=1, processes=True, dashboard_address=None)
    with cluster, Client(cluster) as client:
        client.run(run_point, SCENARIO, {}, 0, None, None)  # warm every worker
        res = run_sweep_dask(SCENARIO, GRID, scheduler=client, seeds=args.seeds)
        line(f"Dask LocalCluster, {args.jobs} workers", len(res.runs), res.wall_s, len(res.pids))


if __name__ == "__main__":
    main()
