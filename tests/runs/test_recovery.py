"""A recording cut short (the writer killed) is found on the next opening of the runs store: marked
interrupted, with sample count, duration and metrics recomputed from the rows its data file holds."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

from app.runs.store import RunStore
from app.runs.writer import RunRecorder
from conftest import free_port
from controller import load_scenario, simulate

ROOT = Path(__file__).resolve().parents[2]


def _complete_rows(data_csv: Path) -> list[list[str]]:
    """The rows of a data file that end in a newline (the header excluded), read as plain text."""
    text = data_csv.read_text()
    return [ln.split(",") for ln in text[: text.rfind("\n") + 1].splitlines()[1:]]


def _serve(runs: Path, port: int) -> tuple[subprocess.Popen[str], str]:
    cmd = [sys.executable, "-m", "app.cli", "serve", "--port", str(port), "--no-scene", "--speed", "10",
           "--scenario", "paper-fig7", "--runs-dir", str(runs)]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=ROOT, env=dict(os.environ, PYTHONUNBUFFERED="1"), text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)  # fmt: skip
    assert proc.stdout is not None
    lines = []
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        lines.append(line)
        if not line or "Ctrl-C" in line:
            break
    return proc, "".join(lines)


def _wait_up(base: str) -> None:
    deadline = time.monotonic() + 30
    while True:
        try:
            httpx.get(base + "/api/state", timeout=2).raise_for_status()
            return
        except httpx.HTTPError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def test_a_killed_live_recording_is_marked_interrupted_on_the_next_start(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    proc, _ = _serve(runs, port)
    try:
        _wait_up(base)
        # paused before the reset: a running loop would step on until the recording starts
        httpx.post(base + "/api/run", json={"action": "pause"}, timeout=5).raise_for_status()
        httpx.post(base + "/api/run", json={"action": "reset"}, timeout=5).raise_for_status()
        run_id = httpx.post(base + "/api/recording", json={"action": "start"}, timeout=5).json()["run_id"]
        httpx.post(base + "/api/run", json={"action": "start"}, timeout=5).raise_for_status()
        deadline = time.monotonic() + 30
        while httpx.get(base + "/api/recording", timeout=5).json()["n_samples"] < 3000:  # past 0.3 s
            assert time.monotonic() < deadline
            time.sleep(0.05)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=10)
    stale = RunStore(runs, recover=False).get(run_id)
    assert stale.status == "recording"  # what the index said before: for ever, without recovery
    rows = _complete_rows(runs / run_id / "data.csv")
    assert len(rows) >= 3000 and stale.n_samples <= len(rows)  # the index's count lags the file

    port2 = free_port()
    proc, text = _serve(runs, port2)  # the next start of the service finds it
    try:
        assert f"run {run_id} was cut short: marked interrupted" in text, text
        assert f"runs       {runs}\n" in text  # the runs folder, absolute
        _wait_up(f"http://127.0.0.1:{port2}")
        info = httpx.get(f"http://127.0.0.1:{port2}/api/runs/latest", timeout=5).json()["run"]
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=20)
    assert info["id"] == run_id and info["status"] == "interrupted"
    assert info["n_samples"] == len(rows)
    header = (runs / run_id / "data.csv").read_text().split("\n", 1)[0].split(",")
    t = np.array([float(r[header.index("t_s")]) for r in rows])
    assert info["duration_s"] == t[-1]
    assert t[0] == pytest.approx(load_scenario("paper-fig7").machine.ts_s)  # from the first sample on
    # the metrics of the recorded part, by the headless definition: the same cut simulated headless
    # to the same sample gives the same RMS error
    sc = load_scenario("paper-fig7")
    head = simulate(sc, controller="robust", seed=0, duration_s=len(rows) * sc.machine.ts_s).metrics()
    assert info["metrics"]["rms_error_n"] == pytest.approx(head["rms_error_n"], rel=1e-9)
    assert RunStore(runs).recovered == []  # once


def test_a_run_whose_writer_lives_is_left_recording(tmp_path: Path) -> None:
    rec = RunRecorder(tmp_path, kind="live", config={"scenario": "paper-fig7", "controller": "robust",
                                                       "seed": 0}, columns=("t_s", "force_n"))  # fmt: skip
    rec.append({"t_s": [0.0, 0.0002], "force_n": [1.0, 2.0]})
    assert RunStore(tmp_path).get(rec.id).status == "recording"  # the writer still holds its lock
    with open(rec.path / "data.csv", "a") as fh:
        fh.write("0.0004,3.")  # a torn last row, as a kill mid-write leaves it
    rec._lock.close()  # the writer's process is gone: the kernel drops its lock
    store = RunStore(tmp_path)
    assert store.recovered == [rec.id]
    info = store.get(rec.id)
    assert (info.status, info.n_samples, info.duration_s) == ("interrupted", 2, 0.0002)
    assert info.metrics["rms_error_n"] is None  # too few columns for figures of merit: none invented
    assert re.fullmatch(r"\d{8}T\d{6}Z-.*", info.id)
