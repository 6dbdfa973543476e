"""The live recorder: every sample of the loop's ring buffer (not the decimated UI stream) copied to a
run folder by the recorder's own thread; its figures of merit are computed from the recorded samples
when it stops, by the definition headless runs use (:mod:`app.runs.metrics`).

Stopping never stalls the loop or the request that stops it: :meth:`LiveRecorder.stop` returns once the
last samples are on disk (one poll of the ring), and the recorder's thread then finishes the run by
itself (metrics, the design in use, the index row ``complete``). The columns the metrics read are kept
in memory as they are recorded, so finishing reads nothing back from disk; the loop thread is asked
only for the design's polynomials (microseconds).
"""

from __future__ import annotations

import logging
import os
import threading
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from app.live.background import Yielder
from app.runs.files import typed_columns
from app.runs.index import runs_dir
from app.runs.metrics import METRIC_COLUMNS, OPTIONAL_METRIC_COLUMNS, recorded_metrics, scenario_of
from app.runs.writer import RunRecorder
from controller.channels import FIELDS

log = logging.getLogger(__name__)


# ring fields recorded, in file order: every channel of a sample (controller.channels), then what only the
# live loop knows (the reachable range it sampled, its run number)
LIVE_COLUMNS = ("seq", *FIELDS, "reach_min_n", "reach_max_n", "run_id")


LIVE_POLL_S = 0.05  # the ring keeps 60 s of machine time: even at 30× real time this loses nothing
RECORDER_WORK_S, RECORDER_PAUSE_S = 0.004, 0.001  # formatting rows: work, then pause (app.live.background)


class ColumnBuffer:
    """Float columns appended batch by batch: one array per column, grown by doubling, so appending
    costs one copy of the batch and reading returns views."""

    def __init__(self, names: Sequence[str], capacity: int = 1 << 14) -> None:
        self.names = tuple(names)
        self._buf = np.empty((len(self.names), capacity))
        self.n = 0

    def append(self, batch: Mapping[str, np.ndarray]) -> None:
        k = len(batch[self.names[0]]) if self.names else 0
        if self.n + k > self._buf.shape[1]:
            grown = np.empty((len(self.names), max(2 * self._buf.shape[1], self.n + k)))
            grown[:, : self.n] = self._buf[:, : self.n]
            self._buf = grown
        for i, name in enumerate(self.names):
            self._buf[i, self.n : self.n + k] = batch[name]
        self.n += k

    def columns(self) -> dict[str, np.ndarray]:
        return {name: self._buf[i, : self.n] for i, name in enumerate(self.names)}


