"""The testbed's bench rows (``make bench``, or ``python benchmarks/bench.py testbed``), side by
side in one run, each after a warm-up (numba compiles on first use):

* env-steps/s of :class:`molding.CavityPressureEnv` alone, of Gymnasium's ``SyncVectorEnv``
  over it and of the native :class:`molding.CavityPressureVectorEnv` at N = 1, 64 and 1024,
  over whole episodes (autoresets included), with a constant action; and of the press's own
  step as the objects' loop calls it (``step``, ``measure_nozzle``, ``state``);
* cycle-samples/s of a vectorised PI written in numpy on 1,000 CP-2 cycles through the
  contract (:func:`molding.run_controller`, batch form), against the batch engine with the
  STR on the same 1,000 cycles (:func:`molding.run_closed_loop_batch`), and the same PI one
  cycle at a time through the contract (the single form, the reference row).
"""

from __future__ import annotations

import gc
import time

import gymnasium as gym
import numpy as np

from molding.experiments import CLOSED_LOOP_DURATION, LOOP, default_theta0, table3_settings
from molding.experiments.batch import run_closed_loop_batch
from molding.press.machine import InjectionMoldingMachine
from molding.testbed import CavityPressureEnv, CavityPressureVectorEnv, run_controller
from molding.testbed.reference import ExamplePI

SIZES = (1, 64, 1024)
#: Episodes each environment runs in a timing (the 1024 SyncVectorEnv: one).
EPISODES = 4
STEPS = 251  # an episode and its autoreset step


def _env_rate(env, n, episodes):
    env.reset(seed=0)
    act = np.full((n, 1), 30.0) if n else np.array([30.0])
    for _ in range(STEPS):  # warm-up: one episode
        _step(env, act, n)
    t0 = time.perf_counter()
    for _ in range(episodes * STEPS):
        _step(env, act, n)
    return max(n, 1) * episodes * STEPS / (time.perf_counter() - t0)


def _step(env, act, n):
    if n:
        return env.step(act)
    if env.step(act)[2]:  # a single environment resets itself, as the autoreset does
        env.reset()
    return None


class OnePI(ExamplePI):
    """The example PI, single form."""

    batch = False


def _press_rate(samples=20_000):
    m = InjectionMoldingMachine(seed=0)
    m.reset(0)
    t0 = time.perf_counter()
    for k in range(samples):
        if k % 250 == 0:
            m.reset(k // 250)
        m.step(30.0)
        m.measure_nozzle()
        m.state  # noqa: B018 - the loop reads the state every sample
    return samples / (time.perf_counter() - t0)


def testbed_speed(record):
    """Record the testbed's rows (see the module)."""
    single = _env_rate(CavityPressureEnv(), 0, EPISODES)
    record("testbed_env_steps [CavityPressureEnv]", single, "env-steps/s", "reference")
    rates = {}
    for n in SIZES:  # each environment alone in the process (no other's objects for the GC)
        rates["native", n] = _env_rate(CavityPressureVectorEnv(n), n, EPISODES)
        gc.collect()
        sync = gym.vector.SyncVectorEnv([CavityPressureEnv for _ in range(n)])
        rates["sync", n] = _env_rate(sync, n, 1 if n > 64 else EPISODES)
        del sync
        gc.collect()
    for n in SIZES:
        record(f"testbed_env_steps [SyncVectorEnv N={n}]", rates["sync", n], "env-steps/s", "")
        target = ">= 1000000" if n == 1024 else ""
        record(f"testbed_env_steps [native N={n}]", rates["native", n], "env-steps/s", target)
    record("testbed_native_vs_sync [N=1024]", rates["native", 1024] / rates["sync", 1024], "x",
           ">= 10x", "native vector env over SyncVectorEnv, both at N = 1024")  # fmt: skip
    record("testbed_press_step [one at a time]", _press_rate(), "samples/s", "reference",
           "InjectionMoldingMachine.step + measure_nozzle + state, as the objects' loop calls it")  # fmt: skip

    n_cycles = 1000
    cycles = np.arange(n_cycles)
    s = table3_settings("CP-2")
    theta0 = default_theta0()
    samples = n_cycles * int(round(CLOSED_LOOP_DURATION / 0.02))

    def engine():
        run_closed_loop_batch(n_cycles, s["forgetting"], LOOP.t1, s["u_min"], s["u_max"], s["slope"],
                              theta0=theta0, duration=CLOSED_LOOP_DURATION)  # fmt: skip

    def timed(fn, repeat=3):
        fn()  # warm-up
        best = np.inf
        for _ in range(repeat):
            t0 = time.perf_counter()
            fn()
            best = min(best, time.perf_counter() - t0)
        return best

    t_engine = timed(engine)
    t_pi = timed(lambda: run_controller(ExamplePI(), cycles=cycles))
    t_one = timed(lambda: run_controller(OnePI(), cycles=cycles[:100]), repeat=1) * 10
    record("testbed_batch_engine_str [1000 cycles]", samples / t_engine, "cycle-samples/s",
           "reference", "run_closed_loop_batch, CP-2, 250 samples a cycle, threads of the engine")  # fmt: skip
    record("testbed_numpy_pi [1000 cycles, batch form]", samples / t_pi, "cycle-samples/s", "",
           "run_controller of a numpy PI, one compiled step of all cycles per sample")  # fmt: skip
    record("testbed_numpy_pi [one cycle at a time]", samples / t_one, "cycle-samples/s",
           "reference", "the same PI in the single form (100 cycles, scaled)")  # fmt: skip
    record("testbed_numpy_pi_vs_engine", t_engine / t_pi, "x", ">= 0.333x",
           "the batch-form PI's throughput over the batch engine's with the STR")  # fmt: skip
