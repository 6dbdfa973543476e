"""The guard around a plugin controller: whatever the plugin does, the simulator gets a command it can make
safe and a fault it can react to.

:class:`GuardedController` is the :class:`controller.control.interface.ForceController` the simulator
holds for a plugin (:func:`controller.run.registry.make_plugin`). It calls the plugin's methods inside
``try``; an exception, or a step that returns something other than a finite number, stops the plugin:
from then on the guard returns NaN (the simulator holds the last command, clamps it and passes it through
the same safety layer as every command, :mod:`controller.supervision.safety`) and reports once, as the
event :data:`CONTROLLER_FAULT` with the plugin's name and what happened; the simulator raises the alarm
and switches to ``off`` from the held command (:func:`controller.run.reactions.controller_events`).
A finite command out of the travel is no fault: it is clamped like any other (and shows as saturation).

The plugin writes its estimate channels into a buffer of its own, of which the guard copies only the
estimate channels (:data:`controller.control.interface.ESTIMATE_CHANNELS`): a plugin cannot overwrite the
machine's channels of a sample. What it says for the dashboard (:meth:`estimates`) and its loop model are
passed on as they are, a failure there stopping it like one in a step.
"""

# mypyc: compiled (the per-sample path; setup.py)

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Final

import numpy as np

from ..channels import CHANNELS
from ..control.design import RSTDesign
from ..control.interface import (
    AT_ACTIVE,
    AT_GAIN,
    AT_GUARD_OK,
    AT_OFFSET,
    AT_REJECTIONS,
    AT_THETA,
    AT_TRACE_P,
    DETAIL_WIDTH,
    ForceController,
)
from ..control.tuning import Tuning
from ..supervision.alarms import CONTROLLER_FAULT

_N_CHANNELS: Final = len(CHANNELS)
_ESTIMATE_AT: Final = (AT_ACTIVE, AT_THETA, AT_THETA + 1, AT_THETA + 2, AT_THETA + 3, AT_GAIN, AT_OFFSET,
                       AT_TRACE_P, AT_GUARD_OK, AT_REJECTIONS)  # fmt: skip


def _what(exc: BaseException) -> str:
    text = str(exc)
    return f"{type(exc).__name__}: {text[:300]}" if text else type(exc).__name__


