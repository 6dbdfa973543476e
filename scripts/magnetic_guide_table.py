"""The magnetic guide in the force loop, against the linear one: set-point steps at the centre and near
both travel limits, and the linearised loop's margins at each position (docs/magnetic-guide.md).

    python scripts/magnetic_guide_table.py [--seeds 5] [--section all|guide|design|steps|oracle|margins]

guide:   the guide alone, linearised at rest at −200, −170, 0, +170, +200 µm (controller.plant.guide_design):
         its poles, the time constant of the slow one, the static stiffness, the largest difference of its
         interval-mean step response from the linear guide's.
design:  the known-plant design (default tuning) with ĝ the true local gain, closed around the magnetic
         guide linearised at those positions: rise time, overshoot, margins, and the largest difference
         of the step response from the one the design promises (what the guide alone does to it).
steps:   the cut of the paper's Fig. 7 at a_p = 2.0 mm (no depth step), the slide alone (coordination
         ``slide``: the Y axis stays on the path, so the slide works where the force puts it), a set-point
         step at STEP_AT_S moving the slide by 30 µm: around the centre (−15 → +15 µm), and towards each
         travel limit (+150 → +180 µm, −150 → −180 µm), the set-points the steady force at those places.
         Per controller, guide and seed: the run with the step minus the same run (same seed, so the same
         noise) without it, over the step (common random numbers), after a 10 ms centred mean: 90 % rise
         time and overshoot; and the RMS of F − F_ref over the STEP_DUR_S after the step in the run with
         the step, and the share of those samples with a coil at the amplifier's current limit (the
         magnetic guide). Medians over seeds.
oracle:  ``robust`` on the magnetic guide, ĝ set at the step to the secant dF/dy over the step (a
         diagnosis, not a controller: does the design hold with the gain it is designed for?).
margins: the loop linearised at each operating point (the slide at −170, 0, +170 µm): the design the
         controller holds after settling there for SETTLE_S (robust: its ĝ; paper: its active θ; fixed:
         its integral gain), closed around the true plant there, the process gain dF/dy times the
         guide linearised there times the revolution mean: gain margin, phase margin, crossover
         (controller.analysis.loop_analysis). Medians over seeds.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from controller import Simulator, scenario_from_dict, simulate
from controller.analysis.loop_analysis import loop_analysis
from controller.control.known_plant import guide_polys, revolution_mean_poly, rise_time_s
from controller.params import GuideParams
from controller.plant.guide_design import design_loop, loop_polys, stiffness_n_m

TS = 2e-4
STEP_AT_S = 0.6
STEP_DUR_S = 0.6
SETTLE_S = 0.6
SMOOTH_S = 0.01
GUIDES = ("linear", "magnetic")
MODES = ("robust", "paper", "fixed")
# (label, slide before, slide after the step) in µm
STEPS = (("centre", -15.0, 15.0), ("+limit", 150.0, 180.0), ("−limit", -150.0, -180.0))
MARGIN_AT_UM = (-170.0, 0.0, 170.0)


def scenario(guide: str, ref0: float, ref1: float | None, duration_s: float) -> Any:
    d: dict[str, Any] = {
        "name": f"guide-{guide}", "duration_s": duration_s, "operating": {"x_start_mm": 80.0},
        "workpiece": {"ap_mm": 2.0}, "machine": {"guide": {"model": guide}},
        "coordination": {"mode": "slide"}, "tuning": {"reference_n": ref0},
    }  # fmt: skip
    if ref1 is not None:
        d["schedule"] = [{"at_s": STEP_AT_S, "reference_n": ref1}]
    return scenario_from_dict(d)


def steady_force(y_um: float) -> float:
    """The cut's steady mean force with the slide at y_um (N)."""
    return Simulator(scenario("linear", 5.0, None, 1.0)).machine.steady_force(y_um)[2]


def med(vals: list[float]) -> float:
    ok = [v for v in vals if math.isfinite(v)]
    return float(np.median(ok)) if len(ok) * 2 > len(vals) else math.nan  # most seeds must have a value


