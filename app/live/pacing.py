"""Pacing of the live loop: which samples are due at a wake-up, so that machine time follows the wall clock.

The loop wakes every ``tick_s`` (10 ms) of wall time and owes ``speed · tick_s / ts_s`` samples per tick
(50 at 1×, 5 at 0.1×, 500 at 10× with Ts = 0.2 ms) counted from an anchor, so fractional counts carry
over and every speed is exact on average. A wake-up more than one tick late is an *overrun*: the samples
due so far are run at once (machine time stays locked to the wall clock) as long as the lateness is at
most ``backlog_max_s`` (100 ms). Beyond that the loop is *starved*: it runs one tick's worth, drops the
rest of the backlog and re-anchors rather than bursting; the machine time lost is returned by
:meth:`Pacer.finish`.

Pure bookkeeping: the wall clock (``now``, seconds on any monotonic clock) is passed in, never read here.
"""

from __future__ import annotations

from dataclasses import dataclass

TICK_S = 0.01  # wall period of the paced loop
BACKLOG_MAX_S = 0.1  # a late tick catches up on at most this much wall time; beyond it the backlog is dropped


@dataclass(frozen=True)
class Tick:
    """One paced wake-up: ``steps`` samples to run now; ``late_s`` (wall s) behind the tick's deadline;
    ``overrun``: more than one tick late; ``starved``: later than the backlog limit (backlog dropped)."""

    steps: int
    late_s: float
    overrun: bool
    starved: bool


class Pacer:
    """The tick schedule for sample time ``ts_s`` (s) at real-time factor ``speed`` (machine s per wall
    s), anchored at wall time ``now`` (s). :meth:`due` at a wake-up, run the samples, :meth:`finish`."""

    def __init__(
        self,
        now: float,
        ts_s: float,
        speed: float,
        *,
        tick_s: float = TICK_S,
        backlog_max_s: float = BACKLOG_MAX_S,
    ) -> None:
        self.tick_s = tick_s
        self.backlog_max_s = backlog_max_s
        self.reset(now, ts_s, speed)

    def reset(self, now: float, ts_s: float, speed: float) -> None:
        """Restart pacing from ``now``: the next tick is one period away, no backlog."""
        self.ts_s = ts_s
        self.speed = speed
        self._anchor_wall = now
        self.next_tick = now + self.tick_s  # wall s of the next deadline
        self._tick_i = 0
        self._anchor_steps = 0
        self._steps_per_tick = speed * self.tick_s / ts_s

    def due(self, now: float) -> Tick | None:
        """The samples owed at wall time ``now``; None before the next tick's deadline."""
        if now < self.next_tick:
            return None
        late = now - self.next_tick
        tick_s = self.tick_s
        starved = late > self.backlog_max_s
        # starved for long (the OS or another thread held us): drop the backlog instead of a burst, machine
        # time reaches the due point of the tick we woke for; otherwise every tick due so far is caught up
        due = self._tick_i + 1 if starved else int((now - self._anchor_wall) / tick_s + 1e-9)
        target = int(due * self._steps_per_tick + 1e-9)
        n = target - self._anchor_steps
        self._anchor_steps = target
        self._tick_i = due
        return Tick(steps=n, late_s=late, overrun=late > tick_s, starved=starved)

    def finish(self, tick: Tick, now: float) -> float:
        """Schedule the next tick after ``tick``'s samples ran, at wall time ``now``; returns the machine
        time (s) dropped: after a starved tick, the wall time since its deadline times the speed."""
        if tick.starved:
            # machine time is where it should have been at next_tick; the wall time since is lost
            dropped_s = (now - self.next_tick) * self.speed
            self.reset(now, self.ts_s, self.speed)
            return dropped_s
        self.next_tick = self._anchor_wall + (self._tick_i + 1) * self.tick_s
        return 0.0


__all__ = ["BACKLOG_MAX_S", "TICK_S", "Pacer", "Tick"]
