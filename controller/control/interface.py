"""The one interface of a force controller: what the simulator and the live loop call, whatever the type.

Sign conventions: ``force_n`` is the controlled variable F(k) (N, the mean force per revolution, eq. 18),
``reference_n`` its set point; the returned command is the total radial tool position u(k) (µm, + towards
the material; under hybrid coordination axis + slide, :mod:`controller.process.coordination`). A non-finite
force means "no valid measurement": the controller holds its command.

A controller fills its own estimator channels of a sample (:data:`ESTIMATE_CHANNELS`, positions from
:data:`controller.channels.POS`) and says what it knows for the dashboard (:meth:`estimates`); what it
does not have it leaves as the base class writes it (NaN, ``active`` = NO_ESTIMATOR, ``guard_ok`` true, no
rejections). The base class is abstract in :meth:`step`, :meth:`reset` and :meth:`set_limits`.
"""

# mypyc: compiled (the per-sample path; setup.py)

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar, Final

import numpy as np
from mypy_extensions import mypyc_attr

from ..channels import NO_ESTIMATOR, POS
from .design import RSTDesign
from .tuning import Tuning

# the channels a controller writes in fill_estimates, in the order of controller.channels.CHANNELS
ESTIMATE_CHANNELS: Final = ("active", "theta_a1", "theta_a2", "theta_b0", "theta_b1", "gain_n_per_um",
                            "offset_n", "trace_p", "guard_ok", "rejections")  # fmt: skip
AT_ACTIVE: Final = POS["active"]
AT_THETA: Final = POS["theta_a1"]  # θ = [a1, a2, b0, b1] at AT_THETA … AT_THETA + 3
AT_GAIN: Final = POS["gain_n_per_um"]
AT_OFFSET: Final = POS["offset_n"]
AT_TRACE_P: Final = POS["trace_p"]
AT_GUARD_OK: Final = POS["guard_ok"]
AT_REJECTIONS: Final = POS["rejections"]
# the live loop's per-estimator columns (app.live.ring): trace P of estimators 0, 1, then θ of 0 and of 1
DETAIL_WIDTH: Final = 10


# a plugin (controller.run.registry) subclasses this class in plain Python: the compiled class allows it;
# the built-ins, compiled subclasses, keep their direct calls
@mypyc_attr(allow_interpreted_subclasses=True)
class ForceController:
    """Base of every force controller. ``structure``: the plant model it estimates ("ARX", "known
    plant", or "" for a model-free law). ``events``: (sample k, kind, detail) the controller wants logged;
    the simulator drains them. ``k``: samples stepped since the last reset."""

    structure: ClassVar[str] = ""

    def __init__(self, tuning: Tuning, ts_s: float) -> None:
        self.tuning = tuning
        self.ts_s = ts_s
        self.events: list[tuple[int, str, str]] = []
        self.k = 0
        self.rejections = 0  # estimates the guard rejected since the reset
        self.guard_ok = True

    # -- the loop ------------------------------------------------------------------------------
    def step(self, force_n: float, reference_n: float) -> float:
        """F(k) and F_ref(k) in, the clamped command u(k) out (µm)."""
        raise NotImplementedError

    def reset(self, start_um: float = 0.0) -> None:
        """Back to k = 0 with the command at ``start_um`` (µm): a bumpless start from there."""
        raise NotImplementedError

    def set_tuning(self, tuning: Tuning) -> None:
        """New tunables, applied from the next sample."""
        self.tuning = tuning

    def set_limits(self, lo_um: float, hi_um: float) -> None:
        """The clamp interval of the command from the next sample on (µm, lo ≤ hi)."""
        raise NotImplementedError

    def set_params(self, params: Mapping[str, float]) -> None:
        """Its own tunables (a plugin's ``tunables``: every one, by name, validated), applied from the
        next sample; called once before the first :meth:`reset` and on every change. The built-ins have
        none: they read :class:`Tuning`."""

    def set_revolution(self, samples_per_rev: float) -> None:
        """A new spindle speed: samples per revolution (a controller that knows the revolution mean)."""

    # -- a model to start from -----------------------------------------------------------------
    def gain_estimate_n_per_um(self) -> float:
        """The process gain dF/dy it has estimated (N/µm), NaN when it estimates none."""
        return math.nan

    def offset_estimate_n(self) -> float:
        """The force offset it has estimated with that gain (N), NaN when it estimates none."""
        return math.nan

    def start_from_gain(self, gain_n_per_um: float) -> bool:
        """Start the next :meth:`reset` from this process gain (a taught model, or the gain of the
        controller before it); False when the controller has no use for one."""
        return False

    # -- what it knows -------------------------------------------------------------------------
    def fill_estimates(self, out: list[float], at: int) -> None:
        """Write :data:`ESTIMATE_CHANNELS` of the present sample into ``out`` (the sample's first
        channel at ``at``). Booleans 0.0/1.0."""
        out[at + AT_ACTIVE] = float(NO_ESTIMATOR)
        out[at + AT_THETA] = out[at + AT_THETA + 1] = out[at + AT_THETA + 2] = math.nan
        out[at + AT_THETA + 3] = out[at + AT_GAIN] = out[at + AT_OFFSET] = out[at + AT_TRACE_P] = math.nan
        out[at + AT_GUARD_OK] = 1.0
        out[at + AT_REJECTIONS] = 0.0

    def fill_estimator_detail(self, out: list[float], at: int) -> None:
        """The live loop's per-estimator columns (:data:`DETAIL_WIDTH` values from ``at``): trace P of
        estimators 0 and 1, θ = [a1, a2, b0, b1] of 0, of 1; NaN where there is none."""
        for i in range(DETAIL_WIDTH):
            out[at + i] = math.nan

    def estimates(self) -> dict[str, Any]:
        """For the state: ``estimators`` (list of {theta, trace_p, last_reset_step}) or None, ``active``
        (index or None), ``design`` (r, s, t descending powers; poles as [re, im]; guard_ok, guard_reason,
        structure) or None."""
        return {"estimators": None, "active": None, "design": None}

    def rst_design(self) -> RSTDesign | None:
        """The RST design of the paper's structure in use, None for any other controller."""
        return None

    def model_gain_at(self, wn_rad_s: float, known_gain: float) -> float:
        """|G(e^(jωTs))| of its plant model at ``wn_rad_s`` (N/µm); ``known_gain`` is |B1/A1| there of the
        known guide and revolution mean. NaN for a model-free controller."""
        return math.nan

    def loop_polys(self) -> tuple[np.ndarray, ...] | None:
        """(A, B, R, S, T, Tf) of the loop with its model as plant, ascending powers of q⁻¹, T/Tf the
        set-point path (:func:`controller.analysis.loop_analysis.loop_analysis`); None for a model-free
        law."""
        return None
