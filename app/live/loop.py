"""The live loop: one thread owns the :class:`controller.Simulator` and steps it in soft real time.

Pacing. The loop thread wakes every ``TICK_S`` (10 ms) of wall time and advances the machine by the
samples :class:`app.live.pacing.Pacer` says are due (``speed · TICK_S / Ts`` per tick, overruns caught up,
a backlog beyond 100 ms dropped and counted in ``dropped_s``). ``speed=None`` runs as fast as the machine
allows, in slices of about 10 ms of wall time.

Commands. Other threads never touch the simulator. They call the public methods below, which validate in
the caller's thread where possible (bad input raises and changes nothing) and hand a closure to the
:class:`app.live.commands.CommandQueue`. The loop thread applies queued commands between batches of
samples, publishes a fresh snapshot and resolves the caller's future with the state the command produced.

Telemetry. Every sample goes into a preallocated :class:`app.live.ring.Ring` (60 s at 5 kHz); the reachable
force range is recomputed every ``REACH_EVERY_S`` (10 ms) of machine time. The event log is a bounded deque
with monotonic ids. A snapshot (``Simulator.snapshot()``, 0.1–0.3 ms) is taken at ``publish_hz`` of wall
time and after every command; readers get the latest one. An overrun is logged with the controller's name.

Faults. An exception inside a step (not a plugin controller's: controller.run.guard stops that one) puts
the loop in the ``fault`` run state: alarm, feed hold, slide retracted (−travel) for ``FAULT_SETTLE_S`` of
machine time stepping only the machine model, then still; ``reset`` (or a scenario switch) clears it.

Besides: run states (:mod:`.runstate`), commands as the loop thread applies them (:mod:`.operations`),
recorded rows (:mod:`.rows`), the fault state (:mod:`.faults`), the loop's alarms (:mod:`.loop_alarms`),
scenario switches (:mod:`.scenarios`), all in :mod:`app.live`.
"""

from __future__ import annotations

import json
import sys
import threading
import time
from collections.abc import Callable, Collection, Mapping
from typing import Any

import numpy as np

from app.jsonvalues import jsonable
from app.live import operations
from app.live.commands import CommandQueue, LoopConflictError, LoopError, LoopUnavailableError
from app.live.events import EventLog
from app.live.faults import enter_fault
from app.live.health import HealthStats
from app.live.loop_alarms import LoopAlarms
from app.live.pacing import TICK_S, Pacer
from app.live.priority import set_thread_priority
from app.live.ring import Ring
from app.live.rows import ReachHold, step_rows
from app.live.runstate import (
    ACTIONS,
    FAULT,
    FINISHED,
    MAX_STEP,
    PAUSED,
    RUN_STATES,
    RUNNING,
    SPEED_RANGE,
    check_action,
    check_speed,
)
from app.live.scenarios import merge_tuning, resolve_scenario
from controller import Scenario, Simulator, Tuning, load_scenario
from controller.control.tuning import TuningError
from controller.process.teach import TaughtModel
from controller.run.registry import check_controller, check_params
from controller.supervision.alarms import check_fault

REACH_EVERY_S = 0.01  # machine time between two evaluations of the reachable force range
EVENT_LOG_LEN = 10_000


