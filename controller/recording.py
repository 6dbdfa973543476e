"""The per-sample recording of a headless run: steps a Simulator and keeps one value per channel and
sample (the loop behind :func:`controller.simulate`). The one computation of a sample's channel values
is :meth:`controller.simulator.Simulator.fill_sample`; the live loop calls it too."""

from __future__ import annotations

from .channels import FIELDS
from .simulator import Simulator

N_CHANNELS = len(FIELDS)


def record(sim: Simulator, n: int) -> dict[str, list[float]]:
    """Step ``sim`` n times; returns a column (list of n floats) per name of FIELDS, stored as floats
    (booleans 0.0/1.0, ``active`` a whole number) for the caller to cast."""
    width = N_CHANNELS
    flat: list[float] = [0.0] * (n * width)
    for i in range(n):
        sim.step()
        sim.fill_sample(flat, i * width)
    return {name: flat[j::width] for j, name in enumerate(FIELDS)}
