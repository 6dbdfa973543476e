"""The channels of a sample: name, unit, dtype, "no value" marker and label, defined once.

Every path that carries samples follows :data:`CHANNELS` in its order: the headless recording
(:func:`controller.run.simulate`), the live loop's ring, the recorded runs' ``data.csv``, the telemetry API
(``GET /api/channels`` lists them), the Python client, the sessions' expectations and the dashboard.
Adding a channel is one entry here plus its value in :meth:`controller.run.simulator.Simulator.fill_sample`
(or, for an estimate, in the controllers' ``fill_estimates``, :mod:`controller.control.interface`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Final

import numpy as np

_NUMPY: Final[dict[str, type]] = {"float": float, "bool": bool, "int": int}
NO_ESTIMATOR: Final = -1  # the value of ``active`` when the controller has no estimator (fixed, off)


@dataclass(frozen=True)
class Channel:
    """One per-sample quantity. ``dtype``: "float", "bool" (stored as 0.0/1.0) or "int" (stored as a
    whole float). ``no_value``: what the channel holds when it has no value; None means NaN for floats
    (sent as JSON ``null``). ``unit``: SI-style symbol, "" for dimensionless."""

    name: str
    unit: str
    dtype: str
    label: str
    no_value: float | None = None

    def cast(self, values: Any) -> np.ndarray:
        """``values`` (floats as stored, a sequence or an array) as an array of this channel's dtype."""
        arr = np.asarray(values, dtype=float)
        return arr.astype(_NUMPY[self.dtype]) if self.dtype != "float" else arr

    def as_dict(self) -> dict[str, object]:
        return {"name": self.name, "unit": self.unit, "dtype": self.dtype, "no_value": self.no_value,
                "label": self.label}  # fmt: skip


# θ = [a1, a2, b0, b1] of the active estimator's ARX model A(q⁻¹) = 1 + a1 q⁻¹ + a2 q⁻², B = b0 + b1 q⁻¹
# (NaN for any other controller); ĝ and ĉ of the known-plant controller (controller.control.gain_adaptive:
# F = ĝ·x + ĉ) under their own names (NaN for any other). Each controller writes these
# (controller.control.interface).
CHANNELS: Final = (
    Channel("t_s", "s", "float", "machine time"),
    Channel("x_mm", "mm", "float", "tool position along the feed"),
    Channel("reference_n", "N", "float", "force reference"),
    Channel("force_n", "N", "float", "measured mean force per revolution"),
    Channel("ff_n", "N", "float", "feed force"),
    Channel("ffn_n", "N", "float", "feed-normal force"),
    Channel("command_um", "µm", "float", "slide command"),
    Channel("slide_um", "µm", "float", "slide position"),
    Channel("saturated", "", "bool", "command at the travel limit"),
    Channel("active", "", "int", "active estimator", NO_ESTIMATOR),
    Channel("theta_a1", "", "float", "model coefficient a1"),
    Channel("theta_a2", "", "float", "model coefficient a2"),
    Channel("theta_b0", "N/µm", "float", "model coefficient b0"),
    Channel("theta_b1", "N/µm", "float", "model coefficient b1"),
    Channel("gain_n_per_um", "N/µm", "float", "estimated process gain ĝ of the known-plant model"),
    Channel("offset_n", "N", "float", "estimated force offset ĉ of the known-plant model"),
    Channel("trace_p", "", "float", "trace of the estimator's covariance P"),
    Channel("guard_ok", "", "bool", "the design guard accepts the estimate"),
    Channel("ap_mm", "mm", "float", "depth of cut"),
    Channel("nominal_ae_mm", "mm", "float", "nominal width of cut"),
    Channel("k_scale", "", "float", "cutting coefficient scale"),
    Channel("fz_mm", "mm", "float", "feed per tooth"),
    Channel("spindle_rpm", "1/min", "float", "spindle speed"),
    Channel("model_gain_wn_n_per_um", "N/µm", "float", "model gain |G| at ωn (every 50 ms, held)"),
    Channel("true_gain_wn_n_per_um", "N/µm", "float", "linearised plant gain |G| at ωn (every 50 ms, held)"),
    Channel("rejections", "", "int", "estimates the guard rejected since the controller started"),
    # the hybrid axis (radial, + towards the material, 0 on the nominal path)
    Channel("axis_um", "µm", "float", "Y axis offset"),
    Channel("axis_command_um", "µm", "float", "Y axis offset command"),
    Channel("radial_um", "µm", "float", "radial tool position (axis + slide)"),
    Channel("radial_command_um", "µm", "float", "radial position command of the force controller"),
    Channel("planned_um", "µm", "float", "planned radial position of the NC block"),
    Channel("deviation_um", "µm", "float", "produced surface − planned at the tool"),
    Channel("feed_override", "", "float", "feed override (fraction)"),
    Channel("repeating", "", "bool", "a repeat pass owns the tool (position control along the plan)"),
    # the tool point's vibration ([machine.structure]; 0 with a rigid tool), the force frame's X and Y
    Channel("vibration_x_um", "µm", "float", "tool point displacement along the feed (X)"),
    Channel("vibration_y_um", "µm", "float", "tool point displacement feed-normal (Y)"),
    Channel("chatter", "", "bool", "chatter detected in the measured force ([chatter])"),
    # the magnetic guide's coil currents (NaN for the linear guide, which has no coils)
    Channel("coil_plus_a", "A", "float", "coil current of the magnets on the +y (material) side"),
    Channel("coil_minus_a", "A", "float", "coil current of the magnets on the −y side"),
    # the wear monitor (controller.process.wear_monitor): NaN while it learns or is off
    Channel("tool_wear_pct", "%", "float", "force growth of the tool at its learned cutting conditions"),
)

FIELDS: Final = tuple(c.name for c in CHANNELS)
POS: Final = {c.name: i for i, c in enumerate(CHANNELS)}  # a channel's position in a sample
BY_NAME: Final = {c.name: c for c in CHANNELS}


def names_of(dtype: str, channels: tuple[Channel, ...] = CHANNELS) -> frozenset[str]:
    """Names of the channels of one dtype ("bool", "int", "float")."""
    return frozenset(c.name for c in channels if c.dtype == dtype)
