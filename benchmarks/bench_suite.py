"""How long the benchmark suite takes: wall time of ``millforce bench`` for one controller (the target:
suite v1 at 5 seeds within 5 minutes on this 2-core machine), with the CPU time of its runs and the
controller's CPU µs per step.

    python benchmarks/bench_suite.py [--controller robust] [--seeds 5] [--suite v1] [--workers 2]

Run it from outside the checkout to time the installed core (compiled by ``pip install .``; an editable
install with MILLFORCE_PURE_PYTHON=1 is plain Python): the line says which core ran. Prints figures;
asserts nothing.
"""

from __future__ import annotations

import argparse
import os

from app.runs.bench import execute_plan, local_executor, plan_bench


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--controller", default="robust")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--suite", default="v1")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args()
    plan = plan_bench([args.controller], suite=args.suite, seeds=args.seeds)
    res = execute_plan(plan, local_executor(args.workers))
    t = res.timing()
    load = os.getloadavg()
    core = "compiled" if t["native_core"] else "plain Python"
    print(f"suite {args.suite}, {args.controller}, {args.seeds} seeds: {len(plan.keys)} runs, {core} core, "
          f"{t['where']}")  # fmt: skip
    print(f"  wall time       {t['wall_s']:.1f} s (target: 300 s)")
    print(f"  CPU of the runs {t['runs_cpu_s']:.1f} s (summed over the workers)")
    print(f"  controller      {t['cpu_us_per_step'][args.controller]:.2f} µs CPU per step")
    print(f"  load average    {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} (1, 5, 15 min) at the end")


if __name__ == "__main__":
    main()
