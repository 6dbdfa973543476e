"""Plugin controllers that misbehave, for the tests of the plugin guard and the registry (loaded by module
path, ``faulty_plugins:Raises``: tests/ is on the path under pytest). Each holds its start position until
``after`` steps, then does its one wrong thing."""

from __future__ import annotations

import math
import time
from typing import Any, ClassVar

from controller import ForceController, Tunable, Tuning


class Holder(ForceController):
    """Holds the start position, within the limits; ``after``: the steps it behaves."""

    after: ClassVar[int] = 100

    def set_limits(self, lo_um: float, hi_um: float) -> None:
        self.lo_um, self.hi_um = lo_um, hi_um

    def reset(self, start_um: float = 0.0) -> None:
        self.u = start_um
        self.n = 0

    def step(self, force_n: float, reference_n: float) -> float:
        self.n += 1
        # a small integral action, so that the command moves and "held" means something
        if math.isfinite(force_n):
            self.u = min(max(self.u + 0.02 * (reference_n - force_n), self.lo_um), self.hi_um)
        return self.misbehave() if self.n > self.after else self.u

    def misbehave(self) -> Any:
        return self.u


class Raises(Holder):
    name = "raises"

    def misbehave(self) -> Any:
        raise ZeroDivisionError("the plugin divided by zero")


class ReturnsNan(Holder):
    name = "returns-nan"

    def misbehave(self) -> Any:
        return math.nan


class ReturnsInf(Holder):
    name = "returns-inf"

    def misbehave(self) -> Any:
        return -math.inf


class ReturnsNone(Holder):
    name = "returns-none"

    def misbehave(self) -> Any:
        return None


class ReturnsHuge(Holder):
    name = "returns-huge"

    def misbehave(self) -> Any:
        return 1e9


class Sleeps(Holder):
    """50 ms per step from the first: 250 times too slow for a 200 µs sample."""

    name = "sleeps"
    after = 0

    def misbehave(self) -> Any:
        time.sleep(0.05)
        return self.u


class EstimatesRaise(Holder):
    name = "estimates-raise"

    def fill_estimates(self, out: list[float], at: int) -> None:
        if self.n > self.after:
            raise RuntimeError("no estimate today")
        super().fill_estimates(out, at)


class WritesEverywhere(Holder):
    """Writes 1e6 into every channel of a sample: only its estimate channels may take it."""

    name = "writes-everywhere"

    def fill_estimates(self, out: list[float], at: int) -> None:
        for i in range(len(out) - at):
            out[at + i] = 1e6


class CtorFails(Holder):
    name = "ctor-fails"

    def __init__(self, tuning: Tuning, ts_s: float) -> None:
        super().__init__(tuning, ts_s)
        raise RuntimeError("no hardware found")


class Tuned(Holder):
    """Declares two tunables and remembers what it was given."""

    name = "tuned"
    label = "tuned: a holder with two tunables"
    tunables = (
        Tunable("gain_um_per_n", 0.02, lo=0.0, hi=1.0, unit="µm/N", description="integral gain"),
        Tunable("window_samples", 5, lo=1, hi=100, unit="samples", integer=True, description="a count"),
    )
    uses = ("wn_rad_s",)

    def set_params(self, params: Any) -> None:
        self.given = dict(params)


class NoRange(Holder):
    name = "no-range"
    tunables = (Tunable("gain_um_per_n", 0.02, unit="µm/N"),)


class BadDefault(Holder):
    name = "bad-default"
    tunables = (Tunable("gain_um_per_n", 2.0, lo=0.0, hi=1.0),)


class Shadows(Holder):
    name = "shadows"
    tunables = (Tunable("xi", 0.5, lo=0.0, hi=1.0),)


class PlainDict(Holder):
    name = "plain-dict"
    tunables = ({"name": "gain", "default": 1.0},)  # type: ignore[assignment]


class NoStep(ForceController):
    name = "no-step"

    def set_limits(self, lo_um: float, hi_um: float) -> None:
        pass

    def reset(self, start_um: float = 0.0) -> None:
        pass


class Robust(Holder):
    name = "robust"


class NotAController:
    name = "not-a-controller"