def section_guide() -> None:
    p = GuideParams(model="magnetic")
    loop = design_loop(p, TS)
    a_l, b_l = guide_polys(p.tau_mag_s, round(p.dead_time_s / TS), TS)
    lin_step = np.ones(3000)
    from scipy import signal

    ref = signal.lfilter(b_l, a_l, lin_step)
    print("## The guide alone, linearised at rest (the magnetic guide's own loop has the centre's gains)\n")
    print("| slide (µm) | poles | slow time constant (ms) | static stiffness (N/µm) | "
          "step response − linear guide's, max |")  # fmt: skip
    print("|---:|---|---:|---:|---:|")
    for y in (-200.0, -170.0, 0.0, 170.0, 200.0):
        a_g, b_g = loop_polys(p, TS, y, loop)
        poles = np.sort(np.roots(a_g).real)
        tau_ms = -TS / math.log(poles[-1]) * 1e3
        err = np.max(np.abs(signal.lfilter(b_g, a_g, lin_step) - ref))
        k = stiffness_n_m(p, TS, y, loop) * 1e-6
        print(f"| {y:+.0f} | {poles[0]:.4f}, {poles[1]:.5f} | {tau_ms:.3f} | {k:.2f} | {err * 100:.2f} % |")
    alpha = math.exp(-TS / p.tau_mag_s)
    print(f"\nlinear guide: pole {alpha:.5f}, time constant {p.tau_mag_s * 1e3:.3f} ms")


def section_design() -> None:
    """The known-plant design (default tuning, ĝ = the local dF/dy: no estimation error) closed around
    the guide linearised at each rest point: what the guide alone does to the designed dynamics."""
    from controller.control.gain_adaptive import GainAdaptiveController

    sim = Simulator(scenario("magnetic", 5.0, None, 1.0))
    m = sim.machine
    p = m.params.guide
    ctrl = GainAdaptiveController(sim.tuning, TS, tau_mag_s=p.tau_mag_s, dead_steps=m.guide.delay_steps,
                                  samples_per_rev=m.samples_per_rev)  # fmt: skip
    des = ctrl.design
    t_num, t_den = des.reference_filter()
    print("\n## The known-plant design around the magnetic guide linearised at each position (ĝ = dF/dy)\n")
    print("| slide (µm) | dF/dy (N/µm) | 90 % rise (ms) | overshoot (%) | gain margin | phase margin (°) | "
          "step − the design's promise, max |")  # fmt: skip
    print("|---:|---:|---:|---:|---:|---:|---:|")
    promised = des.promised_step(round(0.3 / TS))
    p_rise, p_over = rise_time_s(promised, TS), max(0.0, float(promised.max()) - 1) * 100
    print(f"| design | – | {p_rise * 1e3:.2f} | {p_over:.2f} | – | – | – |")
    for y in (-200.0, -170.0, 0.0, 170.0, 200.0):
        a, b, g = true_plant(sim, "magnetic", y)
        la = loop_analysis(a, b, des.r, des.s1 / g, t_num / g, TS, tf=t_den)
        step = la["step"]
        rise, over = rise_time_s(step, TS), max(0.0, float(step.max()) - 1) * 100
        err = float(np.max(np.abs(step - promised)))
        print(f"| {y:+.0f} | {g:.4f} | {rise * 1e3:.2f} | {over:.2f} | {la['gain_margin']:.2f} | "
              f"{la['phase_margin_deg']:.1f} | {err * 100:.2f} % |")  # fmt: skip


def step_figures(sc_step: Any, sc_flat: Any, mode: str, seed: int,
                 dref: float) -> tuple[float, float, float, float]:  # fmt: skip
    """(90 % rise time s, overshoot %, RMS of F − F_ref after the step N, % of the samples after the step
    with a coil at the amplifier's current limit, 0 A or max_current_a: NaN for the linear guide) of one
    seed."""
    r1 = simulate(sc_step, controller=mode, seed=seed)
    r0 = simulate(sc_flat, controller=mode, seed=seed)
    i0 = round(STEP_AT_S / TS)
    i1 = i0 + round(STEP_DUR_S / TS)
    rel = (r1.force_n - r0.force_n) / dref
    n = round(SMOOTH_S / TS)
    fs = np.convolve(np.nan_to_num(rel), np.ones(n) / n, mode="same")[i0 : i1 - n]
    rise = rise_time_s(fs, TS)
    over = float(max(0.0, np.max(fs) - 1.0) * 100.0)
    err = r1.force_n[i0:i1] - r1.data["reference_n"][i0:i1]
    rms = float(np.sqrt(np.nanmean(err**2)))
    top = sc_step.machine.guide.max_current_a
    coils = np.stack([r1.data["coil_plus_a"][i0:i1], r1.data["coil_minus_a"][i0:i1]])
    at_limit = math.nan
    if np.isfinite(coils).all():
        at_limit = float(np.mean(np.any((coils <= 0.0) | (coils >= top), axis=0)) * 100)
    return rise, over, rms, at_limit


