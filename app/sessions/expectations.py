"""Expectations of a session: what is judged (the samples of one controller's run, every channel), the
kinds of check over a time window, and :func:`evaluate`."""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class Samples:
    """What expectations are evaluated on; arrays per sample (t_s in s, forces in N), and events.

    ``reach_t_s``/``reach_min_n``/``reach_max_n``/``reach_ref_n`` are the force range reachable over the
    travel, at the instants it is known (every 25th sample headless, every sample live).
    """

    t_s: np.ndarray
    force_n: np.ndarray
    reference_n: np.ndarray
    saturated: np.ndarray
    reach_t_s: np.ndarray
    reach_min_n: np.ndarray
    reach_max_n: np.ndarray
    reach_ref_n: np.ndarray
    events: list[tuple[float, str, str]] = field(default_factory=list)
    alarms: list[tuple[float, str, str]] = field(default_factory=list)  # (t_s, kind, message)
    data: Mapping[str, np.ndarray] = field(default_factory=dict)  # every channel (controller.CHANNELS)


ALARM_EVENT_KINDS = ("alarm", "fault")  # what `no_alarms` counts (an injected fault raises an alarm live)


@dataclass(frozen=True)
class Expectation:
    """One ``[[expect]]`` table. Window [from_s, to_s] in machine time (s); ``to_s`` None = the end."""

    kind: str
    from_s: float = 0.0
    to_s: float | None = None
    params: tuple[tuple[str, Any], ...] = ()
    controllers: tuple[str, ...] | None = None  # None: applies to every controller of the session
    name: str | None = None

    def param(self, key: str) -> Any:
        return dict(self.params)[key]

    def window(self) -> str:
        to = "end" if self.to_s is None else f"{self.to_s:g}"
        return f"[{self.from_s:g}, {to}] s"

    def label(self) -> str:
        if self.name:
            return self.name
        ps = ", ".join(f"{k}={str(v).lower() if isinstance(v, bool) else v}" for k, v in self.params)
        return f"{self.kind}({ps}) {self.window()}" if ps else f"{self.kind} {self.window()}"


@dataclass(frozen=True)
class Outcome:
    """One expectation evaluated on one controller's run: ``measured`` is the value it was judged on."""

    expectation: Expectation
    controller: str
    passed: bool
    measured: Any
    message: str

    def line(self) -> str:
        verdict = "PASS" if self.passed else "FAIL"
        return f"{verdict} [{self.controller}] {self.expectation.label()}: {self.message}"


def _window(s: Samples, e: Expectation) -> np.ndarray:
    hi = math.inf if e.to_s is None else e.to_s
    return (s.t_s >= e.from_s - 1e-9) & (s.t_s <= hi + 1e-9)


def _reach_window(s: Samples, e: Expectation) -> np.ndarray:
    hi = math.inf if e.to_s is None else e.to_s
    return (s.reach_t_s >= e.from_s - 1e-9) & (s.reach_t_s <= hi + 1e-9)


def _finite(x: np.ndarray) -> np.ndarray:
    return x[np.isfinite(x)]


def _x_rms_error_below(s: Samples, e: Expectation, w: np.ndarray) -> tuple[bool, float, str]:
    err = _finite(s.force_n[w] - s.reference_n[w])
    rms = float(np.sqrt(np.mean(err * err))) if len(err) else math.nan
    lim = float(e.param("value_n"))
    return rms < lim, rms, f"RMS error {rms:.4g} N, expected < {lim:g} N"


def _x_max_abs_error_below(s: Samples, e: Expectation, w: np.ndarray) -> tuple[bool, float, str]:
    err = _finite(s.force_n[w] - s.reference_n[w])
    m = float(np.max(np.abs(err))) if len(err) else math.nan
    lim = float(e.param("value_n"))
    return m < lim, m, f"max |error| {m:.4g} N, expected < {lim:g} N"


def _x_mean_force_between(s: Samples, e: Expectation, w: np.ndarray) -> tuple[bool, float, str]:
    f = _finite(s.force_n[w])
    m = float(np.mean(f)) if len(f) else math.nan
    lo, hi = float(e.param("min_n")), float(e.param("max_n"))
    return lo <= m <= hi, m, f"mean force {m:.4g} N, expected in [{lo:g}, {hi:g}] N"


def _x_max_force_below(s: Samples, e: Expectation, w: np.ndarray) -> tuple[bool, float, str]:
    f = _finite(s.force_n[w])
    m = float(np.max(f)) if len(f) else math.nan
    lim = float(e.param("value_n"))
    return m < lim, m, f"max force {m:.4g} N, expected < {lim:g} N (never reached)"


def _x_never_saturated(s: Samples, e: Expectation, w: np.ndarray) -> tuple[bool, float, str]:
    sat = s.saturated[w]
    n = int(np.sum(sat))
    first = f", first at t = {float(s.t_s[w][np.argmax(sat)]):.4f} s" if n else ""
    return n == 0, n, f"{n} saturated samples of {len(sat)}{first}, expected none"


def _sat_fraction(s: Samples, w: np.ndarray) -> float:
    return float(np.mean(s.saturated[w]))


def _x_saturated_fraction_above(s: Samples, e: Expectation, w: np.ndarray) -> tuple[bool, float, str]:
    fr, lim = _sat_fraction(s, w), float(e.param("value"))
    return fr > lim, fr, f"saturated {fr:.1%} of the time, expected more than {lim:.1%}"


