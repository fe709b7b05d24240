"""The compiled sums equal numpy's to the last bit, so compiled metrics change no result;
the compiled eq 33 search is scipy's step for step."""

import numpy as np
import pytest

from molding import experiments as ex
from molding.experiments import batch, openloop
from molding.experiments import kernels as SK


def lengths():
    return [*range(0, 300), 383, 384, 385, 511, 512, 513, 650, 1000, 1024, 1025, 4099, 20000]


@pytest.mark.parametrize("fn", ["compiled", "python"])
def test_pairwise_sum_is_numpys_sum(fn):
    rng = np.random.default_rng(7)
    f = SK.pairwise_sum if fn == "compiled" else SK.pairwise_sum.py_func
    for n in lengths():
        if fn == "python" and n > 1100:
            continue
        for _ in range(3):
            # magnitudes over ten decades and both signs: any other order rounds differently
            a = rng.standard_normal(n + 5) * 10.0 ** rng.uniform(-5, 5, n + 5)
            for lo in (0, 3):
                assert f(a, lo, n) == np.add.reduce(a[lo : lo + n]), (n, lo)
    a = np.array([1.0, np.nan, 2.0] * 50)
    assert np.isnan(SK.pairwise_sum(a, 0, a.size))


def reference_metrics(res, max_lag=0.5):
    """The tracking metrics' sample loops written with numpy (the definition)."""
    sel = res.active & (res.phase == "filling")
    n, dt, s = int(sel.sum()), res.record.dt, res.settings
    rms_error = float(np.sqrt(np.mean((res.y[sel] - res.r[sel]) ** 2)))
    idx = np.flatnonzero(sel)
    best, best_rms = 0, np.inf
    for shift in range(int(round(max_lag / dt)) + 1):
        j = idx - shift
        ok = (j >= 0) & res.active[np.clip(j, 0, None)]
        if ok.sum() < 3:
            break
        rms = np.sqrt(np.mean((res.y[idx[ok]] - res.r[j[ok]]) ** 2))
        if rms < best_rms:
            best, best_rms = shift, rms
    vv = res.v[sel]
    return {
        "rms_error": rms_error,
        "lag": best * dt,
        "saturated": float(np.mean((vv > s["u_max"]) | (vv < s["u_min"]))),
        "u_tv": float(np.sum(np.abs(np.diff(res.u[sel]))) / (n * dt)),
    }


def same(a, b):
    return a == b or (np.isnan(a) and np.isnan(b))


def test_tracking_metrics_equal_the_numpy_definition():
    # tunings from a quiet loop to one pinned at a low valve bound (saturated samples)
    b = batch.run_closed_loop_batch(
        6, forgetting=[0.75, 0.99, 0.6, 0.95, 0.75, 0.85], t1=[0.7, 0.5, 0.88, 0.6, 0.7, 0.75],
        u_min=0.5, u_max=[90.0, 90.0, 20.0, 30.0, 90.0, 40.0],
        slope=[3.1, 5.19, 1.74, 5.19, 3.1, 4.0], observer_pole=[np.nan, 0.6, np.nan, 0.6, 0.3, np.nan],
        duration=ex.CLOSED_LOOP_DURATION, metrics=False, progress=False,
    )  # fmt: skip
    saturated = 0
    for i in range(len(b)):
        res = b.result(i)
        got, want = ex.tracking_metrics(res), reference_metrics(res)
        for key, value in want.items():
            assert got[key] == value, (i, key, got[key], value)
        saturated += got["saturated"] > 0
    assert saturated >= 1  # the bound comparison was exercised
    # a reading that drops out (NaN) inside the window spreads as numpy's mean spreads it
    res = b.result(0)
    res.y[np.flatnonzero(res.active & (res.phase == "filling"))[5]] = np.nan
    got, want = ex.tracking_metrics(res), reference_metrics(res)
    assert all(same(got[k], v) for k, v in want.items()), (got, want)
    assert np.isnan(got["rms_error"])


@pytest.fixture(scope="module")
def staircase():
    return ex.static_open_loop(ex.TEXT_OPENINGS, 3, dt=0.04, seed=1)


def _windows(res):
    for rec in res.records:
        win = openloop._packing_window(rec)
        if win is not None:
            yield rec.t[win] - rec.t[win][0], np.ascontiguousarray(rec.p[win])


def _compiled_cost(log_tau, t, p, g, coef):
    return SK.eq33_cost(t, p, log_tau, g, coef)


def _numpy_eq33(log_tau, t, p):
    """The eq 33 cost and (p_ef, p_pp) as numpy computes them."""
    g = -np.expm1(-t / np.exp(log_tau))
    x = np.column_stack([1.0 - g, g])
    coef = np.linalg.solve(x.T @ x, x.T @ p)
    return float(np.sum((x @ coef - p) ** 2)), coef


def test_eq33_search_is_scipys_bounded_brent_step_for_step(staircase):
    """On the same cost, the compiled search visits what scipy's visits and stops where it
    stops, to the last bit (its flag included)."""
    import math

    from scipy import optimize

    n = 0
    for t, p in _windows(staircase):
        g, coef, out = np.empty(len(t)), np.empty(2), np.empty(4)
        lo, hi = math.log(1e-4), math.log(100 * max(t[-1], 1e-6))
        for maxfun in (500, 7):  # converged, and cut off (flag 1)
            ref = optimize.minimize_scalar(
                _compiled_cost, bounds=(lo, hi), args=(t, p, g, coef), method="bounded",
                options={"xatol": 1e-10, "maxiter": maxfun},
            )  # fmt: skip
            assert SK.eq33_fit(t, p, lo, hi, 1e-10, maxfun, out) == ref.status
            assert out[2] == math.exp(ref.x) and out[3] == ref.fun
        n += 1
    assert n == len(staircase.records)


def test_eq33_fit_and_slope_agree_with_numpys_least_squares(staircase):
    """Against the numpy formulation they replaced (BLAS dot products, numpy's expm1,
    np.polyfit): tau_p to 1e-6 (the minimum of a flat cost is located to about the square
    root of the rounding of the cost) and p_ef, p_pp with it, the slope to 1e-12."""
    from scipy import optimize

    for t, p in _windows(staircase):
        res = optimize.minimize_scalar(
            lambda z, t, p: _numpy_eq33(z, t, p)[0], bounds=(np.log(1e-4), np.log(100 * t[-1])),
            args=(t, p), method="bounded", options={"xatol": 1e-10},
        )  # fmt: skip
        p_ef, p_pp, tau = ex.packing_fit(t, p)
        np.testing.assert_allclose(tau, np.exp(res.x), rtol=1e-6)
        np.testing.assert_allclose([p_ef, p_pp], _numpy_eq33(res.x, t, p)[1], rtol=1e-6)
    for rec in staircase.records:
        i0, i1 = ex.phase_start(rec, "filling"), ex.phase_start(rec, "packing")
        k = np.arange(len(rec)) - i0
        sel = (k >= 0.2 * (i1 - i0) - 1e-9) & (k <= 0.9 * (i1 - i0) + 1e-9)
        np.testing.assert_allclose(
            ex.filling_slope(rec), np.polyfit(rec.t[sel], rec.p[sel], 1)[0], rtol=1e-12
        )


def test_eq33_fit_reports_a_fit_that_fails():
    t = np.linspace(0.0, 0.2, 6)
    with pytest.raises(ValueError, match="eq 33 fit did not converge: NaN result"):
        ex.packing_fit(t, np.full(6, np.nan))