def section_steps(seeds: int) -> None:
    print(f"\n## Set-point steps (medians over {seeds} seeds)\n")
    print("| place | step (N) | controller | guide | 90 % rise (ms) | overshoot (%) | "
          "F − F_ref RMS after (N) | coil at its current limit (% of samples) |")  # fmt: skip
    print("|---|---|---|---|---:|---:|---:|---:|")
    dur = STEP_AT_S + STEP_DUR_S + 0.02
    for label, y0, y1 in STEPS:
        f0, f1 = steady_force(y0), steady_force(y1)
        for mode in MODES:
            for guide in GUIDES:
                sc_step = scenario(guide, f0, f1, dur)
                sc_flat = scenario(guide, f0, None, dur)
                rows = [step_figures(sc_step, sc_flat, mode, s, f1 - f0) for s in range(seeds)]
                rise, over, rms, at_limit = (med([r[i] for r in rows]) for i in range(4))
                rise_txt = "–" if math.isnan(rise) else f"{rise * 1e3:.1f}"
                over_txt = "–" if math.isnan(over) else f"{over:.1f}"
                limit_txt = "–" if math.isnan(at_limit) else f"{at_limit:.1f}"
                print(f"| {label} ({y0:+.0f} → {y1:+.0f} µm) | {f0:.2f} → {f1:.2f} | {mode} | {guide} | "
                      f"{rise_txt} | {over_txt} | {rms:.3f} | {limit_txt} |")  # fmt: skip


def _forces(sc: Any, mode: str, seed: int, gain_at_step: float | None = None) -> np.ndarray:
    """The run's F per sample; ``gain_at_step``: at STEP_AT_S the known-plant estimate ĝ is set to it (ĉ
    moved so that the model's F at the present x stays), the diagnosis of what the design needs."""
    sim = Simulator(sc, mode=mode, seed=seed)
    n = round(sc.duration_s / TS)
    i0 = round(STEP_AT_S / TS)
    out = np.empty(n)
    for k in range(n):
        if k == i0 and gain_at_step is not None:
            ctrl: Any = sim.controller
            est = ctrl.estimator
            est.c += (est.g - gain_at_step) * ctrl.x_um
            est.g = gain_at_step
        sim.step()
        out[k] = sim.force_n
    return out


def section_oracle(seeds: int) -> None:
    """``robust`` on the magnetic guide with ĝ set at the step to the secant dF/dy over the step."""
    print(f"\n## robust with ĝ set to the step's secant dF/dy at the step (magnetic guide, medians over "
          f"{seeds} seeds)\n")  # fmt: skip
    print("| place | ĝ before the step / secant | 90 % rise (ms) | overshoot (%) |")
    print("|---|---:|---:|---:|")
    dur = STEP_AT_S + STEP_DUR_S + 0.02
    i0, n = round(STEP_AT_S / TS), round(SMOOTH_S / TS)
    for label, y0, y1 in STEPS:
        f0, f1 = steady_force(y0), steady_force(y1)
        secant = (f1 - f0) / (y1 - y0)
        sc_step, sc_flat = scenario("magnetic", f0, f1, dur), scenario("magnetic", f0, None, dur)
        rows, ratios = [], []
        for seed in range(seeds):
            sim = Simulator(sc_flat, mode="robust", seed=seed)
            for _ in range(i0):
                sim.step()
            ratios.append(sim.controller.gain_estimate_n_per_um() / secant)
            rel = (_forces(sc_step, "robust", seed, secant) - _forces(sc_flat, "robust", seed)) / (f1 - f0)
            fs = np.convolve(rel, np.ones(n) / n, mode="same")[i0 : i0 + round(STEP_DUR_S / TS) - n]
            rows.append((rise_time_s(fs, TS), max(0.0, float(fs.max()) - 1.0) * 100))
        rise, over = med([r[0] for r in rows]), med([r[1] for r in rows])
        print(f"| {label} ({y0:+.0f} → {y1:+.0f} µm) | {med(ratios):.2f} | {rise * 1e3:.1f} | {over:.1f} |")


