"""Health statistics of the paced loop: how late its ticks wake, overruns, the real-time factor and
utilisation over a sliding wall-time window, machine time dropped after starvation, and the pauses of
the garbage collector that an overrun may have waited through."""

from __future__ import annotations

import gc
import time
from collections import deque
from typing import Any

import numpy as np

HEALTH_WINDOW_TICKS = 1000  # lateness percentiles over the last 10 s of ticks
OVERRUN_LOG_LEN = 10  # the most recent overruns kept with their time and lateness (last_overruns)
RTF_WINDOW_S = 2.0  # real-time factor measured over the last 2 s of wall time


GC_LOG_LEN = 512  # collections remembered for lining them up with overruns


class GcPauses:
    """The cyclic garbage collector's runs in this process, whichever thread triggered them
    (``gc.callbacks``). A collection holds the interpreter lock from start to end, so a loop tick that is
    due meanwhile waits for it; :meth:`overlap_s` says how much of a late interval was collection.
    Times are ``time.perf_counter`` seconds."""

    def __init__(self) -> None:
        self.log: deque[tuple[float, float, int]] = deque(maxlen=GC_LOG_LEN)  # (start, end, generation)
        self.collections = [0, 0, 0]  # per generation, since install
        self.longest_s = 0.0
        self.total_s = 0.0
        self._started = 0.0

    def _callback(self, phase: str, info: dict[str, Any]) -> None:
        now = time.perf_counter()
        if phase == "start":
            self._started = now
            return
        dur = now - self._started
        gen = int(info.get("generation", 2))
        self.log.append((self._started, now, gen))
        self.collections[gen] += 1
        self.total_s += dur
        self.longest_s = max(self.longest_s, dur)

    def install(self) -> None:
        if self._callback not in gc.callbacks:
            gc.callbacks.append(self._callback)

    def remove(self) -> None:
        if self._callback in gc.callbacks:
            gc.callbacks.remove(self._callback)

    def overlap_s(self, t0: float, t1: float) -> float:
        """Collection time (s) within the wall interval [t0, t1] (perf_counter s)."""
        return sum(max(0.0, min(e, t1) - max(s, t0)) for s, e, _ in list(self.log) if e > t0 and s < t1)

    def figures(self) -> dict[str, Any]:
        return {"collections": list(self.collections), "longest_ms": self.longest_s * 1e3,
                "total_ms": self.total_s * 1e3}  # fmt: skip


class HealthStats:
    """Written by the loop thread, read by any (deque copies are atomic under the GIL)."""

    def __init__(self) -> None:
        self.overruns = 0
        # (epoch s, machine s, lateness s, collector s, controller): the wall clock time lets one line an
        # overrun up with what the rest of the computer did then (the load benchmark compares it with the
        # host's steal time); the collector's share of the lateness is measured here; the controller that
        # ran names a plugin whose step is too slow
        self.overrun_log: deque[tuple[float, float, float, float, str]] = deque(maxlen=OVERRUN_LOG_LEN)
        self.gc = GcPauses()
        self.thread_priority = "unchanged"  # the loop thread's scheduling: fifo, nice, normal, unchanged
        self.server_nice: int | None = None  # the serving process's threads' nice value, if it set one
        self.dropped_s = 0.0  # machine time never simulated because the loop was starved
        self.ticks = 0
        self.lateness: deque[float] = deque(maxlen=HEALTH_WINDOW_TICKS)  # s, per paced tick
        self.rtf_samples: deque[tuple[float, float, float]] = deque()  # (wall, machine, work) s

    def overrun(self, epoch_s: float, t_s: float, late_s: float, now: float, controller: str = "") -> None:
        """A tick ``late_s`` late, woken at perf_counter ``now``: logged with the collections in between
        and the ``controller`` that ran."""
        self.overruns += 1
        self.overrun_log.append((epoch_s, t_s, late_s, self.gc.overlap_s(now - late_s, now), controller))

    def tick(self, now: float, machine_s: float, work_s: float) -> None:
        """One tick done at wall time ``now`` (perf_counter s) with the running machine and work time."""
        self.ticks += 1
        r = self.rtf_samples
        r.append((now, machine_s, work_s))
        while len(r) > 2 and r[0][0] < now - RTF_WINDOW_S:
            r.popleft()

    def restart(self) -> None:
        """Forget the windows (run state or speed changed); counters stay."""
        self.lateness.clear()
        self.rtf_samples.clear()

    def figures(self, *, stepping: bool, speed: float | None, step_us: float | None) -> dict[str, Any]:
        """rtf: measured machine/wall time over the last 2 s (0 when not stepping); lateness of the
        paced ticks (ms, None when not paced); overruns: ticks that woke more than one tick late, since
        start; last_overruns: the latest OVERRUN_LOG_LEN of them, oldest first (``at``: Unix time s,
        ``t_s``: machine time, ``late_ms``, ``gc_ms``: the garbage collector's runs within that lateness,
        ``controller``: the controller that ran);
        gc: the collector's runs since the loop started (per generation), the longest and all (ms);
        dropped_s: machine time skipped after starvation; step_us: wall cost per sample; busy: fraction of
        wall time spent stepping over the last 2 s (the loop's utilisation)."""
        lat = list(self.lateness)
        rtf_s = list(self.rtf_samples)
        rtf = busy = 0.0
        if len(rtf_s) >= 2 and rtf_s[-1][0] > rtf_s[0][0]:
            wall = rtf_s[-1][0] - rtf_s[0][0]
            rtf = (rtf_s[-1][1] - rtf_s[0][1]) / wall
            busy = (rtf_s[-1][2] - rtf_s[0][2]) / wall
        p50 = p99 = None
        if lat:
            p50, p99 = (float(v) * 1e3 for v in np.percentile(np.asarray(lat), [50.0, 99.0]))
        return {
            "rtf": rtf if stepping else 0.0,
            "busy": busy if stepping else 0.0,
            "speed": speed,
            "lateness_p50_ms": p50,
            "lateness_p99_ms": p99,
            "overruns": self.overruns,
            "last_overruns": [
                {"at": at, "t_s": t_s, "late_ms": late * 1e3, "gc_ms": gc_s * 1e3, "controller": ctrl}
                for at, t_s, late, gc_s, ctrl in list(self.overrun_log)
            ],
            "gc": self.gc.figures(),
            "thread_priority": self.thread_priority,
            "server_nice": self.server_nice,
            "dropped_s": self.dropped_s,
            "ticks": self.ticks,
            "step_us": step_us,
        }