class LiveLoop:
    """The live machine. Construct, :meth:`start`, call commands from any thread, :meth:`stop`.

    ``scenario``: built-in name, TOML path or :class:`Scenario`; ``mode``: controller (default: the
    scenario's); ``speed``: real-time factor in [0.1, 10] or None (as fast as possible); ``running``:
    whether the loop runs at once or waits for ``start``; ``publish_hz``: snapshot rate (wall).
    """

    def __init__(
        self,
        scenario: str | Scenario = "demo",
        *,
        mode: str | None = None,
        seed: int = 0,
        speed: float | None = 1.0,
        running: bool = True,
        publish_hz: float = 30.0,
        ring_capacity: int = 300_000,
        event_log_len: int = EVENT_LOG_LEN,
    ) -> None:
        sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
        if mode is not None:
            check_controller(mode)
        check_speed(speed)
        self.ring = Ring(ring_capacity)
        self._max_write = self.ring.max_write
        self._commands: CommandQueue[dict[str, Any]] = CommandQueue(self._settle)
        self._pacer = Pacer(time.perf_counter(), sc.machine.ts_s, speed or 1.0)
        self._thread: threading.Thread | None = None
        self._stop = False
        self._publish_period = 1.0 / publish_hz
        self._next_publish = 0.0
        # event log and alarms: written by the loop thread, read by any thread
        self.event_log = EventLog(event_log_len)
        self._alarms = LoopAlarms()  # the loop's own alarms (a fault inside a step)
        self._alarm_book = self._alarms.book
        self._state_cache: tuple[tuple[int, int], float, str] | None = None
        # health
        self.speed: float | None = speed
        self.stats = HealthStats()
        self._machine_s = 0.0  # machine time advanced since the loop was made (never reset)
        self._work_s = 0.0  # wall time spent stepping, for the cost per step
        self._work_steps = 0
        self.run_id = 0
        self.run_state = RUNNING if running else PAUSED
        self._fault_left = 0
        # what the scenario was made from (a built-in name, a TOML path or an inline table; None: a
        # Scenario object), stored with a live recording so its metrics can be recomputed later
        self.scenario_source: str | Mapping[str, Any] | None = scenario if isinstance(scenario, str) else None
        # what a new run starts from (app.main sets them): the taught model (app.runs.taught), the tool record
        self.model_source: Callable[[str, str], TaughtModel | None] | None = None
        self.tool_store: Any = None  # an app.live.host.ToolKeeping (app.runs.tools): records in, and out
        self._install(Simulator(sc, mode=mode or sc.mode, seed=seed), log=False)
        self._anchor(time.perf_counter())
        self._publish()

    # -- lifecycle -----------------------------------------------------------------------------------
    def start(self) -> None:
        """Start the loop thread (idempotent)."""
        if self._thread is not None and self._thread.is_alive():
            return
        # the loop holds the GIL for whole batches; a 1 ms switch interval keeps the web thread responsive
        sys.setswitchinterval(0.001)
        self._stop = False
        self._anchor(time.perf_counter())
        self.stats.gc.install()
        self._thread = threading.Thread(target=self._main, name="millforce-loop", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> bool:
        """Stop the loop thread and join it; pending commands fail. Returns whether it ended in time."""
        self._stop = True
        self._commands.wake()
        t = self._thread
        ended = True
        if t is not None and t is not threading.current_thread():
            t.join(timeout)
            ended = not t.is_alive()
        self._commands.fail_pending(LoopUnavailableError("the loop has stopped"))
        self.stats.gc.remove()
        return ended

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive() and not self._stop

    def __enter__(self) -> LiveLoop:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- reads (any thread) --------------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        """The latest snapshot (docs/api.md "state") with the loop's health, run state and alarms."""
        st = dict(self._snapshot)
        st["ts_s"] = self._scenario.machine.ts_s
        st["health"] = jsonable(self.health())
        # the machine's alarms (overload, detected faults: controller.Simulator) and the loop's own
        st["alarms"] = list(st.get("alarms") or []) + self.alarms()
        return st

    def state_json(self, max_age_s: float = 0.02) -> str:
        """:meth:`state` encoded as compact JSON, shared by all readers of one published snapshot for
        at most ``max_age_s`` of wall time (the health figures age by that much). Eight WebSocket
        clients at 30 Hz plus a REST poller otherwise build and encode the same state hundreds of times
        a second (0.3 ms each)."""
        key = (id(self._snapshot), len(self._alarm_book.entries))
        now = time.monotonic()
        cached = self._state_cache
        if cached is not None and cached[0] == key and now - cached[1] <= max_age_s:
            return cached[2]
        text = json.dumps(self.state(), separators=(",", ":"), allow_nan=False, ensure_ascii=False)
        self._state_cache = (key, now, text)
        return text

    @property
    def tuning(self) -> Tuning:
        """The tuning in force (immutable; republished by the loop thread)."""
        return self._tuning

    @property
    def scenario(self) -> Scenario:
        return self._scenario

    def health(self) -> dict[str, Any]:
        """The loop's health figures (:meth:`app.live.health.HealthStats.figures`)."""
        steps = self._work_steps
        return self.stats.figures(stepping=self._stepping(), speed=self.speed,
                                  step_us=self._work_s / steps * 1e6 if steps else None)  # fmt: skip

    @property
    def overruns(self) -> int:
        """Ticks that woke more than one tick late, since the loop was made."""
        return self.stats.overruns

    def alarms(self) -> list[dict[str, Any]]:
        """The loop's own alarms (a fault inside a step); the machine's are in the snapshot."""
        return self._alarms.views()

    def events(self, since: int = 0, limit: int | None = None, *,
               newest: bool = False) -> list[dict[str, Any]]:  # fmt: skip
        """Events with ``id > since``, oldest first (at most ``limit``: the oldest of them, or the newest
        when ``newest``)."""
        return self.event_log.since(since, limit, newest=newest)

    @property
    def event_ids(self) -> tuple[int, int]:
        """(oldest, newest) id in the log; (next, next − 1) when empty."""
        return self.event_log.ids

    def event_entries(self, since: int = 0, limit: int | None = None, *,
                      newest: bool = False) -> list[dict[str, Any]]:  # fmt: skip
        """The operator's log (:meth:`app.live.events.EventLog.entries_since`): repeats collapsed into
        one entry with a count."""
        return self.event_log.entries_since(since, limit, newest=newest)

    @property
    def event_entry_ids(self) -> tuple[int, int]:
        """(oldest, newest) id in the operator's log."""
        return self.event_log.entry_ids

    # -- commands (any thread): validate here, apply in the loop thread, return the resulting state ---
    def set_reference(self, force_n: float) -> dict[str, Any]:
        """New set-point F_ref (N)."""
        self._tuning.replace(reference_n=force_n)  # validates: TuningError names the field
        return self._call(lambda: operations.set_reference(self, force_n))

    def set_tuning(self, **changes: Any) -> dict[str, Any]:
        """Change tunables (any of controller.control.tuning's fields); validated as a whole."""
        self._tuning.replace(**changes)
        return self._call(lambda: operations.set_tuning(self, changes))

    def set_mode(self, mode: str) -> dict[str, Any]:
        """Switch the controller (bumpless: the new one starts from the present command)."""
        check_controller(mode)  # known names only: a request never imports code
        return self._call(lambda: self.sim.set_mode(mode))  # logs its own "command" event

    def set_params(self, name: str, **changes: Any) -> dict[str, Any]:
        """Change controller ``name``'s own tunables (a plugin's; validated as a whole)."""
        check_params(name, changes)
        return self._call(lambda: operations.set_params(self, name, changes))

    def set_scenario(self, scenario: Scenario, *, explicit_tuning: Collection[str] | None = None,
                     explicit_mode: bool = True, seed: int | None = None,
                     source: str | Mapping[str, Any] | None = None) -> dict[str, Any]:  # fmt: skip
        """Switch to another scenario: a new simulator from t = 0. By default the scenario's own tuning
        and mode (what it does not set is the product default). ``explicit_tuning``: keep the user's
        tuning except these keys (None: all of the scenario's); ``explicit_mode`` False: keep the user's
        mode. What changed is logged (event ``scenario``). The run state is kept (``finished`` and
        ``fault`` become ``paused``)."""
        if seed is not None and not (isinstance(seed, int) and seed >= 0):
            raise TuningError("seed", seed, "a whole number ≥ 0")
        return self._call(lambda: operations.switch_scenario(self, scenario, explicit_tuning, explicit_mode,
                                                             seed, source))  # fmt: skip

    def run(self, action: str, steps: int = 1) -> dict[str, Any]:
        """start | pause | resume | step (``steps`` samples, pausing first) | reset (to t = 0).

        start: run (from ``finished``: reset first); resume: continue a paused run; pause: hold;
        step: advance exactly ``steps`` samples (stops at a finite scenario's end); reset: back to t = 0,
        clears a fault (``fault``/``finished`` → ``paused``, otherwise the run state is kept)."""
        check_action(action, steps)
        return self._call(lambda: operations.run_action(self, action, steps))

    def set_speed(self, factor: float | None) -> dict[str, Any]:
        """Real-time factor in [0.1, 10], or None for as fast as possible."""
        check_speed(factor)
        return self._call(lambda: operations.set_speed(self, factor))

    def inject_fault(self, name: str) -> dict[str, Any]:
        """Inject a machine fault (dropout, stale, spike, stuck, tool_breakage, inclusion, clear)."""
        try:
            check_fault(name)
        except ValueError as exc:
            raise TuningError("fault", name, str(exc)) from None
        return self._call(lambda: self.sim.inject_fault(name))

    def acknowledge_alarms(self, ids: Collection[int] | None = None) -> dict[str, Any]:
        """Acknowledge the alarms ``ids`` as the state lists them (every alarm when None): the machine's
        (releases an overload latch or a feed hold, see ``Simulator.acknowledge_alarms``) and the loop's
        (ids from ``LOOP_ALARM_ID_BASE``; a loop fault stays until ``reset``). An unknown id raises
        :class:`controller.supervision.alarms.AlarmError` naming it, and nothing is acknowledged."""
        return self._call(lambda: operations.acknowledge(self, ids))

    def recover(self, mode: str) -> dict[str, Any]:
        """Resume the cut after an alarm stopped it (retract, feed hold) with controller ``mode``
        (``Simulator.recover``: clears the injected faults, starts ``mode`` from the present command).
        Refused (:class:`LoopConflictError` on ``alarms``, nothing changes) while any alarm is
        unacknowledged, and in the ``fault`` run state (the simulator raised: only ``reset`` leaves it)."""
        check_controller(mode)
        return self._call(lambda: operations.recover(self, mode))

    def call(self, fn: Callable[[Simulator], object]) -> dict[str, Any]:
        """Run ``fn(simulator)`` in the loop thread between steps (for extensions); returns the state."""

        def apply() -> None:
            fn(self.sim)

        return self._call(apply)

    # -- loop thread ---------------------------------------------------------------------------------
    def _call(self, fn: Callable[[], None]) -> dict[str, Any]:
        if threading.current_thread() is self._thread:  # from inside the loop (an extension): apply now
            fn()
            self._publish()
            return self.state()
        if not self.alive:
            raise LoopUnavailableError("the loop is not running")
        return self._commands.submit(fn)

    def _main(self) -> None:
        paced: bool | None = None
        while not self._stop:
            if (self.speed is not None) != paced:
                paced = self.speed is not None
                self.stats.thread_priority = set_thread_priority(paced)
            try:
                self._once()
            except Exception as exc:  # a bug in the loop itself: fault, keep serving the API
                enter_fault(self, exc, where="loop")
                time.sleep(TICK_S)

    def _once(self) -> None:
        self._commands.drain()
        if self._stop:
            return
        now = time.perf_counter()
        if now >= self._next_publish:
            self._publish()
        if not self._stepping():
            self._commands.wait(self._next_publish - now)
            return
        if self.speed is None:
            self._tick_fast()
            return
        tick = self._pacer.due(now)
        if tick is None:
            self._commands.wait(min(self._pacer.next_tick, self._next_publish) - now)
            return
        self.stats.lateness.append(tick.late_s)
        if tick.overrun:  # missed a deadline; the due samples catch up (or the backlog is dropped)
            self._overrun(tick.late_s, now)
        if tick.steps > 0:
            self._timed_advance(tick.steps)
        self.stats.tick(now, self._machine_s, self._work_s)
        self.stats.dropped_s += self._pacer.finish(tick, time.perf_counter())

    def _overrun(self, late_s: float, now: float) -> None:
        self.stats.overrun(time.time(), self.sim.t_s, late_s, now, self.sim.mode)

    def _stepping(self) -> bool:
        return self.run_state == RUNNING or (self.run_state == FAULT and self._fault_left > 0)

    def _tick_fast(self) -> None:
        """As fast as possible: 10 ms machine-time chunks for about 10 ms of wall time."""
        t0 = time.perf_counter()
        chunk = max(1, round(0.01 / self.sim.ts_s))
        while True:
            done = self._timed_advance(chunk)
            now = time.perf_counter()
            if done < chunk or now - t0 >= TICK_S or not self._commands.empty():
                break
            if self.run_state not in (RUNNING, FAULT):
                break
        self.stats.tick(now, self._machine_s, self._work_s)

    def _settle(self) -> dict[str, Any]:
        """After a command (applied or refused): its log lines, a fresh snapshot, the state."""
        self._drain_sim_events()
        self._publish()
        return self.state()

    def _anchor(self, now: float) -> None:
        """Restart pacing from ``now``: the next tick is one period away, no backlog."""
        self._pacer.reset(now, self.sim.ts_s, self.speed or 1.0)

    def _restart_health(self) -> None:
        self._anchor(time.perf_counter())
        self.stats.restart()

    def _install(self, sim: Simulator, *, log: bool) -> None:
        """Make ``sim`` the live simulator (loop thread, or the constructor before the thread runs)."""
        operations.start_run(self, sim)
        self.sim = sim
        self._scenario = sim.scenario
        self._tuning = sim.tuning
        self.run_id += 1
        self._begin_run()
        if log:
            self._log("scenario", f"scenario {sim.scenario.name} (mode {sim.mode}, seed {sim.seed})")

    def _begin_run(self) -> None:
        sim = self.sim
        self._reach = ReachHold(sim, max(1, round(REACH_EVERY_S / sim.ts_s)))
        dur = sim.scenario.duration_s
        self._end_k = None if dur is None else round(dur / sim.ts_s)
        self._fault_left = 0

    def _timed_advance(self, n: int) -> int:
        t0 = time.perf_counter()
        done = 0
        while n > 0:
            k = min(n, self._max_write)
            d = self._advance(k)
            done += d
            n -= k
            if d < k:
                break
        self._work_s += time.perf_counter() - t0
        self._work_steps += done
        return done

    def _advance(self, n: int) -> int:
        """Step up to ``n`` (≤ max_write) samples, record them; returns how many were done."""
        sim = self.sim
        if self.run_state == FAULT:
            n = min(n, self._fault_left)
            step = sim.step_retracted
        else:
            step = sim.step
        if self._end_k is not None:
            n = min(n, self._end_k - sim.k)
        if n <= 0:
            if self.run_state != FAULT:
                self._finish()
            return 0
        flat, done, error = step_rows(sim, step, n, self.run_id, self._reach)
        if flat:
            self.ring.write(np.array(flat, dtype=float).reshape(done, -1))
        self._machine_s += done * sim.ts_s
        self._drain_sim_events()
        self._tuning = sim.tuning  # the schedule may have changed it
        if self.run_state == FAULT:
            self._fault_left -= done
        if error is not None:
            enter_fault(self, error, where="step")
        elif self._end_k is not None and sim.k >= self._end_k and self.run_state != FAULT:
            self._finish()
        return done

    def _finish(self) -> None:
        if self.run_state in (RUNNING, PAUSED):
            self.run_state = FINISHED
            self._log("scenario", f"scenario {self._scenario.name} finished at t = {self.sim.t_s:.4f} s")
            self._restart_health()

    def _drain_sim_events(self) -> None:
        evs = self.sim.events
        if evs:
            batch = evs[:]
            evs.clear()
            for t_s, kind, detail in batch:
                self._append_event(t_s, kind, detail)

    def _log(self, kind: str, detail: str) -> None:
        self._drain_sim_events()  # keep the log in order
        self._append_event(self.sim.t_s, kind, detail)

    def _append_event(self, t_s: float, kind: str, detail: str) -> None:
        self.event_log.append(t_s, kind, detail, self.run_id)

    def _publish(self) -> None:
        """Take a snapshot for the readers (latest wins)."""
        sim = self.sim
        try:
            snap = sim.snapshot()
        except Exception as exc:
            if self.run_state != FAULT:
                enter_fault(self, exc, where="snapshot")
            snap = dict(getattr(self, "_snapshot", {}))
        snap["k"] = sim.k
        snap["seq"] = self.ring.written
        snap["run_id"] = self.run_id
        snap["t_s"] = sim.t_s
        snap["duration_s"] = sim.scenario.duration_s
        snap["run"] = self.run_state  # in the snapshot, so that run and the values agree
        self._snapshot = jsonable(snap)
        self._tuning = sim.tuning
        self._next_publish = time.perf_counter() + self._publish_period


__all__ = [
    "ACTIONS", "FAULT", "FINISHED", "MAX_STEP", "PAUSED", "RUNNING", "RUN_STATES", "SPEED_RANGE", "LiveLoop",
    "LoopConflictError", "LoopError", "LoopUnavailableError", "merge_tuning", "resolve_scenario",
]  # fmt: skip
