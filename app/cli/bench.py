"""``millforce bench``: the benchmark suite's scorecard of controllers (app.runs.bench, docs/benchmark.md).

    millforce bench [CONTROLLER ...] [--suite v1] [--seeds N] [--family NAME ...] [--workers N]
                    [--out DIR] [-q]

(``--scheduler ADDRESS``, the runs on a Dask cluster, comes with the extra ``cluster``:
app.integrations.cli.) Writes scorecard.json, timing.json, scorecard.md and scorecard.html into
``--out`` and prints the scorecard's table and the wall time. Exit codes: 0 done; 2 bad input (one line
naming the argument or flag; nothing written); 3 runs failed.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from app.cli.options import EXIT_ERROR, EXIT_OK, fail, number

MAX_SEEDS = 1000
MAX_WORKERS = 256


def cmd_bench(args: argparse.Namespace) -> int:
    from app.jsonvalues import jsonable
    from app.runs.bench import BenchError, execute_plan, local_executor, plan_bench
    from app.runs.bench_report import controllers_table, write_outputs
    from app.runs.sweep import Progress

    if Path(args.out).exists() and not Path(args.out).is_dir():
        return fail("bench", f"--out: {args.out} is a file, not a folder")
    try:
        plan = plan_bench(args.controllers, suite=args.suite, seeds=args.seeds, families=args.family)
        # a plug-in (app.cli.main.COMMAND_MODULES) may give the executor: bench --scheduler, on a Dask cluster
        hook = getattr(args, "bench_executor", None)
        execute = hook(args) if hook is not None else None
    except BenchError as exc:
        return fail("bench", str(exc))
    prog = Progress(len(plan.keys), label="bench") if not args.quiet else None
    try:
        res = execute_plan(plan, execute or local_executor(args.workers), prog.update if prog else None)
    except BenchError as exc:
        return fail("bench", str(exc), EXIT_ERROR)
    try:
        paths = write_outputs(res, args.out)
    except OSError as exc:
        return fail("bench", f"--out: cannot write {args.out}: {exc.strerror or exc}", EXIT_ERROR)
    print("\n".join(controllers_table(jsonable(res.scorecard()))))
    for p in paths:
        print(p)
    print(f"{len(plan.keys)} runs in {res.wall_s:.1f} s on {res.where}")
    return EXIT_OK


def add_parser(subparsers: Any) -> None:
    """Register bench."""
    p = subparsers.add_parser("bench", help="score controllers on the benchmark suite",
                              description="Run the fixed, versioned benchmark suite (built-in scenarios and "
                              "families drawn per seed) for each controller and write its scorecard: "
                              "scorecard.json (deterministic: the same command gives the same bytes), "
                              "timing.json (measured: wall time, CPU µs per controller step), "
                              "scorecard.md and scorecard.html (with plots) into --out. See "
                              "docs/benchmark.md.")  # fmt: skip
    p.add_argument("controllers", nargs="*", metavar="CONTROLLER",
                   help="controller names, as 'millforce simulate --controller' takes them (default: the "
                   "four built-ins)")  # fmt: skip
    p.add_argument("--suite", default="v1", metavar="NAME", help="the suite (default v1, the only one)")
    p.add_argument("--seeds", type=number(1, MAX_SEEDS, integer=True, open_lo=False), default=5, metavar="N",
                   help=f"seeds 0..N-1 (1 to {MAX_SEEDS}; default 5)")  # fmt: skip
    p.add_argument("--family", action="append", metavar="NAME",
                   help="only this family of the suite (repeatable; a part of the suite, said so in the "
                   "scorecard)")  # fmt: skip
    p.add_argument("--workers", type=number(1, MAX_WORKERS, integer=True, open_lo=False), default=None,
                   metavar="N",
                   help="local worker processes (default: the CPU count; 1: in this process)")  # fmt: skip
    p.add_argument("--out", default="bench-out", metavar="DIR", help="output folder (default bench-out)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress line")
    p.set_defaults(func=cmd_bench)
