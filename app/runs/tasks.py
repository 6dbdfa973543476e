"""Independent runs of one function over many argument tuples in local worker processes: the one local
mechanism behind sweeps (app.runs.sweep) and the benchmark (app.runs.bench);
app.integrations.dask_tasks runs the same on a Dask cluster.

Workers are processes of a ``forkserver`` context (forking a process that runs threads, such as the
live server or pytest's, is unsafe), preloaded with the numerical core and the module of the function,
so each starts in milliseconds. ``jobs = 1`` runs in this process, in order, with no pool: the reference,
and handy for profiling. A run that raises ends the whole map with its exception.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

#: called with (index into the tasks, the function's result) as each run finishes
OnDone = Callable[[int, Any], None]


def worker_context(module: str) -> mp.context.BaseContext:
    """The processes' start method: forkserver preloaded with ``controller`` and ``module``, else spawn."""
    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["controller", module])
        return ctx
    return mp.get_context("spawn")


def worker_count(jobs: int | None) -> int:
    """``jobs``, or the CPU count when None; at least 1."""
    return max(1, jobs or os.cpu_count() or 1)


def run_local(fn: Callable[..., Any], tasks: Sequence[tuple[Any, ...]], *, jobs: int,
              on_done: OnDone) -> None:  # fmt: skip
    """``fn(*tasks[i])`` for every i in ``jobs`` worker processes (``jobs = 1``: here, in order), calling
    ``on_done(i, result)`` in this process as each finishes, in whatever order."""
    if jobs == 1:
        for i, args in enumerate(tasks):
            on_done(i, fn(*args))
        return
    with ProcessPoolExecutor(max_workers=jobs, mp_context=worker_context(fn.__module__)) as pool:
        futs = {pool.submit(fn, *args): i for i, args in enumerate(tasks)}
        for fut in as_completed(futs):
            on_done(futs[fut], fut.result())
