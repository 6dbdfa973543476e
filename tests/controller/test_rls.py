"""RLS against the exponentially weighted, regularised batch least-squares solution."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import RLS


def batch_ls(phi: np.ndarray, y: np.ndarray, theta0: np.ndarray, p0: float, lam: float) -> np.ndarray:
    """argmin Σ λ^(k−i)(y_i − φ_iᵀθ)² + λ^k (θ−θ0)ᵀ(θ−θ0)/p0, by numpy.linalg.lstsq."""
    k, n = phi.shape
    w = np.sqrt(lam ** (k - 1 - np.arange(k)))
    reg = np.sqrt(lam**k / p0)
    a = np.vstack([phi * w[:, None], np.eye(n) * reg])
    b = np.concatenate([y * w, theta0 * reg])
    return np.linalg.lstsq(a, b, rcond=None)[0]


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.sampled_from([4, 4, 3, 5]),
    lam=st.floats(0.9, 1.0),
    p0=st.sampled_from([1e2, 1e5]),
    k=st.integers(5, 400),
)
def test_rls_equals_weighted_batch_least_squares(seed, n, lam, p0, k):
    rng = np.random.default_rng(seed)
    scales = np.array([10.0, 10.0, 100.0, 100.0, 1.0])[:n]  # forces ~10 N, commands ~100 µm
    phi = rng.standard_normal((k, n)) * scales
    y = phi @ rng.standard_normal(n) + 0.1 * rng.standard_normal(k)
    theta0 = rng.standard_normal(n)
    est = RLS(theta0, p0, lam)
    for i in range(k):
        est.update(phi[i], float(y[i]))
    ref = batch_ls(phi, y, theta0, p0, lam)
    assert np.max(np.abs(est.theta - ref)) <= 1e-6 * np.max(np.abs(ref))
    # the covariance is the inverse of the weighted information matrix, scaled by λ^k…: P = (Σ…)⁻¹
    w = lam ** (k - 1 - np.arange(k))
    info = (phi * w[:, None]).T @ phi + np.eye(n) * lam**k / p0
    p_ref = np.linalg.inv(info)
    np.testing.assert_allclose(est.P, p_ref, rtol=1e-6, atol=1e-9 * np.max(np.abs(p_ref)))
    assert est.trace_p() == pytest.approx(np.trace(p_ref), rel=1e-6)


def test_unrolled_and_general_updates_agree():
    rng = np.random.default_rng(3)
    a, b = RLS([0.1, 0.1, 10, 10], 1e5, 0.95), RLS([0.1, 0.1, 10, 10], 1e5, 0.95)
    for _ in range(500):
        phi = (rng.standard_normal(4) * [10, 10, 100, 100]).tolist()
        y = float(rng.standard_normal())
        a.update(phi, y)
        b._update_n(phi, y)
    np.testing.assert_allclose(a.theta, b.theta, rtol=1e-12)
    np.testing.assert_allclose(a.P, b.P, rtol=1e-10, atol=1e-300)


def test_reset_restores_p0_and_keeps_theta_on_request():
    est = RLS([0.0] * 4, 1e3, 0.98)
    est.update([1.0, 2.0, 3.0, 4.0], 5.0)
    theta = list(est.theta)
    est.reset(keep_theta=True)
    assert est.theta == theta
    np.testing.assert_array_equal(est.P, np.eye(4) * 1e3)
    est.reset()
    assert est.theta == [0.0] * 4


@pytest.mark.parametrize("bad", [{"p0": 0.0}, {"p0": float("nan")}, {"lam": 1.5}, {"lam": 0.0}])
def test_bad_arguments_are_refused(bad):
    kw = {"theta0": [0.0, 0.0], "p0": 1.0, "lam": 0.9} | bad
    with pytest.raises(ValueError):
        RLS(**kw)


def test_numpy_numbers_are_taken():
    """numpy arguments (a sweep over np.arange) give the estimator Python numbers give."""
    rng = np.random.default_rng(5)
    a = RLS([0.1, 0.1, 10, 10], 100000, 0.98)
    b = RLS(np.array([0.1, 0.1, 10.0, 10.0]), np.int64(100000), np.float64(0.98))
    for _ in range(50):
        phi, y = rng.standard_normal(4), float(rng.standard_normal())
        assert a.update(list(phi), y) == b.update(phi, np.float64(y))
