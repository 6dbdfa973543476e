"""The magnetic guide: the magnet pair against the textbook magnet (field in the gap, co-energy) and its
closed-form linearisation; the position loop's design against a closed-form discretisation, its poles and
mean delay; the per-sample guide against the exact linear discretisation, against the linear guide (the
small-signal response within 2 %), under a static load (yield = F / the loop's stiffness) and at the
amplifier's limits."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from controller.control.known_plant import guide_polys
from controller.params import GuideParams
from controller.plant.guide import LinearGuide
from controller.plant.guide_design import design_loop, linearise, loop_polys, stiffness_n_m
from controller.plant.magnet_pair import MagnetPair
from controller.plant.magnetic_guide import RETAINER_FRACTION, MagnetPairGuide, make_guide

TS = 2e-4
P = GuideParams(model="magnetic")
MU0 = 4e-7 * math.pi
G0 = 700e-6
I0 = 2.0
# the default magnets: four per side, 250 turns, two pole faces of 1000 mm² each
K_SIDE = 4 * MU0 * 250**2 * 1000e-6 / 4


def textbook_pull(i_a: float, gap_m: float) -> float:
    """One side's four U-core magnets: the field in each gap B = μ0·N·i/(2g), the pull of a pole face
    B²·A/(2μ0), two faces a magnet."""
    b = MU0 * 250 * i_a / (2 * gap_m)
    return 4 * 2 * b * b * 1000e-6 / (2 * MU0)


@given(y_um=st.floats(-300, 300), plus=st.floats(0, 4), minus=st.floats(0, 4))
@settings(max_examples=60, deadline=None)
def test_pair_force_is_the_textbook_magnets_and_the_coenergys_gradient(y_um, plus, minus):
    pair = MagnetPair(P)
    y = y_um * 1e-6
    f = pair.force_of_currents(y, plus, minus)
    assert f == pytest.approx(textbook_pull(plus, G0 - y) - textbook_pull(minus, G0 + y), rel=1e-12, abs=1e-9)
    # co-energy W' = Σ ½·L(g)·i² over the eight coils at constant currents; F = ∂W'/∂y (central difference)
    dy = 1e-9

    def coenergy(yy: float) -> float:
        return 4 * 0.5 * (pair.inductance_h(G0 - yy) * plus**2 + pair.inductance_h(G0 + yy) * minus**2)

    assert f == pytest.approx((coenergy(y + dy) - coenergy(y - dy)) / (2 * dy), rel=1e-5, abs=1e-4)


@pytest.mark.parametrize("y_um", [-200.0, 0.0, 200.0])
def test_linearisation_at_rest_is_the_closed_form(y_um):
    pair = MagnetPair(P)
    y = y_um * 1e-6
    ic = pair.rest_current_a(y)
    assert ic == pytest.approx(-I0 * y / G0)
    assert pair.force_n(y, ic) == pytest.approx(0.0, abs=1e-9)  # it holds the slide at rest
    ki_closed = 4 * K_SIDE * I0 / (G0**2 - y**2)
    ks_closed = 4 * K_SIDE * I0**2 / (G0 * (G0**2 - y**2))
    assert pair.current_gain_n_a(y, ic) == pytest.approx(ki_closed, rel=1e-12)
    assert pair.stiffness_n_m(y, ic) == pytest.approx(ks_closed, rel=1e-12)
    # finite differences of the force
    di, dy = 1e-6, 1e-10
    fd_ki = (pair.force_n(y, ic + di) - pair.force_n(y, ic - di)) / (2 * di)
    fd_ks = (pair.force_n(y + dy, ic) - pair.force_n(y - dy, ic)) / (2 * dy)
    assert fd_ki == pytest.approx(ki_closed, rel=1e-7)
    assert fd_ks == pytest.approx(ks_closed, rel=1e-5)
    # the figures: 1282.3 N/A and 3.664 N/µm at the centre, 49/45 of them at ±200 µm
    scale = 1.0 if y_um == 0 else 49 / 45
    assert ki_closed == pytest.approx(1282.28 * scale, rel=1e-5)
    assert ks_closed == pytest.approx(3.66366e6 * scale, rel=1e-5)


def test_discretisation_is_the_closed_form():
    """exp of [[0, 1], [ω², 0]]: cosh and sinh; the input and the interval mean integrated in closed form."""
    lin = linearise(P, TS)
    ks, ki, m = lin.stiffness_n_m, lin.current_gain_n_a, P.mass_kg
    w = math.sqrt(ks / m)
    c, s = math.cosh(w * TS), math.sinh(w * TS)
    np.testing.assert_allclose(lin.phi, [[c, s / w], [w * s, c]], rtol=1e-13)
    b = ki / m
    np.testing.assert_allclose(lin.gamma, [b * (c - 1) / w**2, b * s / w], rtol=1e-10)
    np.testing.assert_allclose(lin.hx, [s / (w * TS), (c - 1) / (w**2 * TS)], rtol=1e-10)
    assert lin.hu == pytest.approx(b * (s / w - TS) / (w**2 * TS), rel=1e-7)


@pytest.mark.parametrize("mass_kg", [0.1, 5.0, 50.0, 1000.0])
def test_fast_pole_depends_on_the_time_constant_alone(mass_kg):
    """The open-loop numerator is palindromic whatever the slide and magnets: mean delay 1 sample."""
    p = GuideParams(model="magnetic", mass_kg=mass_kg)
    alpha = math.exp(-TS / p.tau_mag_s)
    assert design_loop(p, TS).fast_pole == pytest.approx(1 - 1 / (2 + p.tau_mag_s / TS - 1 / (1 - alpha)),
                                                         rel=1e-12)  # fmt: skip


def test_loop_places_the_linear_guides_pole_and_matches_its_mean_delay():
    loop = design_loop(P, TS)
    alpha = math.exp(-TS / P.tau_mag_s)
    a_g, b_g = loop_polys(P, TS, 0.0, loop)
    poles = np.sort(np.roots(a_g))
    np.testing.assert_allclose(poles, [loop.fast_pole, alpha], rtol=1e-10)
    assert 0.0 < loop.fast_pole < alpha
    assert np.sum(b_g) / np.sum(a_g) == pytest.approx(1.0, rel=1e-12)  # DC gain 1
    # mean delay Σ k·h_k / Σ h_k of the impulse response, in samples: d + τ/ts + 1 (the sample between
    # command and measurement) for the linear guide, by construction for the magnetic
    h = signal.lfilter(b_g, a_g, np.r_[1.0, np.zeros(6000)])
    a_l, b_l = guide_polys(P.tau_mag_s, 5, TS)
    hl = signal.lfilter(b_l, a_l, np.r_[1.0, np.zeros(6000)])
    k = np.arange(len(h))
    assert np.sum(k * hl) / np.sum(hl) == pytest.approx(5 + P.tau_mag_s / TS + 1, rel=1e-9)
    assert np.sum(k * h) / np.sum(h) == pytest.approx(np.sum(k * hl) / np.sum(hl), rel=1e-9)


@pytest.mark.parametrize("y_um", [-200.0, 0.0, 200.0])
def test_linearised_step_response_stays_within_one_percent_of_the_linear_guides(y_um):
    a_g, b_g = loop_polys(P, TS, y_um)
    a_l, b_l = guide_polys(P.tau_mag_s, 5, TS)
    err = signal.lfilter(b_g, a_g, np.ones(2000)) - signal.lfilter(b_l, a_l, np.ones(2000))
    assert np.max(np.abs(err)) < (0.008 if y_um == 0 else 0.01)


def small_step(guide, n: int, step_um: float) -> np.ndarray:
    return np.array([guide.step(step_um, 0.0) for _ in range(n)])


def test_small_signal_response_at_the_centre_is_the_linear_guides_within_two_percent():
    """The per-sample guide (nonlinear magnets, amplifier, Runge-Kutta) against the linear guide of eq. 1
    (the independent truth: an exact discretisation of the first order + dead time), and against the
    exact discretisation of its own linearisation."""
    n, step = 1500, 1.0
    mag = small_step(MagnetPairGuide(P, TS), n, step)
    lin = small_step(LinearGuide(P, TS), n, step)
    assert np.max(np.abs(mag - lin)) <= 0.02 * step
    assert np.max(np.abs(mag - lin)) <= 0.008 * step  # the figure (docs/magnetic-guide.md)
    a_g, b_g = loop_polys(P, TS)
    exact = signal.lfilter(b_g[1:], a_g, np.full(n, step))  # without the sample before the measurement
    np.testing.assert_allclose(mag, exact, rtol=0, atol=1e-5 * step)  # measured 6.4e-7


@pytest.mark.parametrize("hz", [2.0, 10.0, 30.0, 100.0])
def test_sine_response_at_the_centre_is_the_linear_guides_within_two_percent(hz):
    t = np.arange(5000) * TS
    cmd = np.sin(2 * math.pi * hz * t)
    mag, lin = MagnetPairGuide(P, TS), LinearGuide(P, TS)
    ym = np.array([mag.step(c, 0.0) for c in cmd])[2500:]
    yl = np.array([lin.step(c, 0.0) for c in cmd])[2500:]
    assert np.max(np.abs(ym - yl)) <= 0.02 * np.max(np.abs(yl))


@pytest.mark.parametrize(
    ("command_um", "load_n"), [(0.0, -10.0), (0.0, 25.0), (150.0, -40.0), (-190.0, 60.0)]
)
def test_slide_yields_under_a_static_load_by_force_over_stiffness(command_um, load_n):
    g = MagnetPairGuide(P, TS)
    g.reset(command_um)
    for _ in range(1500):  # 0.3 s: the slow pole's 5 ms many times over
        g.step(command_um, load_n)
    settled = g.position_um
    yield_um = settled - command_um
    k_um = stiffness_n_m(P, TS, command_um) * 1e-6  # N/µm at the rest point
    # the linearisation: yield = F/k, to the order of yield/gap
    assert yield_um == pytest.approx(load_n / k_um, rel=5e-3)
    assert abs(g.velocity_m_s) < 1e-12
    # the exact rest point (Newton on the full magnet force) is where the simulation came to rest
    h = MagnetPairGuide(P, TS)
    h.reset(command_um)
    h.preload(load_n)
    assert h.position_um == pytest.approx(settled, abs=1e-9)
    assert (h.coil_plus_a, h.coil_minus_a) == pytest.approx((g.coil_plus_a, g.coil_minus_a), abs=1e-9)


def test_the_default_cut_barely_moves_the_slide():
    """32.7 N/µm at the centre: the default cut's mean feed-normal force, 4.06 N, yields 0.124 µm."""
    assert stiffness_n_m(P, TS) * 1e-6 == pytest.approx(32.74, abs=0.01)
    assert -4.06 / (stiffness_n_m(P, TS) * 1e-6) == pytest.approx(-0.124, abs=0.001)


