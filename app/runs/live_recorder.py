"""The live recorder: every sample of the loop's ring buffer (not the decimated UI stream) copied to a
run folder by a polling thread, with figures of merit accumulated as it goes."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from app.runs.store import runs_dir
from app.runs.writer import RunRecorder
from controller.channels import FIELDS

if TYPE_CHECKING:
    pass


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
