"""Chatter detection in the measured force: silent on forced vibration and noise, quick on a growing
non-synchronous component; against the regenerative cut on both sides of the lobes and over the built-in
scenarios' measured forces."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controller.analysis.lobes import Cut, sd_limit
from controller.analysis.regenerative import simulate as regenerate
from controller.plant.structure import ModalStructure, Mode
from controller.run.scenario import Scenario, builtin_names, load_scenario
from controller.run.simulate import simulate
from controller.supervision.chatter import ChatterDetector, ChatterParams, detect_chatter

TS = 2e-4  # s, the machine's sample interval
SIGMA = 0.5  # N, the dynamometer's noise σ
BENCH = ModalStructure(x=(Mode.from_mass(922.0, 0.011, 0.03993),))


def forced(rpm: np.ndarray, teeth: int, rng: np.random.Generator, *, mean_n: float = -9.0,
           tooth_n: tuple[float, ...] = (20.0, 12.0, 7.0, 4.0, 2.0),
           runout_n: tuple[float, ...] = (3.0, 1.0)) -> np.ndarray:  # fmt: skip
    """A synchronous force (N) at the sample angles of the speed profile rpm (1/min per sample): the mean,
    tooth-passing harmonics h·N (amplitudes tooth_n) and once-per-revolution ones (runout_n), random
    phases."""
    theta = np.cumsum(2.0 * np.pi * rpm / 60.0 * TS)
    f = np.full(rpm.size, mean_n)
    for h, a in enumerate(tooth_n, start=1):
        f += a * np.cos(h * teeth * theta + rng.uniform(0.0, 2.0 * np.pi))
    for h, a in enumerate(runout_n, start=1):
        f += a * np.cos(h * theta + rng.uniform(0.0, 2.0 * np.pi))
    return f


def comb_lag(rpm: float) -> int:
    """The lag (rev) the detector's comb takes at a constant rpm."""
    det = ChatterDetector(ChatterParams(), TS)
    for _ in range(round(6 * 60.0 / (rpm * TS))):
        det.step(0.0, rpm)
    return det.lag_revs


# ------------------------------------------------------------------------------------ (a) synthetic


@pytest.mark.parametrize(("rpm0", "rpm1"), [(6000.0, 6000.0), (8000.0, 8000.0), (7777.0, 7777.0),
                                            (6000.0, 8000.0), (9000.0, 5000.0)])  # fmt: skip
def test_forced_harmonics_with_runout_and_noise_never_trip(rpm0: float, rpm1: float) -> None:
    # 50, 37.5 and 38.58 samples per revolution, and ramps of ±2000 1/min over 4 s (400 revolutions)
    rng = np.random.default_rng(7)
    rpm = np.linspace(rpm0, rpm1, 20000)
    f = forced(rpm, 2, rng) + rng.normal(0.0, SIGMA, rpm.size)
    trace = detect_chatter(f, rpm, TS)
    assert trace.first_s is None
    assert np.nanmax(trace.nonsync_rms_n / trace.threshold_n) < 0.8


@pytest.mark.parametrize("rpm", [6000.0, 8000.0, 7777.0])
def test_a_growing_non_synchronous_sine_is_detected_within_ten_revolutions_of_crossing_the_noise(
    rpm: float,
) -> None:
    # amplitude a(t) = 0.01 N · e^{(t − t_on)/T_g}, T_g = 2 revolutions, capped at 20 N; onset: a = σ.
    # The frequency lies near the mode (922 Hz) at 0.2 … 0.8 of the comb's zero spacing f_sp/lag from a
    # zero: at a zero (a multiple of f_sp/lag) no synchronous method sees it (module docstring).
    f_sp = rpm / 60.0
    lag = comb_lag(rpm)
    spacing = f_sp / lag
    latencies = []
    for seed in range(12):
        rng = np.random.default_rng(seed)
        f_c = (math.floor(922.0 / spacing) + rng.uniform(0.2, 0.8)) * spacing
        n = 5000
        t = np.arange(n) * TS
        t_on, t_g = 0.2, 2.0 / f_sp
        a = np.where(t >= t_on, np.minimum(0.01 * np.exp((t - t_on) / t_g), 20.0), 0.0)
        rpm_s = np.full(n, rpm)
        f = forced(rpm_s, 2, rng) + rng.normal(0.0, SIGMA, n) + a * np.sin(2.0 * np.pi * f_c * t)
        onset = t_on + t_g * math.log(SIGMA / 0.01)
        trace = detect_chatter(f, rpm_s, TS)
        assert trace.first_s is not None and trace.first_s > onset
        latencies.append((trace.first_s - onset) * f_sp)
    assert float(np.median(latencies)) <= 10.0, latencies
    assert max(latencies) <= 12.0, latencies


