import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from molding.algorithms import controllers as ctl
from molding.algorithms.models import simulate_arx


def _identity_residual(a, b, t, f, g, delay=1):
    lhs = np.convolve(f, a)
    zb_g = np.concatenate([np.zeros(delay), np.convolve(b, g)])
    n = max(len(lhs), len(zb_g), len(t))
    pad = lambda p: np.pad(p, (0, n - len(p)))  # noqa: E731
    return pad(lhs) + pad(zb_g) - pad(t)


def test_pole_from_time_constant_paper_values():
    assert ctl.pole_from_time_constant(0.05, 0.02) == pytest.approx(0.670, abs=1e-3)
    assert ctl.pole_from_time_constant(0.16, 0.02) == pytest.approx(0.8825, abs=1e-3)
    assert ctl.pole_from_time_constant(0.04, 0.02) == pytest.approx(np.exp(-0.5))


def test_diophantine_gives_eq26_for_first_order_model():
    a1, b1, t1 = -0.87, 0.042, 0.7
    f, g = ctl.solve_diophantine([1, a1], [b1], [1, -t1])
    g0, h = ctl.pole_placement_first_order(a1, b1, t1)
    np.testing.assert_allclose(f, [1.0])
    np.testing.assert_allclose(g, [g0])
    assert h == pytest.approx((1 - t1) / b1)


def test_diophantine_observer_design():
    a1, b1, t1, alpha = -0.87, 0.042, 0.7, np.exp(-0.5)
    t = np.convolve([1, -t1], [1, -alpha])
    f, g = ctl.solve_diophantine([1, a1], [b1], t)
    assert f.shape == (2,) and g.shape == (1,)
    np.testing.assert_allclose(_identity_residual([1, a1], [b1], t, f, g), 0, atol=1e-12)


def _coprime_case(draw):
    na = draw(st.integers(1, 3))
    nb = draw(st.integers(1, 3))
    d = draw(st.integers(1, 2))
    roots_a = draw(st.lists(st.floats(-0.95, 0.95), min_size=na, max_size=na))
    roots_b = draw(st.lists(st.floats(-2.0, 2.0), min_size=nb - 1, max_size=nb - 1))
    gap = min((abs(x - y) for x in roots_a for y in roots_b), default=1.0)
    if na > 0:
        gap = min(gap, min(abs(x) for x in roots_a))  # z^-d contributes roots at 0
    return na, nb, d, roots_a, roots_b, gap


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_diophantine_identity_for_random_coprime_polynomials(data):
    na, nb, d, roots_a, roots_b, gap = _coprime_case(data.draw)
    if gap < 0.05:
        return
    a = np.poly(roots_a)
    b = data.draw(st.floats(0.1, 2.0)) * np.poly(roots_b)
    t_roots = data.draw(st.lists(st.floats(0.0, 0.9), min_size=1, max_size=na + nb + d))
    t = np.poly(t_roots)
    f, g = ctl.solve_diophantine(a, b, t, delay=d)
    assert f[0] == 1.0 and len(g) == na
    np.testing.assert_allclose(_identity_residual(a, b, t, f, g, d), 0, atol=1e-7)


def test_diophantine_common_root_raises():
    # A = (1 - 0.5 z^-1)(1 - 0.2 z^-1), B = 1 - 0.5 z^-1 share the root 0.5
    with pytest.raises(ValueError, match="share a root"):
        ctl.solve_diophantine(np.poly([0.5, 0.2]), np.poly([0.5]), [1, -0.7])
    with pytest.raises(ValueError, match="share a root"):
        ctl.solve_diophantine([1, 0.0], [0.1], np.convolve([1, -0.7], [1, -0.6]))


def test_pole_placement_closes_loop_at_t1_with_unit_dc_gain():
    a1, b1, t1 = -0.9, 0.05, 0.7
    g0, h = ctl.pole_placement_first_order(a1, b1, t1)
    # closed loop y(k) = -(a1 + b1 g0) y(k-1) + b1 h r(k-1)
    pole = -(a1 + b1 * g0)
    assert pole == pytest.approx(t1)
    assert b1 * h / (1 - pole) == pytest.approx(1.0)


def test_saturate():
    assert ctl.saturate(50.0, 0.5, 90.0) == 50.0
    np.testing.assert_array_equal(ctl.saturate([-1.0, 100.0], 0.5, 90.0), [0.5, 90.0])


def _run_exact_plant(str_, a1, b1, r, y0=0.0):
    y, u_hist = y0, []
    for rk in r:
        u = str_.step(rk, y)
        u_hist.append(u)
        y = -a1 * y + b1 * u
    return np.array(u_hist)


def test_plain_and_observer_str_agree_on_exact_plant_without_saturation():
    a1, b1 = -0.9, 0.05
    r = np.linspace(0.2, 3.0, 150)
    plain = ctl.SelfTuningRegulator(0.75, 0.7, 0.0, 100.0, theta0=[a1, b1])
    obs = ctl.SelfTuningRegulator(
        0.75, 0.7, 0.0, 100.0, theta0=[a1, b1], observer_pole=np.exp(-0.5)
    )
    u_plain = _run_exact_plant(plain, a1, b1, r)
    u_obs = _run_exact_plant(obs, a1, b1, r)
    assert u_plain.max() < 100.0 and u_plain.min() > 0.0
    np.testing.assert_allclose(u_obs, u_plain, atol=1e-8)
    np.testing.assert_allclose(plain.theta, [a1, b1], atol=1e-10)


