"""Recovery of runs whose writer died: an index row still ``recording`` whose writer lock nobody holds
(the process was killed) is marked ``interrupted``, and its sample count, duration and metrics are
recomputed from the rows its ``data.csv`` holds."""

from __future__ import annotations

import contextlib
import fcntl
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.runs.metrics import recorded_metrics
from app.runs.store import LOCK_NAME, connect_index, read_csv_columns
from app.runs.writer import index_metrics, write_json_atomic

if TYPE_CHECKING:
    from app.runs.store import RunStore


def writer_alive(run_path: Path) -> bool:
    """Whether a process holds the run's writer lock (a missing lock file: no writer)."""
    lock = run_path / LOCK_NAME
    if not lock.is_file():
        return False
    with open(lock, "a") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(fh, fcntl.LOCK_UN)
        return False


def recover_interrupted(store: RunStore) -> list[str]:
    """Mark every run of ``store`` whose writer is gone ``interrupted``; returns their ids."""
    with contextlib.closing(connect_index(store.root)) as con:
        ids = [str(r[0]) for r in con.execute("SELECT id FROM runs WHERE status = 'recording'")]
    done = []
    for run_id in ids:
        p = store.root / run_id
        if not (p / "config.json").is_file() or writer_alive(p):
            continue
        metrics = interrupted_metrics(p)
        write_json_atomic(p / "metrics.json", metrics)
        cols: dict[str, Any] = {**index_metrics(metrics), "status": "interrupted",
                                "n_samples": metrics["n_samples"], "duration_s": metrics.get("duration_s")}
        sets = ", ".join(f"{k} = ?" for k in cols)
        with contextlib.closing(connect_index(store.root)) as con, con:
            con.execute(f"UPDATE runs SET {sets} WHERE id = ? AND status = 'recording'",
                        (*cols.values(), run_id))
        with contextlib.suppress(OSError):
            (p / LOCK_NAME).unlink()
        done.append(run_id)
    return done


def interrupted_metrics(p: Path) -> dict[str, Any]:
    """Metrics of an interrupted run folder from the complete rows of its data (a torn last row is
    dropped), marked ``interrupted``."""
    config = json.loads((p / "config.json").read_text(encoding="utf-8"))
    data_csv = p / "data.csv"
    data = read_csv_columns(data_csv.read_text(encoding="utf-8")) if data_csv.is_file() else {}
    return {**recorded_metrics(data, config), "interrupted": True}
