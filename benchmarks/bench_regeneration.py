"""The machine model's vibrating tool against the stability lobes, and chatter in the built-in scenarios.

    python benchmarks/bench_regeneration.py [--periods 300] [--seeds 5] [--quick] [--only 1234]

1. The published one-mode benchmark (922 Hz, ζ 0.011, 0.03993 kg in X; two teeth, K_t 6·10⁸, K_n 2·10⁸
   N/m², no edge forces, down milling) at a/D = 1 and 0.05, at every speed 5000–25 000 rpm whose tooth
   period is a whole number of 200 µs samples, at 0.8 and 1.2 × the semi-discretisation limit: the
   machine model's cut (the slide held, the depth ramped in over 20 tooth periods so that the cut starts
   gently) and controller.analysis.regenerative's (teeth leaving the cut, started on a perfect surface).
   Growth: rms of |Δq| = |q(t) − q(t − τ)| over the run's last quarter over that of the tooth periods 1–3
   after the ramp (the machine), and the time-domain check's own ratio; "decays" below 0.1, "grows"
   above 1. The zero-order limit beside.
2. The default cutter (up milling, Al7075 with edge forces, a_e 0.343 mm) with the benchmark's mode in X
   (the chatter scenarios' tool point) and with it in X and Y, at 0.8 and 1.2 × the SD limit.
3. chatter-onset: detection latency from the depth step (revolutions) over seeds; chatter-avoid: the
   speed chosen, revolutions to the chatter's end, force error after; no detection in the other
   built-in scenarios with the detector switched on.
4. Speed: the headless ``simulate("paper-fig7")`` with its default controller (robust) on one core, best
   of ``--repeat`` alternating rounds of CPU time per sample and the real-time factor, rigid (as the
   scenario is), with the benchmark mode in X (the chatter scenarios' tool point, the detector on) and in
   X and Y; and chatter-avoid itself (the force loop, the detector, the speed change).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import statistics
import time
from typing import Any

import numpy as np

from controller import Simulator, builtin_names, load_scenario, native_core, simulate
from controller.analysis.lobes import Cut, cut_of, sd_limit, zoa_limit
from controller.analysis.regenerative import simulate as regenerate
from controller.params import CuttingParams
from controller.plant.structure import ModalStructure, Mode
from controller.run.scenario import scenario_from_dict

MODE = {"frequency_hz": 922.0, "damping": 0.011, "mass_kg": 0.03993}
BENCH = ModalStructure(x=(Mode.from_mass(922.0, 0.011, 0.03993),))
RAMP = 20  # tooth periods
FZ = 0.05  # mm


def plain_cut(rpm: float, ap_mm: float, ae_mm: float, structure: dict[str, Any], *, benchmark: bool) -> Any:
    cutting: dict[str, Any] = {"up_milling": not benchmark}
    if benchmark:
        cutting.update(ktc_n_mm2=600.0, krc_n_mm2=200.0, kte_n_mm=0.0, kre_n_mm=0.0)
    return scenario_from_dict({
        "name": "cut", "mode": "off", "duration_s": 10.0,
        "machine": {"cutting": cutting, "dynamometer": {"noise_n": 0.0}, "structure": structure},
        "operating": {"spindle_rpm": rpm, "feed_mm_s": FZ * 2 * rpm / 60.0, "ae0_mm": ae_mm,
                      "x_start_mm": 80.0},
        "workpiece": {"ap_mm": [[80.0, 0.0], [80.0 + RAMP * FZ, ap_mm], [5000.0, ap_mm]]},
        "coordination": {"mode": "slide"}, "chatter": {"detect": False},
        "safety": {"overload_limit_n": 1000.0, "overload_hard_n": 2000.0, "breakage_min_n": 1000.0,
                   "inclusion_min_n": 1000.0},
    })  # fmt: skip


def machine_growth(sc: Any, rpm: float, periods: int) -> float:
    sim = Simulator(sc, mode="off")
    vib = sim.machine.vibration
    per = 60.0 / (rpm * 2) / sc.machine.ts_s
    n = round((periods + RAMP) * per)
    r = np.empty(n)
    for i in range(n):
        sim.step()
        r[i] = math.hypot(vib.regen_x_um, vib.regen_y_um)
    early = r[round((RAMP + 1) * per) : round((RAMP + 3) * per)]
    late = r[-round(periods * per) // 4 :]
    return float(np.sqrt(np.mean(late**2)) / np.sqrt(np.mean(early**2)))


def verdict(g: float) -> str:
    return "decays" if g < 0.1 else "grows" if g > 1.0 else "?"


def lobes_table(periods: int, quick: bool) -> None:
    print("1. the published benchmark: the machine model and the time-domain check against the SD limit")
    print(f"{'a/D':>4s} {'rpm':>6s} {'kind':>5s} {'SD mm':>6s} {'ZOA mm':>6s} | {'0.8×: machine':>14s} "
          f"{'check':>7s} | {'1.2×: machine':>14s} {'check':>7s}")  # fmt: skip
    agree = total = 0
    whole = [150000.0 / m for m in range(6, 31)]  # tooth periods of 6 … 30 samples at 200 µs
    speeds = whole[::4] if quick else whole[::2]
    for immersion in (1.0, 0.05):
        cut = Cut(2, 6e8, 2e8, immersion, up_milling=False)
        for rpm in speeds:
            a_lim, kind = sd_limit(BENCH, cut, rpm, ap_max_m=1e-2)
            if not math.isfinite(a_lim):
                print(f"{immersion:4.2f} {rpm:6.0f} stable to 10 mm")
                continue
            zoa = float(zoa_limit(BENCH, cut, [rpm])[0])
            cells = []
            for factor, want in ((0.8, "decays"), (1.2, "grows")):
                g = machine_growth(plain_cut(rpm, factor * a_lim * 1e3, 10.0 * immersion, {"x": [MODE]},
                                             benchmark=True), rpm, periods)  # fmt: skip
                check = regenerate(BENCH, cut, rpm, factor * a_lim, tooth_periods=periods).growth
                total += 1
                agree += verdict(g) == want
                cells.append(f"{g:9.3g} {verdict(g):>6s} {check:7.3g}")
            print(f"{immersion:4.2f} {rpm:6.0f} {kind:>5s} {a_lim * 1e3:6.3f} {zoa * 1e3:6.3f} | "
                  f"{cells[0]} | {cells[1]}")  # fmt: skip
    print(f"   the machine's growth as the SD limit says: {agree} of {total} cuts")


def default_cutter(periods: int) -> None:
    print("\n2. the default cutter (up milling, edge forces, a_e 0.343 mm), the benchmark mode in X, X + Y")
    mode = Mode.from_mass(922.0, 0.011, 0.03993)
    cases = (
        ("X", ModalStructure(x=(mode,)), {"x": [MODE]}),
        ("X+Y", ModalStructure(x=(mode,), y=(mode,)), {"x": [MODE], "y": [MODE]}),
    )
    for label, structure, tables in cases:
        for rpm in (5000.0, 6000.0, 7500.0, 10000.0):
            cut = cut_of(CuttingParams(), 0.343)
            a_lim, kind = sd_limit(structure, cut, rpm, ap_max_m=2e-2)
            if not math.isfinite(a_lim):
                print(f"   {label:3s} {rpm:6.0f} stable to 20 mm")
                continue
            gs = [machine_growth(plain_cut(rpm, f * a_lim * 1e3, 0.343, tables, benchmark=False), rpm,
                                 periods) for f in (0.8, 1.2)]  # fmt: skip
            print(f"   {label:3s} {rpm:6.0f} {kind:>5s} SD {a_lim * 1e3:6.3f} mm: 0.8× {gs[0]:9.3g} "
                  f"{verdict(gs[0]):>6s}, 1.2× {gs[1]:9.3g} {verdict(gs[1]):>6s}")  # fmt: skip


def scenarios(seeds: int) -> None:
    print("\n3. chatter in the built-in scenarios")
    sc = load_scenario("chatter-onset")
    step_s = (84.0 - sc.operating.x_start_mm) / sc.operating.feed_mm_s
    lat = []
    for seed in range(seeds):
        r = simulate(sc, seed=seed)
        first = [t for t, k, _ in r.events if k == "chatter_detected"]
        lat.append((first[0] - step_s) * sc.operating.spindle_rpm / 60.0 if first else math.inf)
    print(f"   chatter-onset: detected {statistics.median(lat):.2f} revolutions after the depth step "
          f"(median of {seeds} seeds; min {min(lat):.2f}, max {max(lat):.2f})")  # fmt: skip
    for reaction in ("spindle_speed", "width_of_cut", "message"):
        sc = load_scenario("chatter-avoid")
        sc = dataclasses.replace(sc, chatter=dataclasses.replace(sc.chatter, reaction=reaction))
        r = simulate(sc, seed=1)
        onset = [t for t, k, _ in r.events if k == "chatter_detected"]
        cleared = [t for t, k, _ in r.events if k == "chatter_cleared"]
        what = [d for _, k, d in r.events if k == "command" and "(chatter)" in d]
        w = r.t_s >= 1.0
        err = float(np.sqrt(np.mean((r.force_n[w] - r.reference_n[w]) ** 2)))
        end = f"cleared {(cleared[0] - onset[0]) * 100:.1f} rev later" if cleared else "not cleared"
        print(f"   chatter-avoid, {reaction}: detected at {onset[0]:.4f} s, {end}; from 1.0 s F − F_ref rms "
              f"{err:.3f} N, chatter {100 * float(r.data['chatter'][w].mean()):.0f} % of the samples"
              + (f"; {what[0].split(' (chatter)')[0]}" if what else ""))  # fmt: skip
    hits = []
    t0 = time.process_time()
    for name in builtin_names():
        if name in ("chatter-onset", "chatter-avoid"):
            continue
        sc = load_scenario(name)
        sc = dataclasses.replace(sc, chatter=dataclasses.replace(sc.chatter, detect=True))
        r = simulate(sc, seed=1, duration_s=min(sc.duration_s or sc.default_duration_s, 2.0))
        hits.append((name, int(np.sum(r.data["chatter"]))))
    print(
        "   the others with the detector on (2 s or their duration, seed 1): "
        + ", ".join(f"{n} {h}" for n, h in hits)
        + f" samples with chatter ({time.process_time() - t0:.0f} s)"
    )


def speed(repeat: int) -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    core = "compiled (mypyc)" if native_core() else "plain Python"
    print(f"\n4. speed of the headless run, default controller (robust), one core, core {core}")
    base = load_scenario("paper-fig7")
    one = Mode.from_mass(922.0, 0.011, 0.03993)
    detect = dataclasses.replace(base.chatter, detect=True)
    cases = [
        ("paper-fig7, rigid", base),
        ("paper-fig7, mode in X",
         dataclasses.replace(base, structure=ModalStructure(x=(one,)), chatter=detect)),
        ("paper-fig7, mode in X and Y",
         dataclasses.replace(base, structure=ModalStructure(x=(one,), y=(one,)), chatter=detect)),
        ("chatter-avoid", load_scenario("chatter-avoid")),
    ]  # fmt: skip
    # the cases alternate, one run each per round, the best of the rounds kept: a load that comes and goes
    # on the machine falls on all of them alike
    best = {label: math.inf for label, _ in cases}
    for _ in range(repeat):
        for label, sc in cases:
            t0 = time.process_time()
            n = len(simulate(sc, seed=0))
            best[label] = min(best[label], (time.process_time() - t0) / n)
    for label, sc in cases:
        b = best[label]
        ratio = b / best[cases[0][0]]
        rtf = sc.machine.ts_s / b
        print(f"   {label:28s} {b * 1e6:8.2f} µs/sample = {rtf:6.1f}× real time ({ratio:.2f} × rigid)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, default=300)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="every fourth speed only")
    ap.add_argument("--repeat", type=int, default=10, help="section 4: best of this many rounds")
    ap.add_argument("--only", default="1234", help="the sections to run, e.g. 14")
    args = ap.parse_args()
    if "1" in args.only:
        lobes_table(args.periods, args.quick)
    if "2" in args.only:
        default_cutter(args.periods)
    if "3" in args.only:
        scenarios(args.seeds)
    if "4" in args.only:
        speed(args.repeat)


if __name__ == "__main__":
    main()
