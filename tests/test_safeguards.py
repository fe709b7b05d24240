"""Each estimator safeguard of RecursiveLeastSquares keeps the promise it documents."""

import numpy as np
import pytest

from molding.algorithms.estimation import RecursiveLeastSquares

THETA = np.array([-0.9, 0.1])


def excited_data(n, seed=0, noise=0.05):
    """A first-order ARX plant driven by a random opening (%), with noise (MPa)."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(0.0, 70.0, n)
    y = np.zeros(n)
    for k in range(1, n):
        y[k] = -THETA[0] * y[k - 1] + THETA[1] * u[k - 1]
    return y + noise * rng.standard_normal(n), u


def max_eig(P):
    """Largest eigenvalue of a symmetric 2 x 2 matrix (closed form, cheap enough for 10^5 calls)."""
    half_tr = 0.5 * (P[0, 0] + P[1, 1])
    det = P[0, 0] * P[1, 1] - P[0, 1] * P[1, 0]
    return half_tr + np.sqrt(max(half_tr * half_tr - det, 0.0))


def feed(rls, y, u):
    for k in range(1, len(y)):
        rls.update([-y[k - 1], u[k - 1]], y[k])


def test_default_matches_plain_rls_when_the_ceiling_is_not_reached():
    y, u = excited_data(300)
    a = RecursiveLeastSquares(2, forgetting=0.95, p0=100.0)
    b = RecursiveLeastSquares(2, forgetting=0.95, p0=100.0, trace_max=1e300)
    feed(a, y, u)
    feed(b, y, u)
    np.testing.assert_array_equal(a.theta, b.theta)
    np.testing.assert_allclose(a.theta, THETA, atol=5e-3)


@pytest.mark.parametrize("lam", [0.5, 0.75, 1.0])
@pytest.mark.parametrize(
    "options, bound",
    [
        ({}, lambda P: (P[0, 0] + P[1, 1]) / 200.0),  # the replication's ceiling, trace(P0)
        ({"eig_max": 50.0, "trace_max": 1e12}, lambda P: max_eig(P) / 50.0),
    ],
    ids=["trace_ceiling", "eigenvalue_ceiling"],
)
def test_ceiling_holds_over_1e5_unexcited_steps(lam, options, bound):
    """phi stuck at one value (lost excitation): P would grow like lambda^-k in
    the other direction. The ceiling must hold at every one of 10^5 steps."""
    rls = RecursiveLeastSquares(2, forgetting=lam, p0=100.0, theta0=THETA, **options)
    phi = np.array([-10.0, 30.0])
    y = float(phi @ THETA)
    worst = 0.0
    for _ in range(100_000):
        rls.update(phi, y)
        worst = max(worst, bound(rls._P))
    assert worst <= 1.0 + 1e-9
    assert np.all(np.isfinite(rls.P)) and np.all(np.linalg.eigvalsh(rls.P) > 0)
    np.testing.assert_allclose(rls.theta, THETA, atol=1e-9)


def test_constant_trace_keeps_the_trace_at_every_step():
    y, u = excited_data(2000, seed=1)
    rls = RecursiveLeastSquares(2, forgetting=0.75, p0=10.0, constant_trace=7.0)
    for k in range(1, len(y)):
        rls.update([-y[k - 1], u[k - 1]], y[k])
        assert np.trace(rls.P) == pytest.approx(7.0, rel=1e-12)
    for _ in range(1000):  # and without excitation
        rls.update([0.0, 0.0], 0.0)
    assert np.trace(rls.P) == pytest.approx(7.0, rel=1e-12)


def test_eigenvalue_floor_keeps_the_estimator_alert():
    y, u = excited_data(5000, seed=2)
    rls = RecursiveLeastSquares(2, forgetting=1.0, p0=100.0, eig_min=1e-3, eig_max=1e3)
    lowest = np.inf
    for k in range(1, len(y)):
        rls.update([-y[k - 1], u[k - 1]], y[k])
        lowest = min(lowest, np.linalg.eigvalsh(rls.P)[0])
    assert lowest >= 1e-3 * (1 - 1e-9)
    plain = RecursiveLeastSquares(2, forgetting=1.0, p0=100.0)
    feed(plain, y, u)
    assert np.linalg.eigvalsh(plain.P)[0] < 1e-5  # without the floor P collapses


def test_covariance_resetting_restores_p0_on_schedule():
    y, u = excited_data(101, seed=3)
    rls = RecursiveLeastSquares(2, forgetting=0.9, p0=50.0, reset_interval=25)
    for k in range(1, len(y)):
        rls.update([-y[k - 1], u[k - 1]], y[k])
        if rls.n_updates % 25 == 0:
            np.testing.assert_array_equal(rls.P, 50.0 * np.eye(2))
        else:
            assert not np.allclose(rls.P, 50.0 * np.eye(2))
    assert rls.n_resets == 4


def test_directional_forgetting_leaves_unexcited_directions_alone():
    rls = RecursiveLeastSquares(2, forgetting=0.5, p0=np.diag([10.0, 3.0]), directional=True)
    for _ in range(10_000):
        rls.update([1.0, 0.0], 2.0)
    assert rls.P[1, 1] == pytest.approx(3.0, rel=1e-12)  # no growth, no forgetting
    # in the excited direction phi^T P phi settles at the fixed point 1/lambda - 1
    assert rls.P[0, 0] == pytest.approx(1 / 0.5 - 1, rel=1e-9)
    assert rls.theta[0] == pytest.approx(2.0, rel=1e-9)


def test_directional_forgetting_with_lambda_one_is_ordinary_rls():
    y, u = excited_data(400, seed=4)
    a = RecursiveLeastSquares(2, forgetting=1.0, p0=100.0, directional=True)
    b = RecursiveLeastSquares(2, forgetting=1.0, p0=100.0)
    feed(a, y, u)
    feed(b, y, u)
    np.testing.assert_allclose(a.theta, b.theta, rtol=1e-9)
    np.testing.assert_allclose(a.P, b.P, rtol=1e-6)


def test_dead_zone_ignores_small_errors():
    rls = RecursiveLeastSquares(2, forgetting=0.75, p0=10.0, theta0=THETA, dead_zone=0.1)
    rng = np.random.default_rng(5)
    for _ in range(500):
        phi = rng.uniform(-20, 60, 2)
        rls.update(phi, phi @ THETA + rng.uniform(-0.1, 0.1))
    np.testing.assert_array_equal(rls.theta, THETA)
    np.testing.assert_array_equal(rls.P, 10.0 * np.eye(2))
    assert rls.n_dead == 500 and rls.n_updates == 0
    rls.update([1.0, 1.0], float(np.sum(THETA)) + 0.5)  # outside the zone: learns
    assert rls.n_updates == 1 and not np.array_equal(rls.theta, THETA)


def test_outlier_guard_rejects_a_spike_but_accepts_a_persistent_change():
    y, u = excited_data(300, seed=6)
    guarded = RecursiveLeastSquares(2, forgetting=0.9, p0=100.0, outlier_threshold=4.0)
    feed(guarded, y, u)
    before = guarded.theta
    phi = np.array([-y[-1], u[-1]])
    err = guarded.update(phi, phi @ before + 5.0)  # a 5 MPa spike
    assert err == pytest.approx(5.0, abs=1e-9)
    np.testing.assert_array_equal(guarded.theta, before)
    assert guarded.n_outliers == 1
    for _ in range(4):  # the same large error again and again is a real change
        guarded.update(phi, phi @ before + 5.0)
    assert guarded.n_outliers == 3  # the 1st above plus 2 more, then accepted
    assert not np.array_equal(guarded.theta, before)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"constant_trace": 0.0}, "constant_trace must be > 0"),
        ({"eig_max": -1.0}, "eig_max must be > 0"),
        ({"eig_min": 2.0, "eig_max": 1.0}, "eig_min must be < eig_max"),
        ({"reset_interval": 0}, "reset_interval must be an integer >= 1"),
        ({"dead_zone": -0.1}, r"dead_zone must be in \[0.0, inf\]"),
        ({"outlier_threshold": float("nan")}, "outlier_threshold must be finite"),
    ],
)
def test_bad_safeguard_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RecursiveLeastSquares(2, **kwargs)


def test_directional_must_be_a_bool():
    with pytest.raises(TypeError, match="directional must be True or False"):
        RecursiveLeastSquares(2, directional="yes")
