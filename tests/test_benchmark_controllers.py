"""The benchmark's controllers and their tuning: the exact box-constrained solve of the MPC,
the controllers on the contract, the guard and log of every tuning run, and a small benchmark
end to end."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear

import molding
from molding.benchmark import (
    POLICY_SEARCH,
    BoundedPI,
    ConstantOpening,
    IterativeLearning,
    LinearPolicy,
    PredictiveController,
    box_quadratic,
    learn_policy,
    run_benchmark,
    split,
    tuning_score,
    zero_phase_lowpass,
)
from molding.benchmark.entries import ENTRIES, REFERENCE_ENTRY
from molding.experiments.closedloop import default_theta0
from molding.testbed import paper_controllers, run_controller

SMALL_DESIGN = {"opening_step": 40.0, "pi_evaluations": 3, "mpc_weights": (1e-3,),
                "ilc_gains": (10.0,), "ilc_cycles": 2, "tuning_cycles": 1}  # fmt: skip
SMALL_SEARCH = {**POLICY_SEARCH, "generations": 2, "population": 3, "elite": 2, "cycles": 1,
                "tasks": ("CP-2",)}  # fmt: skip


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_box_quadratic_is_the_bounded_least_squares_optimum(n):
    rng = np.random.default_rng(n)
    for _ in range(40):
        a, b = rng.normal(size=(3 * n, n)), 3.0 * rng.normal(size=3 * n)
        h, g = a.T @ a + 1e-3 * np.eye(n), a.T @ b
        x = box_quadratic(h, g, -0.5, 0.5)
        aug = np.vstack([a, np.sqrt(1e-3) * np.eye(n)])
        ref = lsq_linear(aug, np.concatenate([b, np.zeros(n)]), bounds=(-0.5, 0.5),
                         method="bvls", tol=1e-14).x  # fmt: skip
        assert np.all((x >= -0.5) & (x <= 0.5))
        np.testing.assert_allclose(x, ref, atol=1e-9)


def test_box_quadratic_returns_the_free_optimum_inside_the_box():
    h, g = np.array([[2.0, 0.5], [0.5, 1.0]]), np.array([0.3, -0.2])
    np.testing.assert_allclose(box_quadratic(h, g, -10.0, 10.0), np.linalg.solve(h, g), atol=1e-14)


def test_predictive_controller_validates_its_parameters():
    th = default_theta0()
    with pytest.raises(ValueError, match="theta0"):
        PredictiveController([1.0])
    with pytest.raises(ValueError, match="moves"):
        PredictiveController(th, moves=5)
    with pytest.raises(ValueError, match="rho"):
        PredictiveController(th, rho=0.0)
    with pytest.raises(ValueError, match="forgetting"):
        PredictiveController(th, forgetting=1.5)


@pytest.mark.parametrize("forgetting", [None, 0.75])
def test_mpc_keeps_its_bounds_and_holds_through_a_dropout(forgetting):
    c = PredictiveController(default_theta0(), forgetting=forgetting)
    roll = run_controller(c, presses="s01", cycles=np.arange(2), scenarios="dropout", task="CP-4")
    closed = roll.obs[..., molding.OBS_FIELDS.index(("closed_loop", *molding.OBS_FIELDS[7][1:]))]
    assert np.all(np.isfinite(roll.output))
    assert np.all(roll.output[closed == 1] <= 80.0) and np.all(roll.output[closed == 1] >= 0.5)
    assert roll.clipped.sum() == 0  # the solve keeps the bounds itself
    assert 0 < c.solves < 2 * roll.task.n_samples
    if forgetting is None:
        np.testing.assert_array_equal(c.theta, default_theta0())
    else:
        assert not np.array_equal(c.theta, default_theta0())  # it adapted


def test_linear_policy_with_pi_weights_is_the_bounded_pi():
    kw = {"presses": ["s01", "s02"], "cycles": [0, 1], "task": "CP-3"}
    a = run_controller(LinearPolicy([2.0, 30.0, 0, 0, 0, 0]), **kw)
    b = run_controller(BoundedPI(2.0, 30.0), **kw)
    np.testing.assert_array_equal(a.u, b.u)
    with pytest.raises(ValueError, match="weights"):
        LinearPolicy([1.0, 2.0])


def test_bounded_pi_does_not_wind_up():
    roll = run_controller(BoundedPI(2.0, 2000.0), presses="reference", cycles=0, task="CP-4")
    pinned = run_controller(ConstantOpening(80.0), presses="reference", cycles=0, task="CP-4")
    assert roll.metrics["rms_error"][0] < pinned.metrics["rms_error"][0]
    with pytest.raises(ValueError, match="ki"):
        BoundedPI(1.0, -1.0)


def test_zero_phase_lowpass():
    x = np.sin(np.linspace(0, 6, 80))
    np.testing.assert_array_equal(zero_phase_lowpass(x, 0.0), x)
    np.testing.assert_allclose(zero_phase_lowpass(np.full(20, 3.0), 0.7), 3.0, rtol=1e-15)
    pulse = np.zeros(41)
    pulse[20] = 1.0
    y = zero_phase_lowpass(pulse, 0.6)
    assert np.argmax(y) == 20 and y[10] > 0 and y[30] > 0  # no lag: spread both ways
    with pytest.raises(ValueError, match="pole"):
        zero_phase_lowpass(x, 1.0)


class _WeakP:
    """A proportional controller too weak to follow the ramp: a large, repeatable error."""

    def reset(self, info):
        self.u0 = info["u_start"]

    def step(self, obs):
        return self.u0 + 1.0 * (obs[molding.testbed.contract.R] - obs[molding.testbed.contract.P])


def test_ilc_learns_the_repeatable_error_over_consecutive_cycles():
    kw = {"presses": "reference", "cycles": np.arange(8), "task": "CP-2"}
    alone = run_controller(_WeakP(), **kw).metrics["rms_error"]
    ilc = IterativeLearning(_WeakP(), 5.0)
    rms = run_controller(ilc, **kw).metrics["rms_error"]
    assert rms[0] == alone[0]  # the first cycle has nothing learnt yet
    assert rms[-3:].mean() < 0.5 * alone[-3:].mean()
    assert np.any(ilc.profile != 0.0)


def test_ilc_with_no_gain_is_its_feedback_alone():
    pi = paper_controllers("CP-2")["PI (fixed gains)"]
    kw = {"presses": "s03", "cycles": np.arange(3), "scenarios": "spikes", "drawn": True}
    a = run_controller(IterativeLearning(pi(), 0.0), **kw)
    np.testing.assert_array_equal(a.u, run_controller(pi(), **kw).u)


def test_tuning_runs_are_guarded_and_logged():
    log = []
    score = tuning_score(lambda: ConstantOpening(20.0), "CP-2", n_cycles=1, log=log)
    assert np.isfinite(score)
    assert log == [{"presses": split()["tuning"], "cycles": [10000, 10000]}]
    assert not set(log[0]["presses"]) & set(split()["evaluation"])


def test_policy_search_is_seeded_and_logs_tuning_cycles():
    a = learn_policy(np.random.default_rng(3), SMALL_SEARCH, log=(log := []))
    b = learn_policy(np.random.default_rng(3), SMALL_SEARCH)
    assert a == b and len(a["curve"]) == 2 and a["evaluations"] == 8
    assert all(r["cycles"][0] >= molding.TUNING_FIRST_CYCLE for r in log)


@pytest.fixture(scope="module")
def small():
    return run_benchmark(n_cycles=2, design_budget=SMALL_DESIGN, policy_search=SMALL_SEARCH,
                         tasks=["CP-2"], scenarios=["none", "stuck_valve"])  # fmt: skip


def test_a_small_benchmark_has_every_entry_and_its_pairs(small):
    cells = {(c["entry"], c["scenario"]) for c in small["cells"]}
    assert cells == {(e, s) for e, _ in ENTRIES for s in ("none", "stuck_valve")}
    ref = next(c for c in small["cells"] if c["entry"] == REFERENCE_ENTRY)
    assert all(d["difference"] == 0.0 for d in ref["vs_reference"].values())
    assert all(d["pairs"] == 14 for k, d in ref["vs_reference"].items() if k != "peak_sd")
    assert len(small["ilc_curve"]["CP-2"]["ILC + fixed PI"]) == 2
    touched = small["tuning_touched"]
    assert not set(touched["presses"]) & set(split()["evaluation"])
    assert touched["first_cycle"] >= molding.TUNING_FIRST_CYCLE


def test_a_benchmark_does_not_depend_on_how_its_work_is_spread(small):
    from concurrent.futures import ThreadPoolExecutor

    def threads(fn, args):
        with ThreadPoolExecutor(2) as pool:
            return list(pool.map(lambda a: fn(*a), args))

    again = run_benchmark(n_cycles=2, design_budget=SMALL_DESIGN, policy_search=SMALL_SEARCH,
                          tasks=["CP-2"], scenarios=["none", "stuck_valve"], map_=threads)  # fmt: skip
    assert again == small
