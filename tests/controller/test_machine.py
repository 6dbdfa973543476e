"""The machine model against dense sampling, closed-form means and the analytic guide response."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.plant.cutting import CuttingParams, mean_force_per_rev
from controller.plant.dynamometer import DynamometerParams
from controller.plant.guide import GuideParams, LinearGuide
from controller.plant.machine import Machine, MachineParams, OperatingPoint
from controller.plant.workpiece import Profile, Workpiece


def dense_forces(p: CuttingParams, phi: np.ndarray, ae: float, ap: float, fz: float):
    """Instantaneous (F_f, F_fn) summed over teeth, written independently from the formulas."""
    ff = np.zeros_like(phi)
    ffn = np.zeros_like(phi)
    c = 1 - 2 * ae / p.diameter_mm
    ex = math.acos(max(-1.0, c)) if ae > 0 else 0.0
    lo, hi = (0.0, ex) if p.up_milling else (math.pi - ex, math.pi)
    for j in range(p.teeth):
        a = np.mod(phi + j * 2 * math.pi / p.teeth, 2 * math.pi)
        on = (a >= lo) & (a < hi)
        h = fz * np.sin(a)
        ft = p.ktc_n_mm2 * ap * h + p.kte_n_mm * ap
        fr = p.krc_n_mm2 * ap * h + p.kre_n_mm * ap
        ff += np.where(on, -ft * np.cos(a) - fr * np.sin(a), 0.0)
        ffn += np.where(on, ft * np.sin(a) - fr * np.cos(a), 0.0)
    return ff, ffn


def quiet_machine(rpm: float, up: bool = True, ae0: float = 0.2, ap: float = 2.0) -> Machine:
    params = MachineParams(cutting=CuttingParams(up_milling=up), dynamometer=DynamometerParams(noise_n=0.0))
    return Machine(params, Workpiece(ap_mm=Profile.constant(ap)),
                   OperatingPoint(spindle_rpm=rpm, ae0_mm=ae0), np.random.default_rng(0))  # fmt: skip


@pytest.mark.parametrize(("rpm", "up"), [(6000, True), (8000, True), (7000, False), (4321, True)])
def test_revolution_mean_equals_dense_sampling(rpm, up):
    m = quiet_machine(rpm, up)
    n = 700
    forces = [m.step(0.0) for _ in range(n)]
    # the window at the end: the last 60/rpm seconds of cutter rotation, sampled densely
    omega = 2 * math.pi * rpm / 60
    t_end = n * m.ts_s
    t = np.linspace(t_end - 60 / rpm, t_end, 400_001)[:-1] + 0.5 * (60 / rpm) / 400_000
    ff, ffn = dense_forces(m.params.cutting, omega * t, 0.2, 2.0, m.fz_mm)
    assert forces[-1] == pytest.approx(math.hypot(ff.mean(), ffn.mean()), rel=2e-5)
    # and it is the closed-form steady mean, flat from sample to sample (no tooth-passing ripple)
    assert np.ptp(forces[-200:]) < 1e-9 * forces[-1]
    steady = mean_force_per_rev(m.params.cutting, ae_mm=0.2, ap_mm=2.0, fz_mm=m.fz_mm)[2]
    assert forces[-1] == pytest.approx(steady)


def test_design_force_figures_are_reproduced():
    p = CuttingParams()
    for ap, want in ((2.0, (0.0, 7.76, 11.46)), (2.1, (0.0, 8.15, 12.04)), (2.5, (0.0, 9.70, 14.33))):
        got = [mean_force_per_rev(p, ae_mm=0.2 + y * 1e-3, ap_mm=ap, fz_mm=0.05)[2] for y in (-200, 0, 200)]
        assert got == pytest.approx(want, abs=0.006)


def test_zero_force_once_the_tool_leaves_the_cut():
    m = quiet_machine(6000, ae0=0.1)
    for _ in range(300):
        f = m.step(-150.0)  # a_e = 0.1 − 0.15 mm < 0
    assert m.ff_n == 0.0 and m.ffn_n == 0.0  # every raw sample is exactly zero
    assert abs(f) < 1e-12  # the running sum of the window keeps only rounding residue


def test_guide_is_first_order_plus_dead_time_and_clamped():
    g = LinearGuide(GuideParams(tau_mag_s=0.005, dead_time_s=0.001), 2e-4)
    ys = []
    for _ in range(200):
        g.step(500.0)  # clamped to +200
        ys.append(g.position_um)
    k = np.arange(1, 201)
    steps_after_delay = np.maximum(0, k - 5)
    want = 200.0 * (1 - np.exp(-steps_after_delay * 2e-4 / 0.005))
    np.testing.assert_allclose(ys, want, rtol=1e-12, atol=1e-12)
    assert g.command_um == 200.0
    g.step(float("nan"))
    assert g.command_um == 200.0  # a non-finite command holds the last one


def test_noise_statistics_and_mean_window():
    params = MachineParams()
    m = Machine(params, Workpiece(), OperatingPoint(), np.random.default_rng(1))
    raw_ff, mean_f = [], []
    for _ in range(20000):
        mean_f.append(m.step(0.0))
        raw_ff.append(m.ff_n)
    steady = mean_force_per_rev(params.cutting, ae_mm=0.2, ap_mm=2.0, fz_mm=0.05)
    assert np.mean(raw_ff) == pytest.approx(steady[0], abs=0.02)
    # the per-revolution mean of white noise: σ/√50 on each channel
    assert np.std(mean_f) == pytest.approx(0.5 / math.sqrt(50), rel=0.15)


def test_mean_stays_a_revolution_mean_through_a_spindle_speed_change():
    """6000 → 8000 rpm at constant feed: the window is one revolution of cutter angle throughout, so the
    mean moves from the old steady value to the new one without a tooth-passing spike (a fixed-count
    window of 37.5 samples would average old 7.2° samples over 266° and dip to ~3.7 N)."""
    m = quiet_machine(6000)
    for _ in range(300):
        m.step(0.0)
    old = mean_force_per_rev(m.params.cutting, ae_mm=0.2, ap_mm=2.0, fz_mm=m.fz_mm)[2]
    m.set_spindle(8000.0)
    new = mean_force_per_rev(m.params.cutting, ae_mm=0.2, ap_mm=2.0, fz_mm=m.fz_mm)[2]
    forces = np.array([m.step(0.0) for _ in range(200)])
    span = abs(old - new)
    assert forces.min() >= min(old, new) - 0.3 * span
    assert forces.max() <= max(old, new) + 0.3 * span
    # after one revolution at the new speed (37.5 samples) plus the boundary sample: exact again
    np.testing.assert_allclose(forces[40:], new, rtol=1e-9)
