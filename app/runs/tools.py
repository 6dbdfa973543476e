"""How far each tool has worn, kept beside the recorded runs: one record per tool id
(:class:`controller.process.tool_record.ToolRecord`: cut length, the first cut's learned reference, the
force growth) in ``tools.json`` of the runs directory, an object keyed by tool id, each entry the record
with ``updated_at`` (UTC, ISO 8601), ``runs`` (how many runs cut with it) and ``last_run`` (the latest
one's id: a recorded run's, or ``live-<start>-<n>`` for the live loop's run n).

Who writes: ``millforce record`` after its run, and the live service — :class:`ToolKeeper` every
``KEEP_EVERY_S`` of wall time while the tool cuts and when it stops, and at once the record the loop
thread hands it when a run ends (a reset, a scenario switch; the next run continues from that exact cut
length, taken from memory while the write is pending). A run of a
tool with a record starts its wear monitor from it (:meth:`controller.Simulator.use_tool_record`).
Writes are atomic (temporary file + ``os.replace``) and serialised by a lock per store object.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import threading
from datetime import UTC, datetime
from typing import Any

from app.runs.files import write_json_atomic
from app.runs.index import runs_dir
from controller.process.tool_record import ToolRecord, ToolRecordError, check_tool_id

log = logging.getLogger(__name__)

STORE_NAME = "tools.json"
KEEP_EVERY_S = 1.0  # wall time between two saves of the live tool while it cuts


class ToolStore:
    """The tool records of the runs directory ``root`` (None: ``$MILLFORCE_RUNS`` or ./runs)."""

    def __init__(self, root: str | os.PathLike[str] | None = None) -> None:
        self.root = runs_dir(root)
        self.path = self.root / STORE_NAME
        self._lock = threading.Lock()

    def _read(self) -> dict[str, Any]:
        if not self.path.exists():
            return {}
        data = json.loads(self.path.read_text(encoding="utf-8"))
        if not isinstance(data, dict):
            raise ToolRecordError(f"{self.path}: not an object of tool records")
        return data

    def entries(self) -> list[dict[str, Any]]:
        """Every stored entry (the record's fields, ``updated_at``, ``runs``, ``last_run``), by tool id.
        An unreadable file raises (OSError, ValueError); an unreadable entry is left out (logged)."""
        with self._lock:
            data = self._read()
        out = []
        for tool in sorted(data):
            entry = data[tool]
            try:
                rec = ToolRecord.from_dict({k: v for k, v in entry.items() if k in _RECORD_FIELDS})
            except (ToolRecordError, TypeError, AttributeError) as exc:
                log.warning("tool record %r in %s not read: %s", tool, self.path, exc)
                continue
            out.append({**rec.as_dict(), "updated_at": entry.get("updated_at"), "runs": entry.get("runs", 0),
                        "last_run": entry.get("last_run")})  # fmt: skip
        return out

    def load(self, tool: str) -> ToolRecord | None:
        """The record of ``tool``, or None (also for an unreadable store: the run then learns its tool
        anew, it does not fail)."""
        try:
            with self._lock:
                entry = self._read().get(tool)
            if entry is None:
                return None
            return ToolRecord.from_dict({k: v for k, v in entry.items() if k in _RECORD_FIELDS})
        except (OSError, ValueError, TypeError, AttributeError) as exc:
            log.warning("tool record of %r not read from %s: %s", tool, self.path, exc)
            return None

    def save(self, record: ToolRecord, run: str | None = None) -> bool:
        """Store ``record`` for its tool (``run``: the run it comes from, counted once). A record with less
        cut length than the stored one for the same run is older and is not stored (a keeper's snapshot
        from before the run ended); returns whether it was stored."""
        with self._lock:
            self.root.mkdir(parents=True, exist_ok=True)
            try:
                data = self._read()
            except (OSError, ValueError) as exc:  # a damaged file is replaced, not kept failing
                log.warning("tool records in %s not readable, starting afresh: %s", self.path, exc)
                data = {}
            old = data.get(record.tool)
            old = old if isinstance(old, dict) else {}
            same_run = run is not None and old.get("last_run") == run
            if same_run and float(old.get("cut_length_mm") or 0.0) > record.cut_length_mm:
                return False
            runs = int(old.get("runs") or 0) + (0 if same_run or run is None else 1)
            data[record.tool] = {**record.as_dict(), "updated_at": _now(), "runs": runs,
                                 "last_run": run if run is not None else old.get("last_run")}  # fmt: skip
            write_json_atomic(self.path, data)
            return True

    def forget(self, tool: str) -> bool:
        """Remove the record of ``tool`` (a new tool in its place: its next cut learns); whether there was
        one."""
        check_tool_id(tool)
        with self._lock:
            data = self._read()
            if tool not in data:
                return False
            del data[tool]
            write_json_atomic(self.path, data)
            return True


_RECORD_FIELDS = frozenset(ToolRecord.__dataclass_fields__)


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


class ToolKeeper:
    """A service (start/stop) that keeps the live tool's record in ``store``: every ``period_s`` of wall
    time, when the state shows that the tool has cut since the last save, it takes the record from the
    loop thread (:meth:`app.live.loop.LiveLoop.call`) and stores it; and once more when it stops. It is
    also the loop's ``tool_store`` (:class:`app.live.host.ToolKeeping`): the loop thread loads a new run's
    record through it and saves the record of a run that ends (app.live.operations)."""

    def __init__(self, loop: Any, store: ToolStore, period_s: float = KEEP_EVERY_S) -> None:
        self.loop = loop
        self.store = store
        self.period_s = period_s
        self.started = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._kept: tuple[int, float] | None = None  # (run id, cut length) last saved
        self.saves = 0
        self._pending: dict[str, tuple[ToolRecord, str]] = {}  # tool → (record, run) of runs that ended
        self._pending_lock = threading.Lock()
        self._wake = threading.Event()

    def run_label(self, run_id: int) -> str:
        """The ``last_run`` of the live loop's run ``run_id``."""
        return f"live-{self.started}-{run_id}"

    def load(self, tool: str) -> ToolRecord | None:
        """The tool's record: one a run that ended left to be written, else the stored one."""
        with self._pending_lock:
            pending = self._pending.get(tool)
        return pending[0] if pending is not None else self.store.load(tool)

    def save_run(self, record: ToolRecord, run_id: int) -> None:
        """The record of the live loop's run ``run_id`` as it ends (the loop thread): kept in memory at
        once — the next run loads it from there — and written by the keeper's thread (the loop thread
        does not wait for a disk)."""
        with self._pending_lock:
            self._pending[record.tool] = (record, self.run_label(run_id))
        self._wake.set()

    def flush(self) -> None:
        """Write the records runs that ended left (a failed write is logged; the record stays pending)."""
        with self._pending_lock:
            pending = dict(self._pending)
        for tool, (record, run) in pending.items():
            try:
                self.store.save(record, run=run)
            except OSError as exc:
                log.warning("tool record of %r not stored in %s: %s", tool, self.store.path, exc)
                continue
            with self._pending_lock:
                if self._pending.get(tool) == (record, run):
                    del self._pending[tool]

    def start(self) -> None:
        """Start keeping; the run the loop is in (made before the keeper) adopts its tool's record."""
        if self._thread is not None and self._thread.is_alive():
            return
        self._adopt()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="millforce-toolkeeper", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(2.0)
        self.flush()
        self.keep()

    def _adopt(self) -> None:
        def adopt(sim: Any) -> None:
            if sim.wear.on and sim.wear.start is None:
                record = self.load(sim.wear.tool)
                if record is not None:
                    sim.use_tool_record(record)

        if self.loop.alive:
            with contextlib.suppress(Exception):  # a loop in trouble: the next run starts from the record
                self.loop.call(adopt)
        else:  # no loop thread yet: nobody else touches the simulator
            adopt(self.loop.sim)

    def _run(self) -> None:
        while not self._stop.is_set():
            self._wake.wait(self.period_s)
            self._wake.clear()
            self.flush()
            if not self._stop.is_set():
                self.keep()

    def keep(self) -> bool:
        """Store the live tool's record if it has cut since the last save; whether it did."""
        st = self.loop.state()
        wear = st.get("wear") or {}
        run_id = int(st.get("run_id") or 0)
        if not wear.get("enabled") or not wear.get("run_cut_length_mm"):
            return False
        key = (run_id, float(wear.get("cut_length_mm") or 0.0))
        if key == self._kept:
            return False
        got: list[ToolRecord] = []
        try:
            self.loop.call(lambda sim: got.append(sim.wear.record()))
        except Exception:  # a loop that is gone or in fault: its record is taken at the next save
            return False
        if not got:
            return False
        with contextlib.suppress(OSError):
            if self.store.save(got[0], run=self.run_label(run_id)):
                self._kept = key
                self.saves += 1
                return True
        return False