def test_str_tracks_ramp_on_exact_plant():
    a1, b1 = -0.9, 0.05
    str_ = ctl.SelfTuningRegulator(0.75, 0.7, 0.0, 100.0, theta0=[a1, b1])
    y, ys = 0.0, []
    r = np.full(100, 2.0)
    for rk in r:
        u = str_.step(rk, y)
        y = -a1 * y + b1 * u
        ys.append(y)
    assert ys[-1] == pytest.approx(2.0, rel=1e-6)


@settings(max_examples=30, deadline=None)
@given(
    lam=st.floats(0.5, 1.0),
    u_min=st.floats(0.0, 40.0),
    width=st.floats(1.0, 60.0),
    seed=st.integers(0, 1000),
    observer=st.booleans(),
)
def test_str_output_always_within_bounds(lam, u_min, width, seed, observer):
    rng = np.random.default_rng(seed)
    u_max = u_min + width
    str_ = ctl.SelfTuningRegulator(
        lam, 0.7, u_min, u_max, theta0=[-0.5, 0.01], observer_pole=0.6 if observer else None
    )
    for k in range(200):
        y = rng.normal(5.0, 5.0) if k % 17 else np.nan
        u = str_.step(rng.uniform(0, 20), y)
        assert u_min <= u <= u_max
    assert str_.n_skipped == len(range(0, 200, 17))


def test_manual_start_is_bumpless_and_estimates():
    a1, b1 = -0.9, 0.05
    str_ = ctl.SelfTuningRegulator(0.9, 0.7, 0.5, 90.0, theta0=[-0.5, 0.2], p0=1e3)
    rng = np.random.default_rng(3)
    y = 0.0
    for _ in range(50):
        u = str_.step(1.0, y, u_manual=rng.uniform(5, 15))
        y = -a1 * y + b1 * u
    np.testing.assert_allclose(str_.theta, [a1, b1], atol=1e-4)
    assert 0.5 <= str_.step(1.0, y) <= 90.0


def test_b1_floor_keeps_gains_finite():
    str_ = ctl.SelfTuningRegulator(0.75, 0.7, 0.5, 90.0, theta0=[-0.9, 0.0])
    f, g, h = str_.polynomials
    assert np.isfinite(g).all() and np.isfinite(h).all()
    assert h[0] == pytest.approx(0.3 / str_.b1_min)


def test_reset_restores_initial_state():
    str_ = ctl.SelfTuningRegulator(0.75, 0.7, 0.5, 90.0, theta0=[-0.9, 0.05])
    u0 = str_.step(1.0, 0.0)
    str_.step(1.0, 0.5)
    str_.step(1.0, 0.7)
    str_.reset()
    assert str_.step(1.0, 0.0) == u0
    np.testing.assert_array_equal(str_.theta, [-0.9, 0.05])


def test_str_on_simulated_plant_recovers_parameters_in_closed_loop():
    a1, b1 = -0.85, 0.04
    str_ = ctl.SelfTuningRegulator(0.95, 0.7, 0.0, 100.0, theta0=[-0.5, 0.1])
    rng = np.random.default_rng(0)
    r = np.repeat(rng.uniform(1, 4, 20), 15)
    u = _run_exact_plant(str_, a1, b1, r)
    y = simulate_arx([1, a1], [b1], u)
    assert np.isfinite(y).all()
    np.testing.assert_allclose(str_.theta, [a1, b1], atol=1e-6)


@pytest.mark.parametrize(
    "call",
    [
        lambda: ctl.pole_from_time_constant(0.0, 0.02),
        lambda: ctl.pole_from_time_constant(0.1, -0.02),
        lambda: ctl.pole_placement_first_order(-0.9, 0.0, 0.7),
        lambda: ctl.pole_placement_first_order(-0.9, 0.05, 1.0),
        lambda: ctl.pole_placement_first_order(-0.9, 0.05, -0.1),
        lambda: ctl.solve_diophantine([1.0], [1.0], [1.0]),
        lambda: ctl.solve_diophantine([2.0, 1.0], [1.0], [1.0, 0.5]),
        lambda: ctl.solve_diophantine([1.0, 0.5], [0.0], [1.0, 0.5]),
        lambda: ctl.solve_diophantine([1.0, np.nan], [1.0], [1.0, 0.5]),
        lambda: ctl.saturate(1.0, 90.0, 0.5),
        lambda: ctl.saturate(1.0, -1.0, 50.0),
        lambda: ctl.saturate(np.nan, 0.5, 90.0),
        lambda: ctl.SelfTuningRegulator(1.2, 0.7, 0.5, 90.0, theta0=[-0.9, 0.05]),
        lambda: ctl.SelfTuningRegulator(0.75, 1.0, 0.5, 90.0, theta0=[-0.9, 0.05]),
        lambda: ctl.SelfTuningRegulator(0.75, 0.7, 90.0, 0.5, theta0=[-0.9, 0.05]),
        lambda: ctl.SelfTuningRegulator(0.75, 0.7, 0.5, 120.0, theta0=[-0.9, 0.05]),
        lambda: ctl.SelfTuningRegulator(0.75, 0.7, 0.5, 90.0, theta0=[-0.9]),
        lambda: ctl.SelfTuningRegulator(
            0.75, 0.7, 0.5, 90.0, theta0=[-0.9, 0.05], observer_pole=1.0
        ),
        lambda: ctl.SelfTuningRegulator(0.75, 0.7, 0.5, 90.0, theta0=[-0.9, 0.05]).step(
            np.nan, 1.0
        ),
        lambda: ctl.SelfTuningRegulator(0.75, 0.7, 0.5, 90.0, theta0=[-0.9, 0.05]).step(
            1.0, 1.0, u_manual=150.0
        ),
    ],
)
def test_bad_input_raises_value_error(call):
    with pytest.raises(ValueError):
        call()


