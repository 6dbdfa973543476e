"""Pole-placement design against the polynomial identity, the full Sylvester system and the poles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import DesignError, am_at_one, desired_poles, pole_placement

TS = 2e-4


def full_sylvester(theta, d, m1, m2):
    """Independent truth: solve A_full·R + B·S = z^(2d+1)·Am as a (2d+3)×(2d+3) linear system."""
    a1, a2, b0, b1 = theta
    a_full = np.concatenate([[1.0, a1, a2], np.zeros(d)])  # degree d+2
    b = np.array([b0, b1])
    n_r, n_s = d + 1, d + 2  # unknowns: r1..r_{d+1}, s0..s_{d+1}
    deg = 2 * d + 3
    target = np.zeros(deg + 1)
    target[:3] = [1.0, m1, m2]
    rhs = target - np.concatenate([a_full, np.zeros(d + 1)])  # the monic r0 = 1 part
    m = np.zeros((deg + 1, n_r + n_s))
    for i in range(n_r):  # r_{i+1} multiplies z^(d-i) → shifts a_full by i+1
        m[i + 1 : i + 1 + len(a_full), i] = a_full
    for j in range(n_s):  # s_j multiplies z^(d+1-j): B·z^(d+1-j) has degree d+2-j
        m[d + 1 + j : d + 3 + j, n_r + j] = b
    sol = np.linalg.solve(m[1:], rhs[1:])
    return np.concatenate([[1.0], sol[:n_r]]), sol[n_r:]


plausible_theta = st.tuples(
    st.floats(-1.9, 1.9), st.floats(-0.9, 0.9), st.floats(1e-4, 1.0), st.floats(1e-4, 1.0)
).filter(lambda t: abs(t[0]) < 1 + t[1])


@settings(max_examples=60, deadline=None)
@given(theta=plausible_theta, d=st.integers(0, 8), wn=st.floats(5, 300), xi=st.floats(0.3, 1.5))
def test_identity_and_dc_gain(theta, d, wn, xi):
    m1, m2 = desired_poles(wn, xi, TS)
    des = pole_placement(theta, d, m1, m2)
    assert len(des.r) == d + 2 and des.r[0] == 1.0 and len(des.s) == d + 2 and len(des.t) == d + 1
    target = np.zeros(2 * d + 4)
    target[:3] = [1.0, m1, m2]
    scale = max(1.0, float(np.max(np.abs(des.closed_loop()))))
    np.testing.assert_allclose(des.closed_loop(), target, atol=1e-9 * scale)
    assert des.dc_gain() == pytest.approx(1.0, rel=1e-6)
    r_ref, s_ref = full_sylvester(theta, d, m1, m2)
    np.testing.assert_allclose(des.r, r_ref, rtol=1e-7, atol=1e-7 * np.max(np.abs(r_ref)))
    np.testing.assert_allclose(des.s, s_ref, rtol=1e-7, atol=1e-7 * np.max(np.abs(s_ref)))


def test_closed_loop_poles_are_the_desired_ones():
    m1, m2 = desired_poles(40.0, 0.95, TS)
    des = pole_placement([-1.6, 0.64, 0.002, 0.0015], 5, m1, m2)
    poles = des.closed_loop_poles()
    want = np.roots([1.0, m1, m2])
    nonzero = sorted(poles, key=abs)[-2:]
    for w in want:
        assert min(abs(p - w) for p in nonzero) < 1e-6
    assert sum(abs(p) < 1e-2 for p in poles) == 2 * 5 + 1  # the 2d+1 observer poles at the origin


def test_b1_zero_and_common_root_raise():
    m1, m2 = desired_poles(40.0, 0.95, TS)
    with pytest.raises(DesignError, match="b1 = 0"):
        pole_placement([-1.5, 0.6, 0.01, 0.0], 5, m1, m2)
    # A = (z − 0.5)(z − 0.8) and B = b0 (z − 0.5): common root 0.5
    with pytest.raises(DesignError, match="common root"):
        pole_placement([-1.3, 0.4, 0.02, -0.01], 5, m1, m2)


def test_numpy_numbers_are_taken_and_bad_dead_times_refused():
    """A script that sweeps with numpy (np.arange, np.int64) gets the same design as with Python
    numbers, compiled core or not; a dead time that is not a whole number ≥ 0 is a DesignError."""
    theta = [-1.6, 0.64, 0.002, 0.0015]
    m1, m2 = desired_poles(40.0, 0.95, TS)
    assert desired_poles(np.int64(40), np.float64(0.95), TS) == (m1, m2)
    assert am_at_one(np.int64(40), 0.95, TS) == am_at_one(40.0, 0.95, TS)
    ref = pole_placement(theta, 5, m1, m2)
    assert pole_placement(np.array(theta), np.int64(5), m1, m2) == ref
    for bad in (-1, 2.5, 5.0, True, "5"):
        with pytest.raises(DesignError, match="d must be a whole number"):
            pole_placement(theta, bad, m1, m2)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="wn_rad_s"):
        desired_poles("fast", 0.95, TS)  # type: ignore[arg-type]


@given(wn=st.floats(1, 500), xi=st.floats(0.1, 2.0))
def test_am_at_one_is_precise(wn, xi):
    m1, m2 = desired_poles(wn, xi, TS)
    # independent truth: the product (1 − p1)(1 − p2) of the desired poles, in complex arithmetic
    r = math.exp(-xi * wn * TS)
    if xi < 1:
        w = wn * math.sqrt(1 - xi * xi) * TS
        p = complex(r * math.cos(w), r * math.sin(w))
        exact = abs(1 - p) ** 2
    else:
        w = wn * math.sqrt(xi * xi - 1) * TS
        exact = (1 - r * math.exp(w)) * (1 - r * math.exp(-w))
    assert am_at_one(wn, xi, TS) == pytest.approx(exact, rel=1e-9)
    assert 1 + m1 + m2 == pytest.approx(exact, rel=1e-3, abs=1e-12)


def test_desired_poles_match_continuous_poles():
    wn, xi = 40.0, 0.95
    m1, m2 = desired_poles(wn, xi, TS)
    s = complex(-xi * wn, wn * math.sqrt(1 - xi * xi))
    z = np.exp(s * TS)
    assert m1 == pytest.approx(-2 * z.real, rel=1e-12)
    assert m2 == pytest.approx(abs(z) ** 2, rel=1e-12)
