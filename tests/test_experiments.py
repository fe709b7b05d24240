import numpy as np
import pytest

from molding import experiments as ex
from molding.press.machine import load_machine_params
from molding.reporting import plotting


@pytest.fixture(scope="module")
def params():
    return load_machine_params()


def test_square_wave_table1():
    u = ex.square_wave(16, 0.02)
    assert set(u) == {0.5, 70.0}
    assert np.all(u[:4] == 70.0) and np.all(u[4:8] == 0.5) and np.all(u[8:12] == 70.0)
    with pytest.raises(ValueError):
        ex.square_wave(10, 0.1, period=0.16)


def test_packing_fit_recovers_eq33():
    t = np.linspace(0.0, 0.6, 40)
    p = 6.0 + 14.0 * (1 - np.exp(-t / 0.08))
    p_ef, p_pp, tau = ex.packing_fit(t, p)
    assert (p_ef, p_pp, tau) == pytest.approx((6.0, 20.0, 0.08), rel=1e-6)


def test_fit_peak_slope_standard_errors_and_ci():
    rng = np.random.default_rng(0)
    s = rng.uniform(1, 8, 200)
    p = 18.95 + 0.6 * s + rng.normal(0, 0.2, 200)
    fit = ex.fit_peak_slope(s, p)
    (ilo, ihi), (clo, chi) = fit.confidence_interval()
    assert ilo < 18.95 < ihi and clo < 0.6 < chi
    assert 0 < fit.coefficient_se < 0.02 and fit.r2 > 0.9
    with pytest.raises(ValueError):
        ex.fit_peak_slope([1.0, np.nan], [2.0, 3.0])


def test_filling_slope_of_a_synthetic_record(params):
    rec = ex.dynamic_open_loop(seed=0, params=params)
    n = len(rec)
    rec.phase[:] = "holding"
    rec.phase[10:60] = "filling"
    rec.phase[60:] = "packing"
    rec.p = 0.5 + 3.0 * rec.t
    assert ex.filling_slope(rec) == pytest.approx(3.0)
    assert n == 650


def test_static_open_loop_shapes_and_fills(params):
    res = ex.static_open_loop([10.0, 80.0], 2, dt=0.04, params=params)
    assert res.opening.tolist() == [10.0, 10.0, 80.0, 80.0]
    assert res.cycle.tolist() == [0, 1, 2, 3]
    assert np.all(np.isfinite(res.slope)) and np.all(res.slope[2:] > res.slope[:2])
    assert np.all(res.fill_time < 13.0)


def test_closed_loop_cycle_respects_bounds_and_is_deterministic(params):
    kw = dict(
        forgetting=0.75, u_min=0.5, u_max=80.0, slope=5.19, observer_pole=0.6065, params=params
    )
    a = ex.closed_loop_cycle(**kw, duration=3.0)
    b = ex.closed_loop_cycle(**kw, duration=3.0)
    np.testing.assert_array_equal(a.u, b.u)
    act = a.active
    assert act.any() and not act[0]
    assert np.all((a.u[act] >= 0.5) & (a.u[act] <= 80.0))
    assert np.all(a.u[~act] == 10.0)
    assert np.all(np.isfinite(a.theta))
    m = a.metrics
    assert m["n_samples"] > 3 and 0.0 <= m["saturated"] <= 1.0 and m["lag"] >= 0.0


def test_campaign_matches_single_cycles(params):
    theta0 = ex.default_theta0(0, params)
    kw = dict(forgetting=0.75, u_min=0.5, u_max=90.0, slope=3.1, theta0=theta0, duration=2.5)
    camp = ex.closed_loop_campaign(2, seed=0, params=params, **kw)
    single = ex.closed_loop_cycle(**kw, seed=0, cycle=1, params=params)
    np.testing.assert_array_equal(camp["results"][1].u, single.u)
    assert camp["rms_error"].shape == (2,)


def test_identification_campaign_rows(params):
    camp = ex.identification_campaign(1, lambdas=(0.75, 0.99), params=params)
    assert (
        camp["mean"].shape == (4, len(ex.IDENT_KEYS)) == (4, 4 * 2 * 2)
    )  # readings x burn x (V_N, FPE)
    assert [r["model_order"] for r in camp["rows"]] == [1, 1, 2, 2]
    assert np.all(np.isfinite(camp["mean"][:, :2]))


