"""The vibrating tool point in the machine model (controller.plant.vibration): off by default and then
bit-identical to the rigid tool; each mode's exact step against the matrix exponential and its analytic
free and forced response; the regenerative chip's force against quadrature; the static deflection F/k;
the wall against the periodic forced response of the mode (surface location error); growth above and
decay below the semi-discretisation lobes; the trajectory against controller.analysis.regenerative; the
errors naming the key."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import MODES, Simulator, builtin_names, simulate
from controller.analysis.lobes import Cut, sd_limit
from controller.analysis.regenerative import simulate as regenerate
from controller.params import CuttingParams
from controller.plant.cutting import ForceModel, mean_force_per_rev
from controller.plant.structure import ModalStructure, Mode
from controller.run.scenario import Scenario, ScenarioError, scenario_from_dict

DATA = Path(__file__).resolve().parents[1] / "data"
BENCH_MODE = {"frequency_hz": 922.0, "damping": 0.011, "mass_kg": 0.03993}
BENCH = ModalStructure(x=(Mode.from_mass(922.0, 0.011, 0.03993),))
STRUCTURE_CHANNELS = ("vibration_x_um", "vibration_y_um", "chatter")  # what the vibrating tool writes
WEAR_EVENTS = ("wear", "wear_step")


def cut_scenario(rpm: float, ap_mm: float, *, structure: dict[str, Any] | None, ae_mm: float = 0.5,
                 benchmark: bool = True, ramp_mm: float = 0.0, up: bool = False,
                 fz_mm: float = 0.05) -> Scenario:  # fmt: skip
    """A plain cut: the slide held (mode off, coordination slide), no noise, no supervision that could
    stop it; the benchmark's cutter (K_t = 6e8, K_n = 2e8 N/m², no edge forces, down milling) or the
    default one; the depth ramps up over ramp_mm from the start (a gentle entry)."""
    cutting: dict[str, Any] = {"up_milling": up}
    if benchmark:
        cutting.update(ktc_n_mm2=600.0, krc_n_mm2=200.0, kte_n_mm=0.0, kre_n_mm=0.0)
    ap: Any = [[80.0, 0.0], [80.0 + ramp_mm, ap_mm], [2000.0, ap_mm]] if ramp_mm > 0 else ap_mm
    machine: dict[str, Any] = {"cutting": cutting, "dynamometer": {"noise_n": 0.0}}
    if structure is not None:
        machine["structure"] = structure
    return scenario_from_dict({
        "name": "cut", "mode": "off", "duration_s": 10.0, "machine": machine,
        "operating": {"spindle_rpm": rpm, "feed_mm_s": fz_mm * 2 * rpm / 60.0, "ae0_mm": ae_mm,
                      "x_start_mm": 80.0},
        "workpiece": {"ap_mm": ap}, "coordination": {"mode": "slide"},
        "safety": {"overload_limit_n": 1000.0, "overload_hard_n": 2000.0, "breakage_min_n": 1000.0,
                   "inclusion_min_n": 1000.0},
    })  # fmt: skip


# ------------------------------------------------------------------------------------- off by default


def test_without_structure_every_built_in_run_is_the_recorded_run_of_the_rigid_tool() -> None:
    recorded = json.loads((DATA / "rigid_runs.json").read_text("utf-8"))
    digests = recorded["digests"]
    runs = sorted({tuple(key.split("|")[:3]) for key in digests})
    assert len(runs) == 9 * len(MODES) + 1 and {r[0] for r in runs} <= set(builtin_names())
    for name, mode, duration in runs:
        r = simulate(name, controller=mode, seed=recorded["seed"], duration_s=float(duration))
        assert r.scenario.structure is None
        tag = f"{name}|{mode}|{duration}"
        for key, col in r.data.items():
            want = digests.get(f"{tag}|{key}")
            if want is None:  # a channel added since: the tool point's are nothing without the structure
                if key in STRUCTURE_CHANNELS:
                    assert not np.any(col), (tag, key)
                continue
            got = hashlib.sha256(np.ascontiguousarray(col, dtype="<f8").tobytes()).hexdigest()[:16]
            assert got == want, (tag, key)
        # the wear monitor's events came later (controller.process.wear_monitor): not the recording's
        events = [e for e in r.events if e[1] not in WEAR_EVENTS]
        assert hashlib.sha256(json.dumps(events).encode()).hexdigest()[:16] == digests[f"{tag}|events"], tag


# ------------------------------------------------------------------------------------------- the modes


@settings(max_examples=40, deadline=None)
@given(f=st.floats(10.0, 20000.0), zeta=st.floats(0.0, 0.9), k=st.floats(1e4, 1e9),
       dt=st.floats(1e-7, 1e-3))  # fmt: skip
def test_the_exact_step_is_the_matrix_exponential_of_the_held_force(f: float, zeta: float, k: float,
                                                                    dt: float) -> None:  # fmt: skip
    m = Mode(f, zeta, k)
    w = m.omega_rad_s
    aug = np.array([[0.0, 1.0, 0.0], [-w * w, -2.0 * zeta * w, 1.0 / m.mass_kg], [0.0, 0.0, 0.0]])
    e = scipy.linalg.expm(aug * dt)
    want = np.array([e[0, 0], e[0, 1], e[1, 0], e[1, 1], e[0, 2], e[1, 2]])
    got = np.array(m.zoh(dt))
    scale = np.array([1.0, 1.0 / w, w, 1.0, 1.0 / k, 1.0 / (k / w)])  # each entry's natural size
    assert np.allclose(got / scale, want / scale, rtol=0, atol=1e-10)


def test_free_decay_and_step_response_of_a_mode_are_the_analytic_ones() -> None:
    m = Mode(922.0, 0.05, 1.3e6)
    dt = 2.5e-5
    a11, a12, a21, a22, b1, b2 = m.zoh(dt)
    sigma = m.damping * m.omega_rad_s
    wd = m.omega_rad_s * math.sqrt(1 - m.damping**2)
    t = dt * np.arange(1, 401)
    for x0, force in ((1e-6, 0.0), (0.0, 10.0)):
        x, v, xs = x0, 0.0, []
        for _ in t:
            x, v = a11 * x + a12 * v + b1 * force, a21 * x + a22 * v + b2 * force
            xs.append(x)
        rest = force / m.stiffness_n_m
        # x(t) = rest + (x0 − rest) e^{−σt}(cos ω_d t + σ/ω_d sin ω_d t), released at rest velocity
        want = rest + (x0 - rest) * np.exp(-sigma * t) * (np.cos(wd * t) + sigma / wd * np.sin(wd * t))
        assert np.allclose(xs, want, rtol=0, atol=1e-12 * max(abs(x0), abs(rest)))


def test_the_forced_response_to_a_sine_is_the_receptance() -> None:
    # a force sampled finely enough that the hold is the sine: the steady amplitude and phase are G(iω)
    m = Mode(922.0, 0.02, 1.3e6)
    w = 2 * math.pi * 800.0
    dt = 1e-6
    a11, a12, a21, a22, b1, b2 = m.zoh(dt)
    n = round(0.1 / dt)
    x = v = 0.0
    t = (np.arange(n) + 0.5) * dt
    force = np.sin(w * t)
    xs = np.empty(n)
    for i in range(n):
        x, v = a11 * x + a12 * v + b1 * force[i], a21 * x + a22 * v + b2 * force[i]
        xs[i] = x
    g = complex(m.frf(w))
    last = slice(n - round(2 * math.pi / w / dt) * 20, n)
    tt = (np.arange(n) + 1.0)[last] * dt
    basis = np.column_stack([np.sin(w * tt), np.cos(w * tt)])
    (s_coef, c_coef), *_ = np.linalg.lstsq(basis, xs[last], rcond=None)
    assert abs(complex(s_coef, c_coef) - g) < 2e-3 * abs(g)  # sin(ωt)·G → Im part on cos


# ---------------------------------------------------------------------------- the chip and its force


def _quad_force(p: CuttingParams, ap: float, fz: float, phi0: float, dphi: float, lo: float, hi: float,
                dx: float, dy: float) -> tuple[float, float]:  # fmt: skip
    """The force law integrated numerically: per tooth the chip where positive, the edge forces over
    the engagement; split where a tooth crosses lo, hi, the chip's root or 2π (the kinks)."""

    def force(phi: float, which: int) -> float:
        total = 0.0
        for j in range(p.teeth):
            a = (phi + j * 2 * math.pi / p.teeth) % (2 * math.pi)
            if not lo <= a <= hi:
                continue
            h = max(0.0, (fz + dx) * math.sin(a) + dy * math.cos(a))
            ft = ap * (p.ktc_n_mm2 * h + p.kte_n_mm)
            fr = ap * (p.krc_n_mm2 * h + p.kre_n_mm)
            ff, fn = -ft * math.cos(a) - fr * math.sin(a), ft * math.sin(a) - fr * math.cos(a)
            total += ff if which == 0 else fn
        return total

    root = math.atan2(-dy, fz + dx) % math.pi
    cuts = {phi0, phi0 + dphi}
    for j in range(p.teeth):
        for b in (lo, hi, root, 0.0):
            for turn in (-1, 0, 1, 2):
                x = b - j * 2 * math.pi / p.teeth + turn * 2 * math.pi
                if phi0 < x < phi0 + dphi:
                    cuts.add(x)
    pairs = list(itertools.pairwise(sorted(cuts)))
    f = sum(scipy.integrate.quad(force, a, b, args=(0,), epsabs=1e-12, epsrel=1e-12)[0] for a, b in pairs)
    n = sum(scipy.integrate.quad(force, a, b, args=(1,), epsabs=1e-12, epsrel=1e-12)[0] for a, b in pairs)
    return f, n