def test_amplifier_limits_hold_on_a_full_travel_step():
    g = MagnetPairGuide(P, TS)
    g.reset(-200.0)
    lg = g.pair.inductance_l_m
    pos, last = [], (g.coil_plus_a, g.coil_minus_a)
    saturated = 0
    for _ in range(400):
        y0, v0 = g.position_um * 1e-6, g.velocity_m_s
        g.step(200.0, 0.0)
        cur = (g.coil_plus_a, g.coil_minus_a)
        for i_last, i_now, gap, rate in ((last[0], cur[0], G0 - y0, -v0), (last[1], cur[1], G0 + y0, v0)):
            assert 0.0 <= i_now <= P.max_current_a
            # what the coil's voltage equation allows in one sample
            base = i_last * rate / gap
            up = TS * ((P.max_voltage_v - P.coil_resistance_ohm * i_last) * gap / lg + base)
            down = TS * ((-P.max_voltage_v - P.coil_resistance_ohm * i_last) * gap / lg + base)
            assert down - 1e-12 <= i_now - i_last <= up + 1e-12
            saturated += i_now in (0.0, P.max_current_a) or abs(i_now - i_last - up) < 1e-12
        last = cur
        pos.append(g.position_um)
    assert saturated > 0  # a 400 µm step drives the amplifier to its limits
    assert max(abs(p) for p in pos) <= RETAINER_FRACTION * P.air_gap_um
    assert pos[-1] == pytest.approx(200.0, abs=0.01)  # and the loop brings the slide there all the same