def test_burn_in_scores_drop_the_first_errors(params):
    from molding.algorithms.estimation import fpe, loss_vn

    rec = ex.dynamic_open_loop(seed=0, params=params)
    rows, fits = ex.identification_rows(rec, lambdas=(0.75,), burn_in=ex.BURN_IN)
    for row in rows:
        e = fits[(row["model_order"], 0.75)].prediction_errors
        vn = loss_vn(e[ex.BURN_IN :])
        assert row["vn_apriori_burn"] == pytest.approx(vn, rel=1e-12)
        assert row["fpe_apriori_burn"] == pytest.approx(
            fpe(vn, row["n_params"], len(e) - ex.BURN_IN), rel=1e-12
        )
        assert row["vn_apriori"] == pytest.approx(loss_vn(e), rel=1e-12)
    with pytest.raises(ValueError, match="burn_in"):
        ex.identification_rows(rec, burn_in=-1)


def test_every_reading_of_eq35_scores_its_own_errors(params):
    from molding.algorithms.estimation import loss_vn

    rec = ex.dynamic_open_loop(seed=0, params=params)
    sel = rec.mask("filling")
    y, u = rec.p[sel], rec.u[sel]
    rows, fits = ex.identification_rows(rec, lambdas=(0.9,))
    for row in rows:
        fit = fits[(row["model_order"], 0.9)]
        n0, n = max(fit.na, fit.nb), len(y)  # phi(k) = [-y(k-1) .. -y(k-na), u(k-1) .. u(k-nb)]
        phi = np.column_stack([-y[n0 - i : n - i] for i in range(1, fit.na + 1)]
                              + [u[n0 - j : n - j] for j in range(1, fit.nb + 1)])  # fmt: skip
        target = y[n0:]
        # a-posteriori: each sample predicted by the estimate updated with it
        post = target - np.sum(phi * fit.theta_history, axis=1)
        assert row["vn_aposteriori"] == pytest.approx(loss_vn(post), rel=1e-12)
        # final estimate: one fixed theta_N on the whole record, Ljung's V_N(theta_N)
        final = target - phi @ fit.theta
        assert row["vn_final_estimate"] == pytest.approx(loss_vn(final), rel=1e-12)
        # the estimate that has seen the sample predicts it better than the one before it
        assert row["vn_aposteriori"] < row["vn_apriori"]
    assert set(ex.READINGS) == {"apriori", "aposteriori", "final_estimate", "simulation"}


def test_identification_summary_has_every_reading(params):
    from molding.studies import summaries

    camp = ex.identification_campaign(1, params=params)
    s = summaries.identification_summary(camp)
    for reading in ex.READINGS:
        assert set(s[reading]) == {"first_below_second_all_lambda", "first_grows_with_lambda",
                                   "second_falls_with_lambda", "vn_MPa2"}  # fmt: skip
        vn = np.array(s[reading]["vn_MPa2"], float)
        first, second = vn[:4], vn[4:]
        assert s[reading]["first_grows_with_lambda"] == bool(np.all(np.diff(first) > 0))
        assert s[reading]["first_below_second_all_lambda"] == bool(np.all(first < second))
    table = summaries.table4_side_by_side(camp)
    assert table["final_estimate_vn_MPa2"] == s["final_estimate"]["vn_MPa2"]


def test_write_json_is_deterministic(tmp_path):
    from molding.utils import paths

    paths.set_output(tmp_path)
    try:
        a = plotting.write_json("x.json", {"b": np.float64(1 / 3), "a": [np.nan, 2]}).read_bytes()
        b = plotting.write_json("x.json", {"a": [np.nan, 2], "b": 1 / 3}).read_bytes()
        assert a == b and b"0.333333" in a and b"null" in a
    finally:
        paths.set_output(None)


@pytest.mark.parametrize("experiment", ["CP-1", "CP-2", "CP-3", "CP-4"])
def test_closed_loop_duration_covers_the_fill(params, experiment):
    """Every Table 3 run switches over at least 1 s before CLOSED_LOOP_DURATION ends."""
    for seed in (0, 1, 2):
        for pole in (None, np.exp(-0.5)):
            m = ex.closed_loop_cycle(
                **ex.table3_settings(experiment), observer_pole=pole, seed=seed, params=params
            ).metrics
            assert m["takeover_s"] < m["switchover_s"] <= ex.CLOSED_LOOP_DURATION - 1.0
