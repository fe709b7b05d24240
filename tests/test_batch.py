"""The batch engine replays the one-at-a-time closed loop exactly."""

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from molding import experiments as ex
from molding.algorithms.controllers import (
    SelfTuningRegulator,
    pole_from_time_constant,
    solve_diophantine,
)
from molding.algorithms.estimation import RecursiveLeastSquares
from molding.experiments import batch

ALPHA = pole_from_time_constant(0.04, 0.02)


@pytest.fixture(scope="module")
def theta0():
    return ex.default_theta0(0)


CASES = [  # (experiment, observer pole, cycle)
    ("CP-1", None, 0),
    ("CP-2", ALPHA, 3),
    ("CP-3", None, 7),
    ("CP-4", ALPHA, 11),
    ("CP-2", None, 40),
]


@pytest.fixture(scope="module")
def batched(theta0):
    s = [ex.table3_settings(e) for e, _, _ in CASES]
    return batch.run_closed_loop_batch(
        len(CASES),
        forgetting=[x["forgetting"] for x in s],
        t1=0.7,
        u_min=[x["u_min"] for x in s],
        u_max=[x["u_max"] for x in s],
        slope=[x["slope"] for x in s],
        observer_pole=[np.nan if a is None else a for _, a, _ in CASES],
        cycles=[c for _, _, c in CASES],
        theta0=theta0,
        duration=13.0,
        progress=False,
    )


@pytest.mark.parametrize(
    "i", range(len(CASES)), ids=[f"{e}-{a is not None}-{c}" for e, a, c in CASES]
)
def test_cycle_i_matches_the_one_at_a_time_run(batched, theta0, i):
    exp, pole, cycle = CASES[i]
    ref = ex.closed_loop_cycle(
        **ex.table3_settings(exp), observer_pole=pole, cycle=cycle, theta0=theta0, duration=13.0
    )
    for name, a, b in [
        ("p", ref.y, batched.p[i]),
        ("u", ref.u, batched.u[i]),
        ("r", ref.r, batched.r[i]),
        ("v", ref.v, batched.v[i]),
        ("theta", ref.theta, batched.theta[i]),
        ("p_true", ref.record.p_true, batched.p_true[i]),
        ("p_end", ref.record.p, batched.p_end[i]),
    ]:
        np.testing.assert_array_equal(b, a, err_msg=name)  # the same compiled cycle
    np.testing.assert_array_equal(batched.active[i], ref.active)
    res = batched.result(i)
    np.testing.assert_array_equal(res.phase, ref.phase)
    for key in batch.METRICS:
        np.testing.assert_array_equal(batched.metrics[key][i], ref.metrics[key], err_msg=key)


def test_grid_broadcasting_and_shapes(theta0):
    b = batch.run_closed_loop_batch(
        6, [0.75, 0.95] * 3, np.repeat([0.6, 0.7, 0.8], 2), 0.5, 90.0, 3.1,
        duration=2.0, theta0=theta0, metrics=False, progress=False,
    )  # fmt: skip
    assert b.p.shape == b.u.shape == b.r.shape == (6, 100) and b.theta.shape == (6, 100, 2)
    assert b.metrics == {} and b.settings["t1"].tolist() == [0.6, 0.6, 0.7, 0.7, 0.8, 0.8]
    assert np.all(np.isnan(b.settings["observer_pole"]))
    act = b.active
    assert np.all((b.u[act] >= 0.5) & (b.u[act] <= 90.0))


@pytest.mark.parametrize(
    "kw, exc, match",
    [
        ({"forgetting": [0.75, 1.5]}, ValueError, r"forgetting must be in \(0.0, 1.0\]"),
        ({"t1": 1.0}, ValueError, r"t1 must be in \[0.0, 1.0\)"),
        ({"observer_pole": [0.6, 1.2]}, ValueError, r"observer_pole must be in \[0.0, 1.0\)"),
        ({"u_min": 95.0}, ValueError, "u_min must be < u_max"),
        ({"slope": [3.1, -1.0]}, ValueError, "slope must be > 0"),
        ({"cycles": [0, -1]}, ValueError, "cycles must be 2 integers >= 0"),
        ({"forgetting": [0.75, 0.9, 0.95]}, ValueError, "broadcast"),
    ],
)
def test_bad_batch_arguments(kw, exc, match):
    args = dict(n_cycles=2, forgetting=0.75, t1=0.7, u_min=0.5, u_max=90.0, slope=3.1)
    args.update(kw)
    with pytest.raises(exc, match=match):
        batch.run_closed_loop_batch(**args, duration=1.0, theta0=[-0.9, 0.05], progress=False)