def test_chatter_that_stops_clears_after_the_hysteresis() -> None:
    rng = np.random.default_rng(3)
    rpm, n = 6000.0, 10000
    t = np.arange(n) * TS
    on = (t >= 0.5) & (t < 1.0)
    f = forced(np.full(n, rpm), 2, rng) + rng.normal(0.0, SIGMA, n) + on * 8.0 * np.sin(2 * np.pi * 955.0 * t)
    trace = detect_chatter(f, rpm, TS)
    assert trace.first_s is not None and 0.5 < trace.first_s < 0.5 + 10 * 0.01
    cleared = np.flatnonzero(~trace.detected & (t > trace.first_s))[0] * TS
    # after the chatter ends: the window empties (1 rev) and E stays low for clear_revs (5 rev)
    assert 1.0 + 0.05 < cleared < 1.0 + 0.1
    assert not trace.detected[-1]


def test_a_dropout_and_a_speed_step_restart_the_comb_and_keep_the_state() -> None:
    det = ChatterDetector(ChatterParams(), TS)
    rng = np.random.default_rng(0)
    for k in range(3000):
        assert not det.step(float(rng.normal(0.0, SIGMA)) + 10.0 * math.sin(4.0 * math.pi * k / 50), 6000.0)
    det.step(math.nan, 6000.0)
    assert not det.ready
    det.detected = True  # a detection outlives a restart; only the clear logic ends it
    det.step(1.0, 8000.0)
    assert det.detected and not det.ready
    for _ in range(200):
        det.step(1.0, 8000.0)
    assert det.ready
    det.restart()
    assert det.detected and not det.ready


# ------------------------------------------------------------------------------- (b) regenerative cut

# (a/D, rpm): Hopf boundaries of the benchmark, 60, 37.5, 25 and 15 samples per revolution
POINTS = [(1.0, 5000.0), (1.0, 8000.0), (0.05, 5000.0), (0.05, 12000.0), (0.05, 20000.0)]


def regenerative_force(immersion: float, rpm: float, factor: float) -> tuple[np.ndarray, np.ndarray]:
    """F_x (N, interval means every TS) of the benchmark cut at factor × the SD limit with the teeth
    leaving the cut, plus the dynamometer's noise, and the regenerative part alone (the force minus that
    of the same cut on a rigid tool)."""
    cut = Cut(2, 6e8, 2e8, immersion, up_milling=False)
    a_lim, kind = sd_limit(BENCH, cut, rpm, ap_max_m=1e-2)
    assert kind == "hopf"
    run = regenerate(BENCH, cut, rpm, factor * a_lim, tooth_periods=300, sample_s=TS)
    rigid = ModalStructure(x=(Mode(922.0, 0.011, BENCH.x[0].stiffness_n_m * 1e9),))
    nominal = regenerate(rigid, cut, rpm, factor * a_lim, tooth_periods=300, sample_s=TS)
    assert run.force_n is not None and nominal.force_n is not None
    noise = np.random.default_rng(1).normal(0.0, SIGMA, len(run.force_n))
    return run.force_n[:, 0] + noise, run.force_n[:, 0] - nominal.force_n[:, 0]


