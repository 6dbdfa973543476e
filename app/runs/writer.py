"""Writing one run folder: the CSV headers and the config first, samples appended and flushed batch by
batch, metrics at the end.

Crash safety: ``config.json`` and the index row are written when the run *starts* (status
``recording``), after the headers of ``data.csv`` and ``events.csv`` (a folder with a config has both
files); sample rows are appended and flushed batch by batch, so whatever was recorded before a
crash is on disk and a reader drops at most one torn last line. While it records, the writer holds an
exclusive ``flock`` on the run's ``.writer.lock``: the kernel releases it when the process dies however
it dies, which is how :mod:`app.runs.recovery` tells a run still being written from an interrupted one.
JSON files are written atomically (temporary file + ``os.replace``).
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import os
import re
import secrets
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from datetime import UTC, datetime
from typing import TYPE_CHECKING, Any

import numpy as np

from app import version
from app.jsonvalues import jsonable
from app.runs.files import BOOL_FIELDS, INT_FIELDS, LOCK_NAME, write_json_atomic, write_verdict
from app.runs.index import KINDS, connect_index, index_metrics, runs_dir, update_row
from controller.channels import FIELDS

if TYPE_CHECKING:
    from controller import SimulationResult


INDEX_UPDATE_S = 1.0  # wall-clock period of index updates (sample count, duration) while recording


def _slug(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", s).strip("-")[:40] or "run"


def csv_lines(cols: Sequence[str], batch: Mapping[str, Any]) -> list[str]:
    """CSV lines for a columnar batch (arrays or lists of equal length), one per sample: flags and whole
    numbers as integers, every other value in the shortest form that reads back to the same float."""
    _batch_length(cols, batch)
    strs: list[list[str]] = []
    for c in cols:
        arr = np.asarray(batch[c])
        if c in BOOL_FIELDS or c in INT_FIELDS:
            strs.append([str(int(v)) for v in arr.astype(np.int64).tolist()])
        else:
            # tolist gives Python floats, whose repr is the shortest exact form ('nan', 'inf' for the rest)
            strs.append([repr(v) for v in arr.astype(float).tolist()])
    return [",".join(row) + "\n" for row in zip(*strs, strict=True)]


ROWS_PER_CHUNK = 40  # rows formatted at a time: about 2 ms of the interpreter for the live ring's columns


def csv_chunks(cols: Sequence[str], batch: Mapping[str, Any], *, rows: int = ROWS_PER_CHUNK,
               pause: Callable[[], None] | None = None) -> Iterator[str]:  # fmt: skip
    """The text of :func:`csv_lines` of ``batch``, ``rows`` lines at a time (the columns' lengths checked
    before the first), calling ``pause`` between two chunks (an :class:`app.live.background.Yielder`
    when the work runs beside the live loop)."""
    n = _batch_length(cols, batch)
    for i in range(0, n, rows):
        if i and pause is not None:
            pause()
        yield "".join(csv_lines(cols, {c: batch[c][i : i + rows] for c in cols}))


def _batch_length(cols: Sequence[str], batch: Mapping[str, Any]) -> int:
    """The common length of the columns ``cols`` of ``batch``; ValueError naming one that differs."""
    n = None
    for c in cols:
        k = len(batch[c])
        if n is None:
            n = k
        elif k != n:
            raise ValueError(f"column {c!r} has {k} values, expected {n}")
    return n or 0


class RunRecorder:
    """Writes one run incrementally. Use as a context manager or call :meth:`close`.

    ``config`` is stored as ``config.json`` (``scenario``, ``controller``, ``seed`` and ``label`` are also
    indexed); ``columns`` are the per-sample fields in file order; ``pause`` is called between two chunks
    of rows formatted (:func:`csv_chunks`).
    """

    def __init__(self, root: str | os.PathLike[str] | None, *, kind: str, config: Mapping[str, Any],
                 columns: Sequence[str], pause: Callable[[], None] | None = None) -> None:  # fmt: skip
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
        self.root = runs_dir(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.kind = kind
        self.columns = tuple(columns)
        self.pause = pause
        self.started_at = datetime.now(UTC).isoformat(timespec="milliseconds")
        stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
        sc_slug = _slug(str(config.get("scenario") or "run"))
        base = f"{stamp}-{sc_slug}-{_slug(str(config.get('controller') or kind))}"
        while True:  # unique even for many runs per second (sweeps, tests)
            self.id = f"{base}-{secrets.token_hex(2)}"
            self.path = self.root / self.id
            try:
                self.path.mkdir()
                break
            except FileExistsError:
                continue
        self._lock = open(self.path / LOCK_NAME, "w")  # noqa: SIM115  # held until close()
        fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        self.config = {"id": self.id, "kind": kind, **dict(config), "millforce_version": version(),
                       "started_at": self.started_at,
                       "columns": list(self.columns)}  # fmt: skip
        # the CSV files (headers flushed) before config.json: a folder that looks like a run has them
        self._data = open(self.path / "data.csv", "w", encoding="utf-8", newline="")  # noqa: SIM115
        self._data.write(",".join(self.columns) + "\n")
        self._data.flush()
        self._events = open(self.path / "events.csv", "w", encoding="utf-8", newline="")  # noqa: SIM115
        self._ev_writer = csv.writer(self._events, lineterminator="\n")
        self._ev_writer.writerow(["t_s", "kind", "detail"])
        self._events.flush()
        write_json_atomic(self.path / "config.json", self.config)
        self.n_samples = 0
        self.last_t_s: float | None = None  # machine time of the newest sample (s)
        self.duration_s: float | None = None  # machine time recorded (s)
        self.closed = False
        self._last_index = 0.0
        seed = config.get("seed")
        with contextlib.closing(connect_index(self.root)) as con, con:
            con.execute(
                "INSERT INTO runs (id, kind, scenario, controller, seed, started_at, n_samples, status,"
                " label) VALUES (?, ?, ?, ?, ?, ?, 0, 'recording', ?)",
                (self.id, kind, config.get("scenario"), config.get("controller"),
                 None if seed is None else int(seed), self.started_at, config.get("label")),
            )  # fmt: skip

    # -- writing -------------------------------------------------------------------------------
    def append(self, batch: Mapping[str, Any], *, span_s: float | None = None) -> int:
        """Append a columnar batch (every recorded column, equal lengths) and flush; returns rows written.
        ``span_s``: the machine time the batch covers (s), added to ``duration_s``; without it the run is
        taken to start at t = 0, and ``duration_s`` is the newest sample's ``t_s``."""
        n = _batch_length(self.columns, batch)
        if not n:
            return 0
        for text in csv_chunks(self.columns, batch, pause=self.pause):
            self._data.write(text)
        self._data.flush()
        self.n_samples += n
        if "t_s" in batch:
            self.last_t_s = float(np.asarray(batch["t_s"])[-1])
        if span_s is not None:
            self.duration_s = (self.duration_s or 0.0) + span_s
        elif self.last_t_s is not None:
            self.duration_s = self.last_t_s
        now = time.monotonic()
        if now - self._last_index >= INDEX_UPDATE_S:
            self._last_index = now
            self.checkpoint()
        return n

    def add_events(self, events: Iterable[tuple[float, str, str]]) -> None:
        """Append events (t_s in s, kind, detail) and flush."""
        for t, kind, detail in events:
            self._ev_writer.writerow([repr(float(t)), kind, detail])
        self._events.flush()

    def checkpoint(self, **extra: Any) -> None:
        """Bring the index row up to date: sample count and duration (and ``extra`` columns)."""
        update_row(self.root, self.id, {"n_samples": self.n_samples, "duration_s": self.duration_s, **extra})

    def close(self, metrics: Mapping[str, Any] | None = None, *, verdict: str | None = None,
              outcomes: list[dict[str, Any]] | None = None, loop: Mapping[str, Any] | None = None,
              nc: Mapping[str, Any] | None = None) -> str:  # fmt: skip
        """Finish the run: write ``metrics.json`` (and ``verdict.json`` with a verdict, ``loop.json`` with
        the design in use at the end: :func:`controller.analysis.loop_analysis.loop_record`, ``nc.json``
        with the NC block table at the end: :func:`controller.run.nc_blocks.nc_blocks`), mark the index
        row complete (a verdict stored meanwhile, :meth:`app.runs.store.RunStore.set_verdict`, is kept unless
        ``verdict`` is given), release the writer lock; returns the run id."""
        if self.closed:
            return self.id
        self._close_files()
        m = jsonable(dict(metrics or {}))
        if loop is not None:
            write_json_atomic(self.path / "loop.json", jsonable(dict(loop)))
        if nc is not None:
            write_json_atomic(self.path / "nc.json", jsonable(dict(nc)))
        write_json_atomic(self.path / "metrics.json", m)
        extra: dict[str, Any] = {**index_metrics(m), "status": "complete"}
        if verdict is not None:
            write_verdict(self.path, verdict, outcomes)
            extra["verdict"] = verdict
        self.checkpoint(**extra)
        self._release()
        return self.id

    def abandon(self) -> None:
        """Stop writing without finishing: the files as they are, the index row still ``recording``, the
        writer lock released, so the next store that opens the runs directory recovers the run as
        ``interrupted`` (app.runs.recovery)."""
        if not self.closed:
            self._close_files()
            self._lock.close()

    def _close_files(self) -> None:
        self.closed = True
        self._data.close()
        self._events.close()

    def _release(self) -> None:
        self._lock.close()  # releases the flock
        with contextlib.suppress(OSError):
            (self.path / LOCK_NAME).unlink()

    def __enter__(self) -> RunRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def result_config(result: SimulationResult, *, scenario_dict: Mapping[str, Any] | None = None,
                  **extra: Any) -> dict[str, Any]:  # fmt: skip
    """The config of a headless result: scenario name (+ its source dict), controller, tuning, seed."""
    sc = result.scenario
    cfg: dict[str, Any] = {
        "scenario": sc.name,
        "scenario_dict": dict(scenario_dict) if scenario_dict is not None else None,
        "controller": result.mode,
        "tuning": sc.tuning.as_dict(),
        "seed": result.seed,
        "duration_s": float(result.data["t_s"][-1]) if len(result) else 0.0,
        "schedule": [{"at_s": ev.at_s, **dict(ev.changes)} for ev in sc.schedule],
    }
    cfg.update(extra)
    return cfg


def record_result(result: SimulationResult, root: str | os.PathLike[str] | None = None, *,
                  kind: str = "headless", scenario_dict: Mapping[str, Any] | None = None,
                  metrics: Mapping[str, Any] | None = None, verdict: str | None = None,
                  **extra: Any) -> str:  # fmt: skip
    """Record a finished headless :class:`controller.SimulationResult`; returns the run id.

    Note ``result.scenario.tuning`` must be the tuning the run used (build the scenario with
    ``Scenario.with_tuning`` rather than passing overrides to ``simulate``) for the config to be exact.
    """
    cols = [f for f in FIELDS if f in result.data]
    rec = RunRecorder(root, kind=kind, config=result_config(result, scenario_dict=scenario_dict, **extra),
                      columns=cols)  # fmt: skip
    rec.append(result.data)
    rec.add_events(result.events)
    return rec.close(
        metrics if metrics is not None else result.metrics(), verdict=verdict, loop=result.loop, nc=result.nc
    )