def test_make_guide_follows_the_model_key():
    assert isinstance(make_guide(GuideParams(), TS), LinearGuide)
    assert isinstance(make_guide(P, TS), MagnetPairGuide)
    g = make_guide(GuideParams(), TS)
    assert math.isnan(g.coil_plus_a) and math.isnan(g.coil_minus_a)
    m = make_guide(P, TS)
    assert (m.coil_plus_a, m.coil_minus_a) == (I0, I0)


@pytest.mark.parametrize(
    ("guide", "needle"),
    [
        (
            {"model": "magnetic", "bias_current_a": 5.0},
            "bias_current_a = 5.0 is not allowed: above the amplifier's limit max_current_a = 4 A",
        ),
        ({"bias_current_a": 3.5}, "bias_current_a = 3.5 is not allowed: at most 3.111 A"),  # the far magnet
        ({"model": "magnetic", "max_voltage_v": 1.5}, "max_voltage_v = 1.5 is not allowed"),
        ({"model": "levitated"}, "model = 'levitated' is not allowed: one of linear, magnetic"),
        ({"coil_turns": 2.5}, "coil_turns = 2.5 is not allowed: a whole number"),
        ({"mass_kg": -1.0}, "mass_kg = -1.0 is not allowed"),
        ({"model": "magnetic", "dead_time_s": 0.0}, "dead_time_s = 0.0 is not allowed with model = magnetic"),
        # no loop: a light slide on strong magnets (unstable within a sample), a time constant shorter than
        # the loop's own lag
        (
            {"model": "magnetic", "mass_kg": 0.1, "coil_turns": 2000, "pole_area_mm2": 5e4},
            "unstable pole √(k_s/m) = 3.424e+05 rad/s grows",
        ),
        ({"model": "magnetic", "tau_mag_s": 1e-5}, "its fast pole 0.0476 falls outside [0, 2.061e-09)"),
    ],
)
def test_bad_guide_keys_name_the_key(guide, needle):
    from controller import ScenarioError, scenario_from_dict

    with pytest.raises(ScenarioError, match=re.escape(needle)):
        scenario_from_dict({"name": "x", "machine": {"guide": guide}})


