"""The testbed: the contract, the batch stepper, the Gymnasium environments and the
python-control systems give the cycles of the compiled closed loop."""

from __future__ import annotations

import math
import subprocess
import sys

import control as ct
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from molding.algorithms.rst import RSTController, pi_design
from molding.algorithms.supervision import MONITOR, Supervisor
from molding.experiments import closed_loop_cycle, compiled, default_theta0, str_controller
from molding.experiments.settings import table3_settings
from molding.press.machine import admissible_presses, load_machine_params
from molding.press.scenarios import SCENARIOS, make_faults
from molding.testbed import (
    ENV_ID,
    OBS_FIELDS,
    CavityPressureEnv,
    CavityPressureVectorEnv,
    ControllerAdapter,
    PressBatch,
    make_task,
    observation_bounds,
    press_feedback,
    press_iosystem,
    run_controller,
    str_iosystem,
)
from molding.testbed import contract as C
from molding.testbed.reference import ExamplePI

CP2 = table3_settings("CP-2")
THETA0 = default_theta0()
OBSERVER = math.exp(-0.5)


def _str(pole=None):
    return str_controller(CP2["forgetting"], CP2["u_min"], CP2["u_max"], observer_pole=pole,
                          theta0=THETA0)  # fmt: skip


def _pi():
    d = pi_design(THETA0[0], THETA0[1], 0.02, 0.7)
    return RSTController(d["f"], d["g"], d["h"], CP2["u_min"], CP2["u_max"])


class NumpyPI(ExamplePI):
    """The package's example PI (batch form), named as the tests name it."""

    name = "numpy PI"


class OnePI(ExamplePI):
    """The same PI in the single form."""

    batch = False


def _same(roll, res, i=0):
    """The contract's cycle ``i`` equals a ClosedLoopResult to the bit."""
    assert np.array_equal(roll.u[i], res.u)
    assert np.array_equal(roll.obs[i, :, C.P][np.isfinite(res.y)], res.y[np.isfinite(res.y)])
    assert np.array_equal(roll.r[i][res.active], res.r[res.active])
    assert np.array_equal(roll.p_true[i, 1:], res.record.p_true[:-1])
    assert np.array_equal(roll.closed_loop[i], res.active)


@pytest.mark.parametrize("pole", [None, OBSERVER])
def test_the_str_through_the_contract_is_closed_loop_cycle_to_the_bit(pole):
    ref = closed_loop_cycle(**CP2, observer_pole=pole, seed=0, cycle=3, theta0=THETA0)
    roll = run_controller(ControllerAdapter(_str(pole)), seeds=0, cycles=3)
    _same(roll, ref)
    assert roll.metrics["clipped"][0] == 0


def test_the_str_on_another_press_and_seed_is_closed_loop_cycle():
    name, params = admissible_presses()[-1]  # a second-order valve
    ref = closed_loop_cycle(**CP2, seed=2, cycle=7, theta0=THETA0, params=params)
    roll = run_controller(ControllerAdapter(_str()), presses=name, seeds=2, cycles=7)
    _same(roll, ref)
    assert roll.press == [name]


@pytest.mark.parametrize("scenario", [s for s in SCENARIOS if s != "none"])
def test_a_supervised_str_through_the_contract_equals_the_compiled_fault_cycle(scenario):
    params = load_machine_params()
    sup = Supervisor(_str(), MONITOR)
    res = compiled.run(make_faults(scenario), CP2, None, 0, 1, THETA0, params, 5.0, sup)
    roll = run_controller(ControllerAdapter(Supervisor(_str(), MONITOR)), cycles=1,
                          scenarios=scenario)  # fmt: skip
    _same(roll, res)
    assert np.isfinite(roll.obs).all()


def test_the_pi_rst_controller_through_the_contract_equals_the_compiled_cycle():
    res = compiled.run(make_faults("stuck_valve"), CP2, None, 0, 4, THETA0,
                       load_machine_params(), 5.0, controller=_pi())  # fmt: skip
    roll = run_controller(ControllerAdapter(_pi()), cycles=4, scenarios="stuck_valve")
    _same(roll, res)


def test_closed_loop_cycle_still_takes_an_imitating_controller():
    res = closed_loop_cycle(**CP2, controller=_pi())
    assert res.engine != "compiled" and np.isfinite(res.u).all()


