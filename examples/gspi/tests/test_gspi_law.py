"""The gain-scheduled PI on a known first-order plant, against closed forms: with ĝ = g the closed-loop step
response is r0 + Δ·(1 − p^n); the estimate is the true gain after one reference step, at any gain, and
stays put without one; the command respects its limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from millforce_gspi import SPAN, GainScheduledPI

from controller import Tuning

TS = 2e-4
TAU = 0.01  # the plant's lag: the controller's lag_s (a first-order plant has no revolution mean)
TCL = 0.02
P = math.exp(-TS / TCL)


def closed_loop(g: float, ghat0: float, reference, n: int, *, c: float = 2.0, noise: float = 0.0,
                disturbance=None, seed: int = 0, limits=(-1e9, 1e9)):  # fmt: skip
    """F(k+1) = a·F(k) + (1 − a)·(g·u(k) + c + d(k)) under the controller from rest (F = c, u = 0);
    ``reference(k)``, ``disturbance(k)`` in N. Returns (F, ĝ, u) per sample k (F before u(k))."""
    ctl = GainScheduledPI(Tuning(), TS)
    ctl.set_params({"lag_s": TAU, "tcl_s": TCL, "ghat0_n_per_um": ghat0, "memory_s": 2.0})
    ctl.set_limits(*limits)
    ctl.reset(0.0)
    a = math.exp(-TS / TAU)
    rng = np.random.default_rng(seed)
    y = c
    f_out, g_out, u_out = np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        u = ctl.step(y + noise * rng.standard_normal(), reference(k))
        f_out[k], g_out[k], u_out[k] = y, ctl.ghat, u
        d = disturbance(k) if disturbance else 0.0
        y = a * y + (1.0 - a) * (g * u + c + d)
    return f_out, g_out, u_out


def steps(*pairs):
    """The reference: value v from sample k on, for each (k, v)."""

    def r(k: int) -> float:
        return next(v for at, v in reversed(pairs) if k >= at)

    return r


def test_with_the_true_gain_the_step_response_is_the_designed_first_order_one() -> None:
    f, g, _ = closed_loop(0.02, 0.02, steps((0, 2.0), (100, 10.0)), 2100)
    n = np.arange(2000)
    assert np.max(np.abs(f[100:2100] - (2.0 + 8.0 * (1.0 - P**n)))) < 1e-9
    assert np.allclose(g, 0.02, rtol=1e-12)


@pytest.mark.parametrize("gain", [0.25 * 0.02, 0.5 * 0.02, 2 * 0.02, 4 * 0.02])
def test_one_reference_step_teaches_the_gain_and_the_next_step_is_the_designed_one(gain: float) -> None:
    f, g, _ = closed_loop(gain, 0.02, steps((0, 2.0), (100, 10.0), (3000, 12.0)), 5100)
    assert g[2999] == pytest.approx(gain, rel=1e-9)  # the first step's samples identify it exactly
    n = np.arange(2000)
    # the first step's transient has decayed below 1e-11 N by the second (p^2900 ≈ 5e-32)
    assert np.max(np.abs(f[3000:5000] - (10.0 + 2.0 * (1.0 - P**n)))) < 1e-8


def test_with_noise_the_estimate_is_near_the_truth() -> None:
    # σ = 0.07 N, the dynamometer's noise in the revolution mean; three steps of 1–2 N
    ref = steps((0, 9.0), (100, 10.0), (2500, 12.0), (5000, 10.0))
    for gain in (0.005, 0.02, 0.08):
        _, g, _ = closed_loop(gain, 0.02, ref, 7500, c=8.0, noise=0.07, seed=3)
        assert g[-1] == pytest.approx(gain, rel=0.05)


@settings(max_examples=20, deadline=None)
@given(at=st.integers(50, 1500), size=st.floats(-3.0, 3.0), seed=st.integers(0, 2**16))
def test_without_a_reference_change_the_estimate_does_not_move(at: int, size: float, seed: int) -> None:
    # a load disturbance (a depth step: the force's offset) and noise, the reference constant
    _, g, u = closed_loop(0.05, 0.02, steps((0, 2.0)), 2000, noise=0.07, seed=seed,
                          disturbance=lambda k: size if k >= at else 0.0)  # fmt: skip
    assert np.all(g == 0.02)
    assert np.all(np.isfinite(u))


def test_the_estimate_stays_within_its_span() -> None:
    # a process gain 100× the start: ĝ ends at ĝ0·SPAN, the loop (now slower than designed) still tracks
    f, g, _ = closed_loop(2.0, 0.02, steps((0, 2.0), (100, 10.0)), 20000)
    assert g[-1] == pytest.approx(0.02 * SPAN) and abs(f[-1] - 10.0) < 1e-6


def test_the_command_respects_its_limits_and_recovers() -> None:
    # the reference needs u = 400 µm; the limits allow 100: clamped at 100, no windup once it is reachable
    f, _, u = closed_loop(0.02, 0.02, steps((0, 2.0), (100, 10.0), (3000, 3.0)), 6000, limits=(-100.0, 100.0))
    assert np.max(u) == 100.0 and np.all(u[2000:3000] == 100.0)
    assert abs(f[-1] - 3.0) < 1e-6  # leaves the limit at once: the PI's state is the clamped command


def test_a_missing_measurement_holds_the_command() -> None:
    ctl = GainScheduledPI(Tuning(), TS)
    ctl.set_limits(-200.0, 200.0)
    ctl.reset(12.5)
    assert ctl.step(math.nan, 10.0) == 12.5
    assert ctl.step(5.0, 10.0) != 12.5