def _magnetic(sc):
    import dataclasses

    guide = dataclasses.replace(sc.machine.guide, model="magnetic")
    return dataclasses.replace(sc, machine=dataclasses.replace(sc.machine, guide=guide))


def test_the_cut_pushes_the_slide_by_its_feed_normal_force_over_the_stiffness():
    """The machine: the slide held at 0 yields, over a revolution, by the cut's mean feed-normal force
    (+ towards the material in up milling) over the loop's stiffness; the linear guide does not move."""
    from controller import Simulator, scenario_from_dict

    for up in (True, False):
        d = {"name": "cut", "machine": {"guide": {"model": "magnetic"}, "dynamometer": {"noise_n": 0.0},
                                        "cutting": {"up_milling": up}}}  # fmt: skip
        m = Simulator(scenario_from_dict(d), mode="off").machine
        ys, loads = [], []
        for _ in range(1000):
            m.step(0.0)
            ys.append(m.guide.position_um)
            loads.append(m.ffn_n)
        rev = round(m.samples_per_rev)
        mean_y = float(np.mean(ys[-rev:]))
        load = float(np.mean(loads[-rev:])) * (1.0 if up else -1.0)
        assert load < 0  # the cut pushes the tool out of the material
        assert mean_y == pytest.approx(load / (stiffness_n_m(P, TS) * 1e-6), rel=0.02)
        assert m.guide.coil_minus_a < I0 < m.guide.coil_plus_a  # the +y side pulls it back to the material
    lin = Simulator(scenario_from_dict({"name": "cut"}), mode="off").machine
    for _ in range(300):
        lin.step(0.0)
    assert lin.guide.position_um == 0.0


def test_runs_record_the_coil_currents():
    from controller import load_scenario, simulate

    mag = simulate(_magnetic(load_scenario("demo")), controller="robust", duration_s=0.05)
    plus, minus = mag.data["coil_plus_a"], mag.data["coil_minus_a"]
    assert np.isfinite(plus).all() and np.isfinite(minus).all()
    assert ((plus >= 0) & (plus <= P.max_current_a) & (minus >= 0) & (minus <= P.max_current_a)).all()
    lin = simulate("demo", controller="robust", duration_s=0.05)
    assert np.isnan(lin.data["coil_plus_a"]).all() and np.isnan(lin.data["coil_minus_a"]).all()
