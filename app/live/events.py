"""The loop's event log (bounded, contiguous ids, one writer: the loop thread) and its own latched
alarms (a fault inside a step)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any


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

    def since(self, since: int = 0, limit: int | None = None) -> list[dict[str, Any]]:
        """Events with ``id > since``, oldest first (at most ``limit``, the oldest of them)."""
        evs = list(self._events)
        if not evs:
            return []
        start = max(0, since - evs[0]["id"] + 1)  # ids are contiguous
        out = evs[start:]
        return out[:limit] if limit is not None else out

    @property
    def ids(self) -> tuple[int, int]:
        """(oldest, newest) id in the log; (next, next − 1) when empty."""
        evs = list(self._events)
        if not evs:
            return self._next_id, self._next_id - 1
        return evs[0]["id"], evs[-1]["id"]


@dataclass
class Alarm:
    """A latched alarm of the loop. ``active`` turns false when its cause is cleared (reset);
    acknowledging it sets ``acknowledged``."""

    id: int
    kind: str
    message: str
    t_s: float
    acknowledged: bool = False
    active: bool = True

    def as_dict(self) -> dict[str, Any]:
        return {"id": self.id, "kind": self.kind, "message": self.message, "t_s": self.t_s,
                "reaction": "retract", "acknowledged": self.acknowledged, "active": self.active,
                "source": "loop"}  # fmt: skip
