import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from molding.algorithms import estimation as est
from molding.algorithms.models import simulate_arx


def _data(n=500, seed=0, a=(1.0, -1.5, 0.56), b=(0.05, 0.03)):
    rng = np.random.default_rng(seed)
    u = rng.uniform(0.5, 70.0, n)
    return simulate_arx(a, b, u), u


def test_rls_lambda_one_recovers_noise_free_second_order_system():
    y, u = _data()
    fit = est.identify_arx(y, u, 2, 2, forgetting=1.0, p0=1e6)
    np.testing.assert_allclose(fit.theta, [-1.5, 0.56, 0.05, 0.03], atol=1e-6)
    assert fit.theta_history.shape == (fit.n_samples, 4)
    np.testing.assert_array_equal(fit.theta_history[-1], fit.theta)
    assert fit.n_samples == len(y) - 2 and fit.n_params == 4


@pytest.mark.parametrize("lam", [0.75, 0.9, 0.99])
def test_rls_equals_weighted_batch_least_squares_of_eq18(lam):
    rng = np.random.default_rng(1)
    y, u = _data(n=80, seed=1)
    y = y + 0.05 * rng.standard_normal(len(y))
    p0, theta0 = 1e3, np.array([0.1, -0.2, 0.0, 0.01])
    fit = est.identify_arx(y, u, 2, 2, forgetting=lam, p0=p0, theta0=theta0)
    phis = np.array([est.arx_regressor(y, u, k, 2, 2) for k in range(2, len(y))])
    k = len(phis)
    w = lam ** np.arange(k - 1, -1, -1.0)
    # eq 18 plus the prior that the recursion starts from: lambda^k (theta-theta0)^T P0^-1 (...)
    lhs = phis.T @ (w[:, None] * phis) + lam**k / p0 * np.eye(4)
    rhs = phis.T @ (w * y[2:]) + lam**k / p0 * theta0
    np.testing.assert_allclose(fit.theta, np.linalg.solve(lhs, rhs), rtol=1e-7, atol=1e-9)


def test_a_priori_errors_are_y_minus_phi_theta_previous():
    y, u = _data(n=30)
    fit = est.identify_arx(y, u, 1, 1, forgetting=0.9)
    for i in (1, 5, 20):
        phi = est.arx_regressor(y, u, i + 1, 1, 1)
        assert fit.prediction_errors[i] == pytest.approx(y[i + 1] - phi @ fit.theta_history[i - 1])
    assert fit.vn == pytest.approx(est.loss_vn(fit.prediction_errors))
    assert fit.fpe == pytest.approx(est.fpe(fit.vn, 2, fit.n_samples))


def test_unexcited_long_run_keeps_covariance_finite_and_bounded():
    rls = est.RecursiveLeastSquares(2, forgetting=0.75, p0=1e4)
    phi = np.array([-1.0, 1.0])  # constant regressor: only one direction excited
    for _ in range(100_000):
        rls.update(phi, 0.0)
    P = rls.P
    assert np.all(np.isfinite(P))
    assert np.trace(P) <= rls.trace_max * (1 + 1e-12)
    np.testing.assert_array_equal(P, P.T)


def test_non_finite_sample_is_skipped_and_counted():
    rls = est.RecursiveLeastSquares(2, forgetting=0.9, theta0=[0.5, 0.1])
    assert np.isnan(rls.update([1.0, 2.0], np.nan))
    assert np.isnan(rls.update([np.inf, 2.0], 1.0))
    assert rls.n_skipped == 2 and rls.n_updates == 0
    np.testing.assert_array_equal(rls.theta, [0.5, 0.1])


def test_theta_and_P_are_copies_and_reset_restores():
    rls = est.RecursiveLeastSquares(2, p0=np.diag([1.0, 2.0]))
    rls.theta[0] = 99.0
    rls.P[0, 0] = 99.0
    assert rls.theta[0] == 0.0 and rls.P[0, 0] == 1.0
    rls.update([1.0, 1.0], 3.0)
    rls.reset(theta0=[1.0, 1.0], p0=5.0)
    np.testing.assert_array_equal(rls.theta, [1.0, 1.0])
    np.testing.assert_array_equal(rls.P, 5.0 * np.eye(2))
    assert rls.predict([1.0, 2.0]) == 3.0


def test_arx_regressor_sign_convention():
    y = np.array([1.0, 2.0, 3.0, 4.0])
    u = np.array([10.0, 20.0, 30.0, 40.0])
    np.testing.assert_array_equal(est.arx_regressor(y, u, 3, 2, 2), [-3.0, -2.0, 30.0, 20.0])
    np.testing.assert_array_equal(est.arx_regressor(y, u, 1, 1, 1), [-1.0, 10.0])


def test_loss_and_fpe_reproduce_table4_ratio():
    assert est.loss_vn([2.0, 0.0]) == 1.0
    # Table 4 first-order rows imply (1 + n/N)/(1 - n/N) = 1.0408 with n = 2, N = 100
    assert est.fpe(0.147, 2, 100) == pytest.approx(0.1530, abs=1e-4)


def test_simulation_errors_zero_for_true_model():
    y, u = _data(n=100)
    np.testing.assert_allclose(
        est.simulation_errors(y, u, [1, -1.5, 0.56], [0.05, 0.03]), 0, atol=1e-9
    )


@settings(max_examples=25, deadline=None)
@given(
    a1=st.floats(-0.95, 0.95),
    b1=st.floats(0.01, 2.0),
    seed=st.integers(0, 2**16),
)
def test_first_order_recovery_property(a1, b1, seed):
    rng = np.random.default_rng(seed)
    u = rng.uniform(0, 10, 60)
    y = simulate_arx([1.0, a1], [b1], u)
    fit = est.identify_arx(y, u, 1, 1, p0=1e8)
    np.testing.assert_allclose(fit.theta, [a1, b1], rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize(
    "call",
    [
        lambda: est.RecursiveLeastSquares(2, forgetting=0.0),
        lambda: est.RecursiveLeastSquares(2, forgetting=1.01),
        lambda: est.RecursiveLeastSquares(2, forgetting=np.nan),
        lambda: est.RecursiveLeastSquares(2, p0=-1.0),
        lambda: est.RecursiveLeastSquares(2, p0=np.ones((3, 3))),
        lambda: est.RecursiveLeastSquares(2, theta0=[1.0]),
        lambda: est.RecursiveLeastSquares(0),
        lambda: est.RecursiveLeastSquares(2).update([1.0], 1.0),
        lambda: est.arx_regressor([1.0, 2.0], [1.0, 2.0], 0, 1, 1),
        lambda: est.arx_regressor([1.0, 2.0], [1.0], 1, 1, 1),
        lambda: est.identify_arx([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], 1, 1),
        lambda: est.identify_arx(np.ones(10), np.ones(9), 1, 1),
        lambda: est.identify_arx(np.r_[np.ones(9), np.nan], np.ones(10), 1, 1),
        lambda: est.identify_arx(np.ones(10), np.ones(10), 1, 1, forgetting=1.5),
        lambda: est.fpe(0.1, 100, 100),
        lambda: est.fpe(-0.1, 2, 100),
        lambda: est.loss_vn([]),
        lambda: est.loss_vn([np.nan]),
    ],
)
def test_bad_input_raises_value_error(call):
    with pytest.raises(ValueError):
        call()


def test_wrong_types_raise_type_error():
    with pytest.raises(TypeError):
        est.identify_arx(np.ones(10), np.ones(10), 1.5, 1)
    with pytest.raises(TypeError):
        est.RecursiveLeastSquares(2, forgetting="0.9")
