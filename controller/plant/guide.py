"""The guide of the Z-slide in y: commanded → actual position. :class:`Guide` is what the machine asks of
one; :class:`LinearGuide` is eq. 1, a first order lag + dead time (the magnet pair with its own position
loop is :mod:`controller.plant.magnetic_guide`).

Positions in µm, + towards the material (a larger width of cut). The command is clamped to ±travel_um
before it enters the dead-time line: the travel limit is a safety limit inside the 0.7 mm air gap and is
enforced here, in the machine, whatever any controller asks for.
"""

# mypyc: compiled (the per-sample path; setup.py)

from __future__ import annotations

import math
from typing import Final

from ..channels import POS
from ..params import GuideParams
from ..supervision.safety import safe_command
from .delay import DelayLine

_AT_COIL_PLUS_A: Final = POS["coil_plus_a"]
_AT_COIL_MINUS_A: Final = POS["coil_minus_a"]


class Guide:
    """A guide at interval ts_s: ``position_um`` (the slide at the end of the last interval),
    ``command_um`` (the clamped command it was given), ``stuck`` (the slide-stuck fault: it stops moving),
    ``delay_steps`` (the dead time of its small-signal model, samples), ``coil_plus_a`` and
    ``coil_minus_a`` (the coil currents of the magnets on the +y and −y side, A; NaN for a model
    without coils)."""

    def __init__(self, params: GuideParams, ts_s: float) -> None:
        self.params = params
        self.ts_s = ts_s
        self.delay_steps = round(params.dead_time_s / ts_s)
        self._travel_um = params.travel_um  # per-sample copy: params is a plain-Python dataclass
        self.stuck = False
        self.position_um = 0.0
        self.command_um = 0.0
        self.coil_plus_a = math.nan
        self.coil_minus_a = math.nan

    def reset(self, position_um: float = 0.0) -> None:
        """At rest at ``position_um``, commanded there, the dead-time line holding it."""
        raise NotImplementedError

    def step(self, command_um: float, load_n: float = 0.0) -> float:
        """Advance one interval with the command (µm) and the cut's force on the slide over the last
        interval (N, + towards the material); returns the mean actual position over it (what cuts)."""
        raise NotImplementedError

    def preload(self, load_n: float) -> None:
        """Settle at rest under the constant load ``load_n`` (N), commanded where it is commanded now."""

    def fill_sample(self, out: list[float], at: int) -> None:
        """Write the coil currents into the sample ``out`` from ``at`` (controller.channels)."""
        out[at + _AT_COIL_PLUS_A] = self.coil_plus_a
        out[at + _AT_COIL_MINUS_A] = self.coil_minus_a


class LinearGuide(Guide):
    """Exact zero-order-hold discretisation of 1/(τs+1)·e^(−Tt·s) at interval ts_s. It holds any load
    without moving (an infinitely stiff position loop)."""

    def __init__(self, params: GuideParams, ts_s: float) -> None:
        super().__init__(params, ts_s)
        self._delay = DelayLine(self.delay_steps)  # commands waiting out the dead time
        self._alpha = math.exp(-ts_s / params.tau_mag_s)
        # mean of the lag output over one interval, as a weight on (y_start − u): τ/Ts·(1 − α)
        self._mean_w = params.tau_mag_s / ts_s * (1.0 - self._alpha)
        self.reset()

    def reset(self, position_um: float = 0.0) -> None:
        self.position_um = position_um
        self.command_um = position_um
        self._delay.reset(position_um)

    def step(self, command_um: float, load_n: float = 0.0) -> float:
        c = safe_command(command_um, self.command_um, self._travel_um)
        self.command_um = c
        c = self._delay.push(c)
        y0 = self.position_um
        if self.stuck:
            return y0
        self.position_um = c + (y0 - c) * self._alpha
        return c + (y0 - c) * self._mean_w
