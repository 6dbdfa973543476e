"""gs-pi against the built-ins on millforce's machine: the set-point step across process gains, and the
tracking of the built-in scenarios.

    python examples/gspi/benchmarks/bench_gspi.py [--seeds 5] [--section gains|scenarios]

gains: paper-fig7's machine with every cutting coefficient ×k (process gain ×k, k = 0.25 … 4), F_ref = 9·k
N, +10 % at 0.3 s (which teaches gs-pi's estimate) and +10 % more at 0.8 s, the step measured: per seed,
the run with it minus the same run (same seed) without it, over its size, averaged over the seeds, after
a 10 ms centred mean; 90 % rise time and overshoot, and gs-pi's ĝ at the end over ×1's. The design: the
first-order closed loop of tcl_s = 20 ms, rise tcl_s·ln 10 = 46.1 ms.
scenarios: RMS error after the 0.3 s transient and the post-step RMS (controller.analysis.metrics),
medians over the seeds, for gs-pi, robust and fixed.
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from controller import load_scenario, scenario_from_dict, simulate

GAINS = (0.25, 0.5, 1.0, 2.0, 4.0)
STEP_AT_S = 0.8
TS = 2e-4
SCENARIOS = ("paper-fig7", "material-zone", "unknown-geometry", "spindle-change", "demo")


def gain_scenario(k: float, second_step: bool):
    base = load_scenario("paper-fig7")
    cut = base.machine.cutting
    scaled = dataclasses.replace(cut, ktc_n_mm2=cut.ktc_n_mm2 * k, krc_n_mm2=cut.krc_n_mm2 * k,
                                 kte_n_mm=cut.kte_n_mm * k, kre_n_mm=cut.kre_n_mm * k)  # fmt: skip
    ref = 9.0 * k
    schedule = [{"at_s": 0.3, "reference_n": 1.1 * ref}]
    if second_step:
        schedule.append({"at_s": STEP_AT_S, "reference_n": 1.2 * ref})
    sc = scenario_from_dict({
        "name": f"gain-x{k:g}", "duration_s": 1.3, "operating": {"x_start_mm": 80.0},
        "workpiece": {"ap_mm": 2.0}, "tuning": {"reference_n": ref}, "schedule": schedule,
        "safety": {"overload_limit_n": 20.0 * max(k, 1.0), "overload_hard_n": 30.0 * max(k, 1.0),
                   "breakage_min_n": 2.0 * min(k, 1.0), "inclusion_min_n": 2.0 * min(k, 1.0)},
    })  # fmt: skip
    return dataclasses.replace(sc, machine=dataclasses.replace(sc.machine, cutting=scaled)), ref


def step_figures(controller: str, k: float, seeds: int) -> tuple[float, float, float]:
    """(90 % rise time s, overshoot %, ĝ at the end (N/µm; NaN but for gs-pi))."""
    with_step, ref = gain_scenario(k, True)
    without, _ = gain_scenario(k, False)
    diffs, ghat = [], []
    for s in range(seeds):
        a = simulate(with_step, controller=controller, seed=s)
        diffs.append(a.force_n - simulate(without, controller=controller, seed=s).force_n)
        ghat.append(a.gain_n_per_um[-1])
    unit = np.convolve(np.mean(diffs, axis=0) / (0.1 * ref), np.ones(50) / 50, mode="same")
    unit = unit[round(STEP_AT_S / TS) : -50]
    hit = unit >= 0.9
    rise = float(np.argmax(hit)) * TS if hit.any() else math.inf
    return rise, float(max(0.0, unit.max() - 1.0) * 100.0), float(np.median(ghat))


def section_gains(seeds: int) -> None:
    print(f"\n## +10 % set-point step at process gains ×0.25 … ×4 ({seeds} seeds)\n")
    print(f"design: first-order closed loop, tcl_s = 20 ms: 90 % rise {0.02 * math.log(10) * 1e3:.1f} ms\n")
    print("| gain | gs-pi rise (ms) | gs-pi overshoot (%) | ĝ / ĝ(×1) | robust rise (ms) | fixed rise (ms) | "
          "fixed overshoot (%) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    g1 = step_figures("gs-pi", 1.0, seeds)[2]
    for k in GAINS:
        gr, go, gh = step_figures("gs-pi", k, seeds)
        rr, _, _ = step_figures("robust", k, seeds)
        fr, fo, _ = step_figures("fixed", k, seeds)
        cells = (f"×{k:g}", f"{gr * 1e3:.1f}", f"{go:.1f}", f"{gh / g1:.3f}", f"{rr * 1e3:.1f}",
                 f"{fr * 1e3:.1f}", f"{fo:.1f}")  # fmt: skip
        print("| " + " | ".join(cells) + " |")


def section_scenarios(seeds: int) -> None:
    print(f"\n## The built-in scenarios (medians over {seeds} seeds)\n")
    print("| scenario | controller | RMS error (N) | post-step RMS (N) | saturated |")
    print("|---|---|---|---|---|")
    for name in SCENARIOS:
        for c in ("gs-pi", "robust", "fixed"):
            ms = [simulate(name, controller=c, seed=s).metrics() for s in range(seeds)]
            rms = float(np.median([m["rms_error_n"] for m in ms]))
            post = [m["post_step_rms_error_n"] for m in ms]
            missing = any(p is None or not math.isfinite(p) for p in post)
            post_txt = "–" if missing else f"{np.median(post):.3f}"
            sat = float(np.median([m["saturated_fraction"] for m in ms]))
            print(f"| {name} | {c} | {rms:.3f} | {post_txt} | {sat:.1%} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--section", choices=("gains", "scenarios"))
    args = ap.parse_args()
    if args.section in (None, "gains"):
        section_gains(args.seeds)
    if args.section in (None, "scenarios"):
        section_scenarios(args.seeds)


if __name__ == "__main__":
    main()
