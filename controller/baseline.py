"""Non-adaptive controllers: the classical fixed-gain baseline and the uncontrolled cut."""

from __future__ import annotations

import math

from .tuning import Tuning


class FixedGainController:
    """Integral force control with a fixed gain, in the spirit of Koren & Masory:
    u(k) = u(k−1) + Ki·Ts·(F_ref − F(k)), the integrator clamped to the travel (anti-windup).
    Ki (µm per N·s) is tuned for the default plant (static gain ≈ 0.019 N/µm, 1 ms dead time, 10 ms
    revolution mean): Ki = 1500 gives a crossover near 28 rad/s. A non-finite force holds the command."""

    def __init__(self, tuning: Tuning, ts_s: float) -> None:
        self.ts_s = ts_s
        self.events: list[tuple[int, str, str]] = []
        self.set_tuning(tuning)
        self.reset()

    def set_tuning(self, tuning: Tuning) -> None:
        self.tuning = tuning

    def reset(self, start_um: float = 0.0) -> None:
        self.u_um = start_um
        self.k = 0

    def step(self, force_n: float, reference_n: float) -> float:
        self.k += 1
        if math.isfinite(force_n):
            lim = self.tuning.travel_um
            u = self.u_um + self.tuning.ki_um_per_ns * self.ts_s * (reference_n - force_n)
            self.u_um = lim if u > lim else -lim if u < -lim else u
        return self.u_um


class OffController:
    """Uncontrolled: the slide stays where it started."""

    def __init__(self, tuning: Tuning, ts_s: float) -> None:
        self.events: list[tuple[int, str, str]] = []
        self.set_tuning(tuning)
        self.reset()

    def set_tuning(self, tuning: Tuning) -> None:
        self.tuning = tuning

    def reset(self, start_um: float = 0.0) -> None:
        self.u_um = start_um
        self.k = 0

    def step(self, force_n: float, reference_n: float) -> float:
        self.k += 1
        return self.u_um
