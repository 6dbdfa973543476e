"""How a controller declares a tunable of its own: name, default, range and unit.

The built-in controllers read the shared :class:`controller.control.tuning.Tuning`. A plugin controller
(:mod:`controller.run.registry`) declares its own tunables as a tuple of :class:`Tunable` in the class
attribute ``tunables``; the registry checks the declaration when it loads the plugin (every tunable needs
a finite range ``lo`` ≤ ``default`` ≤ ``hi``, else the plugin is refused) and every value set later
(:func:`check_value`: out of range raises :class:`controller.control.tuning.TuningError` naming the
field and the range). The values reach the controller as a dict name → value
(:meth:`controller.control.interface.ForceController.set_params`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

from ..params import range_problem
from .tuning import TuningError

NAME_RE = re.compile(r"[a-z][a-z0-9_]*\Z")


@dataclass(frozen=True)
class Tunable:
    """One tunable of a controller. ``name``: a lower-case identifier whose suffix names the unit like
    the built-ins' (``crossover_rad_s``); ``default``, ``lo``, ``hi``: its value at start and the closed
    range it may take, in ``unit`` (``"1"`` for a plain number); ``integer``: only whole numbers;
    ``description``: what it does, for people (the dashboard's label, the API's field description).

    ``lo`` and ``hi`` default to None only so that a declaration without them can be refused with a
    message that names the plugin (:func:`declaration_problem`), not a bare TypeError."""

    name: str
    default: float
    lo: float | None = None
    hi: float | None = None
    unit: str = "1"
    description: str = ""
    integer: bool = False


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def declaration_problem(t: Any, reserved: frozenset[str]) -> str | None:
    """What is wrong with the declaration ``t`` of one tunable (None: nothing). ``reserved``: names it
    must not take (the shared tunables of :class:`controller.control.tuning.Tuning`)."""
    if not isinstance(t, Tunable):
        return (f"{t!r} is not a controller.Tunable: declare each tunable as Tunable(name, default, lo=…, "
                "hi=…, unit=…)")  # fmt: skip
    if not isinstance(t.name, str) or not NAME_RE.match(t.name):
        return f"tunable name {t.name!r} must be a lower-case identifier (a-z, 0-9, _), unit last"
    if t.name in reserved:
        return (f"tunable {t.name} has the name of a shared tunable (controller.Tuning): read that one "
                "from self.tuning, or name yours otherwise")  # fmt: skip
    if t.lo is None or t.hi is None:
        return f"tunable {t.name} declares no range: give lo and hi (finite, lo ≤ default ≤ hi)"
    if not (_finite(t.lo) and _finite(t.hi) and t.lo <= t.hi):
        return f"tunable {t.name}: lo = {t.lo!r}, hi = {t.hi!r} is no range (finite numbers, lo ≤ hi)"
    if not isinstance(t.integer, bool):
        return f"tunable {t.name}: integer must be true or false, got {t.integer!r}"
    problem = range_problem(t.default, t.lo, t.hi, integer=t.integer)
    if problem is not None:
        return f"tunable {t.name}: default {t.default!r} is not {problem}"
    if not isinstance(t.unit, str) or not isinstance(t.description, str):
        return f"tunable {t.name}: unit and description must be text"
    return None


def check_value(t: Tunable, value: Any) -> float:
    """``value`` as the float the controller gets; TuningError naming ``t`` and its range when it is not
    a number in it (a whole one for an integer tunable)."""
    assert t.lo is not None and t.hi is not None  # a declaration the registry accepted
    problem = range_problem(value, t.lo, t.hi, integer=t.integer)
    if problem is not None:
        raise TuningError(t.name, value, problem)
    return float(value)