def _x_saturated_fraction_below(s: Samples, e: Expectation, w: np.ndarray) -> tuple[bool, float, str]:
    fr, lim = _sat_fraction(s, w), float(e.param("value"))
    return fr < lim, fr, f"saturated {fr:.1%} of the time, expected less than {lim:.1%}"


def _x_reachable_is(s: Samples, e: Expectation, w: np.ndarray) -> tuple[bool, float, str]:
    rw = _reach_window(s, e)
    ref, lo, hi = s.reach_ref_n[rw], s.reach_min_n[rw], s.reach_max_n[rw]
    ok = (ref >= lo) & (ref <= hi)
    reachable = bool(np.all(ok))
    want = bool(e.param("value"))
    worst = f", reachable max {float(np.min(hi)):.4g} N" if len(hi) else ""
    return (reachable == want, reachable,
            f"reference reachable throughout: {str(reachable).lower()} ({float(np.mean(ok)):.0%} of the "
            f"window{worst}), expected {str(want).lower()}")  # fmt: skip


def _x_no_alarms(s: Samples, e: Expectation, w: np.ndarray) -> tuple[bool, float, str]:
    hi = math.inf if e.to_s is None else e.to_s
    hits = sorted({(round(t, 6), k, d) for t, k, d in [*s.alarms, *s.events]
                   if k in ALARM_EVENT_KINDS and e.from_s - 1e-9 <= t <= hi + 1e-9})  # fmt: skip
    first = f", first {hits[0][1]} '{hits[0][2]}' at t = {hits[0][0]:.4f} s" if hits else ""
    return not hits, len(hits), f"{len(hits)} alarms{first}, expected none"


def _x_no_chatter(s: Samples, e: Expectation, w: np.ndarray) -> tuple[bool, float, str]:
    """No sample in the window with chatter detected (the ``chatter`` channel, controller.run.chatter)."""
    flags = np.asarray(s.data.get("chatter", np.zeros(len(s.t_s))), dtype=bool)[w]
    n = int(np.sum(flags))
    first = f", first at t = {float(s.t_s[w][np.argmax(flags)]):.4f} s" if n else ""
    return n == 0, n, f"chatter detected in {n} samples of {len(flags)}{first}, expected none"


_BLOCK = re.compile(r"block (\d+):")  # how nc_repeat_result and nc_deviation name a block


def _x_no_block_out_of_tolerance(s: Samples, e: Expectation, w: np.ndarray) -> tuple[bool, Any, str]:
    """The NC blocks out of tolerance: after the last repeat pass that ended in the window (its
    ``nc_repeat_result`` event lists the blocks still out and why), or, without one, every block the
    deviation trigger (``nc_deviation``) named in the window."""
    hi = math.inf if e.to_s is None else e.to_s
    inside = [(t, k, d) for t, k, d in s.events if e.from_s - 1e-9 <= t <= hi + 1e-9]
    results = [(t, d) for t, k, d in inside if k == "nc_repeat_result"]
    if results:
        t, detail = results[-1]
        bad = sorted({int(n) for n in _BLOCK.findall(detail)})
        what = f"after the repeat pass ending at t = {t:.4f} s"
    else:
        bad = sorted({int(n) for _, k, d in inside if k == "nc_deviation" for n in _BLOCK.findall(d)})
        what = "no repeat pass in the window; the deviation trigger"
    named = ", ".join(map(str, bad)) if bad else "none"
    return not bad, bad, f"{what}: blocks out of tolerance {named}, expected none"


Check = Callable[[Samples, Expectation, np.ndarray], tuple[bool, Any, str]]
# kind -> (check, required parameters with their types)
EXPECTATIONS: dict[str, tuple[Check, dict[str, type]]] = {
    "rms_error_below": (_x_rms_error_below, {"value_n": float}),
    "max_abs_error_below": (_x_max_abs_error_below, {"value_n": float}),
    "mean_force_between": (_x_mean_force_between, {"min_n": float, "max_n": float}),
    "max_force_below": (_x_max_force_below, {"value_n": float}),
    "never_saturated": (_x_never_saturated, {}),
    "saturated_fraction_above": (_x_saturated_fraction_above, {"value": float}),
    "saturated_fraction_below": (_x_saturated_fraction_below, {"value": float}),
    "reachable_is": (_x_reachable_is, {"value": bool}),
    "no_alarms": (_x_no_alarms, {}),
    "no_block_out_of_tolerance": (_x_no_block_out_of_tolerance, {}),
    "no_chatter": (_x_no_chatter, {}),
}


def evaluate(samples: Samples, expectations: Sequence[Expectation], controller: str) -> list[Outcome]:
    """Judge each expectation that applies to ``controller`` on ``samples``."""
    out = []
    for e in expectations:
        if e.controllers is not None and controller not in e.controllers:
            continue
        check, _ = EXPECTATIONS[e.kind]
        w = _window(samples, e)
        if not np.any(w):
            out.append(Outcome(e, controller, False, None, f"no samples in the window {e.window()}"))
            continue
        ok, measured, msg = check(samples, e, w)
        out.append(Outcome(e, controller, bool(ok), measured, msg))
    return out