def test_a_batch_of_mixed_cycles_equals_each_cycle_alone():
    names = ["reference", admissible_presses()[0][0], "reference", admissible_presses()[-1][0]]
    seeds, cycles = [0, 1, 2, 0], [5, 0, 9, 3]
    scenarios = ["none", "dropout", "spikes", "viscosity_jump"]
    roll = run_controller(NumpyPI(), names, seeds, cycles, scenarios)
    for i in range(4):
        one = run_controller(OnePI(), names[i], seeds[i], cycles[i], scenarios[i])
        assert np.array_equal(roll.obs[i], one.obs[0])
        assert np.array_equal(roll.u[i], one.u[0])
        assert np.array_equal(roll.p_true[i], one.p_true[0])


def test_observations_are_finite_and_inside_their_bounds_under_a_dropout():
    roll = run_controller(NumpyPI(), cycles=[0, 1], scenarios="dropout")
    low, high = observation_bounds(make_task())
    assert np.isfinite(roll.obs).all()
    assert ((roll.obs >= low) & (roll.obs <= high)).all()
    t = roll.t
    lost = roll.obs[0, :, C.P_VALID] == 0.0
    assert lost.any() and (t[lost] >= 1.0 - 1e-9).all() and (t[lost] < 1.4 + 1e-9).all()
    held = np.flatnonzero(lost)
    assert (roll.obs[0, held, C.P] == roll.obs[0, held[0] - 1, C.P]).all()  # the last valid
    assert roll.obs[0, 0, C.P_N_VALID] == 0.0 and roll.obs[0, 1, C.P_N_VALID] == 1.0


def test_before_take_over_the_valve_is_held_and_outside_the_bounds_it_is_clipped():
    class Wide:
        def reset(self, info):
            pass

        def step(self, obs):
            return 150.0 if obs[C.T] < 1.0 else -5.0

    roll = run_controller(Wide())
    closed = roll.closed_loop[0]
    assert (roll.u[0][~closed] == make_task().u_start).all()
    assert set(roll.u[0][closed]) == {make_task().u_max, make_task().u_min}
    assert roll.metrics["clipped"][0] == closed.sum()
    assert (roll.output[0] != roll.u[0]).sum() == len(roll.u[0])  # held, then clipped


@pytest.mark.parametrize(
    ("out", "match"),
    [(math.nan, "returned nan at sample 0"), (math.inf, "returned inf at sample 0"),
     ([1.0, 2.0], r"returned shape \(2,\) at sample 0")],
)  # fmt: skip
def test_a_controller_that_breaks_the_contract_is_named(out, match):
    class Broken:
        name = "broken"

        def reset(self, info):
            pass

        def step(self, obs):
            return out

    with pytest.raises(ValueError, match=f"controller 'broken' {match}"):
        run_controller(Broken())


def test_a_batch_controller_of_the_wrong_shape_is_named():
    class Short(NumpyPI):
        def step(self, obs):
            return super().step(obs)[:-1]

    with pytest.raises(
        ValueError, match=r"'numpy PI' returned shape \(2,\) at sample 0, expected \(3,\)"
    ):
        run_controller(Short(), cycles=[0, 1, 2])


def test_info_carries_the_task_and_the_press_identity_not_its_parameters():
    seen = {}

    class Spy(OnePI):
        def reset(self, info):
            seen.update(info)
            super().reset(info)

    run_controller(Spy(), presses="s01", cycles=2)
    assert seen["press"] == "s01" and len(seen["press_sha256"]) == 64 and seen["cycle"] == 2
    assert (seen["u_min"], seen["u_max"], seen["slope"]) == (
        CP2["u_min"],
        CP2["u_max"],
        CP2["slope"],
    )
    assert seen["dt"] == 0.02 and seen["n_samples"] == 250
    assert not any(isinstance(val, type(load_machine_params())) for val in seen.values())
    assert [name for name, _, _ in OBS_FIELDS][C.U_LAST] == "u_last"


def test_the_environment_passes_gymnasiums_checker_and_is_registered():
    check_env(CavityPressureEnv(), skip_render_check=True)
    spec = gym.spec(ENV_ID)
    assert spec.vector_entry_point.endswith(":CavityPressureVectorEnv")
    env = gym.make(ENV_ID)
    assert isinstance(env.unwrapped, CavityPressureEnv)


