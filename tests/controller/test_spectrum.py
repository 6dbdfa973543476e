"""The force spectrum's numerics (controller.analysis.spectrum) against closed forms: a sum of sinusoids on
the bin grid shows its amplitudes; off the grid every bin equals the windowed DFT summed as geometric
series; white noise shows its stated floor; the whole-revolution window against a brute-force search;
the harmonic marks and their folds against sampled cosines; the peak-hold reduction against a loop.
Runout's once-per-revolution component in the machine's measured force against the closed form of the
runout tests, and its absence from the per-revolution mean (the controlled variable)."""

from __future__ import annotations

import cmath
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_runout import quiet_machine, two_tooth_up_milling_c1

from controller.analysis.spectrum import (
    WHOLE_TOLERANCE,
    amplitude_spectrum,
    folded,
    harmonic_marks,
    noise_floor,
    peak_hold,
    whole_revolutions,
)
from controller.params import CuttingParams, DynamometerParams, MachineParams, OperatingPoint
from controller.plant.cutting import engagement
from controller.plant.machine import Machine
from controller.plant.workpiece import Profile, Workpiece

TS = 2e-4


def cosines(n: int, parts: list[tuple[float, float, float]], dc: float = 0.0) -> np.ndarray:
    """dc + Σ A·cos(2π f t + φ) at t = 0, TS, …; parts of (A, f_hz, φ_rad)."""
    t = np.arange(n) * TS
    return dc + sum(a * np.cos(2 * math.pi * f * t + p) for a, f, p in parts)


def test_a_sum_of_sinusoids_on_the_grid_shows_its_amplitudes():
    n = 1000  # 5 Hz bins
    parts = [(3.0, 250.0, 0.3), (0.7, 500.0, -1.2), (0.01, 1185.0, 2.0), (1.5, 2400.0, 0.0)]
    s = amplitude_spectrum(cosines(n, parts, dc=8.0), TS)
    assert s.resolution_hz == pytest.approx(5.0) and s.samples == n and len(s.freq_hz) == n // 2 + 1
    assert s.mean == pytest.approx(8.0, abs=1e-12) and s.amplitude[0] == pytest.approx(8.0, abs=1e-12)
    want = np.zeros_like(s.amplitude)
    want[0] = 8.0
    for a, f, _ in parts:
        k = round(f / 5.0)
        want[k] += a
        want[k - 1] += a / 2  # the Hann kernel: three bins on the grid
        want[k + 1] += a / 2
        assert s.at(f) == pytest.approx(a, rel=1e-12)
    np.testing.assert_allclose(s.amplitude, want, atol=1e-12)
    nyq = amplitude_spectrum(2.5 * np.cos(math.pi * np.arange(n)), TS)
    assert nyq.amplitude[-1] == pytest.approx(2.5, rel=1e-12) and nyq.freq_hz[-1] == pytest.approx(2500.0)


def windowed_dft(n: int, a: float, f_hz: float, phase: float, k: np.ndarray) -> np.ndarray:
    """Σ_n w_n·A cos(ω n + φ)·e^{−2πikn/N} with w_n = ½ − ¼e^{2πin/N} − ¼e^{−2πin/N}, as geometric
    series S(α) = Σ e^{iαn} = (1 − e^{iαN}) / (1 − e^{iα})."""

    def s(alpha: np.ndarray) -> np.ndarray:
        z = np.exp(1j * alpha)
        near = np.abs(1 - z) < 1e-12
        return np.where(near, n, (1 - z**n) / np.where(near, 1, 1 - z))

    w = 2 * math.pi * f_hz * TS
    b = 2 * math.pi / n
    out = np.zeros(k.shape, dtype=complex)
    for sign in (1, -1):
        x = sign * w - b * k
        out += a / 2 * cmath.exp(sign * 1j * phase) * (0.5 * s(x) - 0.25 * s(x + b) - 0.25 * s(x - b))
    return out


@settings(max_examples=40, deadline=None)
@given(f_hz=st.floats(20.0, 2480.0), a=st.floats(0.01, 100.0), phase=st.floats(-math.pi, math.pi),
       n=st.integers(200, 3000))  # fmt: skip
