"""Independent runs of one function over many argument tuples on an existing Dask cluster (extra
``cluster``): what :func:`app.runs.tasks.run_local` does in local processes, behind ``--scheduler ADDRESS``
of ``millforce sweep`` (app.integrations.dask_sweep) and ``millforce bench`` (app.runs.bench).

Each run is one future; results arrive as runs finish, in whatever order. A run that fails is handed
on with its error (``"Type: message"``) rather than ending the map, so the caller decides. Ctrl-C
cancels every pending future on the cluster and raises :class:`RunsCancelledError`.

The workers import ``controller`` and the function's module: install millforce on every worker.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from app.integrations.extras import require

require("cluster", "--scheduler")

from distributed import Client, as_completed  # noqa: E402

CONNECT_TIMEOUT_S = 10.0

#: called with (index into the tasks, the result or None, None or the error) as each run finishes
OnOutcome = Callable[[int, Any, str | None], None]


class ClusterError(ValueError):
    """The cluster cannot be reached; the message names ``--scheduler``."""


class RunsCancelledError(ClusterError):
    """The map was interrupted (Ctrl-C); its pending runs were cancelled on the cluster."""


@dataclass
class ClusterRun:
    """Where the runs went: the scheduler's address and its number of workers."""

    scheduler: str
    workers: int


def run_on_cluster(fn: Callable[..., Any], tasks: Sequence[tuple[Any, ...]], *, scheduler: str | Client,
                   on_outcome: OnOutcome) -> ClusterRun:  # fmt: skip
    """``fn(*tasks[i])`` for every i on the Dask cluster at ``scheduler`` (an address, or a connected
    :class:`distributed.Client`), calling ``on_outcome`` in this process as each finishes."""
    own = not isinstance(scheduler, Client)
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT_S) if own else scheduler
    except (OSError, TimeoutError) as exc:
        raise ClusterError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
    assert isinstance(client, Client)
    rpc = client.scheduler
    assert rpc is not None  # set by a client that has connected
    where = ClusterRun(str(rpc.address), len(client.scheduler_info()["workers"]))
    futs = {}
    done = 0
    try:
        for i, args in enumerate(tasks):
            # pure=False: a re-run of the same map computes again rather than reusing old futures
            futs[client.submit(fn, *args, pure=False)] = i
        for fut in as_completed(list(futs)):
            if fut.status == "finished":
                result, err = fut.result(), None
            elif fut.status == "cancelled":  # by someone else on the cluster: no exception to show
                result, err = None, "cancelled on the cluster"
            else:
                raised = fut.exception()
                result, err = None, f"{type(raised).__name__}: {raised}"
            done += 1
            on_outcome(futs[fut], result, err)
    except KeyboardInterrupt:
        pending = [f for f in futs if not f.done()]
        client.cancel(list(futs), force=True)
        msg = (f"interrupted: {done} of {len(futs)} runs had finished; {len(pending)} pending runs "
               f"cancelled on {where.scheduler}")  # fmt: skip
        raise RunsCancelledError(msg) from None
    finally:
        if own:
            client.close()
    return where