def test_an_episode_is_a_cycle_and_its_return_is_the_fault_tables_rms():
    env = CavityPressureEnv()
    obs, info = env.reset(seed=0)
    pi, total, n = OnePI(), 0.0, 0
    pi.reset(info)
    while True:
        obs, reward, terminated, truncated, _ = env.step(np.array([pi.step(obs)]))
        total, n = total + reward, n + 1
        assert not truncated
        if terminated:
            break
    assert n == 250
    roll = run_controller(OnePI())
    scored = int(roll.scored[0].sum())
    assert total == pytest.approx(-scored * roll.metrics["rms_error"][0] ** 2, rel=1e-12)


def test_consecutive_resets_run_consecutive_cycles_and_a_seed_restarts():
    env = CavityPressureEnv()
    first = [env.reset(seed=4)[1]["cycle"], env.reset()[1]["cycle"], env.reset()[1]["cycle"]]
    assert first == [0, 1, 2]
    o_a = env.reset(seed=4, options={"cycle": 2})[0]
    o_b = PressBatch(None, 4, 2).obs[0]
    assert np.array_equal(o_a, o_b)
    with pytest.raises(ValueError, match="options must be among"):
        env.reset(options={"pres": "s01"})


def test_the_peak_reward_comes_at_the_end():
    env = CavityPressureEnv(reward="peak")
    env.reset(seed=0)
    rewards = [env.step(np.array([30.0]))[1] for _ in range(250)]
    assert all(r == 0.0 for r in rewards[:-1]) and rewards[-1] < 0.0


def test_the_native_vector_env_equals_single_envs_step_by_step_with_autoreset():
    n = 3
    kw = {"scenario": "spikes", "drawn": True}  # each cycle its own spike onset and size
    native = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    sync = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="sync", **kw)
    assert isinstance(native.unwrapped, CavityPressureVectorEnv)
    assert native.metadata["autoreset_mode"] == sync.metadata["autoreset_mode"]
    a, b = native.reset(seed=7)[0], sync.reset(seed=7)[0]
    assert np.array_equal(a, b)
    rng = np.random.default_rng(0)
    for _ in range(2 * 251 + 3):  # two episodes, the autoreset steps and into the third
        act = rng.uniform(0.0, 100.0, size=(n, 1))
        for x, y in zip(native.step(act)[:4], sync.step(act)[:4], strict=True):
            assert np.array_equal(x, y)


def test_the_press_and_a_python_control_pi_equal_that_pi_through_the_contract():
    press = press_iosystem()
    kp, ki, dt = 2.0, 20.0, press.dt
    pi = ct.tf([kp + ki * dt, -kp], [1.0, -1.0], dt)
    loop = press_feedback(pi, press)
    n = press.info["n_samples"]
    resp = ct.input_output_response(loop, np.arange(n) * dt, U=np.zeros((0, n)), X0=loop.x0)

    class SamePI:  # the state-space realisation python-control simulates, on the contract
        def reset(self, info):
            self.x = 0.0

        def step(self, obs):
            e = obs[C.R] - obs[C.P]
            u = 10.0 + (0.4 * self.x + 2.4 * e)
            self.x = self.x + e
            return u

    roll = run_controller(SamePI())
    assert np.allclose(resp.outputs[-1], roll.output[0], rtol=0, atol=1e-9)
    assert np.allclose(resp.outputs[list(loop.output_labels).index("p")], roll.obs[0, :, C.P],
                       rtol=0, atol=1e-9)  # fmt: skip


def test_the_str_as_a_python_control_system_is_closed_loop_cycle_to_the_bit():
    ref = closed_loop_cycle(**CP2, seed=0, cycle=0, theta0=THETA0)
    press, regulator = press_iosystem(), str_iosystem(_str())
    loop = ct.interconnect([press, regulator], inputs=[], outputs=["u"], check_unused=False)
    n = press.info["n_samples"]
    resp = ct.input_output_response(loop, np.arange(n) * press.dt, U=np.zeros((0, n)),
                                    X0=np.concatenate([press.x0, regulator.x0]), return_x=True)  # fmt: skip
    assert np.array_equal(np.asarray(resp.outputs).reshape(-1), ref.u)
    theta = resp.states[len(press.x0) : len(press.x0) + 2]
    assert np.array_equal(theta[:, 1:].T, ref.theta[:-1])


def test_a_continuous_time_controller_is_refused_with_the_way_to_discretise_it():
    with pytest.raises(ValueError, match=r"discrete-time .*does not mix timebases.*sample\(0.02"):
        press_feedback(ct.tf([2.0, 20.0], [1.0, 0.0]))
    press = press_iosystem()
    n = press.info["n_samples"]
    with pytest.raises(ValueError, match="runs its task's 250 samples"):
        ct.input_output_response(press, np.arange(n + 2) * press.dt, U=np.full(n + 2, 30.0),
                                 X0=press.x0)  # fmt: skip


