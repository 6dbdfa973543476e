"""The benchmark's figures of a step response and of an error signal (controller.analysis.step_response)
against closed forms: a first-order lag, an underdamped second order (its overshoot in closed form, its
crossings by root finding on the analytic response), and the RMS of a sine with an offset."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from controller.analysis.step_response import (
    centred_mean,
    crossing_time_s,
    overshoot_pct,
    rise_time_s,
    rms,
    window_mask,
)

TS = 1e-5  # fine sampling: the linear interpolation between samples errs by O(TS²·y'')


def second_order(t: np.ndarray | float, wn: float, zeta: float) -> np.ndarray | float:
    """The unit step response of wn²/(s² + 2ζwn s + wn²), 0 < ζ < 1."""
    wd = wn * math.sqrt(1 - zeta * zeta)
    phi = math.acos(zeta)
    return 1 - np.exp(-zeta * wn * t) / math.sqrt(1 - zeta * zeta) * np.sin(wd * t + phi)


def test_first_order_lag_rises_from_10_to_90_percent_in_tau_ln9() -> None:
    tau = 0.005
    t = np.arange(0, 0.1, TS)
    y = 1 - np.exp(-t / tau)
    assert rise_time_s(y, TS) == pytest.approx(tau * math.log(9), rel=1e-6)
    assert crossing_time_s(y, TS, 0.5) == pytest.approx(tau * math.log(2), rel=1e-6)
    assert overshoot_pct(y) == 0.0


@settings(max_examples=25, deadline=None)
@given(wn=st.floats(10.0, 200.0), zeta=st.floats(0.15, 0.9))
def test_second_order_overshoot_and_crossings_match_the_closed_forms(wn: float, zeta: float) -> None:
    t = np.arange(0, 12 / (zeta * wn), TS)
    y = second_order(t, wn, zeta)
    assert isinstance(y, np.ndarray)
    over = 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta * zeta))
    assert overshoot_pct(y) == pytest.approx(over, rel=1e-4, abs=1e-6)
    wd = wn * math.sqrt(1 - zeta * zeta)
    assert crossing_time_s(y, TS, 1.0) == pytest.approx((math.pi - math.acos(zeta)) / wd, rel=1e-5)
    first_peak = math.pi / wd  # y rises monotonically up to it: each level's crossing is one root

    def cross(level: float) -> float:
        return brentq(lambda s: float(second_order(s, wn, zeta)) - level, 0.0, first_peak, xtol=1e-14)

    assert rise_time_s(y, TS) == pytest.approx(cross(0.9) - cross(0.1), rel=1e-5)


def test_a_response_that_never_reaches_90_percent_has_no_rise_time() -> None:
    y = 0.8 * (1 - np.exp(-np.arange(0, 0.1, TS) / 0.005))
    assert math.isnan(rise_time_s(y, TS))
    assert overshoot_pct(y) == 0.0
    assert math.isnan(overshoot_pct(np.array([])))


def test_crossing_at_the_first_sample_is_time_zero_and_interpolates_between_samples() -> None:
    assert crossing_time_s(np.array([1.0, 1.0]), 0.1, 0.5) == 0.0
    assert crossing_time_s(np.array([0.0, 0.2, 1.0]), 0.1, 0.6) == pytest.approx(0.15)


@settings(max_examples=30, deadline=None)
@given(amp=st.floats(0.0, 10.0), offset=st.floats(-5.0, 5.0), periods=st.integers(1, 20),
       per=st.integers(8, 200))  # fmt: skip
def test_rms_of_a_sine_with_an_offset_over_whole_periods(amp: float, offset: float, periods: int,
                                                          per: int) -> None:  # fmt: skip
    k = np.arange(periods * per)
    x = offset + amp * np.sin(2 * np.pi * k / per + 0.3)
    assert rms(x) == pytest.approx(math.sqrt(offset**2 + amp**2 / 2), rel=1e-9, abs=1e-12)


def test_rms_of_nothing_is_nan() -> None:
    assert math.isnan(rms(np.array([])))


def test_centred_mean_keeps_constants_and_the_interior_of_a_ramp() -> None:
    assert np.allclose(centred_mean(np.full(50, 3.5), 11), 3.5, rtol=1e-15, atol=0)
    ramp = 0.25 * np.arange(100.0)
    out = centred_mean(ramp, 11)
    assert len(out) == 100
    assert np.allclose(out[5:-5], ramp[5:-5], rtol=0, atol=1e-12)  # a centred mean of a line is the line
    assert np.array_equal(centred_mean(ramp, 1), ramp)


def test_window_mask_marks_each_window_from_its_start() -> None:
    t = np.arange(10) * 0.1
    mask = window_mask(t, [0.2, 0.65], 0.2)
    assert list(np.flatnonzero(mask)) == [2, 3, 7, 8]
    assert not window_mask(t, [], 0.2).any()