def onset_rev(regen_n: np.ndarray, rpm: float) -> int:
    """The first revolution of the last run of revolutions whose regenerative rms exceeds σ."""
    per_rev = 60.0 / (rpm * TS)
    revs = int(len(regen_n) // per_rev)
    rms = [float(np.sqrt(np.mean(regen_n[int(i * per_rev) : int((i + 1) * per_rev)] ** 2)))
           for i in range(revs)]  # fmt: skip
    j = revs - 1
    assert rms[j] > SIGMA
    while j > 0 and rms[j - 1] > SIGMA:
        j -= 1
    return j


@pytest.mark.parametrize(("immersion", "rpm"), POINTS)
def test_a_regenerative_cut_above_the_lobes_is_detected_within_ten_revolutions(
    immersion: float, rpm: float
) -> None:
    f, regen = regenerative_force(immersion, rpm, 1.3)
    trace = detect_chatter(f, rpm, TS)
    assert trace.first_s is not None
    assert trace.first_s * rpm / 60.0 - onset_rev(regen, rpm) <= 10.0


@pytest.mark.parametrize(("immersion", "rpm"), POINTS)
def test_a_regenerative_cut_below_the_lobes_is_not_detected(immersion: float, rpm: float) -> None:
    f, regen = regenerative_force(immersion, rpm, 0.7)
    assert float(np.sqrt(np.mean(regen[-200:] ** 2))) < 0.01  # the entry transient has died out
    assert detect_chatter(f, rpm, TS).first_s is None


# ------------------------------------------------------------------------------ (c) built-in scenarios


def spindle_rpm(sc: Scenario, t_s: np.ndarray) -> np.ndarray:
    """The spindle speed (1/min) at each sample time: the operating point and the schedule's changes."""
    rpm = np.full(t_s.size, sc.operating.spindle_rpm)
    for ev in sc.schedule:
        for key, value in ev.changes:
            if key == "spindle_rpm":
                rpm[t_s >= ev.at_s - 1e-9] = float(value)
    return rpm


def with_runout(name: str, runout_um: float) -> Scenario:
    sc = load_scenario(name)
    cutting = dataclasses.replace(sc.machine.cutting, runout_um=runout_um)
    machine = dataclasses.replace(sc.machine, cutting=cutting)
    return dataclasses.replace(sc, name=f"{name}+runout", machine=machine)


CHATTERING = ("chatter-onset", "chatter-avoid")  # built to chatter (tests/controller/test_chatter_run.py)


@pytest.mark.parametrize("name", [*(n for n in builtin_names() if n not in CHATTERING), "paper-fig7+runout"])
def test_no_detection_over_the_measured_force_of_every_built_in_scenario(name: str) -> None:
    sc = with_runout("paper-fig7", 5.0) if name.endswith("+runout") else load_scenario(name)
    run = simulate(sc, seed=1, duration_s=2.0, controller=sc.mode)
    rpm = spindle_rpm(sc, run.t_s)
    params = ChatterParams(noise_n=sc.machine.dynamometer.noise_n)
    for channel in ("ff_n", "ffn_n"):
        trace = detect_chatter(run.data[channel], rpm, TS, params)
        assert trace.first_s is None, (channel, trace.first_s)


# ------------------------------------------------------------------------------------ (d) properties


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rpm=st.floats(3000.0, 12000.0), teeth=st.integers(1, 6), seed=st.integers(0, 2**32 - 1),
       tooth=st.lists(st.floats(0.0, 40.0), min_size=1, max_size=6),
       runout=st.lists(st.floats(0.0, 10.0), min_size=0, max_size=3),
       mean=st.floats(-30.0, 30.0))  # fmt: skip