def test_pure_python_batch_path_gives_the_same_cycle(tmp_path):
    code = (
        "import sys, numpy as np; from molding.experiments import batch; from molding.utils import jit as _jit;"
        "b = batch.run_closed_loop_batch(1, 0.75, 0.7, 0.5, 80.0, 5.19, observer_pole=0.6,"
        " cycles=[2], duration=2.5, theta0=[-0.88, 0.14], metrics=False, progress=False);"
        "np.savez(sys.argv[1], p=b.p, u=b.u, th=b.theta, numba=_jit.HAVE_NUMBA)"
    )
    out = {}
    for flag in ("0", "1"):
        path = tmp_path / f"b{flag}.npz"
        subprocess.run(
            [sys.executable, "-c", code, str(path)],
            check=True,
            env=dict(os.environ, MOLDING_NUMBA=flag),
        )
        out[flag] = np.load(path)
    assert not out["0"]["numba"] and out["1"]["numba"]
    for key in ("p", "u", "th"):
        np.testing.assert_allclose(out["1"][key], out["0"][key], rtol=0, atol=1e-9)


def test_every_engine_shares_one_compiled_cycle():
    """The batch, closed_loop_cycle, a supervised fault cycle and a fixed RST controller run
    one compiled specialization of the cycle: a second one would cost a fresh clone another
    cold compile of the whole loop (about half a minute)."""
    code = (
        "import numpy as np; from molding import experiments as E; from molding.experiments import batch, compiled;"
        "from molding.algorithms.rst import RSTController, pi_design;"
        "from molding.algorithms.supervision import Thresholds; from molding.studies import reliability as R;"
        "batch.run_closed_loop_batch(3, 0.75, 0.7, 0.5, 90.0, 3.1, duration=0.5, progress=False);"
        "E.closed_loop_cycle(**E.table3_settings('CP-2'), duration=0.5);"
        "th = E.default_theta0(0);"
        "R.fault_cycle('spikes', 0.6, 0, 0, th, duration=2.0, thresholds=Thresholds());"
        "d = pi_design(th[0], th[1], 0.02, 0.7);"
        "E.closed_loop_cycle(**E.table3_settings('CP-2'), duration=0.5,"
        " controller=RSTController(d['f'], d['g'], d['h'], 0.5, 90.0));"
        "print(len(compiled.fault_cycle.signatures), len(compiled.run_cycles.signatures))"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    assert out.stdout.split() == ["1", "1"], out.stdout


# -- the scalar kernels equal the general algorithms ---------------------------------------------


@pytest.mark.parametrize("lam", [0.5, 0.75, 0.95, 1.0])
def test_rls_fast_path_equals_the_general_update(lam):
    rng = np.random.default_rng(1)
    fast = RecursiveLeastSquares(2, forgetting=lam, p0=100.0)
    general = RecursiveLeastSquares(2, forgetting=lam, p0=100.0, dead_zone=0.0)  # numpy path
    assert not fast.safeguarded and general.safeguarded
    for _ in range(2000):
        phi = rng.uniform(-30, 70, 2) * (rng.random() < 0.7)  # with unexcited stretches
        y = phi @ [-0.9, 0.1] + 0.05 * rng.standard_normal()
        assert fast.update(phi, y) == pytest.approx(general.update(phi, y), rel=1e-9, abs=1e-12)
    np.testing.assert_allclose(fast.theta, general.theta, rtol=1e-9)
    np.testing.assert_allclose(fast.P, general.P, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("a1, b1", [(-0.9, 0.05), (-1.7, 0.3), (0.4, -0.02), (3.0, 8.0)])
def test_closed_form_observer_design_equals_the_diophantine_solver(a1, b1):
    str_ = SelfTuningRegulator(0.75, 0.7, 0.5, 90.0, theta0=[a1, b1], observer_pole=ALPHA)
    f, g, h = str_.polynomials
    f_ref, g_ref = solve_diophantine([1.0, a1], [b1], np.convolve([1.0, -0.7], [1.0, -ALPHA]))
    np.testing.assert_allclose(f, f_ref, rtol=1e-12)
    np.testing.assert_allclose(g, g_ref, rtol=1e-12)
    np.testing.assert_allclose(h, (1 - 0.7) / b1 * np.array([1.0, -ALPHA]), rtol=1e-12)
    plain = SelfTuningRegulator(0.75, 0.7, 0.5, 90.0, theta0=[a1, b1])
    assert plain.polynomials[1][0] == pytest.approx(-(0.7 + a1) / b1, rel=1e-12)
    assert math.isclose(plain.polynomials[2][0], 0.3 / b1, rel_tol=1e-12)


def test_singular_theta0_for_the_observer_form_is_rejected():
    with pytest.raises(ValueError, match="theta0 gives a singular observer design"):
        SelfTuningRegulator(0.75, 0.7, 0.5, 90.0, theta0=[0.0, 0.05], observer_pole=ALPHA)


def test_progress_bars_are_quiet_when_not_a_terminal():
    assert batch.progress_bar(False, 10, "x") is None
    bar = batch.progress_bar(None, 10, "x")  # pytest captures stderr: not a terminal
    assert bar.disable
    bar.close()