def true_plant(sim: Simulator, guide: str, y_um: float) -> tuple[np.ndarray, np.ndarray, float]:
    """(A, B, g) of the plant linearised at the slide's rest point y_um: g·guide·revolution mean."""
    m = sim.machine
    p = m.params.guide
    if guide == "magnetic":
        a_g, b_g = loop_polys(p, TS, y_um)
    else:
        a_g, b_g = guide_polys(p.tau_mag_s, m.guide.delay_steps, TS)
    g = m.small_signal_gain(y_um)
    return a_g, g * np.convolve(b_g, revolution_mean_poly(m.samples_per_rev)), g


def fixed_polys(sim: Simulator) -> tuple[np.ndarray, ...]:
    """R, S, T of ``fixed``: (1 − q⁻¹)·u = Ki·Ts·(F_ref − F)."""
    kt = sim.tuning.ki_um_per_ns * TS
    return np.array([1.0, -1.0]), np.array([kt]), np.array([kt]), np.ones(1)


def margins(guide: str, mode: str, y_um: float, seed: int) -> tuple[float, float, float, float]:
    """(gain margin, phase margin °, crossover rad/s, model gain / true gain) of one settled run."""
    sim = Simulator(scenario(guide, steady_force(y_um), None, SETTLE_S + 0.1), mode=mode, seed=seed)
    for _ in range(round(SETTLE_S / TS)):
        sim.step()
    a, b, g = true_plant(sim, guide, y_um)
    if mode == "fixed":
        r, s, t, tf = fixed_polys(sim)
        ratio = math.nan
    else:
        polys = sim.loop_polys()
        assert polys is not None
        a_m, b_m, r, s, t, tf = polys
        ratio = float(np.sum(b_m) / np.sum(a_m)) / g if abs(np.sum(a_m)) > 1e-12 else math.nan
    la = loop_analysis(a, b, r, s, t, TS, tf=tf)
    return la["gain_margin"], la["phase_margin_deg"], la["phase_margin_w_rad_s"], ratio


def section_margins(seeds: int) -> None:
    print(f"\n## Linearised loop margins at each position (medians over {seeds} seeds)\n")
    print("| slide (µm) | dF/dy (N/µm) | controller | guide | gain margin | phase margin (°) | "
          "crossover (rad/s) | model DC gain / true |")  # fmt: skip
    print("|---:|---:|---|---|---:|---:|---:|---:|")
    for y in MARGIN_AT_UM:
        g = Simulator(scenario("linear", 5.0, None, 1.0)).machine.small_signal_gain(y)
        for mode in MODES:
            for guide in GUIDES:
                rows = [margins(guide, mode, y, s) for s in range(seeds if mode != "fixed" else 1)]
                gm, pm, wc, ratio = (med([r[i] for r in rows]) for i in range(4))
                ratio_txt = "–" if math.isnan(ratio) else f"{ratio:.2f}"
                cross = math.isfinite(pm)  # NaN: most seeds' |L| < 1 at every frequency
                pm_txt, wc_txt = (f"{pm:.1f}", f"{wc:.1f}") if cross else ("none", "none")
                print(f"| {y:+.0f} | {g:.4f} | {mode} | {guide} | {gm:.3g} | {pm_txt} | {wc_txt} | "
                      f"{ratio_txt} |")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    sections = ("all", "guide", "design", "steps", "oracle", "margins")
    ap.add_argument("--section", choices=sections, default="all")
    args = ap.parse_args()
    if args.section in ("all", "guide"):
        section_guide()
    if args.section in ("all", "design"):
        section_design()
    if args.section in ("all", "steps"):
        section_steps(args.seeds)
    if args.section in ("all", "oracle"):
        section_oracle(args.seeds)
    if args.section in ("all", "margins"):
        section_margins(args.seeds)


if __name__ == "__main__":
    main()
