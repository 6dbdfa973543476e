"""The tool wear monitor's settings (scenario table ``[wear_monitor]``): a frozen dataclass validated on
entry, kept apart from :mod:`controller.process.wear_monitor` because that module is compiled (see
:mod:`controller.params` for why validation lives outside compiled code)."""

from __future__ import annotations

from dataclasses import dataclass

from ..params import range_problem

# field -> (min, max) of the wear monitor (scenario table [wear_monitor]); the percentages are open at 0
WEAR_MONITOR_RANGES: dict[str, tuple[float, float]] = {
    "warning_pct": (0.0, 1000.0),
    "alarm_pct": (0.0, 1000.0),
    "learn_revolutions": (1, 1000),
    "smoothing_revolutions": (1, 1000),
}
WEAR_ALARM_REACTIONS = ("message", "feed_hold")


@dataclass(frozen=True)
class WearMonitorParams:
    """The tool wear monitor (scenario table ``[wear_monitor]``; :mod:`controller.process.wear_monitor`).

    enabled: whether it runs. learn_revolutions: the first cut of a tool without a record learns its
    force over this many spindle revolutions of steady cut. warning_pct, alarm_pct: the force growth at
    the learned cutting conditions (%) at which the wear warning and then the wear alarm are raised
    (0 < warning_pct < alarm_pct). alarm_reaction: what the wear alarm does, ``message`` or
    ``feed_hold`` (the warning only informs). smoothing_revolutions: the time constant of the
    exponential mean of the growth (revolutions)."""

    enabled: bool = True
    warning_pct: float = 15.0
    alarm_pct: float = 30.0
    alarm_reaction: str = "message"
    learn_revolutions: int = 10
    smoothing_revolutions: int = 5

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ValueError(f"enabled = {self.enabled!r} is not allowed: true or false")
        for name, (lo, hi) in WEAR_MONITOR_RANGES.items():
            v = getattr(self, name)
            whole = name.endswith("revolutions")
            problem = range_problem(v, lo, hi, integer=whole, lo_open=not whole)
            if problem is not None:
                raise ValueError(f"{name} = {v!r} is not allowed: {problem}")
            object.__setattr__(self, name, int(v) if whole else float(v))
        if not self.warning_pct < self.alarm_pct:
            raise ValueError(f"warning_pct = {self.warning_pct:g} is not allowed: below alarm_pct = "
                             f"{self.alarm_pct:g} (the warning comes before the alarm)")  # fmt: skip
        if self.alarm_reaction not in WEAR_ALARM_REACTIONS:
            raise ValueError(f"alarm_reaction = {self.alarm_reaction!r} is not allowed: one of "
                             f"{', '.join(WEAR_ALARM_REACTIONS)}")  # fmt: skip
