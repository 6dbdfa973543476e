"""Sweeps on a Dask cluster (app/integrations/dask_sweep.py) against the local sweep, on a small
in-process LocalCluster of two workers."""

from __future__ import annotations

import io
import math
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("distributed")

from distributed import Client, LocalCluster

from app.cli.main import main
from app.integrations.dask_sweep import SweepCancelledError, run_sweep_dask
from app.runs.sweep import SWEEP_METRICS, run_point
from conftest import wait_for

GRID = ["--grid", "wn_rad_s=20,40,80", "--grid", "xi=0.7,0.95"]  # 6 points × 2 seeds = 12 runs
DURATION_S = 0.4  # past the 0.3 s transient: every metric but settling is defined


@pytest.fixture(scope="module")
def cluster() -> Iterator[LocalCluster]:
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as c:
        yield c


def test_the_same_sweep_gives_the_same_table_locally_and_on_the_cluster(
    cluster: LocalCluster, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    common = ["sweep", "paper-fig7", *GRID, "--seeds", "2", "--duration", str(DURATION_S)]
    assert main([*common, "--jobs", "1", "--out", str(tmp_path / "local"), "-q"]) == 0
    assert main([*common, "--scheduler", cluster.scheduler_address, "--out", str(tmp_path / "dask")]) == 0
    err = capsys.readouterr().err
    assert "12/12" in err  # the progress line reached the end
    for name in ("sweep.csv", "points.csv"):
        local = (tmp_path / "local" / name).read_text()
        assert local == (tmp_path / "dask" / name).read_text(), name
        assert len(local.splitlines()) == (7 if name == "sweep.csv" else 13)


def fails_for_xi_07(scenario: str, point: dict[str, float], seed: int, controller: str | None,
                    duration_s: float | None) -> dict[str, Any]:  # fmt: skip
    if point["xi"] == 0.7 and seed == 1:
        raise RuntimeError("worker lost its scenario")
    return run_point(scenario, point, seed, controller, duration_s)


def test_a_failed_run_is_reported_with_its_parameters_and_kept_in_the_table(cluster: LocalCluster) -> None:
    stream = io.StringIO()
    done: list[int] = []
    grid = {"wn_rad_s": [20, 40], "xi": [0.7, 0.95]}
    res = run_sweep_dask("paper-fig7", grid, scheduler=cluster.scheduler_address, seeds=2,
                         duration_s=DURATION_S, point_fn=fails_for_xi_07, stream=stream,
                         progress=done.append)  # fmt: skip
    assert len(done) == 8
    assert sorted((f["point"]["wn_rad_s"], f["seed"]) for f in res.failures) == [(20, 1), (40, 1)]
    assert all(f["point"]["xi"] == 0.7 and "worker lost its scenario" in f["error"] for f in res.failures)
    text = stream.getvalue()
    assert "wn_rad_s=20, xi=0.7, seed 1" in text and "RuntimeError" in text
    header, rows = res.table()
    assert len(rows) == 4  # every grid point keeps its row
    n_col = header.index("rms_error_n_n")
    by_point = {(r[0], r[1]): r[n_col] for r in rows}
    assert by_point == {(20, 0.7): 1, (20, 0.95): 2, (40, 0.7): 1, (40, 0.95): 2}
    assert all(math.isnan(res.runs[(0, 1)][m]) for m in SWEEP_METRICS)


def test_ctrl_c_cancels_the_pending_runs_and_leaves_no_worker_busy(cluster: LocalCluster) -> None:
    seen: list[int] = []

    def interrupt(n: int) -> None:
        seen.append(n)
        raise KeyboardInterrupt  # what Ctrl-C raises in the main thread while waiting for results

    with pytest.raises(SweepCancelledError, match="pending runs cancelled"):
        run_sweep_dask("paper-fig7", {"wn_rad_s": [20, 40, 80, 160], "xi": [0.7, 0.95, 1.2]},
                       scheduler=cluster.scheduler_address, seeds=3, duration_s=DURATION_S,
                       progress=interrupt)  # fmt: skip
    assert seen == [1]
    with Client(cluster.scheduler_address) as client:

        def idle() -> bool:
            busy = client.run(lambda dask_worker: len(dask_worker.state.executing))
            return not any(client.processing().values()) and not any(busy.values())

        assert wait_for(idle, timeout=10.0, every=0.05)
        assert client.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks)) == 0
    assert threading.active_count() < 100  # nothing ran away
