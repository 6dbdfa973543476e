"""``millforce plan``: the feed of a G-code program planned offline for a reference force
(docs/process-chain.md, "Planning the feed offline"; the model: ``controller/process/planning.py``).

    millforce plan PROGRAM --scenario NAME_OR_FILE [--scan STOCK.csv] [--reference-n F] [--out OUT.nc]
                   [--feed-min MM_MIN] [--feed-max MM_MIN] [--max-feed-step MM_MIN] [--split-tolerance FRAC]
                   [--json]

The scenario gives the machine (cutter, coefficients), the stock (its workpiece, or ``--scan``), a_e0 and
the reference (its tuning's reference_n, or ``--reference-n``); the program the blocks, their planned
radial positions and programmed feeds. Prints per planned block N, x range, programmed and planned feed,
the predicted force at each and what limited the feed, and the cycle time before and after; ``--out``
writes the planned program. Errors name the argument or flag and exit 2.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from app.cli.options import EXIT_OK, fail

# PlanLimits fields as the flags that set them
FLAGS = {
    "feed_min_mm_min": "--feed-min",
    "feed_max_mm_min": "--feed-max",
    "max_step_mm_min": "--max-feed-step",
    "split_tolerance": "--split-tolerance",
    "reference_n": "--reference-n",
    "program": "PROGRAM",
}


def cmd_plan(args: argparse.Namespace) -> int:
    from controller import ScenarioError, load_scenario
    from controller.plant.scan import ScanError
    from controller.plant.scan_file import read_scan
    from controller.process.gcode import read_gcode
    from controller.process.gcode_export import export_planned
    from controller.process.nc import NcError
    from controller.process.planning import PlanError, PlanLimits, plan_feeds, planned_changes
    from controller.run.scenario import with_scan

    try:
        sc = load_scenario(args.scenario)
    except ScenarioError as exc:
        return fail("plan", f"--scenario {args.scenario}: {exc}")
    try:
        prog = read_gcode(args.program)
    except NcError as exc:
        return fail("plan", f"PROGRAM {args.program}: {exc.args[0].removeprefix('program: ')}")
    if args.scan is not None:
        try:
            sc = with_scan(sc, read_scan(args.scan))
        except ScanError as exc:
            return fail("plan", f"--scan {exc}")
    if sc.scan is not None:
        lo, hi = sc.scan.x_mm[0], sc.scan.x_mm[-1]
        outside = next((c for c in prog.cuts if c.x_from_mm < lo - 1e-9 or c.x_to_mm > hi + 1e-9), None)
        if outside is not None:
            which = "--scan" if args.scan is not None else f"--scenario {args.scenario} (workpiece.scan)"
            return fail("plan", f"{which} {sc.scan.source}: the scan covers x {lo:g} … {hi:g} mm, block "
                                f"{outside.number} (line {outside.line}) cuts {outside.x_from_mm:g} … "
                                f"{outside.x_to_mm:g} mm: scan the whole pass")  # fmt: skip
    reference = sc.tuning.reference_n if args.reference_n is None else args.reference_n
    res = 0.1 * 25.4 if prog.inch else 1.0  # a feed the program writes: 0.1 in/min, 1 mm/min
    try:
        limits = PlanLimits(
            feed_min_mm_min=args.feed_min,
            feed_max_mm_min=args.feed_max,
            feed_min_fraction=sc.coordination.feed_min,
            feed_max_fraction=sc.coordination.feed_max,
            max_step_mm_min=args.max_feed_step,
            split_tolerance=args.split_tolerance,
            feed_resolution_mm_min=res,
            x_resolution_mm=10.0**-prog.decimals * (25.4 if prog.inch else 1.0),
        )
        plan = plan_feeds(
            prog.cuts,
            workpiece=sc.workpiece,
            cutting=sc.machine.cutting,
            ae0_mm=sc.operating.ae0_mm,
            reference_n=reference,
            limits=limits,
        )
    except PlanError as exc:
        flag = FLAGS.get(exc.field, exc.field)
        return fail("plan", f"{flag}: {str(exc).split(': ', 1)[1]}")
    text = export_planned(prog, planned_changes(plan))
    if args.out is not None:
        try:
            Path(args.out).write_text(text, encoding="utf-8")
        except OSError as exc:
            return fail("plan", f"--out: cannot write {args.out}: {exc.strerror or exc}")
    if args.json:
        doc: dict[str, Any] = {
            "program": args.program,
            "scenario": sc.name,
            "out": args.out,
            "scan": sc.scan.source if sc.scan is not None else None,
            **plan.as_dict(),
        }
        print(json.dumps(doc))
        return EXIT_OK
    stock = f"scan {sc.scan.source}" if sc.scan is not None else "the scenario's workpiece"
    print(
        f"plan of {args.program} on {sc.name} ({stock}) for {reference:g} N: {len(prog.cuts)} blocks -> "
        f"{len(plan.blocks)}"
    )
    print(
        f"{'N':>6} {'of':>6} {'x_from_mm':>10} {'x_to_mm':>9} {'F_mm_min':>9} {'planned':>8} "
        f"{'F_before_n':>10} {'F_after_n':>9} {'limit':>12}"
    )
    for b in plan.blocks:
        print(
            f"{b.number:>6} {b.parent:>6} {b.x_from_mm:>10.3f} {b.x_to_mm:>9.3f} "
            f"{b.programmed_feed_mm_min:>9.1f} {b.planned_feed_mm_min:>8.1f} {b.force_before_n:>10.3f} "
            f"{b.force_after_n:>9.3f} {b.limit or '-':>12}"
        )
    before, after = plan.cycle_time_before_s, plan.cycle_time_after_s
    print(f"cycle time {before:.3f} s -> {after:.3f} s ({(after / before - 1.0) * 100.0:+.1f} %)")
    reached = sum(1 for b in plan.blocks if b.limit is None)
    print(
        f"{reached} of {len(plan.blocks)} blocks at the reference; limited: "
        + (", ".join(f"N{b.number} {b.limit}" for b in plan.blocks if b.limit) or "none")
    )
    if args.out is not None:
        print(f"wrote {args.out}")
    return EXIT_OK


def _feed(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a feed in mm/min, got {text!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise argparse.ArgumentTypeError(f"a feed > 0 mm/min, got {text}")
    return v


def _fraction(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a fraction, e.g. 0.025, got {text!r}") from None
    return v


def add_parser(subparsers: Any) -> None:
    """Register plan."""
    p = subparsers.add_parser("plan", help="plan a G-code program's feeds offline for a reference force",
                              description="Choose each cutting block's feed so that the predicted "
                              "per-revolution mean force is the reference over the scenario's (or a scanned) "
                              "stock, splitting blocks whose force varies, within feed limits and a limit on "
                              "the feed change from block to block; the planned radial positions stay as "
                              "programmed (docs/process-chain.md).")  # fmt: skip
    p.add_argument("program", metavar="PROGRAM", help="the G-code program to plan")
    p.add_argument(
        "--scenario",
        required=True,
        metavar="NAME_OR_FILE",
        help="a built-in scenario or a scenario TOML file: machine, stock, a_e0, reference",
    )
    p.add_argument("--scan", metavar="STOCK.csv", help="the measured stock (x_mm, ae_offset_mm, ap_mm) in "
                   "place of the scenario's workpiece")  # fmt: skip
    p.add_argument(
        "--reference-n",
        type=float,
        metavar="F",
        help="the reference force in N (default: the scenario's reference_n)",
    )
    p.add_argument("--out", metavar="OUT.nc", help="output file for the planned program (G-code)")
    p.add_argument("--feed-min", type=_feed, metavar="MM_MIN", help="least planned feed in mm/min (default: "
                   "the scenario's coordination feed_min × each block's F, 50 %%)")  # fmt: skip
    p.add_argument("--feed-max", type=_feed, metavar="MM_MIN", help="greatest planned feed in mm/min "
                   "(default: the scenario's coordination feed_max × each block's F, 150 %%)")  # fmt: skip
    p.add_argument(
        "--max-feed-step",
        type=_feed,
        default=150.0,
        metavar="MM_MIN",
        help="largest change of the feed from one block to the next, mm/min (default 150)",
    )
    p.add_argument(
        "--split-tolerance",
        type=_fraction,
        default=0.025,
        metavar="FRAC",
        help="split a block whose predicted force varies by more than ± this (default 0.025)",
    )
    p.add_argument("--json", action="store_true", help="print the plan as one JSON object")
    p.set_defaults(func=cmd_plan)
