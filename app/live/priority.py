"""Scheduling priority of the loop thread: real-time FIFO where the OS allows it, else a negative nice."""

from __future__ import annotations

import contextlib
import os
import threading

LOOP_RT_PRIORITY = 1  # SCHED_FIFO priority of the paced loop thread where allowed
LOOP_NICE = -10  # its nice value where FIFO is refused but a negative nice is not


def set_thread_priority(paced: bool) -> str:
    """Scheduling of the calling (loop) thread, where the OS allows it (Linux, root or CAP_SYS_NICE);
    returns what was set. Paced: real-time FIFO priority LOOP_RT_PRIORITY, else nice LOOP_NICE, else
    unchanged. On 2 cores a woken loop thread at normal priority can queue behind the web server's and the
    clients' threads for more than a tick, with every server thread idle: a missed tick
    (benchmarks/bench_load.py measures it). A paced loop needs a few percent of a core, so
    preferring it costs the others little. As fast as possible it would take a whole core: then it runs
    at normal priority. What FIFO cannot remove (the thread's /proc schedstat under the same load: no
    run-queue wait left): the wait for the interpreter lock when the web server's thread holds it at the
    wake-up, and the host taking the virtual CPU (steal)."""
    tid = threading.get_native_id()
    try:
        if paced:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(LOOP_RT_PRIORITY))
            return "fifo"
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        os.setpriority(os.PRIO_PROCESS, tid, 0)
        return "normal"
    except (AttributeError, OSError):
        pass
    if paced:
        with contextlib.suppress(AttributeError, OSError):
            os.setpriority(os.PRIO_PROCESS, tid, LOOP_NICE)
            return "nice"
    return "unchanged"
