"""Speed of the numerical core on one core: µs per 200 µs sample and real-time factor.

    python benchmarks/bench_core.py [--repeat 5]

Prints, per controller: the machine + controller step alone (Simulator.step), the machine step alone,
and the whole headless ``simulate("paper-fig7")`` (with per-sample recording), as the best of N
repeats of CPU time per sample, and the real-time factor (200 µs of machine time per sample / time per
sample). Also prints the wall-clock real-time factor of one ``simulate`` for comparison.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

from controller import MODES, Simulator, load_scenario, native_core, simulate


def best_of(fn, repeat: int) -> float:
    """Best CPU time per sample (process time: robust against other load on the machine; on an idle
    machine it equals wall time for this single-threaded loop)."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        n = fn()
        best = min(best, (time.process_time() - t0) / n)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    sc = load_scenario("paper-fig7")
    ts = sc.machine.ts_s
    n = round(sc.duration_s / ts)
    core = "compiled (mypyc)" if native_core() else "plain Python"
    print(f"python {platform.python_version()} on {platform.machine()}, one core, {n} samples per run,"
          f" core {core}")
    head = ("controller", "step µs", "machine µs", "simulate µs", "RTF simulate")
    print(f"{head[0]:10s} {head[1]:>8s} {head[2]:>10s} {head[3]:>11s} {head[4]:>12s}")
    for mode in MODES:
        def steps(mode: str = mode) -> int:
            sim = Simulator(sc, mode=mode, seed=0)
            for _ in range(n):
                sim.step()
            return n

        def machine_only() -> int:
            sim = Simulator(sc, mode="off", seed=0)
            m = sim.machine
            for _ in range(n):
                m.step(100.0)
            return n

        def whole(mode: str = mode) -> int:
            return len(simulate(sc, controller=mode, seed=0))

        s, m, w = best_of(steps, args.repeat), best_of(machine_only, args.repeat), best_of(whole, args.repeat)
        print(f"{mode:10s} {s * 1e6:8.2f} {m * 1e6:10.2f} {w * 1e6:11.2f} {ts / w:11.1f}×")
    t0 = time.perf_counter()
    r = simulate(sc, controller="robust", seed=0)
    wall = (time.perf_counter() - t0) / len(r)
    print(f"wall clock: simulate('paper-fig7', controller='robust') {wall * 1e6:.2f} µs/sample"
          f" = {ts / wall:.1f}× real time")


if __name__ == "__main__":
    main()
