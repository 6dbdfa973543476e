"""``millforce bench --scheduler``: the benchmark's runs on a small in-process Dask LocalCluster of two
workers give the same scorecard, byte for byte, as the same command run locally."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("distributed")

from distributed import LocalCluster

from app.cli.main import main

SMALL = ["bench", "fixed", "robust", "--seeds", "2", "--family", "setpoint", "--family", "spindle", "-q"]


@pytest.fixture(scope="module")
def cluster() -> Iterator[LocalCluster]:
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as c:
        yield c


def test_a_dask_run_gives_the_same_scorecard_as_a_local_one(cluster: LocalCluster, tmp_path: Path) -> None:
    assert main([*SMALL, "--workers", "1", "--out", str(tmp_path / "local")]) == 0
    assert main([*SMALL, "--scheduler", cluster.scheduler_address, "--out", str(tmp_path / "dask")]) == 0
    local = (tmp_path / "local" / "scorecard.json").read_bytes()
    assert local == (tmp_path / "dask" / "scorecard.json").read_bytes()
    assert len(json.loads(local)["controllers"]["robust"]["runs"]) == 4
    timing = json.loads((tmp_path / "dask" / "timing.json").read_text())
    assert timing["where"] == f"the Dask cluster at {cluster.scheduler_address} (2 workers)"
    assert timing["workers"] == 2
