"""The recorded runs of a runs directory: listed and queried through its SQLite index
(:mod:`app.runs.index`), read back as :class:`RecordedRun`. Layout::

    runs/
      index.sqlite                 one row per run (id, kind, scenario, controller, seed, started_at, ...)
      20250101T120000Z-paper-fig7-robust-3fa2/
        config.json                scenario (name, source dict), controller mode, tuning, seed, version
        data.csv                   one row per sample; header = the recorded channels (controller.CHANNELS)
        events.csv                 t_s,kind,detail
        metrics.json               figures of merit (written when the run ends, or on recovery)
        loop.json                  the design in use at the end (a model-based controller only)
        nc.json                    the NC block table at the end: the program's blocks and their status
        verdict.json               {"verdict": "pass" | "fail", "outcomes": [...]} of a session's run
        .writer.lock               held (flock) by the process writing the run while it records

A run is referred to by its full id, a unique prefix of it, or ``latest`` (the newest run):
:meth:`RunStore.resolve`. Opening a store recovers runs whose writer died (``kill -9``, power loss):
their index row still says ``recording`` but nobody holds the writer lock, so they are marked
``interrupted`` with sample count, duration and metrics recomputed from their data
(:mod:`app.runs.recovery`).

``RunStore.reindex`` rebuilds the index from the folders. Numbers are written in the shortest form that
reads back to the same float (:func:`app.runs.writer.csv_lines`), so reading a run back returns
bit-identical arrays.
"""

from __future__ import annotations

import builtins
import contextlib
import csv
import io
import json
import os
import re
import sqlite3
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.jsonvalues import jsonable
from app.runs.files import VERDICTS, read_csv_columns, read_verdict, write_verdict
from app.runs.index import (
    INDEX_COLUMNS,
    INDEX_METRICS,
    INDEX_NAME,
    KINDS,
    STATUSES,
    connect_index,
    runs_dir,
)
from app.runs.metrics import recorded_span
from app.runs.recovery import recover_interrupted

LATEST = "latest"


