"""Run export (app/integrations/export.py): one schema for every run (the channel registry,
controller.CHANNELS), and pandas reads the Parquet and the CSV export of a run as the same frame, equal
to the arrays the run recorded."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pd = pytest.importorskip("pandas")
pytest.importorskip("pyarrow")

import controller as mf  # noqa: E402
from app.cli.main import main  # noqa: E402
from app.integrations.export import export_channels, pandas_dtypes, write_csv, write_parquet  # noqa: E402
from app.runs.live_recorder import LIVE_COLUMNS  # noqa: E402
from app.runs.store import RunStore  # noqa: E402
from app.runs.writer import RunRecorder, record_result  # noqa: E402


def both(run: object, tmp_path: Path) -> tuple[object, object]:
    pq = write_parquet(run, tmp_path / "run.parquet")  # type: ignore[arg-type]
    cs = write_csv(run, tmp_path / "run.csv")  # type: ignore[arg-type]
    return pd.read_parquet(pq), pd.read_csv(cs, dtype=pandas_dtypes())


def test_a_headless_run_reads_back_the_same_from_parquet_and_csv(tmp_path: Path) -> None:
    res = mf.simulate("paper-fig7", seed=3, duration_s=0.1)
    rid = record_result(res, tmp_path / "runs")
    a, b = both(RunStore(tmp_path / "runs").read(rid), tmp_path)
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert list(a.columns) == list(mf.FIELDS) == [c.name for c in export_channels()]
    assert {c.name: str(a[c.name].dtype) for c in mf.CHANNELS} == pandas_dtypes()
    assert len(a) == len(res)
    for name in mf.FIELDS:  # the simulation's own arrays, bit for bit
        got = a[name].to_numpy(dtype=float, na_value=np.nan)
        np.testing.assert_array_equal(got, np.asarray(res.data[name], dtype=float), err_msg=name)
    assert str(a["saturated"].dtype) == "boolean" and str(a["active"].dtype) == "Int64"


def test_a_live_run_and_one_without_some_channels_have_the_same_schema(tmp_path: Path) -> None:
    # a live run's columns, less some channels (a run folder written with fewer): those are nulls, and
    # what only the live loop records (seq, the reachable band, the run number) is not in the schema
    gone = {"guard_ok", "ap_mm", "theta_b1"}
    cols = [c for c in LIVE_COLUMNS if c not in gone]
    n = 50
    rng = np.random.default_rng(0)
    batch = {c: rng.normal(size=n) for c in cols}
    batch["saturated"] = rng.integers(0, 2, n)
    batch["active"] = rng.integers(mf.NO_ESTIMATOR, 2, n)
    batch["seq"] = np.arange(1, n + 1)
    batch["run_id"] = np.ones(n)
    batch["force_n"][7] = np.nan  # a dropout
    with RunRecorder(tmp_path / "runs", kind="live", config={"scenario": "demo"}, columns=cols) as rec:
        rec.append(batch)
    a, b = both(RunStore(tmp_path / "runs").read(rec.id), tmp_path)
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert list(a.columns) == list(mf.FIELDS)
    missing = [f for f in mf.FIELDS if f not in cols]
    assert sorted(missing) == sorted(gone) and all(a[f].isna().all() for f in missing)
    assert all(a[f].notna().any() for f in mf.FIELDS if f not in gone)
    assert a["force_n"].isna().sum() == 1 and pd.isna(a["force_n"][7])
    np.testing.assert_array_equal(a["saturated"].to_numpy(dtype=bool), batch["saturated"].astype(bool))
    np.testing.assert_array_equal(a["active"].to_numpy(dtype=int), batch["active"])


def test_runs_export_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    runs = tmp_path / "runs"
    rid = record_result(mf.simulate("paper-fig7", duration_s=0.02), runs)
    out = tmp_path / "x.parquet"
    assert main(["runs", "export", rid, "--out", str(out), "--runs-dir", str(runs)]) == 0  # parquet: default
    assert capsys.readouterr().out.strip() == str(out)
    csv_out = tmp_path / "x.csv"
    args = ["runs", "--runs-dir", str(runs), "export", rid, "--format", "csv", "--out", str(csv_out)]
    assert main(args) == 0
    pd.testing.assert_frame_equal(pd.read_parquet(out), pd.read_csv(csv_out, dtype=pandas_dtypes()))
    assert main(["runs", "export", "no-such-run", "--runs-dir", str(runs)]) == 3
    assert "RUN: no run" in capsys.readouterr().err
    assert main(["runs", "--runs-dir", str(runs)]) == 0  # listing still works beside the subcommand
    assert rid in capsys.readouterr().out