def test_a_band_limited_synchronous_force_with_noise_never_trips(rpm: float, teeth: int, seed: int,
                                                                 tooth: list[float], runout: list[float],
                                                                 mean: float) -> None:  # fmt: skip
    # at any speed, harmonics up to f_s/5 (a sensor with an anti-aliasing filter): the comb interpolates
    f_tooth = teeth * rpm / 60.0
    tooth = [a for h, a in enumerate(tooth, start=1) if h * f_tooth <= 0.2 / TS]
    rng = np.random.default_rng(seed)
    n = 4000  # 0.8 s: 40 to 160 revolutions
    rpm_s = np.full(n, rpm)
    f = forced(rpm_s, teeth, rng, mean_n=mean, tooth_n=tuple(tooth), runout_n=tuple(runout))
    assert detect_chatter(f + rng.normal(0.0, SIGMA, n), rpm_s, TS).first_s is None


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(per_rev=st.sampled_from([20, 25, 30, 37.5, 40, 50, 60, 75, 100]), teeth=st.integers(1, 6),
       seed=st.integers(0, 2**32 - 1), width=st.floats(0.02, 0.5), peak=st.floats(1.0, 200.0))  # fmt: skip
def test_a_pulse_train_on_the_sample_grid_never_trips(per_rev: float, teeth: int, seed: int, width: float,
                                                      peak: float) -> None:  # fmt: skip
    # where a whole number of samples spans whole revolutions (6000 rpm: 50, 8000 rpm: 37.5 over two),
    # any synchronous waveform, far beyond the Nyquist frequency, is removed exactly: tooth pulses of
    # random width (fraction of the tooth period) with a different height per tooth (runout)
    rpm = 60.0 / (per_rev * TS)
    rng = np.random.default_rng(seed)
    n = round(80 * per_rev)
    theta = 2.0 * np.pi * np.arange(n) / per_rev
    pos = (theta * teeth / (2.0 * np.pi)) % 1.0
    tooth = np.floor((theta % (2.0 * np.pi)) * teeth / (2.0 * np.pi)).astype(int)
    height = peak * (1.0 + 0.2 * rng.uniform(-1.0, 1.0, teeth))
    f = np.where(pos < width, height[tooth] * np.sin(np.pi * pos / width), 0.0)
    assert detect_chatter(f + rng.normal(0.0, SIGMA, n), rpm, TS).first_s is None


# ---------------------------------------------------------------------------------- (e) parameters


@pytest.mark.parametrize(("field", "value", "message"), [
    ("window_revs", 0.5, r"window_revs must lie in \[1, 100\] rev, got 0\.5"),
    ("ratio", -0.1, r"ratio must lie in \[0, 100\], got -0\.1"),
    ("min_rms_n", -1.0, r"min_rms_n must lie in \[0, 1e\+06\] N, got -1\.0"),
    ("noise_n", math.nan, r"noise_n must lie in \[0, 1e\+06\] N, got nan"),
    ("hold_revs", -1.0, r"hold_revs must lie in \[0, 1000\] rev"),
    ("clear_fraction", 0.0, r"clear_fraction must lie in \(0, 1\], got 0\.0"),
    ("comb_revs", 0, r"comb_revs must lie in \[1, 16\] rev, got 0"),
    ("comb_revs", 1.5, r"comb_revs must be a whole number, got 1\.5"),
    ("window_min_samples", 0, r"window_min_samples must lie in \[1, 10000\] samples, got 0"),
    ("max_lag_revs", 0, r"max_lag_revs must lie in \[comb_revs = 1, 32\] rev, got 0"),
    ("speed_jump", 0.0, r"speed_jump must lie in \(0, 1\]"),
    ("min_rpm", 1.0, r"min_rpm must lie in \[10, 1e\+06\] 1/min, got 1\.0"),
    ("ratio", True, r"ratio must be a number, got True"),
])  # fmt: skip
def test_bad_parameters_are_refused_naming_the_field_and_range(field: str, value: object,
                                                                message: str) -> None:  # fmt: skip
    with pytest.raises(ValueError, match=message):
        ChatterParams(**{field: value})  # type: ignore[arg-type]


def test_a_bad_sample_interval_is_refused() -> None:
    with pytest.raises(ValueError, match=r"ts_s must lie in \(0, 0\.1\] s, got 0\.0"):
        ChatterDetector(ChatterParams(), 0.0)
