"""Overload protection in the manner of industrial adaptive feed controls, plus the safety parameters.

Pure: no clock, no threads. Time comes in as machine time (s).

Semantics of :class:`OverloadMonitor`:

- The monitored quantity is the controlled variable, the mean force per spindle revolution F (N).
- *Sustained overload*: F has stayed above ``limit_n`` for **longer than** ``hold_s`` of machine time
  (each sample above the limit counts; one sample at or below the limit restarts the timer).
- *Hard overload*: F above ``hard_limit_n`` raises at once (the first such sample).
- A non-finite F (a dynamometer dropout) neither starts nor restarts the timer: the fault detectors
  report the dropout, and the overload state is simply held until valid samples come back.
- Alarms are **latched**: after an alarm no further overload alarm is raised until :meth:`acknowledge`.
  After an acknowledgement the timer starts afresh, so a persisting overload alarms again after
  ``hold_s`` (or at once above the hard limit).
- ``reaction`` says what the owner (the simulator) does when the alarm is raised:
  ``"message"`` (alarm only), ``"feed_hold"`` (feed set to 0, restored on acknowledgement) or
  ``"retract"`` (slide commanded to −travel, away from the material, and adaptation stopped; stays so
  after acknowledgement until the operator chooses a controller mode again). The monitor itself only
  decides; it never touches the machine.

Per sample :meth:`OverloadMonitor.update` costs two comparisons while the force is below the limit.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

REACTIONS = ("message", "feed_hold", "retract")


class SafetyError(ValueError):
    """A safety parameter outside its range; the message names the field."""


@dataclass(frozen=True)
class Alarm:
    """A latched alarm. kind: what raised it; message: for the operator; t_s: machine time (s);
    reaction: what was done ("message", "feed_hold" or "retract")."""

    kind: str
    message: str
    t_s: float
    reaction: str = "message"


# field -> (min, max); every SafetyParams float field is range-checked
SAFETY_RANGES: dict[str, tuple[float, float]] = {
    "overload_limit_n": (0.1, 1000.0),
    "overload_hold_s": (0.0, 60.0),
    "overload_hard_n": (0.1, 2000.0),
    "stale_samples": (2, 100_000),
    "spike_n": (0.1, 1000.0),
    "stuck_um": (0.1, 400.0),
    "stuck_s": (0.001, 10.0),
    "breakage_frac": (0.0, 1.0),
    "breakage_min_n": (0.01, 1000.0),
    "breakage_s": (0.0, 10.0),
    "inclusion_rise": (0.01, 10.0),
    "inclusion_min_n": (0.01, 1000.0),
    "level_tau_s": (0.001, 10.0),
}


@dataclass(frozen=True)
class SafetyParams:
    """Overload protection and fault detection thresholds (scenario table ``[safety]``).

    overload_limit_n, overload_hold_s, overload_hard_n, overload_reaction: see :class:`OverloadMonitor`
    (defaults: 20 N for > 50 ms, 30 N at once, feed hold; the default cut peaks near 14.3 N with the
    slide at +200 µm on a 2.5 mm step, so only a fault or a bad set-point reaches them).
    stale_samples: a non-zero raw force pair repeated bit-identically for more than this many samples
    is a frozen signal (noise makes two real samples differ). spike_n: a raw sample that deviates by
    more than this (N, |ΔF_f, ΔF_fn|) from the same tooth position one revolution before *and* one
    revolution after is a spike. stuck_um, stuck_s: commanded and actual slide differ by more than
    stuck_um while the slide does not move, for longer than stuck_s. breakage_frac, breakage_min_n,
    breakage_s: the mean force falls below breakage_frac × its recent level (which was ≥ breakage_min_n)
    with the tool in the cut, for longer than breakage_s. inclusion_rise, inclusion_min_n: the mean force
    rises above (1 + inclusion_rise) × its recent level (≥ inclusion_min_n). level_tau_s: time constant
    of that "recent level" (an exponential mean of F).
    """

    overload_limit_n: float = 20.0
    overload_hold_s: float = 0.05
    overload_hard_n: float = 30.0
    overload_reaction: str = "feed_hold"
    stale_samples: int = 20
    spike_n: float = 15.0
    stuck_um: float = 20.0
    stuck_s: float = 0.02
    breakage_frac: float = 0.25
    breakage_min_n: float = 2.0
    breakage_s: float = 0.004
    inclusion_rise: float = 0.4
    inclusion_min_n: float = 2.0
    level_tau_s: float = 0.05

    def __post_init__(self) -> None:
        for name, (lo, hi) in SAFETY_RANGES.items():
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise SafetyError(f"{name} = {v!r}: a number in [{lo:g}, {hi:g}]")
            if not (math.isfinite(v) and lo <= v <= hi):
                raise SafetyError(f"{name} = {v!r} is not allowed: [{lo:g}, {hi:g}]")
        if int(self.stale_samples) != self.stale_samples:
            raise SafetyError(f"stale_samples = {self.stale_samples!r}: a whole number")
        object.__setattr__(self, "stale_samples", int(self.stale_samples))
        if self.overload_reaction not in REACTIONS:
            raise SafetyError(
                f"overload_reaction = {self.overload_reaction!r}: one of {', '.join(REACTIONS)}"
            )
        if not self.overload_hard_n >= self.overload_limit_n:
            raise SafetyError("overload_hard_n must be ≥ overload_limit_n")

    def replace(self, **changes: Any) -> SafetyParams:
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            name = sorted(unknown)[0]
            raise SafetyError(f"{name}: unknown key; known: {', '.join(f.name for f in fields(self))}")
        return SafetyParams(**{**asdict(self), **changes})

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


class OverloadMonitor:
    """Mean-force overload monitor. ``limit_n``/``hard_limit_n`` in N, ``hold_s`` in s of machine time."""

    def __init__(
        self, limit_n: float, hold_s: float, hard_limit_n: float, reaction: str = "feed_hold"
    ) -> None:
        if reaction not in REACTIONS:
            raise SafetyError(f"reaction must be one of {', '.join(REACTIONS)}, got {reaction!r}")
        if not (0.0 < limit_n <= hard_limit_n) or not (hold_s >= 0.0) or not math.isfinite(hard_limit_n):
            raise SafetyError("need 0 < limit_n ≤ hard_limit_n (finite) and hold_s ≥ 0")
        self.limit_n = float(limit_n)
        self.hold_s = float(hold_s)
        self.hard_limit_n = float(hard_limit_n)
        self.reaction = reaction
        self.reset()

    @classmethod
    def from_params(cls, p: SafetyParams) -> OverloadMonitor:
        return cls(p.overload_limit_n, p.overload_hold_s, p.overload_hard_n, p.overload_reaction)

    def reset(self) -> None:
        """Forget the timer and the latch (a new run)."""
        self.latched = False
        self._above_since: float | None = None  # machine time of the first sample above the limit

    def acknowledge(self) -> None:
        """Release the latch; the timer starts afresh from the next sample."""
        self.latched = False
        self._above_since = None

    def update(self, t_s: float, force_n: float) -> Alarm | None:
        """One sample of the mean force F (N) at machine time t_s (s); an :class:`Alarm` when one is
        raised by this sample, else None."""
        if not force_n > self.limit_n:  # below, at the limit, or NaN
            if force_n <= self.limit_n:  # a valid sample at or below the limit restarts the timer
                self._above_since = None
            return None
        if self.latched:
            return None
        if force_n > self.hard_limit_n:
            return self._raise(
                t_s, "overload_hard", f"hard overload: mean force {force_n:.2f} N > {self.hard_limit_n:g} N"
            )
        since = self._above_since
        if since is None:
            self._above_since = t_s
            since = t_s
        if t_s - since > self.hold_s + 1e-12:
            return self._raise(
                t_s,
                "overload",
                f"overload: mean force above {self.limit_n:g} N for "
                f"{(t_s - since) * 1e3:.1f} ms (> {self.hold_s * 1e3:g} ms), now {force_n:.2f} N",
            )
        return None

    def _raise(self, t_s: float, kind: str, message: str) -> Alarm:
        self.latched = True
        self._above_since = None
        return Alarm(kind, f"{message}; reaction: {self.reaction}", t_s, self.reaction)
