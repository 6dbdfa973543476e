"""Scheduling priority of the loop thread (real-time FIFO where the OS allows it, else a negative nice)
and of the serving process's other threads (a negative nice where allowed)."""

from __future__ import annotations

import contextlib
import os
import threading

LOOP_RT_PRIORITY = 1  # SCHED_FIFO priority of the paced loop thread where allowed
LOOP_NICE = -10  # its nice value where FIFO is refused but a negative nice is not
SERVER_NICE = -10  # nice value of the serving process's threads where allowed


def set_server_priority() -> int | None:
    """Nice SERVER_NICE for the calling thread and so for every thread it starts afterwards (on Linux
    nice is a per-thread value that new threads inherit), where the OS allows it (root or
    CAP_SYS_NICE); returns the nice value set, None when refused (then the default scheduling stays).
    Call it before the server's threads start. Why: the loop thread runs at FIFO priority, but each
    sample needs the interpreter lock, and when the thread that holds it (the web server's, the scene's)
    is preempted by another program on the machine — the operator's browser rendering the 3D scene in
    software takes 1.6 of 2 cores — the loop waits until that thread runs again and lets go: a priority
    inversion, 10–18 ms late ticks with every other cause ruled out (docs/live-loop.md). At nice −10 the
    server's threads run before normal-priority programs; they need about a fifth of a core."""
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), SERVER_NICE)
    except (AttributeError, OSError):
        return None
    return SERVER_NICE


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