def test_off_the_grid_every_bin_is_the_closed_form_of_the_windowed_sinusoid(f_hz, a, phase, n):
    x = cosines(n, [(a, f_hz, phase)])
    s = amplitude_spectrum(x, TS)
    k = np.arange(2, len(s.amplitude) - (1 if n % 2 == 0 else 0))  # bins 0, 1 carry the mean's share
    want = np.abs(windowed_dft(n, a, f_hz, phase, k)) * 2 / (n / 2)
    np.testing.assert_allclose(s.amplitude[k], want, atol=1e-9 * a)
    # the nearest bin: the Hann scalloping A·sinc δ/(1 − δ²), within the leakage of the image at −f
    delta = f_hz / s.resolution_hz - round(f_hz / s.resolution_hz)
    if 3 <= round(f_hz / s.resolution_hz) <= len(s.amplitude) - 4:
        gap = min(f_hz, 1 / (2 * TS) - f_hz) / s.resolution_hz  # bins to the image
        scallop = a * abs(np.sinc(delta) / (1 - delta**2))
        assert s.at(f_hz) == pytest.approx(scallop, abs=a * 2 / gap**3 + 1e-9 * a)
        assert s.at(f_hz) >= a * 0.848 - a * 2 / gap**3


def test_white_noise_shows_the_stated_floor():
    rng = np.random.default_rng(7)
    n, sigma = 5000, 0.5
    s = amplitude_spectrum(rng.normal(0.0, sigma, n), TS)
    rms = math.sqrt(float(np.mean(s.amplitude[2:-1] ** 2)))
    assert rms == pytest.approx(noise_floor(sigma, n), rel=0.1)
    assert noise_floor(sigma, n) == pytest.approx(2 * sigma * math.sqrt(3 * n / 8) / (n / 2))


def brute_whole(spr: float, max_samples: int, min_revs: int) -> tuple[int, int]:
    best = None
    for m in range(min_revs, 100_000):
        length = m * spr
        if length > max_samples + WHOLE_TOLERANCE:
            break
        miss = abs(length - round(length))
        key = (miss <= WHOLE_TOLERANCE, m if miss <= WHOLE_TOLERANCE else -miss, m)
        if best is None or key > best[0]:
            best = (key, min(max_samples, round(length)), m)
    return (0, 0) if best is None else (best[1], best[2])


@pytest.mark.parametrize(("rpm", "want"), [(6000.0, (5000, 100)), (8000.0, (4950, 132)),
                                            (7000.0, (4800, 112)), (25000.0, (4992, 416))])  # fmt: skip
def test_whole_revolutions_of_familiar_speeds(rpm, want):
    assert whole_revolutions(60 / rpm / TS, 5000) == want


@settings(max_examples=60, deadline=None)
@given(rpm=st.integers(600, 30000), max_samples=st.integers(10, 20000), min_revs=st.integers(1, 4))
def test_whole_revolutions_is_the_search_it_describes(rpm, max_samples, min_revs):
    spr = 60 / rpm / TS
    assert whole_revolutions(spr, max_samples, min_revs=min_revs) == brute_whole(spr, max_samples, min_revs)


def test_the_marks_of_familiar_speeds():
    h = harmonic_marks(6000.0, 2, TS)
    assert (h.spindle_hz, h.tooth_hz, h.nyquist_hz) == pytest.approx((100.0, 200.0, 2500.0))
    assert h.harmonics_hz == pytest.approx([100.0 * k for k in range(1, 26)])
    assert h.tooth_harmonics_hz == pytest.approx([200.0 * k for k in range(1, 13)])
    assert h.aliases == ()  # 5 kHz is 50 revolutions' worth: every fold lands on a harmonic or 0 Hz
    h = harmonic_marks(8000.0, 2, TS)
    assert len(h.harmonics_hz) == 18 and h.tooth_harmonics_hz[-1] == pytest.approx(2400.0)
    assert h.aliases[0] == pytest.approx((5000.0 - 10 * 800.0 / 3.0, 10))
    assert all(abs(f / h.spindle_hz - round(f / h.spindle_hz)) == pytest.approx(0.5) for f, _ in h.aliases)
    assert max(j for _, j in h.aliases) * h.tooth_hz <= 2 * 5000.0


@pytest.mark.parametrize(("rpm", "teeth"), [(8000.0, 2), (7000.0, 3), (13000.0, 4), (6000.0, 3)])
def test_a_tooth_harmonic_above_nyquist_peaks_where_its_mark_folds_it(rpm, teeth):
    h = harmonic_marks(rpm, teeth, TS)
    n, _ = whole_revolutions(60 / rpm / TS, 6000)
    for f_fold, order in h.aliases[:6]:
        s = amplitude_spectrum(cosines(n, [(1.0, order * h.tooth_hz, 0.4)]), TS)
        assert s.freq_hz[np.argmax(s.amplitude[1:]) + 1] == pytest.approx(f_fold, abs=0.51 * s.resolution_hz)
        assert s.at(f_fold) == pytest.approx(1.0, rel=1e-3)
        assert folded(order * h.tooth_hz, 1 / TS) == pytest.approx(f_fold)


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(2, 3000), max_points=st.integers(2, 500), rows=st.integers(1, 3), seed=st.integers(0, 1000)
)
def test_peak_hold_keeps_each_groups_largest(n, max_points, rows, seed):
    rng = np.random.default_rng(seed)
    f, a = np.arange(n) * 0.5, rng.random((rows, n))
    pf, pa = peak_hold(f, a, max_points)
    assert pa.shape[0] == rows and pa.shape[1] == len(pf) <= max_points
    if n <= max_points:
        assert pf is f and np.array_equal(pa, a)
        return
    g = math.ceil(n / max_points)
    for i in range(len(pf)):
        assert pf[i] == pytest.approx(f[i * g : (i + 1) * g].mean())
        for r in range(rows):
            assert pa[r, i] == a[r, i * g : (i + 1) * g].max()
    assert np.array_equal(pa.max(axis=1), a.max(axis=1))


