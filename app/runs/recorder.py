"""Recorded runs: one folder per run in a runs directory, and an SQLite index to list and query them.

Layout of a runs directory (default ``./runs``, else ``$MILLFORCE_RUNS_DIR`` or an explicit path)::

    runs/
      index.sqlite                 one row per run (id, kind, scenario, controller, seed, started_at, ...)
      20250101T120000Z-paper-fig7-robust-3fa2/
        config.json                scenario (name, source dict), controller mode, tuning, seed, version
        data.csv                   one row per sample; header = the recorded columns (controller.FIELDS)
        events.csv                 t_s,kind,detail
        metrics.json               figures of merit (written when the run ends)

Crash safety: ``config.json`` and the index row are written when the run *starts* (status
``recording``); sample rows are appended and flushed batch by batch, so whatever was recorded before a
crash is on disk and a reader drops at most one torn last line. JSON files are written atomically
(temporary file + ``os.replace``). ``RunStore.reindex`` rebuilds the index from the folders.

Numbers are written with ``repr(float)`` (shortest round-trip form), so reading a run back returns
bit-identical arrays.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import re
import secrets
import sqlite3
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from app import version
from app.live.ring import BOOL_FIELDS as RING_BOOL
from app.live.ring import INT_FIELDS as RING_INT
from controller.channels import FIELDS

if TYPE_CHECKING:
    from controller import SimulationResult

RUNS_ENV = "MILLFORCE_RUNS_DIR"
INDEX_NAME = "index.sqlite"
KINDS = ("headless", "session", "live")
BOOL_FIELDS = RING_BOOL
INT_FIELDS = RING_INT | {"seq"}
# metrics copied into the index so runs can be queried without opening their folders
INDEX_METRICS = ("rms_error_n", "post_step_rms_error_n", "saturated_fraction", "mean_force_n", "reachable")
INDEX_UPDATE_S = 1.0  # wall-clock period of index updates (sample count, duration) while recording

_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    id TEXT PRIMARY KEY,
    kind TEXT NOT NULL,
    scenario TEXT,
    controller TEXT,
    seed INTEGER,
    started_at TEXT NOT NULL,
    duration_s REAL,
    n_samples INTEGER NOT NULL DEFAULT 0,
    status TEXT NOT NULL,
    rms_error_n REAL,
    post_step_rms_error_n REAL,
    saturated_fraction REAL,
    mean_force_n REAL,
    reachable INTEGER,
    verdict TEXT,
    label TEXT
)
"""
_COLUMNS = ("id", "kind", "scenario", "controller", "seed", "started_at", "duration_s", "n_samples", "status",
            *INDEX_METRICS, "verdict", "label")  # fmt: skip


class RunNotFoundError(KeyError):
    """No run with that id in the runs directory."""


def runs_dir(explicit: str | os.PathLike[str] | None = None) -> Path:
    """The runs directory: ``explicit``, else ``$MILLFORCE_RUNS_DIR``, else ``./runs``."""
    return Path(explicit or os.environ.get(RUNS_ENV) or "runs")


