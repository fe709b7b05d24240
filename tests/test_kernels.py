"""The compiled sums equal numpy's to the last bit, so compiled metrics change no result."""

import numpy as np
import pytest

from molding import _kernels as SK
from molding import batch
from molding import experiments as ex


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