@pytest.mark.parametrize("bad", [dict(x=[1.0, 2.0, 3.0]), dict(x=[1.0, math.nan, 2.0, 3.0, 4.0]),
                                 dict(x=np.ones(10), ts_s=0.0)])  # fmt: skip
def test_what_has_no_spectrum_is_refused(bad):
    with pytest.raises(ValueError):
        amplitude_spectrum(bad["x"], bad.get("ts_s", TS))


# ------------------------------------------------------------------------------------- runout, 1×/rev

RUNOUT = CuttingParams(runout_um=5.0, runout_phase_deg=20.0)
# the per-revolution mean removes the once-per-revolution component exactly: without noise, what is left
# at f_sp is rounding; with the dynamometer's noise the revolution mean's comb has a zero there too, so
# what is left is the square root's mixing of the noise (about σ²/(2·50·F), spread over all bins), below a
# tenth of the raw channels' noise floor (measured up to 1.8e-3 N against 3.9e-3 N at 1000 samples)
FLOOR_QUIET_N = 1e-9
NOISY_FLOOR_FRACTION = 0.1


def noisy_machine(cut: CuttingParams, rpm: float, seed: int) -> Machine:
    return Machine(MachineParams(cutting=cut, dynamometer=DynamometerParams(noise_n=0.5)),
                   Workpiece(ap_mm=Profile.constant(2.0)), OperatingPoint(spindle_rpm=rpm, ae0_mm=0.2),
                   np.random.default_rng(seed))  # fmt: skip


def record(m: Machine, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    for _ in range(500):  # the revolution mean filled, the surface of every tooth cut
        m.step(0.0)
    rows = [(m.step(0.0), m.ff_n, m.ffn_n) for _ in range(n)]
    f, ff, ffn = (np.array(c) for c in zip(*rows, strict=True))
    return f, ff, ffn


@pytest.mark.parametrize("rpm", [6000.0, 8000.0, 7000.0])
def test_runouts_once_per_revolution_component_is_in_the_force_and_not_in_the_mean(rpm):
    """The sampled F_f, F_fn at f_sp against 2|c_1| of the closed form (two teeth, up milling, the contact
    loss), times the 200 µs interval mean's |sinc| at f_sp. The rest is the harmonics next to f_s
    (k = M ± 1 for M samples per revolution) folding onto f_sp through the interval mean's sinc (a few
    10⁻⁴ here): the spectrum is the samples'."""
    spr = 60 / rpm / TS
    n, revs = whole_revolutions(spr, 1000)
    m = quiet_machine(RUNOUT, rpm)
    f, ff, ffn = record(m, n)
    cf, cn, _ = two_tooth_up_milling_c1(RUNOUT, engagement(RUNOUT, 0.2)[1], m.fz_mm)
    box = abs(np.sinc(1 / spr))  # the interval mean of 1/spr of a revolution, at the first harmonic
    f_sp = rpm / 60
    for x, c in ((ff, cf), (ffn, cn)):
        s = amplitude_spectrum(x, TS)
        assert s.freq_hz[revs] == pytest.approx(f_sp)
        assert s.at(f_sp) == pytest.approx(2 * abs(c) * box, rel=1e-3)
    assert 2 * abs(cf) > 5.0
    assert amplitude_spectrum(f, TS).at(f_sp) < FLOOR_QUIET_N
    # with the dynamometer's noise (σ = 0.5 N), over seeds
    for seed in range(3):
        f, ff, ffn = record(noisy_machine(RUNOUT, rpm, seed), n)
        floor = noise_floor(0.5, n)
        assert amplitude_spectrum(ff, TS).at(f_sp) == pytest.approx(2 * abs(cf) * box, abs=4 * floor)
        assert amplitude_spectrum(f, TS).at(f_sp) < NOISY_FLOOR_FRACTION * floor