def jsonable(v: Any) -> Any:
    """Plain JSON values: numpy scalars/arrays to Python, tuples to lists, NaN/inf to None (strict JSON)."""
    if isinstance(v, Mapping):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple | np.ndarray):
        return [jsonable(x) for x in v]
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def write_json_atomic(path: Path, obj: Any) -> None:
    """Write JSON so a reader sees the old file or the new one, never half of one."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(jsonable(obj), f, indent=2, sort_keys=False, allow_nan=False)
        f.write("\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _slug(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", s).strip("-")[:40] or "run"


def _connect(root: Path) -> sqlite3.Connection:
    # one short-lived connection per operation: safe from any thread (the live recorder, web handlers)
    con = sqlite3.connect(root / INDEX_NAME, timeout=10.0)
    con.row_factory = sqlite3.Row
    with contextlib.suppress(sqlite3.OperationalError):
        con.execute("PRAGMA journal_mode=WAL")  # readers do not block the recorder
    con.execute(_SCHEMA)
    return con


def csv_lines(cols: Sequence[str], batch: Mapping[str, Any]) -> list[str]:
    """CSV lines for a columnar batch (arrays or lists of equal length), one per sample: flags and whole
    numbers as integers, every other value in the shortest form that reads back to the same float."""
    strs: list[list[str]] = []
    n = None
    for c in cols:
        arr = np.asarray(batch[c])
        if n is None:
            n = len(arr)
        elif len(arr) != n:
            raise ValueError(f"column {c!r} has {len(arr)} values, expected {n}")
        if c in BOOL_FIELDS or c in INT_FIELDS:
            strs.append([str(int(v)) for v in arr.astype(np.int64).tolist()])
        else:
            # tolist gives Python floats, whose repr is the shortest exact form ('nan', 'inf' for the rest)
            strs.append([repr(v) for v in arr.astype(float).tolist()])
    return [",".join(row) + "\n" for row in zip(*strs, strict=True)]


@dataclass
class RunInfo:
    """One row of the index. ``duration_s`` is machine time recorded (s)."""

    id: str
    kind: str
    scenario: str | None
    controller: str | None
    seed: int | None
    started_at: str
    duration_s: float | None
    n_samples: int
    status: str  # "recording" | "complete"
    metrics: dict[str, Any] = field(default_factory=dict)
    verdict: str | None = None
    label: str | None = None

    @classmethod
    def from_row(cls, row: sqlite3.Row) -> RunInfo:
        d = dict(row)
        metrics = {k: d.pop(k) for k in INDEX_METRICS}
        if metrics["reachable"] is not None:
            metrics["reachable"] = bool(metrics["reachable"])
        return cls(metrics=metrics, **d)

    def as_dict(self) -> dict[str, Any]:
        return jsonable(
            {"id": self.id, "kind": self.kind, "scenario": self.scenario, "controller": self.controller,
             "seed": self.seed, "started_at": self.started_at, "duration_s": self.duration_s,
             "n_samples": self.n_samples, "status": self.status, "verdict": self.verdict,
             "label": self.label, "metrics": self.metrics}
        )  # fmt: skip


@dataclass
class RecordedRun:
    """A run read back: its folder, config, per-sample columns, events (t_s, kind, detail), metrics."""

    info: RunInfo
    path: Path
    config: dict[str, Any]
    data: dict[str, np.ndarray]
    events: list[tuple[float, str, str]]
    metrics: dict[str, Any]

    def __len__(self) -> int:
        return len(self.data.get("t_s", ()))


class RunRecorder:
    """Writes one run incrementally. Use as a context manager or call :meth:`close`.

    ``config`` is stored as ``config.json`` (``scenario``, ``controller``, ``seed`` and ``label`` are also
    indexed); ``columns`` are the per-sample fields in file order.
    """

    def __init__(self, root: str | os.PathLike[str] | None, *, kind: str, config: Mapping[str, Any],
                 columns: Sequence[str]) -> None:  # fmt: skip
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
        self.root = runs_dir(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.kind = kind
        self.columns = tuple(columns)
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
        self.config = {"id": self.id, "kind": kind, **dict(config), "millforce_version": version(),
                       "started_at": self.started_at,
                       "columns": list(self.columns)}  # fmt: skip
        write_json_atomic(self.path / "config.json", self.config)
        self._data = open(self.path / "data.csv", "w", encoding="utf-8", newline="")  # noqa: SIM115
        self._data.write(",".join(self.columns) + "\n")
        self._data.flush()
        self._events = open(self.path / "events.csv", "w", encoding="utf-8", newline="")  # noqa: SIM115
        self._ev_writer = csv.writer(self._events, lineterminator="\n")
        self._ev_writer.writerow(["t_s", "kind", "detail"])
        self._events.flush()
        self.n_samples = 0
        self.last_t_s: float | None = None
        self.closed = False
        self._last_index = 0.0
        seed = config.get("seed")
        with contextlib.closing(_connect(self.root)) as con, con:
            con.execute(
                "INSERT INTO runs (id, kind, scenario, controller, seed, started_at, n_samples, status,"
                " label) VALUES (?, ?, ?, ?, ?, ?, 0, 'recording', ?)",
                (self.id, kind, config.get("scenario"), config.get("controller"),
                 None if seed is None else int(seed), self.started_at, config.get("label")),
            )  # fmt: skip

    # -- writing -------------------------------------------------------------------------------
    def append(self, batch: Mapping[str, Any]) -> int:
        """Append a columnar batch (every recorded column, equal lengths) and flush; returns rows written."""
        lines = csv_lines(self.columns, batch)
        if not lines:
            return 0
        self._data.writelines(lines)
        self._data.flush()
        self.n_samples += len(lines)
        if "t_s" in batch:
            self.last_t_s = float(np.asarray(batch["t_s"])[-1])
        now = time.monotonic()
        if now - self._last_index >= INDEX_UPDATE_S:
            self._last_index = now
            self._update_index()
        return len(lines)

    def add_events(self, events: Iterable[tuple[float, str, str]]) -> None:
        """Append events (t_s in s, kind, detail) and flush."""
        for t, kind, detail in events:
            self._ev_writer.writerow([repr(float(t)), kind, detail])
        self._events.flush()

    def _update_index(self, **extra: Any) -> None:
        cols = {"n_samples": self.n_samples, "duration_s": self.last_t_s, **extra}
        sets = ", ".join(f"{k} = ?" for k in cols)
        with contextlib.closing(_connect(self.root)) as con, con:
            con.execute(f"UPDATE runs SET {sets} WHERE id = ?", (*cols.values(), self.id))

    def close(self, metrics: Mapping[str, Any] | None = None, *, verdict: str | None = None) -> str:
        """Finish the run: write ``metrics.json``, mark the index row complete; returns the run id."""
        if self.closed:
            return self.id
        self.closed = True
        self._data.close()
        self._events.close()
        m = jsonable(dict(metrics or {}))
        write_json_atomic(self.path / "metrics.json", m)
        extra: dict[str, Any] = {"status": "complete", "verdict": verdict}
        for k in INDEX_METRICS:
            v = m.get(k)
            extra[k] = int(v) if isinstance(v, bool) else v
        self._update_index(**extra)
        return self.id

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
    return rec.close(metrics if metrics is not None else result.metrics(), verdict=verdict)


def read_csv_columns(text: str) -> dict[str, np.ndarray]:
    """Columns of a data.csv; a torn last line (crash while writing) is dropped."""
    lines = text.split("\n")
    if not lines or not lines[0]:
        return {}
    header = lines[0].split(",")
    body = lines[1:]
    # the file ends with "\n" when complete; anything after the last newline is a torn row
    body = body[:-1]
    rows = [ln.split(",") for ln in body if ln]
    rows = [r for r in rows if len(r) == len(header)]
    out: dict[str, np.ndarray] = {}
    arr = np.array(rows, dtype=float).reshape(len(rows), len(header))
    for j, name in enumerate(header):
        col = arr[:, j]
        if name in BOOL_FIELDS:
            out[name] = col.astype(bool)
        elif name in INT_FIELDS:
            out[name] = col.astype(int)
        else:
            out[name] = col
    return out


def _read_events(path: Path) -> list[tuple[float, str, str]]:
    if not path.is_file():
        return []
    text = path.read_text(encoding="utf-8")
    out = []
    for row in list(csv.reader(io.StringIO(text)))[1:]:
        if len(row) == 3:
            with contextlib.suppress(ValueError):
                out.append((float(row[0]), row[1], row[2]))
    return out


class RunStore:
    """Query and read the runs of one runs directory."""

    def __init__(self, root: str | os.PathLike[str] | None = None) -> None:
        self.root = runs_dir(root)

    def _con(self) -> sqlite3.Connection:
        self.root.mkdir(parents=True, exist_ok=True)
        return _connect(self.root)

    def list(self, *, kind: str | None = None, scenario: str | None = None, controller: str | None = None,
             limit: int | None = None) -> list[RunInfo]:  # fmt: skip
        """Runs, newest first, optionally filtered."""
        where, args = [], []
        for col, val in (("kind", kind), ("scenario", scenario), ("controller", controller)):
            if val is not None:
                where.append(f"{col} = ?")
                args.append(val)
        sql = "SELECT " + ", ".join(_COLUMNS) + " FROM runs"
        if where:
            sql += " WHERE " + " AND ".join(where)
        sql += " ORDER BY started_at DESC, id DESC"
        if limit is not None:
            sql += " LIMIT ?"
            args.append(int(limit))
        with contextlib.closing(self._con()) as con:
            return [RunInfo.from_row(r) for r in con.execute(sql, args)]

    def get(self, run_id: str) -> RunInfo:
        with contextlib.closing(self._con()) as con:
            sql = "SELECT " + ", ".join(_COLUMNS) + " FROM runs WHERE id = ?"
            row = con.execute(sql, (run_id,)).fetchone()
        if row is None:
            raise RunNotFoundError(run_id)
        return RunInfo.from_row(row)

    def path(self, run_id: str) -> Path:
        """The folder of a run (checked: ids never escape the runs directory)."""
        if not re.fullmatch(r"[A-Za-z0-9_.-]+", run_id) or run_id.startswith("."):
            raise RunNotFoundError(run_id)
        p = self.root / run_id
        if not (p / "config.json").is_file():
            raise RunNotFoundError(run_id)
        return p

    def read(self, run_id: str) -> RecordedRun:
        """Everything of one run; a run still recording (or cut short by a crash) reads as far as written."""
        p = self.path(run_id)
        try:
            info = self.get(run_id)
        except RunNotFoundError:  # folder without index row (index lost): still readable
            info = _info_from_folder(p)
        return read_run_folder(p, info)

    def data_csv_path(self, run_id: str) -> Path:
        return self.path(run_id) / "data.csv"

    def reindex(self) -> int:
        """Rebuild index rows from the run folders (after the index was lost); returns rows added."""
        added = 0
        with contextlib.closing(self._con()) as con, con:
            known = {r[0] for r in con.execute("SELECT id FROM runs")}
            for p in sorted(self.root.iterdir()):
                if p.name in known or not (p / "config.json").is_file():
                    continue
                i = _info_from_folder(p)
                marks = ", ".join("?" * len(_COLUMNS))
                con.execute(
                    "INSERT INTO runs (" + ", ".join(_COLUMNS) + ") VALUES (" + marks + ")",
                    (i.id, i.kind, i.scenario, i.controller, i.seed, i.started_at, i.duration_s, i.n_samples,
                     i.status, *[int(v) if isinstance(v, bool) else v for v in
                                 (i.metrics.get(k) for k in INDEX_METRICS)], i.verdict, i.label),
                )  # fmt: skip
                added += 1
        return added

    def __iter__(self) -> Iterator[RunInfo]:
        return iter(self.list())


def _info_from_folder(p: Path) -> RunInfo:
    cfg = json.loads((p / "config.json").read_text(encoding="utf-8"))
    metrics = {}
    if (p / "metrics.json").is_file():
        metrics = json.loads((p / "metrics.json").read_text(encoding="utf-8"))
    data_csv = p / "data.csv"
    data = read_csv_columns(data_csv.read_text(encoding="utf-8")) if data_csv.is_file() else {}
    t = data.get("t_s")
    return RunInfo(
        id=p.name, kind=cfg.get("kind", "headless"), scenario=cfg.get("scenario"),
        controller=cfg.get("controller"), seed=cfg.get("seed"), started_at=cfg.get("started_at", ""),
        duration_s=float(t[-1]) if t is not None and len(t) else None, n_samples=0 if t is None else len(t),
        status="complete" if (p / "metrics.json").is_file() else "recording",
        metrics={k: metrics.get(k) for k in INDEX_METRICS}, verdict=None, label=cfg.get("label"),
    )  # fmt: skip


def read_run_folder(p: Path, info: RunInfo | None = None) -> RecordedRun:
    """Read a run folder directly (a path given on the command line, or a copied folder)."""
    p = Path(p)
    config = json.loads((p / "config.json").read_text(encoding="utf-8"))
    data = read_csv_columns((p / "data.csv").read_text(encoding="utf-8"))
    metrics = {}
    if (p / "metrics.json").is_file():
        metrics = json.loads((p / "metrics.json").read_text(encoding="utf-8"))
    return RecordedRun(info or _info_from_folder(p), p, config, data, _read_events(p / "events.csv"), metrics)


# ------------------------------------------------------------------------------------------------
# live recording: every sample from the loop's ring buffer (not the decimated UI stream)
# ------------------------------------------------------------------------------------------------
# ring fields recorded, in file order: every channel of a sample (controller.channels), then what only the
# live loop knows (the reachable range it sampled, its run number)
LIVE_COLUMNS = ("seq", *FIELDS, "reach_min_n", "reach_max_n", "run_id")
LIVE_POLL_S = 0.05  # the ring keeps 60 s of machine time: even at 30× real time this loses nothing


class LiveStats:
    """Figures of merit of a live recording, accumulated batch by batch (O(1) memory, any length):
    force error RMS and max, mean force, saturated fraction, reachability over the sampled band."""

    def __init__(self) -> None:
        self.n = 0
        self.n_finite = 0
        self.sum_sq = 0.0
        self.max_abs_err = 0.0
        self.sum_f = 0.0
        self.n_sat = 0
        self.n_reach_ok = 0
        self.max_abs_cmd = 0.0
        self.t0: float | None = None
        self.t1: float | None = None

    def add(self, batch: Mapping[str, np.ndarray]) -> None:
        f = np.asarray(batch["force_n"], dtype=float)
        if len(f) == 0:
            return
        ref = np.asarray(batch["reference_n"], dtype=float)
        fin = np.isfinite(f)
        err = (f - ref)[fin]
        self.n += len(f)
        self.n_finite += int(np.sum(fin))
        self.sum_sq += float(np.sum(err * err))
        if len(err):
            self.max_abs_err = max(self.max_abs_err, float(np.max(np.abs(err))))
        self.sum_f += float(np.sum(f[fin]))
        self.n_sat += int(np.sum(np.asarray(batch["saturated"]) != 0))
        lo, hi = np.asarray(batch["reach_min_n"]), np.asarray(batch["reach_max_n"])
        self.n_reach_ok += int(np.sum((ref >= lo) & (ref <= hi)))
        self.max_abs_cmd = max(self.max_abs_cmd, float(np.max(np.abs(batch["command_um"]))))
        t = np.asarray(batch["t_s"], dtype=float)
        self.t0 = float(t[0]) if self.t0 is None else self.t0
        self.t1 = float(t[-1])

    def metrics(self) -> dict[str, Any]:
        if self.n == 0:
            return {"n_samples": 0}
        nf = self.n_finite
        return {
            "n_samples": self.n,
            "duration_s": (self.t1 or 0.0) - (self.t0 or 0.0),
            "rms_error_n": math.sqrt(self.sum_sq / nf) if nf else None,
            "max_abs_error_n": self.max_abs_err if nf else None,
            "mean_force_n": self.sum_f / nf if nf else None,
            "saturated_fraction": self.n_sat / self.n,
            "max_abs_command_um": self.max_abs_cmd,
            "nonfinite_force_samples": self.n - nf,
            "reachable": self.n_reach_ok == self.n,
            "reachable_fraction": self.n_reach_ok / self.n,
        }


class LiveRecorder:
    """Records the live loop: a thread polls the loop's ring (``loop.ring.read``) and event log and
    appends every new sample to a :class:`RunRecorder` (kind ``live``). ``loop`` is an
    :class:`app.live.loop.LiveLoop` (duck-typed: ``ring``, ``events(since)``, ``state()``, ``event_ids``)."""

    def __init__(self, loop: Any, root: str | os.PathLike[str] | None = None, *, label: str | None = None,
                 scenario_dict: Mapping[str, Any] | None = None) -> None:  # fmt: skip
        import threading

        self.loop = loop
        self.root = runs_dir(root)
        st = loop.state()
        self.start_seq = int(loop.ring.written)
        self._since = self.start_seq
        self._event_since = int(loop.event_ids[1])
        self.lost_samples = 0
        self.stats = LiveStats()
        sdict = dict(scenario_dict) if scenario_dict else None
        cfg = {"scenario": st.get("scenario"), "scenario_dict": sdict,
               "controller": st.get("mode"), "tuning": st.get("tuning"), "seed": st.get("seed"),
               "label": label, "start_seq": self.start_seq, "start_t_s": st.get("t_s"),
               "speed": (st.get("health") or {}).get("speed")}  # fmt: skip
        self.rec = RunRecorder(self.root, kind="live", config=cfg, columns=LIVE_COLUMNS)
        self.id = self.rec.id
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._main, name=f"millforce-rec-{self.id}", daemon=True)
        self._thread.start()

    def _main(self) -> None:
        while not self._stop.wait(LIVE_POLL_S):
            self.poll()

    def poll(self) -> int:
        """Copy what is new in the ring and the event log to disk; returns samples appended."""
        with self._lock:
            if self.rec.closed:
                return 0
            ring = self.loop.ring
            fields = [c for c in LIVE_COLUMNS if c != "seq"]
            seq, cols = ring.read(self._since, fields=fields)
            n = len(seq)
            if n:
                expected = self._since + 1
                if int(seq[0]) > expected:  # the ring overwrote samples before we came (only if starved)
                    gap = int(seq[0]) - expected
                    self.lost_samples += gap
                    self.rec.add_events([(float(cols["t_s"][0]), "recording_gap", f"{gap} samples lost")])
                batch = dict(cols)
                batch["seq"] = seq
                batch["run_id"] = np.where(np.isfinite(batch["run_id"]), batch["run_id"], 0.0)
                self.rec.append(batch)
                self.stats.add(batch)
                self._since = int(seq[-1])
            evs = self.loop.events(self._event_since)
            if evs:
                self.rec.add_events([(e["t_s"], e["kind"], e["detail"]) for e in evs])
                self._event_since = int(evs[-1]["id"])
            return n

    @property
    def n_samples(self) -> int:
        return self.rec.n_samples

    def status(self) -> dict[str, Any]:
        return {"recording": not self.rec.closed, "run_id": self.id, "n_samples": self.rec.n_samples,
                "duration_s": self.rec.last_t_s, "lost_samples": self.lost_samples}  # fmt: skip

    def stop(self) -> str:
        """Take the last samples, write metrics, close; returns the run id."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        self.poll()
        with self._lock:
            if self.rec.closed:
                return self.id
            m = self.stats.metrics()
            m["lost_samples"] = self.lost_samples
            return self.rec.close(m)
