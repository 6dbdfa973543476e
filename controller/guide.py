"""The magnetic guide of the Z-slide: commanded → actual position, eq. 1 (first order + dead time).

Positions in µm, + towards the material (a larger width of cut). The command is clamped to ±travel_um
before it enters the dead-time line: the travel limit is a safety limit inside the 0.7 mm air gap and is
enforced here, in the machine, whatever any controller asks for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .safety import safe_command


@dataclass(frozen=True)
class GuideParams:
    """tau_mag_s: time constant of the position loop; dead_time_s: transport delay (rounded to samples);
    travel_um: safety limit of the command, ±; air_gap_um: nominal gap at each magnet (slide centred)."""

    tau_mag_s: float = 0.005
    dead_time_s: float = 0.001
    travel_um: float = 200.0
    air_gap_um: float = 700.0

    def __post_init__(self) -> None:
        if not (self.tau_mag_s > 0 and math.isfinite(self.tau_mag_s)):
            raise ValueError(f"tau_mag_s must be > 0, got {self.tau_mag_s}")
        if not (0 <= self.dead_time_s <= 0.05):
            raise ValueError(f"dead_time_s must lie in [0, 0.05], got {self.dead_time_s}")
        if not (0 < self.travel_um <= 200.0):
            raise ValueError(f"travel_um must lie in (0, 200], got {self.travel_um}")
        if not (2 * self.travel_um < self.air_gap_um):
            raise ValueError("the travel must fit inside the air gap")


class MagneticGuide:
    """Exact zero-order-hold discretisation of 1/(τs+1)·e^(−Tt·s) at interval ts_s."""

    def __init__(self, params: GuideParams, ts_s: float) -> None:
        self.params = params
        self.ts_s = ts_s
        self.delay_steps = round(params.dead_time_s / ts_s)
        self._alpha = math.exp(-ts_s / params.tau_mag_s)
        # mean of the lag output over one interval, as a weight on (y_start − u): τ/Ts·(1 − α)
        self._mean_w = params.tau_mag_s / ts_s * (1.0 - self._alpha)
        self.stuck = False
        self.reset()

    def reset(self, position_um: float = 0.0) -> None:
        self.position_um = position_um
        self.command_um = position_um
        self._line = [position_um] * self.delay_steps  # ring: commands waiting out the dead time
        self._pos = 0

    def step(self, command_um: float) -> float:
        """Advance one interval; returns the mean actual position over it (what cuts)."""
        c = safe_command(command_um, self.command_um, self.params.travel_um)
        self.command_um = c
        line = self._line
        if line:
            pos = self._pos
            line[pos], c = c, line[pos]
            pos += 1
            self._pos = 0 if pos == self.delay_steps else pos
        y0 = self.position_um
        if self.stuck:
            return y0
        self.position_um = c + (y0 - c) * self._alpha
        return c + (y0 - c) * self._mean_w