@settings(max_examples=60, deadline=None)
@given(phi0=st.floats(0.0, 6.28), dphi=st.floats(0.01, 1.0), ae=st.floats(0.05, 10.0), up=st.booleans(),
       dx=st.floats(-0.08, 0.08), dy=st.floats(-0.08, 0.08), teeth=st.integers(1, 4))  # fmt: skip
def test_the_regenerative_chips_force_is_the_integral_of_the_force_law(phi0: float, dphi: float, ae: float,
                                                                       up: bool, dx: float, dy: float,
                                                                       teeth: int) -> None:  # fmt: skip
    p = CuttingParams(teeth=teeth, up_milling=up)
    model = ForceModel(p)
    model.set_conditions(ap_mm=2.0, fz_mm=0.05, k_scale=1.0)
    phi_ex = math.acos(max(-1.0, 1 - 2 * ae / p.diameter_mm))
    lo, hi = (0.0, phi_ex) if up else (math.pi - phi_ex, math.pi)
    got = model.chip_integral(phi0, dphi, lo, hi, dx, dy)
    want = _quad_force(p, 2.0, 0.05, phi0, dphi, lo, hi, dx, dy)
    assert np.allclose(got, want, rtol=1e-10, atol=1e-10)
    if dx == dy == 0.0:
        assert np.allclose(got, model.integral(phi0, dphi, lo, hi), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(("rpm", "up"), [(6000.0, True), (8000.0, False), (7777.0, True)])
def test_a_stiff_tool_cuts_as_the_rigid_one_tails_of_fractional_revolutions_too(rpm: float, up: bool) -> None:
    stiff = {"y": [{"frequency_hz": 1000.0, "damping": 0.05, "stiffness_n_m": 1e20}],
             "x": [{"frequency_hz": 1000.0, "damping": 0.05, "stiffness_n_m": 1e20}]}  # fmt: skip
    runs = [simulate(cut_scenario(rpm, 2.0, structure=s, ae_mm=0.3, benchmark=False, up=up), duration_s=0.05)
            for s in (None, stiff)]  # fmt: skip
    for key in ("ff_n", "ffn_n", "force_n"):
        assert np.allclose(runs[1].data[key], runs[0].data[key], rtol=1e-9, atol=1e-9), key
    assert np.max(np.abs(runs[1].vibration_y_um)) < 1e-6


# ------------------------------------------------------------------ the deflection and the surface


def _steady(sc: Scenario, revs: int, settle_revs: int) -> tuple[Simulator, dict[str, np.ndarray]]:
    sim = Simulator(sc, mode="off")
    per = round(sim.machine.samples_per_rev)
    cols: dict[str, list[float]] = {"x": [], "y": [], "ff": [], "fn": [], "wall": [], "radial": []}
    for i in range((settle_revs + revs) * per):
        sim.step()
        if i >= settle_revs * per:
            m = sim.machine
            cols["x"].append(m.vibration_x_um)
            cols["y"].append(m.vibration_y_um)
            cols["ff"].append(m.ff_n)
            cols["fn"].append(m.ffn_n)
            cols["wall"].append(m.produced_um)
            cols["radial"].append(m.radial_um)
    return sim, {k: np.array(v) for k, v in cols.items()}


@pytest.mark.parametrize("up", [True, False])
def test_the_static_deflection_is_the_mean_force_over_the_stiffness_and_narrows_the_cut(up: bool) -> None:
    # slow modes (far below the 200 Hz tooth passing): the displacement is nearly the static one, whose
    # revolution mean is exactly F̄/k in the periodic steady state
    kx, ky = 2e6, 1e6
    structure = {"x": [{"frequency_hz": 10.0, "damping": 0.3, "stiffness_n_m": kx}],
                 "y": [{"frequency_hz": 12.0, "damping": 0.3, "stiffness_n_m": ky}]}  # fmt: skip
    sc = cut_scenario(6000.0, 2.0, structure=structure, ae_mm=0.3, benchmark=False, up=up)
    _, c = _steady(sc, revs=20, settle_revs=80)
    fx, fy = float(np.mean(c["ff"])), float(np.mean(c["fn"]))
    assert abs(np.mean(c["x"]) * 1e-6 * kx - fx) < 2e-3 * abs(fx)
    assert abs(np.mean(c["y"]) * 1e-6 * ky - fy) < 2e-3 * abs(fy)
    # the tool yields away from the material: the cut is the rigid one at a_e + s·ȳ (fixed point)
    s = 1.0 if up else -1.0
    p = sc.machine.cutting
    y_m = 0.0
    for _ in range(50):
        ff, fn, _f = mean_force_per_rev(p, ae_mm=0.3 + s * y_m * 1e3, ap_mm=2.0, fz_mm=0.05)
        y_m = fn / ky
    assert s * y_m < -1e-6  # at least a micrometre away
    assert abs(fy - fn) < 2e-3 * abs(fn) and abs(fx - ff) < 2e-3 * abs(ff)
    # and the wall it leaves lies there too (the ripple of a slow mode is small)
    assert abs(np.mean(c["wall"] - c["radial"]) - s * y_m * 1e6) < 0.01 * abs(y_m * 1e6)


def test_the_wall_is_the_periodic_forced_response_of_the_mode_when_a_tooth_passes_it() -> None:
    # a stiff Y mode near the tooth harmonics: the surface location error is dynamic, not F/k. The
    # independent truth: the steady periodic response of the mode to the rigid tool's force, as a
    # Fourier series over the tooth period (G at each harmonic), at the instant the tooth points into
    # the wall (φ = 0 in up milling)
    mode = Mode(1450.0, 0.03, 2e7)
    structure = {"y": [{"frequency_hz": 1450.0, "damping": 0.03, "stiffness_n_m": 2e7}]}
    sc = cut_scenario(6000.0, 2.0, structure=structure, ae_mm=0.3, benchmark=False, up=True)
    _, c = _steady(sc, revs=4, settle_revs=60)
    sle_um = c["wall"] - c["radial"]
    p = sc.machine.cutting
    model = ForceModel(p)
    model.set_conditions(ap_mm=2.0, fz_mm=0.05, k_scale=1.0)
    phi_ex = math.acos(1 - 2 * 0.3 / p.diameter_mm)
    n = 4096
    pitch = 2 * math.pi / p.teeth
    grid = np.arange(n) * pitch / n
    fy = np.array([model.integral(a, pitch / n, 0.0, phi_ex)[1] / (pitch / n) for a in grid])  # N, per bin
    w_tooth = 2 * math.pi * 6000.0 / 60.0 * p.teeth
    coef = np.fft.rfft(fy) / n
    h = np.arange(coef.size)
    g = mode.frf(h * w_tooth)
    # the bins are means over [a, a + Δ): the response at a bin's start is Σ c_h G_h e^{ihθ} with the
    # bin-mean's sinc removed
    sinc = np.where(h > 0, np.sinc(h / n) * np.exp(1j * math.pi * h / n), 1.0)
    spec = coef * g / sinc
    y0 = float(np.real(spec[0]) + 2.0 * np.sum(np.real(spec[1:])))  # θ = 0: the tooth at the wall
    static = float(np.mean(fy)) / mode.stiffness_n_m
    assert abs(y0 - static) > 0.2 * abs(static)  # dynamic: not the static deflection
    assert abs(np.median(sle_um) - y0 * 1e6) < 0.01 * abs(y0 * 1e6)
    assert np.ptp(sle_um) < 0.01 * abs(y0 * 1e6)  # the same wall at every tooth: periodic


@pytest.mark.parametrize(("immersion", "rpm"), [(0.05, 15000.0), (1.0, 10000.0)])
def test_a_stable_cut_starts_in_the_periodic_response_it_settles_to(immersion: float, rpm: float) -> None:
    # the start (controller.plant.forced_response: Fourier series through the receptance) against the
    # time-domain integration's own steady state long after: the first tooth period repeats there
    cut = Cut(2, 6e8, 2e8, immersion, up_milling=False)
    a_lim, _ = sd_limit(BENCH, cut, rpm, ap_max_m=1e-2)
    ap_mm = 0.5 * min(a_lim, 1e-2) * 1e3
    per = round(60.0 / (rpm * 2) / 2e-4)  # samples per tooth period (whole at these speeds)

    def run(at_rest: bool) -> np.ndarray:
        sim = Simulator(cut_scenario(rpm, ap_mm, structure={"x": [BENCH_MODE]}, ae_mm=10.0 * immersion),
                        mode="off")  # fmt: skip
        vib = sim.machine.vibration
        assert vib is not None
        if at_rest:
            vib.reset()
            vib.set_spindle(rpm)
        x = []
        for _ in range(150 * per):
            sim.step()
            x.append(sim.machine.vibration_x_um)
        return np.array(x)

    x = run(False)
    first, settled = x[:per], x[-per:]
    assert np.ptp(settled) > 1.0  # a forced vibration of micrometres, not a tool at rest
    assert np.max(np.abs(first - settled)) < 0.01 * np.ptp(settled)
    rest = run(True)  # struck at rest instead: the entry transient is no small part of the first period
    assert np.max(np.abs(rest[:per] - settled)) > 0.1 * np.ptp(settled)
    assert np.max(np.abs(rest[-per:] - settled)) < 0.01 * np.ptp(settled)  # and it settles the same


# ------------------------------------------------------------------------------- stability, growth


def regeneration_growth(rpm: float, ap_mm: float, immersion: float, *, periods: int = 300,
                        ramp_periods: int = 20) -> float:  # fmt: skip
    """rms of |Δq| (the regeneration the machine's chip sees) over the last quarter of the run over that
    just after a gentle entry (the depth ramped up over ramp_periods tooth periods)."""
    sc = cut_scenario(rpm, ap_mm, structure={"x": [BENCH_MODE]}, ae_mm=10.0 * immersion,
                      ramp_mm=ramp_periods * 0.05)  # fmt: skip
    sim = Simulator(sc, mode="off")
    vib = sim.machine.vibration
    assert vib is not None
    per = 60.0 / (rpm * 2) / sc.machine.ts_s
    n = round((periods + ramp_periods) * per)
    r = np.empty(n)
    for i in range(n):
        sim.step()
        r[i] = math.hypot(vib.regen_x_um, vib.regen_y_um)
    early = r[round((ramp_periods + 1) * per) : round((ramp_periods + 3) * per)]
    late = r[-round(periods * per) // 4 :]
    return float(np.sqrt(np.mean(late**2)) / np.sqrt(np.mean(early**2)))


@pytest.mark.parametrize(("immersion", "rpm"), [(0.05, 25000.0), (0.05, 150000.0 / 7), (1.0, 15000.0)])
def test_the_vibration_grows_above_and_decays_below_the_sd_boundary(immersion: float, rpm: float) -> None:
    a_lim, _ = sd_limit(BENCH, Cut(2, 6e8, 2e8, immersion, up_milling=False), rpm, ap_max_m=1e-2)
    assert regeneration_growth(rpm, 0.8 * a_lim * 1e3, immersion) < 0.1
    assert regeneration_growth(rpm, 1.2 * a_lim * 1e3, immersion) > 2.0


@pytest.mark.parametrize(("immersion", "rpm", "factor"), [(0.05, 25000.0, 0.8), (1.0, 15000.0, 0.8),
                                                          (0.05, 6000.0, 0.5)])  # fmt: skip
def test_the_tool_point_moves_as_the_time_domain_check_of_the_lobes_says(immersion: float, rpm: float,
                                                                         factor: float) -> None:  # fmt: skip
    # the same cut by controller.analysis.regenerative (its own sub-steps on the tooth period, the chip
    # at the sub-steps' middles, 64 per sample here): the displacement once per tooth period
    cut = Cut(2, 6e8, 2e8, immersion, up_milling=False)
    a_lim, _ = sd_limit(BENCH, cut, rpm, ap_max_m=1e-2)
    per = round(60.0 / (rpm * 2) / 2e-4)
    periods = 60
    ref = regenerate(BENCH, cut, rpm, factor * a_lim, tooth_periods=periods, substeps=64 * per)
    sim = Simulator(cut_scenario(rpm, factor * a_lim * 1e3, structure={"x": [BENCH_MODE]},
                                 ae_mm=10.0 * immersion), mode="off")  # fmt: skip
    vib = sim.machine.vibration
    assert vib is not None
    vib.reset()  # at rest on a perfect surface, as the check starts (not in the steady cut's response)
    vib.set_spindle(rpm)
    x = []
    for _ in range(periods * per):
        sim.step()
        x.append(sim.machine.vibration_x_um * 1e-6)
    got = np.array(x)[per - 1 :: per]
    want = ref.samples_m[1:, 0]
    assert np.max(np.abs(got - want)) < 0.015 * np.max(np.abs(want))


# ------------------------------------------------------------------------------------------- errors


@pytest.mark.parametrize(("structure", "extra", "message"), [
    ({"y": [{"frequency_hz": 900.0, "damping": -0.01, "mass_kg": 0.04}]}, {},
     r"machine\.structure\.y\[0\]\.damping must be a ratio in \[0, 1\), got -0\.01"),
    ({"x": [{"frequency_hz": 3000.0, "damping": 0.01, "mass_kg": 0.04}], "substeps": 1}, {},
     r"machine\.structure\.x\[0\]\.frequency_hz = 3000\.0 Hz lies above the Nyquist frequency 2500\.0 Hz"),
    ({"x": [BENCH_MODE], "substeps": 0}, {},
     r"machine\.structure\.substeps must be a whole number in \[1, 64\]"),
    ({"x": [BENCH_MODE], "substeps": 1}, {"cutting": {"teeth": 16}, "operating": {"spindle_rpm": 12000.0}},
     r"machine\.structure\.substeps = 1: the tooth period at 12000 1/min spans 1\.56 sub-steps"),
    ({"x": [BENCH_MODE]}, {"cutting": {"runout_um": 5.0}}, r"machine\.cutting\.runout_um must be 0"),
])  # fmt: skip
def test_a_structure_the_model_cannot_vibrate_is_refused_naming_the_key(structure: dict[str, Any],
                                                                        extra: dict[str, Any],
                                                                        message: str) -> None:  # fmt: skip
    d = {"name": "bad", "machine": {"structure": structure, "cutting": extra.get("cutting", {})},
         "operating": extra.get("operating", {})}  # fmt: skip
    with pytest.raises(ScenarioError, match=message):
        scenario_from_dict(d)


def test_a_scheduled_speed_whose_tooth_period_is_too_short_is_refused_at_load() -> None:
    d = {"name": "bad", "schedule": [{"at_s": 0.1, "spindle_rpm": 30000.0}],
         "machine": {"structure": {"x": [BENCH_MODE], "substeps": 2}, "cutting": {"teeth": 16}}}  # fmt: skip
    scenario_from_dict({**d, "schedule": []})  # 6000 1/min: 6.25 sub-steps
    with pytest.raises(ScenarioError, match=r"substeps = 2: the tooth period at 30000 1/min spans 1\.25"):
        scenario_from_dict(d)
