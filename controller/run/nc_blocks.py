"""The NC block table of a run: each block's record (:meth:`controller.process.deviation.DeviationMonitor.
report`, its status among them) with what the program plans for it — the feed (mm/min) and, for a G-code
program, the line it stands on — and the pass's summary: the blocks out of tolerance, the records of the
earlier passes, the tolerance, the repeat pass. One table for the live API, headless results and
recorded runs."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .scenario import Scenario
    from .simulator import Simulator


def block_table(sc: Scenario, records: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """``records`` with ``feed_mm_min``, the block's planned feed (its F in a G-code program, else the
    scenario's feed; mm/min), and ``line``, its 1-based line in the G-code program (None: the scenario's
    own blocks)."""
    cuts = {c.number: c for c in sc.gcode.cuts} if sc.gcode is not None else {}
    feed_mm_min = sc.operating.feed_mm_s * 60.0
    out = []
    for r in records:
        c = cuts.get(int(r["number"]))
        out.append({**r, "feed_mm_min": c.feed_mm_s * 60.0 if c is not None else feed_mm_min,
                    "line": c.line if c is not None else None})  # fmt: skip
    return out


def nc_blocks(sim: Simulator) -> dict[str, Any]:
    """The simulator's block table now: ``blocks`` (:func:`block_table` of its records, path order),
    ``out_of_tolerance`` (numbers), ``history`` (the tables as each repeat pass began, oldest first),
    ``tolerance_um``, ``repeating`` and ``repeat_blocks`` (what the running repeat has still to cut)."""
    sc = sim.scenario
    return {"blocks": block_table(sc, sim.nc_report()), "out_of_tolerance": sim.out_of_tolerance(),
            "history": [block_table(sc, h) for h in sim.nc_history],
            "tolerance_um": sim.coordination.tolerance_um, "repeating": sim.repeating,
            "repeat_blocks": sim.repeat_blocks}  # fmt: skip
