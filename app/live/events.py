"""The loop's event log (bounded, contiguous ids, one writer: the loop thread) and its own latched
alarms (a fault inside a step)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

from controller.overload import severity_of

# The loop's alarm ids in the API: LOOP_ALARM_ID_BASE + n (n = 1, 2, … over the loop's life), so that
# they never collide with the machine's alarm ids (1, 2, … per run, far below it) in one alarm list.
LOOP_ALARM_ID_BASE = 1_000_000


class EventLog:
    """The newest ``maxlen`` events as dicts {id, t_s, kind, detail, run_id}; ids start at 1 and are
    contiguous. The loop thread appends; any thread reads (a deque copy is atomic under the GIL)."""

    def __init__(self, maxlen: int) -> None:
        self._events: deque[dict[str, Any]] = deque(maxlen=maxlen)
        self._next_id = 1

    def append(self, t_s: float, kind: str, detail: str, run_id: int) -> None:
        self._events.append({"id": self._next_id, "t_s": float(t_s), "kind": kind, "detail": detail,
                             "run_id": run_id})  # fmt: skip
        self._next_id += 1

    def since(self, since: int = 0, limit: int | None = None, *,
              newest: bool = False) -> list[dict[str, Any]]:  # fmt: skip
        """Events with ``id > since``, oldest first; at most ``limit`` of them: the oldest ones, or the
        newest ones when ``newest``."""
        evs = list(self._events)
        if not evs:
            return []
        start = max(0, since - evs[0]["id"] + 1)  # ids are contiguous
        out = evs[start:]
        if limit is None or len(out) <= limit:
            return out
        return out[len(out) - limit :] if newest else out[:limit]

    @property
    def ids(self) -> tuple[int, int]:
        """(oldest, newest) id in the log; (next, next − 1) when empty."""
        evs = list(self._events)
        if not evs:
            return self._next_id, self._next_id - 1
        return evs[0]["id"], evs[-1]["id"]


@dataclass
class Alarm:
    """A latched alarm of the loop. ``id`` is its number n; the API shows ``LOOP_ALARM_ID_BASE + n``.
    ``active`` turns false when its cause is cleared (reset); acknowledging it sets ``acknowledged``."""

    id: int
    kind: str
    message: str
    t_s: float
    acknowledged: bool = False
    active: bool = True

    def as_dict(self) -> dict[str, Any]:
        return {"id": LOOP_ALARM_ID_BASE + self.id, "kind": self.kind,
                "severity": severity_of(self.kind, "retract"), "message": self.message, "t_s": self.t_s,
                "reaction": "retract", "condition": "", "acknowledged": self.acknowledged,
                "active": self.active, "source": "loop"}  # fmt: skip
