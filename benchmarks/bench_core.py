"""Speed of the numerical core on one core: µs per 200 µs sample and real-time factor.

    python benchmarks/bench_core.py [--repeat 5] [--controller NAME ...]
    python benchmarks/bench_core.py --against PYTHON PYTHON ... [--rounds 3] [--repeat 5]

Prints, per controller: the machine + controller step alone (Simulator.step), the machine step alone,
and the whole headless ``simulate("paper-fig7")`` (with per-sample recording), as the best of N
repeats of CPU time per sample, and the real-time factor (200 µs of machine time per sample / time per
sample); each with the linear guide (the scenario's) and again with the magnetic guide (``[machine.guide]
model = "magnetic"``, rows ``MODE/magnetic``), and the magnetic guide's cost over the linear one's per
row. Also prints the wall-clock real-time factor of one ``simulate`` for comparison.
``--controller`` (repeatable) measures these controllers instead of the four built-ins: a plugin's name or
module path too (a plugin's step is plain Python whatever the core: docs/controllers.md).

``--against`` compares installs in one session: this benchmark runs under each interpreter in turn (a
subprocess each, ``--rounds`` times, alternating, so that load on the machine falls on all of them
alike) and every figure is the best over the rounds. Each interpreter imports its own installed
``controller`` (run it from outside the checkout: the header of each names the core that ran).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import subprocess
import sys
import time

from controller import MODES, Scenario, Simulator, load_scenario, native_core, simulate


def best_of(fn, repeat: int) -> float:
    """Best CPU time per sample (process time: robust against other load on the machine; on an idle
    machine it equals wall time for this single-threaded loop)."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        n = fn()
        best = min(best, (time.process_time() - t0) / n)
    return best


def measure(repeat: int, modes: tuple[str, ...] = MODES) -> dict:
    """The figures of one session: header fields, per controller (step, machine, simulate) in s per
    sample, and the wall-clock s per sample of one simulate."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    linear = load_scenario("paper-fig7")
    guide = dataclasses.replace(linear.machine.guide, model="magnetic")
    magnetic = dataclasses.replace(linear, machine=dataclasses.replace(linear.machine, guide=guide))
    ts = linear.machine.ts_s
    n = round(linear.duration_s / ts)
    out: dict = {"python": platform.python_version(), "machine": platform.machine(), "n": n, "ts_s": ts,
                 "core": "compiled (mypyc)" if native_core() else "plain Python", "rows": {}}  # fmt: skip
    for label, sc in (("", linear), ("/magnetic", magnetic)):
        for mode in modes:

            def steps(mode: str = mode, sc: Scenario = sc) -> int:
                sim = Simulator(sc, mode=mode, seed=0)
                for _ in range(n):
                    sim.step()
                return n

            def machine_only(sc: Scenario = sc) -> int:
                sim = Simulator(sc, mode="off", seed=0)
                m = sim.machine
                for _ in range(n):
                    m.step(100.0)
                return n

            def whole(mode: str = mode, sc: Scenario = sc) -> int:
                return len(simulate(sc, controller=mode, seed=0))

            out["rows"][mode + label] = [best_of(steps, repeat), best_of(machine_only, repeat),
                                         best_of(whole, repeat)]  # fmt: skip
    t0 = time.perf_counter()
    r = simulate(linear, controller="robust", seed=0)
    out["wall"] = (time.perf_counter() - t0) / len(r)
    return out


def report(fig: dict, label: str = "") -> None:
    ts = fig["ts_s"]
    print(
        f"{label}python {fig['python']} on {fig['machine']}, one core, {fig['n']} samples per run,"
        f" core {fig['core']}"
    )
    head = ("controller", "step µs", "machine µs", "simulate µs", "RTF simulate")
    print(f"{head[0]:19s} {head[1]:>8s} {head[2]:>10s} {head[3]:>11s} {head[4]:>12s}")
    for mode, (s, m, w) in fig["rows"].items():
        print(f"{mode:19s} {s * 1e6:8.2f} {m * 1e6:10.2f} {w * 1e6:11.2f} {ts / w:11.1f}×")
    print("magnetic guide / linear guide, per sample (step, machine, simulate):")
    for mode in [m for m in fig["rows"] if not m.endswith("/magnetic")]:
        mag = fig["rows"].get(mode + "/magnetic")
        if mag is not None:
            ratios = "  ".join(f"{a / b:.2f}×" for a, b in zip(mag, fig["rows"][mode], strict=True))
            print(f"  {mode:10s} {ratios}")
    wall = fig["wall"]
    print(
        f"wall clock: simulate('paper-fig7', controller='robust') {wall * 1e6:.2f} µs/sample"
        f" = {ts / wall:.1f}× real time"
    )


def compare(pythons: list[str], rounds: int, repeat: int) -> None:
    """Each interpreter in turn, ``rounds`` times; the best figure of each over the rounds."""
    best: dict[str, dict] = {}
    for _ in range(rounds):
        for py in pythons:
            run = subprocess.run([py, __file__, "--repeat", str(repeat), "--json"], check=True,
                                 capture_output=True, text=True)  # fmt: skip
            fig = json.loads(run.stdout)
            old = best.get(py)
            if old is not None:
                for mode, row in fig["rows"].items():
                    fig["rows"][mode] = [min(a, b) for a, b in zip(row, old["rows"][mode], strict=True)]
                fig["wall"] = min(fig["wall"], old["wall"])
            best[py] = fig
    for py in pythons:
        report(best[py], f"{py}: ")
        print()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--against", nargs="+", metavar="PYTHON", help="compare these interpreters' installs")
    ap.add_argument("--rounds", type=int, default=3, help="with --against: sessions per interpreter")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON (for --against)")
    ap.add_argument("--controller", action="append", metavar="NAME",
                    help="measure this controller (repeatable; a plugin's name or module path too; default: "
                    "the built-ins); not with --against")  # fmt: skip
    args = ap.parse_args()
    modes = MODES  # an install from before the plugins (--against) has no resolve_controller
    if args.controller:
        from controller import resolve_controller

        modes = tuple(resolve_controller(c) for c in args.controller)
    if args.against:
        compare(args.against, args.rounds, args.repeat)
    elif args.json:
        json.dump(measure(args.repeat, modes), sys.stdout)
    else:
        report(measure(args.repeat, modes))


if __name__ == "__main__":
    main()
