"""Tool wear over the built-in worn-tool cut (20 mm, VB 0.02 → 0.119 mm): what it does to the force loops,
and what the wear monitor makes of it.

    python benchmarks/bench_wear.py [--seeds 5] [--section all|gain|rise|monitor|scenarios|cost]

gain:      robust's ĝ over the true small-signal gain dF/dy at the radial position, every 50 ms after the
           0.3 s transient: min / median / max per seed; the same with the wear land frozen at its start
           and at its end (no growth), and with least squares instead of instrumental variables.
rise:      90 % rise time of a +10 % set-point step at 0.4 s and at 1.6 s (the run with the step minus the
           same run without it, the seeds' mean, 10 ms centred mean) for fixed and robust, the late over
           the early one; for fixed beside the linearised loop's at the true gain then.
monitor:   per controller and seed, the law's growth (closed form, over the learned force) at the samples
           the wear warning (15 %) and the wear alarm (30 %) were raised; the channel's error against it.
scenarios: every built-in scenario under robust, fixed and paper: the largest |growth| and the wear
           alarms and steps (without wear there should be none).
cost:      CPU µs per sample of paper-fig7 under robust, Simulator.step and simulate(), with the monitor on
           and off (best of 8, alternating).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
from scipy.signal import lfilter

from controller import builtin_names, load_scenario, native_core, simulate
from controller.control.known_plant import rise_time_s
from controller.params import WearParams
from controller.plant.average_force import average_forces
from controller.process.wear_monitor_params import WearMonitorParams
from controller.run.scenario import ScheduleEvent
from controller.run.simulator import Simulator

WORN = "worn-tool"


def _stats(x: np.ndarray) -> str:
    return f"{np.min(x):.3f} / {np.median(x):.3f} / {np.max(x):.3f}"


def gain_ratios(sc, seed: int, mode: str = "robust") -> np.ndarray:
    sim = Simulator(sc, mode=mode, seed=seed)
    out = []
    for k in range(1, round(sc.duration_s / sim.ts_s) + 1):
        sim.step()
        if k % 250 == 0 and sim.t_s >= 0.3:
            out.append(sim.controller.gain_estimate_n_per_um() / sim.true_gain_n_per_um())
    return np.array(out)


def section_gain(seeds: int) -> None:
    sc = load_scenario(WORN)
    w = sc.machine.wear
    frozen = {"wearing (the scenario)": sc}
    for label, vb in (("VB frozen at the start, 0.02 mm", w.vb0_mm), ("VB frozen at the end, 0.119 mm",
                                                                      w.vb_mm(20.0))):  # fmt: skip
        frozen[label] = dataclasses.replace(sc, machine=dataclasses.replace(
            sc.machine, wear=dataclasses.replace(WearParams(vb0_mm=vb), kte_per_vb_n_mm2=w.kte_per_vb_n_mm2,
                                                 kre_per_vb_n_mm2=w.kre_per_vb_n_mm2)))  # fmt: skip
    frozen["wearing, least squares (instrumental = false)"] = sc.with_tuning(instrumental=False)
    print(f"## robust: ĝ / true dF/dy every 50 ms after 0.3 s (min / median / max), {seeds} seeds\n")
    print("| case | " + " | ".join(f"seed {s}" for s in range(seeds)) + " | all |")
    print("|---|" + "---|" * (seeds + 1))
    for label, s in frozen.items():
        rs = [gain_ratios(s, seed) for seed in range(seeds)]
        print(f"| {label} | " + " | ".join(_stats(r) for r in rs) + f" | {_stats(np.concatenate(rs))} |")
    sim = Simulator(sc, mode="robust", seed=0)
    g0 = sim.true_gain_n_per_um()
    print(f"\ntrue dF/dy at the start (slide centred, VB 0.02 mm): {g0:.4f} N/µm")


def _run(sc, mode: str, seed: int, probe_at: tuple[float, ...]) -> tuple[np.ndarray, dict[float, float]]:
    sim = Simulator(sc, mode=mode, seed=seed)
    n = round(sc.duration_s / sim.ts_s)
    at = {round(t / sim.ts_s): t for t in probe_at}
    force, gains = np.empty(n), {}
    for k in range(n):
        sim.step()
        force[k] = sim.force_n
        if k + 1 in at:
            gains[at[k + 1]] = sim.true_gain_n_per_um()
    return force, gains


def _fixed_rise(sc, g: float) -> float:
    sim = Simulator(sc, mode="fixed")
    a1, b1 = sim.known_plant_polys()
    ki = sc.tuning.ki_um_per_ns * sim.ts_s
    num, den = g * ki * np.asarray(b1), np.convolve(a1, [1.0, -1.0])
    size = max(len(num), len(den))
    num, den = np.pad(num, (0, size - len(num))), np.pad(den, (0, size - len(den)))
    return rise_time_s(lfilter(num, den + num, np.ones(2000)), sim.ts_s)


def section_rise(seeds: int) -> None:
    sc = load_scenario(WORN)
    ts, ref = sc.machine.ts_s, sc.tuning.reference_n
    steps = (0.4, 1.6)
    print(f"\n## +10 % set-point step early and late in the cut ({seeds} seeds, common random numbers)\n")
    print("| controller | rise at 0.4 s (ms) | overshoot (%) | rise at 1.6 s (ms) | overshoot (%) | "
          "late / early | true dF/dy 0.4 → 1.6 s (N/µm) | linearised fixed: late / early |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for mode in ("fixed", "robust"):
        bases = [_run(sc, mode, s, steps) for s in range(seeds)]
        rise, over, gains = {}, {}, {}
        for at in steps:
            stepped = dataclasses.replace(sc, schedule=(ScheduleEvent(at, (("reference_n", 1.1 * ref),)),))
            diffs = [_run(stepped, mode, s, ())[0] - bases[s][0] for s in range(seeds)]
            rel = np.mean(diffs, axis=0) / (0.1 * ref)
            w = round(0.01 / ts)
            fs = np.convolve(rel, np.ones(w) / w, mode="same")[round(at / ts) : round((at + 0.35) / ts)]
            rise[at], over[at] = rise_time_s(fs, ts), max(0.0, float(np.max(fs)) - 1.0) * 100.0
            gains[at] = float(np.mean([b[1][at] for b in bases]))
        lin = (f"{_fixed_rise(sc, gains[1.6]) / _fixed_rise(sc, gains[0.4]):.3f} "
               f"({_fixed_rise(sc, gains[0.4]) * 1e3:.1f} → {_fixed_rise(sc, gains[1.6]) * 1e3:.1f} ms)"
               if mode == "fixed" else "–")  # fmt: skip
        print(f"| {mode} | {rise[0.4] * 1e3:.1f} | {over[0.4]:.1f} | {rise[1.6] * 1e3:.1f} | "
              f"{over[1.6]:.1f} | {rise[1.6] / rise[0.4]:.3f} | {gains[0.4]:.4f} → {gains[1.6]:.4f} | "
              f"{lin} |")  # fmt: skip


def _law_growth(sc, wm, cut_mm: np.ndarray) -> np.ndarray:
    w, cut, ref = sc.machine.wear, sc.machine.cutting, wm.reference()
    vb = np.array([w.vb_mm(x) for x in cut_mm])
    k = [ref.k_scale * c for c in (cut.ktc_n_mm2, cut.krc_n_mm2)]
    forces = []
    for v in vb:
        coefficients = [*k, ref.k_scale * (cut.kte_n_mm + w.kte_per_vb_n_mm2 * v),
                        ref.k_scale * (cut.kre_n_mm + w.kre_per_vb_n_mm2 * v)]  # fmt: skip
        ff, ffn = average_forces(coefficients, ref.ae_mm, ref.ap_mm, ref.fz_mm, teeth=cut.teeth,
                                 diameter_mm=cut.diameter_mm, up_milling=cut.up_milling)  # fmt: skip
        forces.append(np.hypot(ff[0], ffn[0]))
    return (np.array(forces) / wm.ref_force_n - 1.0) * 100.0


def section_monitor(seeds: int) -> None:
    sc = load_scenario(WORN)
    p = WearMonitorParams()
    print(f"\n## wear monitor on {WORN} (warning {p.warning_pct:g} %, alarm {p.alarm_pct:g} %): the law's "
          "growth at the sample each was raised, and the channel's error\n")  # fmt: skip
    print("| controller | seed | learned F (N) | law at the warning (%) | at the alarm (%) | warning at "
          "(mm) | alarm at (mm) | channel − law: mean / min / max (points) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    at_warning, at_alarm = [], []
    dx = sc.operating.feed_mm_s * sc.machine.ts_s
    for mode in ("off", "robust", "fixed", "paper"):
        for seed in range(seeds):
            sim = Simulator(sc, mode=mode, seed=seed)
            n = round(sc.duration_s / sim.ts_s)
            growth = np.empty(n)
            raised = []
            for k in range(n):
                sim.step()
                growth[k] = sim.wear.growth_pct
                for _, kind, detail in sim.events:
                    if kind == "alarm" and "worn" in detail:
                        raised.append(k)
                sim.events.clear()
            law = _law_growth(sc, sim.wear, dx * np.arange(1, n + 1))
            ok = np.isfinite(growth)
            err = growth[ok] - law[ok]
            w_i, a_i = raised[:2]  # the warning, then the alarm
            at_warning.append(law[w_i])
            at_alarm.append(law[a_i])
            print(f"| {mode} | {seed} | {sim.wear.ref_force_n:.3f} | {law[w_i]:.2f} | {law[a_i]:.2f} | "
                  f"{(w_i + 1) * dx:.2f} | {(a_i + 1) * dx:.2f} | {err.mean():+.2f} / {err.min():+.2f} / "
                  f"{err.max():+.2f} |")  # fmt: skip
    print(
        f"\nthe law's growth when the warning was raised: {_stats(np.array(at_warning))} %; "
        f"the alarm: {_stats(np.array(at_alarm))} % (min / median / max)"
    )


def section_scenarios() -> None:
    print("\n## without wear: the largest |growth| per built-in scenario (seed 0), wear alarms and steps\n")
    print("| scenario | robust | fixed | paper |")
    print("|---|---|---|---|")
    for name in builtin_names():
        sc = load_scenario(name)
        cells = []
        for mode in ("robust", "fixed", "paper"):
            r = simulate(sc, controller=mode, seed=0, duration_s=None if sc.duration_s else 3.0)
            g = r.tool_wear_pct[np.isfinite(r.tool_wear_pct)]
            alarms = sum(1 for _, k, d in r.events if k == "alarm" and "tool" in d and "worn" in d)
            steps = sum(1 for _, k, _ in r.events if k == "wear_step")
            cells.append(f"{np.max(np.abs(g)):.2f} % ({alarms} alarms, {steps} steps)")
        print(f"| {name} | " + " | ".join(cells) + " |")


def section_cost(repeats: int = 8) -> None:
    """CPU time per sample (process time: another program's load on the host does not count), best of
    ``repeats``, of Simulator.step alone and of simulate(), monitor on and off, rounds alternating."""
    sc = load_scenario("paper-fig7")
    off = dataclasses.replace(sc, wear_monitor=WearMonitorParams(enabled=False))
    per: dict[str, list[float]] = {}
    for _ in range(repeats):
        for label, s in (("on", sc), ("off", off)):
            sim = Simulator(s, mode="robust", seed=0)
            t = time.process_time()
            for _ in range(6000):
                sim.step()
            per.setdefault(f"step {label}", []).append((time.process_time() - t) / 6000 * 1e6)
            t = time.process_time()
            r = simulate(s, controller="robust", seed=0)
            per.setdefault(f"simulate {label}", []).append((time.process_time() - t) / len(r) * 1e6)
    best = {k: min(v) for k, v in per.items()}
    print(f"\n## cost: paper-fig7 under robust, CPU µs per sample, best of {repeats} (native core: "
          f"{native_core()})\n")  # fmt: skip
    for what in ("step", "simulate"):
        on, of = best[f"{what} on"], best[f"{what} off"]
        print(f"{what:8s}: {on:.3f} with the monitor, {of:.3f} without ({on - of:+.3f} µs, "
              f"{on / of - 1:+.1%})")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--section", default="all",
                        choices=("all", "gain", "rise", "monitor", "scenarios", "cost"))  # fmt: skip
    args = parser.parse_args()
    if args.section in ("all", "gain"):
        section_gain(args.seeds)
    if args.section in ("all", "rise"):
        section_rise(args.seeds)
    if args.section in ("all", "monitor"):
        section_monitor(args.seeds)
    if args.section in ("all", "scenarios"):
        section_scenarios()
    if args.section in ("all", "cost"):
        section_cost()


if __name__ == "__main__":
    main()