class LiveRecorder:
    """Records the live loop: a thread polls the loop's ring (``loop.ring.read``) and event log and
    appends every new sample to a :class:`RunRecorder` (kind ``live``), until :meth:`stop`; then it
    finishes the run. ``loop`` is an :class:`app.live.loop.LiveLoop` (duck-typed: ``ring``,
    ``events(since)``, ``state()``, ``event_ids``, ``scenario``, ``call``).

    ``duration_s`` is the recording's length: samples recorded × the loop's sample period when it
    started (s); ``first_sample_t_s`` and ``last_sample_t_s`` are the loop's machine time at its first and
    newest sample."""

    def __init__(self, loop: Any, root: str | os.PathLike[str] | None = None, *, label: str | None = None,
                 scenario_dict: Mapping[str, Any] | None = None) -> None:  # fmt: skip
        self.loop = loop
        self.root = runs_dir(root)
        st = loop.state()
        self.ts_s = float(loop.scenario.machine.ts_s)
        self.start_seq = int(loop.ring.written)
        self._since = self.start_seq
        self._event_since = int(loop.event_ids[1])
        self.lost_samples = 0
        self.first_sample_t_s: float | None = None
        source = getattr(loop, "scenario_source", None)
        if scenario_dict is None and isinstance(source, Mapping):
            scenario_dict = source
        sdict = dict(scenario_dict) if scenario_dict else None
        name = source if isinstance(source, str) else st.get("scenario")
        cfg = {"scenario": name, "scenario_dict": sdict,
               "controller": st.get("mode"), "tuning": st.get("tuning"), "seed": st.get("seed"),
               "label": label, "start_seq": self.start_seq, "ts_s": self.ts_s,
               "speed": (st.get("health") or {}).get("speed")}  # fmt: skip
        # the recorder formats about a third of a core's worth of CSV while it records: it pauses less
        # often than request handlers do, so that it keeps up with the ring on a busy machine
        pause = Yielder(work_s=RECORDER_WORK_S, pause_s=RECORDER_PAUSE_S)
        self.rec = RunRecorder(self.root, kind="live", config=cfg, columns=LIVE_COLUMNS, pause=pause)
        self.id = self.rec.id
        kept = [c for c in (*METRIC_COLUMNS, *OPTIONAL_METRIC_COLUMNS) if c in LIVE_COLUMNS]
        self._metric_data = ColumnBuffer(kept)
        self.error: BaseException | None = None  # what ended the recorder's thread, if anything failed
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._drained = threading.Event()  # the samples up to the stop are on disk
        self._done = threading.Event()  # the run is finished (or abandoned after an error)
        self._thread = threading.Thread(target=self._main, name=f"millforce-rec-{self.id}", daemon=True)
        self._thread.start()

    # -- the recorder's thread --------------------------------------------------------------------
    def _main(self) -> None:
        try:
            while not self._stop.wait(LIVE_POLL_S):
                self.poll()
            self.poll()  # the samples up to the stop
            self.rec.checkpoint()  # the index row: the final count and length
        except Exception as exc:  # a full disk, say: finish with what is on disk
            self._failed(exc, "recording")
        finally:
            self._drained.set()
        try:
            self._finish()
        except Exception as exc:
            self._failed(exc, "finishing")
            self.rec.abandon()  # read back as interrupted, metrics recomputed from its data
        finally:
            self._done.set()

    def _failed(self, exc: Exception, what: str) -> None:
        self.error = self.error or exc
        log.error("live recording %s: %s failed: %s: %s", self.id, what, type(exc).__name__, exc)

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
                self.rec.append(batch, span_s=n * self.ts_s)
                self._metric_data.append(batch)
                if self.first_sample_t_s is None:
                    self.first_sample_t_s = float(cols["t_s"][0])
                self._since = int(seq[-1])
            evs = self.loop.events(self._event_since)
            if evs:
                self.rec.add_events([(e["t_s"], e["kind"], e["detail"]) for e in evs])
                self._event_since = int(evs[-1]["id"])
            return n

    def _finish(self) -> None:
        """Metrics from the recorded columns, the design in use now, close the run."""
        with self._lock:  # a poll from another thread now finds the run closed
            data = typed_columns(self._metric_data.columns())
            config = self.rec.config
            m = recorded_metrics(data, config, scenario_of(config) or self.loop.scenario)
            m["lost_samples"] = self.lost_samples
            self.rec.close(m, loop=self._loop_now(), nc=self._nc_now())

    def _loop_now(self) -> dict[str, Any] | None:
        """The design in use now (controller.analysis.loop_analysis.loop_record); None without a model or when
        the loop cannot be asked (stopped, in fault)."""
        from controller.analysis.loop_analysis import loop_record

        taken: list[Any] = []
        try:
            self.loop.call(lambda sim: taken.append((sim.loop_polys(), sim.ts_s)))
        except Exception:  # a loop that is gone has no design to report; the run is kept regardless
            return None
        return loop_record(*taken[0]) if taken else None

    def _nc_now(self) -> dict[str, Any] | None:
        """The NC block table now (controller.run.nc_blocks.nc_blocks); None when the loop cannot be asked."""
        from controller.run.nc_blocks import nc_blocks

        taken: list[dict[str, Any]] = []
        try:
            self.loop.call(lambda sim: taken.append(nc_blocks(sim)))
        except Exception:  # a loop that is gone has no table to report; the run is kept regardless
            return None
        return taken[0] if taken else None

    # -- any thread -------------------------------------------------------------------------------
    @property
    def n_samples(self) -> int:
        return self.rec.n_samples

    @property
    def recording(self) -> bool:
        return not self._stop.is_set()

    @property
    def finishing(self) -> bool:
        """Stopped, and the run's metrics are still being computed (its index row says ``recording``
        until they are written)."""
        return self._drained.is_set() and not self._done.is_set()

    def status(self) -> dict[str, Any]:
        return {"recording": self.recording, "run_id": self.id, "n_samples": self.rec.n_samples,
                "duration_s": self.rec.duration_s or 0.0, "first_sample_t_s": self.first_sample_t_s,
                "last_sample_t_s": self.rec.last_t_s, "lost_samples": self.lost_samples,
                "finishing": self.finishing}  # fmt: skip

    def stop(self, *, wait: bool = True) -> str:
        """End the recording; returns the run id. When it returns every sample up to now is on disk and
        counted in the index row; the recorder's thread then finishes the run (metrics, ``loop.json``,
        status ``complete``): with ``wait``, this waits for that too (:meth:`wait`)."""
        self._stop.set()
        self._drained.wait()
        if wait:
            self._done.wait()
        return self.id

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until the stopped recording's run is finished; whether it is."""
        return self._done.wait(timeout)