class GuardedController(ForceController):
    """Plugin ``inner`` (registered as ``name``) behind the guard. ``fault``: why it was stopped, ""
    while it runs."""

    def __init__(self, inner: ForceController, name: str, tuning: Tuning, ts_s: float) -> None:
        super().__init__(tuning, ts_s)
        self.inner = inner
        self.name = name
        self.fault = ""
        self._scratch: list[float] = [math.nan] * _N_CHANNELS
        self._detail: list[float] = [math.nan] * DETAIL_WIDTH

    def _stop(self, fault: str) -> None:
        """Stop the plugin (once) and report why."""
        if self.fault:
            return
        self.fault = fault
        self.events.append((self.k, CONTROLLER_FAULT, f"{self.name}: {fault}"))

    def _take_events(self) -> None:
        """The plugin's own events, as (sample, kind, detail) of the guard's count."""
        ev = self.inner.events
        if not ev:
            return
        try:
            for e in list(ev):
                self.events.append((self.k, str(e[1]), str(e[2])))
        except Exception as exc:
            self._stop(f"logged an event that is no (sample, kind, detail): {_what(exc)}")
        ev.clear()

    # -- the loop ------------------------------------------------------------------------------
    def step(self, force_n: float, reference_n: float) -> float:
        self.k += 1
        if self.fault:
            return math.nan
        try:
            u = self.inner.step(force_n, reference_n)
            # compiled, a plugin's step that returns no number raises here already; plain, it is checked
            if isinstance(u, bool) or not isinstance(u, float | int):
                raise TypeError(f"returned {u!r}, not a number")
            u = float(u)
        except Exception as exc:
            self._stop(f"step raised {_what(exc)}")
            return math.nan
        if u - u != 0.0:  # NaN or ±inf
            self._stop(f"step returned {u!r}, not a finite command")
            return math.nan
        if self.inner.events:
            self._take_events()
        return u

    def reset(self, start_um: float = 0.0) -> None:
        self.k = 0
        if self.fault:
            return
        try:
            self.inner.reset(start_um)
        except Exception as exc:
            self._stop(f"reset raised {_what(exc)}")

    def set_tuning(self, tuning: Tuning) -> None:
        self.tuning = tuning
        if self.fault:
            return
        try:
            self.inner.set_tuning(tuning)
        except Exception as exc:
            self._stop(f"set_tuning raised {_what(exc)}")

    def set_limits(self, lo_um: float, hi_um: float) -> None:
        if self.fault:
            return
        try:
            self.inner.set_limits(lo_um, hi_um)
        except Exception as exc:
            self._stop(f"set_limits raised {_what(exc)}")

    def set_revolution(self, samples_per_rev: float) -> None:
        if self.fault:
            return
        try:
            self.inner.set_revolution(samples_per_rev)
        except Exception as exc:
            self._stop(f"set_revolution raised {_what(exc)}")

    def set_params(self, params: Mapping[str, float]) -> None:
        if self.fault:
            return
        try:
            self.inner.set_params(params)
        except Exception as exc:
            self._stop(f"set_params raised {_what(exc)}")

    # -- a model to start from -----------------------------------------------------------------
    def gain_estimate_n_per_um(self) -> float:
        if self.fault:
            return math.nan
        try:
            return float(self.inner.gain_estimate_n_per_um())
        except Exception as exc:
            self._stop(f"gain_estimate_n_per_um raised {_what(exc)}")
            return math.nan

    def offset_estimate_n(self) -> float:
        if self.fault:
            return math.nan
        try:
            return float(self.inner.offset_estimate_n())
        except Exception as exc:
            self._stop(f"offset_estimate_n raised {_what(exc)}")
            return math.nan

    def start_from_gain(self, gain_n_per_um: float) -> bool:
        if self.fault:
            return False
        try:
            return bool(self.inner.start_from_gain(gain_n_per_um))
        except Exception as exc:
            self._stop(f"start_from_gain raised {_what(exc)}")
            return False

    # -- what it knows -------------------------------------------------------------------------
    def fill_estimates(self, out: list[float], at: int) -> None:
        ForceController.fill_estimates(self, out, at)
        if self.fault:
            return
        s = self._scratch
        try:
            self.inner.fill_estimates(s, 0)
            for p in _ESTIMATE_AT:
                v: float = s[p]
                out[at + p] = v
        except Exception as exc:
            ForceController.fill_estimates(self, out, at)
            self._stop(f"fill_estimates raised {_what(exc)}")

    def fill_estimator_detail(self, out: list[float], at: int) -> None:
        d = self._detail
        for i in range(DETAIL_WIDTH):
            out[at + i] = math.nan
        if self.fault:
            return
        try:
            self.inner.fill_estimator_detail(d, 0)
            for i in range(DETAIL_WIDTH):
                v: float = d[i]
                out[at + i] = v
        except Exception as exc:
            for i in range(DETAIL_WIDTH):
                out[at + i] = math.nan
            self._stop(f"fill_estimator_detail raised {_what(exc)}")

    def estimates(self) -> dict[str, Any]:
        none: dict[str, Any] = {"estimators": None, "active": None, "design": None}
        if self.fault:
            return none
        try:
            got = self.inner.estimates()
            return {k: got.get(k) for k in ("estimators", "active", "design")}
        except Exception as exc:
            self._stop(f"estimates raised {_what(exc)}")
            return none

    def rst_design(self) -> RSTDesign | None:
        if self.fault:
            return None
        try:
            return self.inner.rst_design()
        except Exception as exc:
            self._stop(f"rst_design raised {_what(exc)}")
            return None

    def model_gain_at(self, wn_rad_s: float, known_gain: float) -> float:
        if self.fault:
            return math.nan
        try:
            return float(self.inner.model_gain_at(wn_rad_s, known_gain))
        except Exception as exc:
            self._stop(f"model_gain_at raised {_what(exc)}")
            return math.nan

    def loop_polys(self) -> tuple[np.ndarray, ...] | None:
        if self.fault:
            return None
        try:
            return self.inner.loop_polys()
        except Exception as exc:
            self._stop(f"loop_polys raised {_what(exc)}")
            return None
