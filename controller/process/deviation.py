"""Produced against planned, per NC block: the deviation trigger and each block's record.

Per sample the monitor is told where the next cut lies (:meth:`locate`, which returns the planned radial
position there, µm) and, after the cut, the surface it produced (:meth:`record`). When
|produced − planned| first exceeds the tolerance in a block during a pass, an event names the block and
the machine time (the trigger that lets the block be identified and repeated). Records per block: the
largest stock left (planned − produced > 0, a repeat can remove it), the largest overcut
(produced − planned > 0, beyond the plan into the finishing allowance: nothing can undo it), and the time
out of tolerance (s), how often a repeat pass re-cut it, and its status (:data:`STATUSES`).
"""

# mypyc: compiled (the per-sample path; setup.py)

from __future__ import annotations

import math
from typing import Any

from .nc import NcProgram

#: a block's status in :meth:`DeviationMonitor.report`: not cut in this pass yet (``pending``); the tool in
#: it now, within the tolerance so far (``cutting``); cut and left within the tolerance
#: (``in_tolerance``), or the same after a repeat pass re-cut it (``repeated``); cut out of tolerance,
#: in the pass or the repeat that cut it last, the tool in it or not (``out_of_tolerance``)
STATUSES = ("pending", "cutting", "in_tolerance", "out_of_tolerance", "repeated")


class DeviationMonitor:
    def __init__(self, program: NcProgram, tolerance_um: float, ts_s: float) -> None:
        self.program = program
        self.numbers = [b.number for b in program.blocks]
        self._lo = [float(b.x_from_mm) for b in program.blocks]
        self._hi = [float(b.x_to_mm) for b in program.blocks]
        self._planned = [float(b.planned_um) for b in program.blocks]
        self.tolerance_um = tolerance_um
        self.ts_s = ts_s
        n = len(self.numbers)
        self.max_stock_um = [0.0] * n
        self.max_overcut_um = [0.0] * n
        self.out_samples = [0] * n
        self.cut_samples = [0] * n
        self.first_out_s = [math.nan] * n
        self.repeats = [0] * n
        self.events: list[tuple[float, str, str]] = []
        self.reset()

    def reset(self) -> None:
        for i in range(len(self.numbers)):
            self.clear(i)
            self.repeats[i] = 0
        self.events.clear()
        self.block = -1
        self.planned_um = 0.0
        self.deviation_um = 0.0
        self._cache_lo = math.inf
        self._cache_hi = -math.inf

    def clear(self, i: int) -> None:
        """Forget block i's record (a new pass over it)."""
        self.max_stock_um[i] = 0.0
        self.max_overcut_um[i] = 0.0
        self.out_samples[i] = 0
        self.cut_samples[i] = 0
        self.first_out_s[i] = math.nan

    def begin_repeat(self, i: int) -> None:
        """A repeat pass starts over block i: its record anew, one repeat more."""
        self.clear(i)
        self.repeats[i] += 1

    def x_range(self, i: int) -> tuple[float, float]:
        """Block i's [x_from, x_to) along the path (mm)."""
        return self._lo[i], self._hi[i]

    def planned_of(self, i: int) -> float:
        """Block i's planned radial position (µm, relative to the nominal contour)."""
        return self._planned[i]

    def locate(self, x_mm: float) -> float:
        """The block (index, −1 between blocks) and planned radial position (µm) at x_mm."""
        if not (self._cache_lo <= x_mm < self._cache_hi):
            self._find(x_mm)
        return self.planned_um

    def _find(self, x_mm: float) -> None:
        lo = -math.inf
        hi = math.inf
        block = -1
        for i in range(len(self._lo)):
            if x_mm < self._lo[i]:
                hi = self._lo[i]
                break
            if x_mm < self._hi[i]:
                block = i
                lo = self._lo[i]
                hi = self._hi[i]
                break
            lo = self._hi[i]
        self.block = block
        self.planned_um = self._planned[block] if block >= 0 else 0.0
        self._cache_lo = lo
        self._cache_hi = hi

    def record(self, produced_um: float, t_s: float) -> None:
        """The surface produced by the cut just made in the located block."""
        dev = produced_um - self.planned_um
        self.deviation_um = dev
        i = self.block
        if i < 0:
            return
        self.cut_samples[i] += 1
        if dev > self.max_overcut_um[i]:
            self.max_overcut_um[i] = dev
        elif -dev > self.max_stock_um[i]:
            self.max_stock_um[i] = -dev
        if dev > self.tolerance_um or -dev > self.tolerance_um:
            self.out_samples[i] += 1
            if self.first_out_s[i] != self.first_out_s[i]:
                self.first_out_s[i] = t_s
                what = "overcut" if dev > 0.0 else "stock left"
                self.events.append((t_s, "nc_deviation", f"block {self.numbers[i]}: {what} {abs(dev):.1f} µm "
                                    f"> {self.tolerance_um:g} µm at t = {t_s:.4f} s"))  # fmt: skip

    def report(self) -> list[dict[str, Any]]:
        """One record per block, in path order."""
        tol = self.tolerance_um
        out: list[dict[str, Any]] = []
        for i, number in enumerate(self.numbers):
            stock, over = self.max_stock_um[i], self.max_overcut_um[i]
            cut = self.cut_samples[i] > 0
            ok = cut and stock <= tol and over <= tol
            status = "out_of_tolerance"
            if not cut:
                why = "not cut"
                status = "pending"
            elif ok:
                why = ""
                status = "cutting" if i == self.block else "repeated" if self.repeats[i] else "in_tolerance"
            elif over > tol:
                why = f"overcut {over:.1f} µm > {tol:g} µm: cannot be repaired"
            else:
                why = f"stock left {stock:.1f} µm > {tol:g} µm: repeat the block"
            out.append({"number": number, "x_from_mm": self._lo[i], "x_to_mm": self._hi[i],
                        "planned_um": self._planned[i], "max_stock_um": stock, "max_overcut_um": over,
                        "out_of_tolerance_s": self.out_samples[i] * self.ts_s,
                        "first_out_t_s": None if math.isnan(self.first_out_s[i]) else self.first_out_s[i],
                        "cut": cut, "within_tolerance": ok, "reason": why, "repeats": self.repeats[i],
                        "status": status})  # fmt: skip
        return out
