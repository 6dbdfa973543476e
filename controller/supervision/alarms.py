"""The alarm book, and the names of the faults and of what they raise. Pure: no clock, no threads.

The vocabulary, in one place:

- :data:`FAULTS` — the machine faults that can be injected (a scenario's ``fault`` key, ``POST
  /api/faults``, :meth:`controller.Simulator.inject_fault`); :data:`CLEAR` ends them all.
- :data:`CONDITIONS` — what the detectors (:mod:`controller.supervision.faults`) judge from the signals: the
  faults, the live loop's ``lagging_loop`` and ``chatter`` (:mod:`controller.supervision.chatter`).
- :data:`FAULT_ALARMS` — the alarm a detected condition raises and the reaction to it; a ``spike`` is an
  event only (the revolution mean attenuates it 1/m).
- :data:`SEVERITY` — how urgent each alarm kind is; :func:`event_level` — what an event of the log is to
  an operator (an alarm, a warning, or information).

:class:`AlarmBook` keeps the latched alarms of one run in the manner of ISA-18.2 / EEMUA 191: an alarm has
an id, a severity, the reaction that was taken and the detector condition behind it; it stays latched
until acknowledged by id; a repeat of an alarm that is still unacknowledged is no new alarm but counts in
it (``count``, ``last_t_s``); the book keeps the newest ``keep`` alarms, dropping acknowledged ones first.
The owner (the simulator, the live loop) performs the reactions and logs; the book only keeps the record.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Sequence
from typing import Any

from ..params import REACTIONS
from .chatter_params import CHATTER_REACTIONS

FAULTS = ("dropout", "stale", "spike", "stuck", "tool_breakage", "inclusion")
CLEAR = "clear"
LAGGING_LOOP = "lagging_loop"
CHATTER = "chatter"  # the chatter detector's condition and its alarm's kind (controller.run.chatter)
CONTROLLER_FAULT = "controller_fault"  # a plugin controller raised or gave no finite command (run/guard.py)
CONDITIONS = (*FAULTS, LAGGING_LOOP, CHATTER)
# what an alarm's reaction may be: the overload's and the faults', and the chatter's own
ALARM_REACTIONS = tuple(dict.fromkeys((*REACTIONS, *CHATTER_REACTIONS)))

# condition -> (alarm kind, reaction); stale and stuck also hold the controller's input (the simulator),
# a dropout is held by the controller itself
FAULT_ALARMS = {
    "dropout": ("sensor_fault", "message"),
    "stale": ("sensor_fault", "message"),
    "stuck": ("slide_stuck", "feed_hold"),
    "tool_breakage": ("tool_breakage", "retract"),
    "inclusion": ("inclusion", "message"),
}

# Most severe first: "critical" stopped the cut (retract, hard overload, a loop fault), "warning" held the
# feed or needs the operator's attention, "notice" only informs.
SEVERITIES = ("critical", "warning", "notice")
SEVERITY = {
    "tool_breakage": "critical",
    "overload_hard": "critical",
    "fault": "critical",
    "slide_stuck": "warning",
    "overload": "warning",
    "sensor_fault": "warning",
    "inclusion": "warning",
    CHATTER: "warning",
    "tool_wear": "warning",  # the wear alarm (controller.process.wear_monitor): change the tool
    "tool_wear_warning": "notice",  # the wear warning: plan the change
    CONTROLLER_FAULT: "warning",
    LAGGING_LOOP: "notice",
}

# What an event of the log is to an operator: "alarm" (an alarm was raised), "warning" (something he
# should look at, that latches nothing), "info" (what the machine and the controller did).
EVENT_LEVELS = ("alarm", "warning", "info")
WARNING_EVENTS = frozenset({"fault_detected", "nc_deviation", "estimator_fault", "allowance_limit",
                            "saturation_on", "guard_trip", "nc_repeat_refused", "wear_step",
                            "chatter_detected", CONTROLLER_FAULT})  # fmt: skip

ALARM_KEEP = 100  # alarms kept in a book (the oldest acknowledged ones go first)


def severity_of(kind: str, reaction: str = "message") -> str:
    """The severity of an alarm of ``kind``; an unknown kind is as severe as its reaction: "critical"
    for a retract, "warning" for a feed hold, else "notice"."""
    if kind in SEVERITY:
        return SEVERITY[kind]
    return "critical" if reaction == "retract" else "warning" if reaction == "feed_hold" else "notice"


def event_level(kind: str) -> str:
    """ "alarm", "warning" or "info" for an event of ``kind`` (see :data:`EVENT_LEVELS`)."""
    if kind == "alarm":
        return "alarm"
    return "warning" if kind in WARNING_EVENTS else "info"


def check_fault(v: Any) -> str:
    """``v`` if it names an injectable fault or :data:`CLEAR`; else ValueError listing them."""
    if v not in FAULTS and v != CLEAR:
        raise ValueError(f"fault must be one of {', '.join((*FAULTS, CLEAR))}, got {v!r}")
    return str(v)


class AlarmError(ValueError):
    """An alarm operation that cannot be done: an unknown alarm id, a recovery while alarms are
    unacknowledged, or one with nothing to recover from. The message says which and why; nothing was
    changed."""


class AlarmBook:
    """The latched alarms of one run. ``first_id``: the id of its first alarm (ids count up from it and
    are never reused within the book's life); ``source``: added to every entry when given (the live
    loop's own alarms say ``"loop"``); ``keep``: how many alarms it keeps.

    An entry is a dict: id, kind, severity, message (of its first raise), t_s (machine time of its first
    raise, s), last_t_s (of its latest), count (raises while unacknowledged), reaction, condition (the
    detector condition behind it, '' for none) and acknowledged."""

    def __init__(self, *, first_id: int = 1, source: str | None = None, keep: int = ALARM_KEEP) -> None:
        self.first_id = first_id
        self.source = source
        self.keep = keep
        self.entries: list[dict[str, Any]] = []
        self.reset()

    def reset(self) -> None:
        """A new run: no alarms, ids from ``first_id`` again."""
        self.entries.clear()
        self._next_id = self.first_id

    def raise_alarm(self, kind: str, message: str, t_s: float, reaction: str = "message",
                    condition: str = "") -> dict[str, Any] | None:  # fmt: skip
        """Latch an alarm; returns its new entry, or None when an alarm of ``kind`` is still
        unacknowledged: the repeat then counts in that one (``count``, ``last_t_s``) and its reaction
        stands as taken."""
        if reaction not in ALARM_REACTIONS:
            raise ValueError(f"reaction must be one of {', '.join(ALARM_REACTIONS)}, got {reaction!r}")
        for a in self.entries:
            if a["kind"] == kind and not a["acknowledged"]:
                a["count"] += 1
                a["last_t_s"] = t_s
                return None
        entry: dict[str, Any] = {"id": self._next_id, "kind": kind, "severity": severity_of(kind, reaction),
                                 "message": message, "t_s": t_s, "last_t_s": t_s, "count": 1,
                                 "reaction": reaction, "condition": condition,
                                 "acknowledged": False}  # fmt: skip
        if self.source is not None:
            entry["source"] = self.source
        self._next_id += 1
        self.entries.append(entry)
        if len(self.entries) > self.keep:
            old = next((i for i, a in enumerate(self.entries) if a["acknowledged"]), 0)
            del self.entries[old]
        return entry

    @property
    def ids(self) -> list[int]:
        return [a["id"] for a in self.entries]

    def unacknowledged(self) -> list[int]:
        """Ids of the alarms not yet acknowledged, oldest first."""
        return [a["id"] for a in self.entries if not a["acknowledged"]]

    def acknowledge(self, ids: Collection[int] | None = None) -> list[dict[str, Any]]:
        """Acknowledge the alarms ``ids`` (every alarm when None); returns the entries this acknowledged
        (not those acknowledged before). An unknown id raises :class:`AlarmError` and acknowledges
        nothing."""
        if ids is None:
            chosen = list(self.entries)
        else:
            check_ids([self], ids)
            known = {a["id"]: a for a in self.entries}
            chosen = [known[i] for i in dict.fromkeys(ids)]
        done = [a for a in chosen if not a["acknowledged"]]
        for a in done:
            a["acknowledged"] = True
        return done

    def views(self, active_conditions: Collection[str]) -> list[dict[str, Any]]:
        """The entries as the state shows them, each with ``active``: whether its cause is still present
        (its condition among ``active_conditions``; without a condition, until it is acknowledged)."""
        out = []
        for a in self.entries:
            cond = a["condition"]
            out.append({**a, "active": cond in active_conditions if cond else not a["acknowledged"]})
        return out

    def drop(self, condition: str) -> list[dict[str, Any]]:
        """Forget the alarms of ``condition`` (their cause was cleared; the event log keeps their
        history); returns them."""
        gone = [a for a in self.entries if a["condition"] == condition]
        self.entries[:] = [a for a in self.entries if a["condition"] != condition]
        return gone


def acknowledged_detail(entry: dict[str, Any]) -> str:
    """The event detail that records the acknowledgement of ``entry``."""
    return f"alarm {entry['id']} ({entry['kind']}) acknowledged"


def check_ids(books: Iterable[AlarmBook], ids: Iterable[int]) -> None:
    """AlarmError naming the first of ``ids`` that none of ``books`` holds (and the ids there are)."""
    books = list(books)
    known = {i for b in books for i in b.ids}
    unknown = [i for i in ids if i not in known]
    if unknown:
        listed = ", ".join(str(i) for i in sorted(known)) or "none"
        raise AlarmError(f"no alarm with id {unknown[0]} (alarms now: {listed})")


def require_acknowledged(books: Sequence[AlarmBook]) -> None:
    """AlarmError listing the unacknowledged alarms of ``books``, if any: a recovery needs every alarm
    acknowledged."""
    pending = sorted(i for b in books for i in b.unacknowledged())
    if pending:
        ids = ", ".join(str(i) for i in pending)
        raise AlarmError(f"acknowledge every alarm before resuming (unacknowledged: {ids})")