class RunNotFoundError(KeyError):
    """No run with that id (or prefix) in the runs directory."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class AmbiguousRunError(RunNotFoundError):
    """A run-id prefix that several runs share; ``candidates`` are their ids, newest first."""

    def __init__(self, prefix: str, candidates: list[str]) -> None:
        super().__init__(prefix)
        self.prefix = prefix
        self.candidates = candidates

    def __str__(self) -> str:
        return f"{self.prefix!r} matches {len(self.candidates)} runs: {', '.join(self.candidates)}"


@dataclass
class RunInfo:
    """One row of the index. ``duration_s`` is the machine time recorded, the run's length (s)."""

    id: str
    kind: str
    scenario: str | None
    controller: str | None
    seed: int | None
    started_at: str
    duration_s: float | None
    n_samples: int
    status: str  # one of STATUSES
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
    loop: dict[str, Any] | None = None  # loop.json: the design in use at the end of the run
    nc: dict[str, Any] | None = None  # nc.json: the NC block table at the end (controller.run.nc_blocks)

    def __len__(self) -> int:
        return len(self.data.get("t_s", ()))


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

    def __init__(self, root: str | os.PathLike[str] | None = None, *, recover: bool = True) -> None:
        self.root = runs_dir(root)
        self.recovered: list[str] = []
        if recover and (self.root / INDEX_NAME).is_file():
            self.recovered = recover_interrupted(self.root)

    def _con(self) -> sqlite3.Connection:
        self.root.mkdir(parents=True, exist_ok=True)
        return connect_index(self.root)

    def list(self, *, kind: str | None = None, scenario: str | None = None, controller: str | None = None,
             limit: int | None = None) -> list[RunInfo]:  # fmt: skip
        """Runs, newest first, optionally filtered."""
        where: list[str] = []
        args: list[str | int] = []
        for col, val in (("kind", kind), ("scenario", scenario), ("controller", controller)):
            if val is not None:
                where.append(f"{col} = ?")
                args.append(val)
        sql = "SELECT " + ", ".join(INDEX_COLUMNS) + " FROM runs"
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
            sql = "SELECT " + ", ".join(INDEX_COLUMNS) + " FROM runs WHERE id = ?"
            row = con.execute(sql, (run_id,)).fetchone()
        if row is None:
            raise RunNotFoundError(run_id)
        return RunInfo.from_row(row)

    def resolve(self, ref: str) -> str:
        """The full id of the run ``ref`` names: a full id, a unique prefix, or ``latest`` (the newest
        run). RunNotFoundError when none matches, AmbiguousRunError (listing them) when several do."""
        with contextlib.closing(self._con()) as con:
            if ref == LATEST:
                row = con.execute("SELECT id FROM runs ORDER BY started_at DESC, id DESC LIMIT 1").fetchone()
                if row is None:
                    raise RunNotFoundError(f"no runs in {self.root}")
                return str(row[0])
            if con.execute("SELECT 1 FROM runs WHERE id = ?", (ref,)).fetchone():
                return ref
            rows = con.execute("SELECT id FROM runs WHERE substr(id, 1, ?) = ?"
                               " ORDER BY started_at DESC, id DESC", (len(ref), ref)).fetchall()  # fmt: skip
        ids = [str(r[0]) for r in rows]
        if not ids:
            if (self.root / ref / "config.json").is_file() and self._safe(ref):  # a folder the index lost
                return ref
            raise RunNotFoundError(f"no run {ref!r} in {self.root}")
        if len(ids) > 1:
            raise AmbiguousRunError(ref, ids)
        return ids[0]

    @staticmethod
    def _safe(run_id: str) -> bool:
        return bool(re.fullmatch(r"[A-Za-z0-9_.-]+", run_id)) and not run_id.startswith(".")

    def set_verdict(self, ref: str, verdict: str,
                    outcomes: builtins.list[dict[str, Any]] | None = None) -> RunInfo:  # fmt: skip
        """Store a session's verdict (``pass`` | ``fail``) with the run: ``verdict.json`` in its folder and
        the index row. Returns the updated row."""
        if verdict not in VERDICTS:
            raise ValueError(f"verdict must be one of {', '.join(VERDICTS)}, got {verdict!r}")
        run_id = self.resolve(ref)
        write_verdict(self.path(run_id), verdict, outcomes)
        with contextlib.closing(self._con()) as con, con:
            con.execute("UPDATE runs SET verdict = ? WHERE id = ?", (verdict, run_id))
        return self.get(run_id)

    def path(self, run_id: str) -> Path:
        """The folder of a run (checked: ids never escape the runs directory)."""
        if not self._safe(run_id):
            raise RunNotFoundError(run_id)
        p = self.root / run_id
        if not (p / "config.json").is_file():
            raise RunNotFoundError(run_id)
        return p

    def read(self, run_id: str, *, samples: bool = True) -> RecordedRun:
        """Everything of one run (without ``samples``: all but its per-sample data, which stays empty);
        a run still recording (or cut short by a crash) reads as far as written."""
        p = self.path(run_id)
        try:
            info = self.get(run_id)
        except RunNotFoundError:  # folder without index row (index lost): still readable
            info = _info_from_folder(p)
        return read_run_folder(p, info, samples=samples)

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
                marks = ", ".join("?" * len(INDEX_COLUMNS))
                con.execute(
                    "INSERT INTO runs (" + ", ".join(INDEX_COLUMNS) + ") VALUES (" + marks + ")",
                    (i.id, i.kind, i.scenario, i.controller, i.seed, i.started_at, i.duration_s, i.n_samples,
                     i.status, *[int(v) if isinstance(v, bool) else v for v in
                                 (i.metrics.get(k) for k in INDEX_METRICS)], i.verdict, i.label),
                )  # fmt: skip
                added += 1
        return added

    def __iter__(self) -> Iterator[RunInfo]:
        return iter(self.list())


def _folder_status(p: Path, metrics: dict[str, Any]) -> str:
    if not (p / "metrics.json").is_file():
        return "recording"
    return "interrupted" if metrics.get("interrupted") else "complete"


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
        duration_s=recorded_span(np.empty(0) if t is None else t, cfg).get("duration_s"),
        n_samples=0 if t is None else len(t),
        status=_folder_status(p, metrics),
        metrics={k: metrics.get(k) for k in INDEX_METRICS}, verdict=read_verdict(p), label=cfg.get("label"),
    )  # fmt: skip


def read_run_folder(p: Path, info: RunInfo | None = None, *, samples: bool = True) -> RecordedRun:
    """Read a run folder directly (a path given on the command line, or a copied folder); without
    ``samples``, its data stays empty."""
    p = Path(p)
    config = json.loads((p / "config.json").read_text(encoding="utf-8"))
    data = read_csv_columns((p / "data.csv").read_text(encoding="utf-8")) if samples else {}
    metrics = {}
    if (p / "metrics.json").is_file():
        metrics = json.loads((p / "metrics.json").read_text(encoding="utf-8"))
    loop = json.loads((p / "loop.json").read_text(encoding="utf-8")) if (p / "loop.json").is_file() else None
    nc = json.loads((p / "nc.json").read_text(encoding="utf-8")) if (p / "nc.json").is_file() else None
    return RecordedRun(info or _info_from_folder(p), p, config, data, _read_events(p / "events.csv"), metrics,
                       loop, nc)  # fmt: skip


# KINDS, INDEX_METRICS, STATUSES, runs_dir and read_csv_columns belong to app.runs.index and
# app.runs.files; named here too, since readers of runs look for them beside the store
__all__ = ["INDEX_METRICS", "KINDS", "LATEST", "STATUSES", "AmbiguousRunError", "RecordedRun", "RunInfo",
           "RunNotFoundError", "RunStore", "read_csv_columns", "read_run_folder", "runs_dir"]  # fmt: skip