def test_observer_design_singular_theta0_raises_and_later_singularity_keeps_design():
    with pytest.raises(ValueError, match="share a root"):
        ctl.SelfTuningRegulator(0.75, 0.7, 0.5, 90.0, theta0=[0.0, 0.05], observer_pole=0.6)
    str_ = ctl.SelfTuningRegulator(0.75, 0.7, 0.5, 90.0, theta0=[-0.9, 0.05], observer_pole=0.6)
    before = str_.polynomials
    str_.rls.reset(theta0=[0.0, 0.05])  # force a singular estimate, as RLS could reach
    str_._design()
    for p, q in zip(str_.polynomials, before, strict=True):
        np.testing.assert_array_equal(p, q)


PLANTS = [  # (A, B, T) that have a solution, first and second order, plain and observer T
    ([1.0, -0.9], [0.05], [1.0, -0.7]),
    ([1.0, -0.9], [0.05], np.convolve([1.0, -0.7], [1.0, -0.6065])),
    ([1.0, -1.5, 0.7], [0.5, 0.3], [1.0, -0.8, 0.2]),
    # ill-conditioned but solvable (B's root 4e-6 from A's): refused before at c = 1e-6 or
    # 1e6, when the condition number was taken on the unscaled equations
    (np.convolve([1.0, -0.5], [1.0, -0.3]), [1.0, -0.5 + 4e-6], [1.0, -0.7, 0.1]),
]


@pytest.mark.parametrize("c", np.logspace(-6, 6, 13))
def test_solvability_does_not_depend_on_the_units_of_b(c):
    """B times c is the same plant in other units: solved for every c, and the identity
    F A + z^-1 (c B) G = T holds; a true common factor is refused for every c."""
    for a, b, t in PLANTS:
        f, g = ctl.solve_diophantine(a, c * np.asarray(b), t)
        fa = np.convolve(f, a)
        zbg = np.convolve(np.r_[0.0, c * np.asarray(b)], g)
        lhs = np.zeros(max(len(fa), len(zbg), len(t)))
        lhs[: len(fa)] += fa
        lhs[: len(zbg)] += zbg
        scale = np.abs(fa).sum() + np.abs(zbg).sum()  # the terms that cancel
        np.testing.assert_allclose(lhs[: len(t)], t, atol=1e-12 * scale)
        np.testing.assert_allclose(lhs[len(t) :], 0.0, atol=1e-12 * scale)
    a = np.convolve([1.0, -0.5], [1.0, -0.3])  # A and z^-1 B share the root z = 0.5
    with pytest.raises(ValueError, match="share a root"):
        ctl.solve_diophantine(a, c * np.array([1.0, -0.5]), [1.0, -0.7, 0.1])


@pytest.mark.parametrize("c", np.logspace(-6, 6, 13))
def test_compiled_str_design_uses_the_same_solvability_rule(c):
    """The observer design of the STR kernel is solvable for b1 times any c, and refused
    (the last design kept) where A and z^-1 B share the root 0 (a1 = 0), as
    solve_diophantine decides."""
    from molding.algorithms import kernels as SK

    design = np.zeros(3)
    for a1, b1 in ((-0.9, 0.05), (-0.2, 3.0), (0.5, -0.01)):
        assert SK.str_design(a1, c * b1, 0.7, 0.6065, 1e-300, design)
        f, g = ctl.solve_diophantine([1.0, a1], [c * b1], np.convolve([1.0, -0.7], [1.0, -0.6065]))
        np.testing.assert_allclose(design[1:], [g[0], f[1]], rtol=1e-9)
    assert not SK.str_design(0.0, c * 0.05, 0.7, 0.6065, 1e-300, design)
    with pytest.raises(ValueError, match="share a root"):
        ctl.solve_diophantine([1.0, 0.0], [c * 0.05], np.convolve([1.0, -0.7], [1.0, -0.6065]))