def test_without_gymnasium_the_environment_names_the_extra():
    code = (
        "import sys; sys.modules['gymnasium'] = None\n"
        "import molding\n"
        "try:\n    molding.CavityPressureEnv\nexcept ImportError as e:\n    print(e)\n"
        "print(molding.run_controller.__name__)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "pip install 'molding[gym]'" in out.stdout and "run_controller" in out.stdout


def test_bad_tasks_and_environments_are_refused():
    with pytest.raises(ValueError, match="u_min must be < u_max"):
        make_task(u_min=50.0, u_max=40.0)
    with pytest.raises(ValueError, match="task changes must be fields of Task"):
        make_task(slop=3.0)
    with pytest.raises(ValueError, match="reward must be one of"):
        CavityPressureEnv(reward="fast")
    with pytest.raises(ValueError, match="press must be 'reference' or one of"):
        PressBatch("nope")
    with pytest.raises(ValueError, match="must have one length"):
        PressBatch(None, [0, 1], [0, 1, 2])
    batch = PressBatch(None, 0, [0, 1])
    with pytest.raises(
        ValueError, match=r"u must be 2 finite openings \(%\) at sample 0, got shape \(3,\)"
    ):
        batch.step([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="at sample 0, got nan"):
        batch.step([1.0, math.nan])


def test_threads_and_prefetched_autoresets_change_no_number(monkeypatch):
    from molding.testbed import stepper

    def run(n_rows):
        monkeypatch.setattr(stepper, "ROWS_PER_THREAD", n_rows)
        env = CavityPressureVectorEnv(512, scenario="gate_jump", drawn=True)
        obs = [env.reset(seed=3)[0]]
        act = np.linspace(0.0, 100.0, 512)[:, None]
        obs += [env.step(act)[0] for _ in range(2 * 251 + 2)]
        return np.array(obs)

    if stepper.threads() < 2:
        pytest.skip("one core: the stepper runs no thread")
    threaded, alone = run(256), run(10**6)  # two threads and the next cycles prepared ahead
    assert np.array_equal(threaded, alone)


def test_the_ids_version_follows_what_an_episode_is():
    from molding.testbed import envs

    assert envs.episode_inputs_sha256() == envs.EPISODE_INPUTS, (
        "the presses, tasks, scenarios or observation of an episode changed: move "
        f"{ENV_ID}'s version on and set EPISODE_INPUTS to the new hash"
    )
    assert ENV_ID.endswith("-v0")


@pytest.mark.parametrize("scenario", ["drift", "viscosity_jump"])
def test_a_drawn_fault_through_the_contract_equals_the_compiled_cycle_of_those_faults(scenario):
    from molding.press.scenarios import draw_faults

    faults = draw_faults(scenario, np.random.default_rng([0, 5, 3]))
    res = compiled.run(faults, CP2, None, 0, 5, THETA0, load_machine_params(), 5.0)
    roll = run_controller(ControllerAdapter(_str()), cycles=5, scenarios=scenario, drawn=True)
    _same(roll, res)
    fixed = run_controller(ControllerAdapter(_str()), cycles=5, scenarios=scenario)
    assert not np.array_equal(fixed.u, roll.u)  # the drawn onset and size are not the fixed ones


def test_switch_over_error_and_total_variation_are_scored():
    class Constant:
        def reset(self, info):
            pass

        def step(self, obs):
            return 30.0

    roll = run_controller(Constant(), cycles=[0, 1])
    m = roll.metrics
    assert (m["u_tv"] == 0.0).all()  # the jump from u_start at take-over is not counted
    first = np.argmax(roll.obs[0, :, C.PHASE] >= C.PACKING)
    assert m["switch_over_error"][0] == roll.p_true[0, first] - roll.r[0, first]
    short = run_controller(Constant(), task=make_task(duration=1.0))
    assert np.isnan(short.metrics["switch_over_error"][0])  # no switch-over within 1 s


def test_cvar_averages_the_worst_tail():
    from molding.testbed import cvar

    values = np.arange(1.0, 11.0)
    assert cvar(values, 0.9) == 10.0 and cvar(values, 0.8) == 9.5 and cvar(values, 0.0) == 5.5
    assert cvar([np.nan, 2.0], 0.9) == 2.0 and np.isnan(cvar([np.nan]))
    with pytest.raises(ValueError, match="level"):
        cvar(values, 1.0)
