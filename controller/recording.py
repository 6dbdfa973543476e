"""The per-sample recording of a headless run: steps a Simulator and keeps one value per channel and
sample (the loop behind :func:`controller.simulate`). The one computation of a sample's channel values
is :meth:`controller.simulator.Simulator.fill_sample`; the live loop calls it too.

The samples are filled into one reused block of ``BLOCK_SAMPLES`` rows and each full block is packed
into bytes as C doubles (exact: the bits of every float, NaN included, are kept), so the Python floats
of a block are freed while they are still in the cache and the columns are made once at the end."""

from __future__ import annotations

import struct
from typing import Final

import numpy as np

from .channels import FIELDS
from .simulator import Simulator

N_CHANNELS: Final = len(FIELDS)
BLOCK_SAMPLES: Final = 256


def record(sim: Simulator, n: int) -> dict[str, np.ndarray]:
    """Step ``sim`` n times; returns a column (float array of n values) per name of FIELDS, stored as
    floats (booleans 0.0/1.0, ``active`` a whole number) for the caller to cast. The columns are rows
    of one (len(FIELDS), n) array."""
    width = N_CHANNELS
    rows = BLOCK_SAMPLES
    flat: list[float] = [0.0] * (rows * width)
    pack = struct.Struct(f"{rows * width}d").pack
    blocks: list[bytes] = []
    left = n
    while left > 0:
        m = rows if left >= rows else left
        for i in range(m):
            sim.step()
            sim.fill_sample(flat, i * width)
        if m < rows:  # the last, shorter block
            del flat[m * width :]
            pack = struct.Struct(f"{m * width}d").pack
        blocks.append(pack(*flat))
        left -= m
    table = np.frombuffer(b"".join(blocks), dtype=float).reshape(n, width).T.copy()
    return {name: table[j] for j, name in enumerate(FIELDS)}
