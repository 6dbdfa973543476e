"""The offline feed plan under force control: `recontour` on its scanned stock
(controller/scenarios/scans/recontour-buildup.csv), its first pass cut with the programmed feed and with
the planned feeds, under the scenario's force control (the robust adaptive loop, hybrid coordination),
over seeds.

Per program and seed, from x = 82 mm (block 20 on: block 10 is the adaptive loop's start) to the end of the
pass: the RMS of the slide position and of the tool's radial position (axis + slide), µm, along the path
(each sample weighted by the path it covers); the force error RMS (N, over time); the programmed blocks
left out of tolerance at the end of the pass (a planned piece out of tolerance counts for its block); the
cycle time of the pass (Σ length / feed). Medians over the seeds (the out-of-tolerance count: its median,
and the blocks named in any seed). The scenario's repeat pass is left out: it would recut the named
blocks, and cost what the count says.

    python scripts/plan_table.py [--seeds 10]
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from statistics import median
from typing import Any

import numpy as np

from controller import load_scenario
from controller.plant.scan_file import read_scan
from controller.process.gcode import GcodeProgram, parse_gcode
from controller.process.gcode_export import export_planned, program_gcode
from controller.process.planning import Plan, PlanLimits, plan_feeds, planned_changes
from controller.run.recording import record
from controller.run.scenario import Scenario, pass_time_s, with_program, with_scan
from controller.run.simulator import Simulator

SCAN = Path(__file__).resolve().parents[1] / "controller" / "scenarios" / "scans" / "recontour-buildup.csv"
FROM_X_MM = 82.0


def planned(sc: Scenario, prog: GcodeProgram, limits: PlanLimits) -> tuple[GcodeProgram, Plan]:
    plan = plan_feeds(
        prog.cuts,
        workpiece=sc.workpiece,
        cutting=sc.machine.cutting,
        ae0_mm=sc.operating.ae0_mm,
        reference_n=sc.tuning.reference_n,
        limits=limits,
    )
    return parse_gcode(export_planned(prog, planned_changes(plan))), plan


def run(sc: Scenario, prog: GcodeProgram, parent: dict[int, int], seed: int) -> dict[str, Any]:
    cut = with_program(sc, prog, feeds=True)
    sim = Simulator(cut, mode=cut.mode, seed=seed)
    data = record(sim, round(pass_time_s(prog) / sim.ts_s))
    part = data["x_mm"] >= FROM_X_MM
    err = data["force_n"][part] - data["reference_n"][part]
    # positions along the part: each sample weighted by the path it covers (a slower feed spends more
    # samples on the same millimetre; time-weighting would count the slow blocks more)
    dx = np.diff(data["x_mm"], prepend=data["x_mm"][0] - data["x_mm"][1] + data["x_mm"][0])[part]
    out = sorted({parent[n] for n in sim.out_of_tolerance()})
    return {"slide": float(np.sqrt(np.average(data["slide_um"][part] ** 2, weights=dx))),
            "radial": float(np.sqrt(np.average(data["radial_um"][part] ** 2, weights=dx))),
            "error": float(np.sqrt(np.mean(err**2))), "out": out, "time": pass_time_s(prog)}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    args = ap.parse_args()
    sc = dataclasses.replace(with_scan(load_scenario("recontour"), read_scan(SCAN)), schedule=())
    op = sc.operating
    prog = parse_gcode(program_gcode(sc.program(), op.feed_mm_s, op.spindle_rpm, "recontour"))
    cases: list[tuple[str, GcodeProgram, dict[int, int]]] = [
        ("programmed (F600 throughout)", prog, {c.number: c.number for c in prog.cuts})
    ]
    for label, limits in (
        ("planned, default limits (F 300 … 900, step 150)", PlanLimits()),
        ("planned, --feed-min 60 --feed-max 900", PlanLimits(feed_min_mm_min=60.0, feed_max_mm_min=900.0)),
    ):
        p, plan = planned(sc, prog, limits)
        reached = sum(1 for b in plan.blocks if b.limit is None)
        cases.append(
            (
                f"{label}: {len(plan.blocks)} blocks, {reached} at the reference",
                p,
                {b.number: b.parent for b in plan.blocks},
            )
        )
    print(
        f"recontour, scanned stock, robust, hybrid; {args.seeds} seeds; RMS from x = {FROM_X_MM:g} mm to "
        "the end of the first pass (positions along the path); medians over seeds"
    )
    print()
    print(
        "| program | slide RMS (µm) | axis + slide RMS (µm) | blocks out of tolerance (median; named) | "
        "cycle time (s) | force error RMS (N) |"
    )
    print("|---|---|---|---|---|---|")
    for label, p, parent in cases:
        rows = [run(sc, p, parent, seed) for seed in range(args.seeds)]
        named = sorted({n for r in rows for n in r["out"]})
        slide, radial = median(r["slide"] for r in rows), median(r["radial"] for r in rows)
        out = f"{median(len(r['out']) for r in rows):g}; {', '.join(map(str, named)) or 'none'}"
        print(
            f"| {label} | {slide:.1f} | {radial:.1f} | {out} | {rows[0]['time']:.3f} | "
            f"{median(r['error'] for r in rows):.3f} |"
        )


if __name__ == "__main__":
    main()
