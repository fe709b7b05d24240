"""Press and closed-loop timings, run by ``benchmarks/bench.py`` on this tree and on
the pre-change press (a git worktree of :data:`bench.BASELINE`).

Uses only functions that both versions have. Prints one JSON object (seconds,
best of several repeats after a warm-up that also triggers numba compilation).

Usage: ``python press_speed.py [integrator substep [tolerance]]`` (the optional
arguments pick an integrator of this tree, e.g. ``euler 0.00025`` for the
first-order reference kept as an option, or ``trbdf2 0.02 0.01`` for the default
scheme at a looser error tolerance in MPa).
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from molding.experiments import (
    TEXT_OPENINGS,
    closed_loop_cycle,
    default_theta0,
    dynamic_open_loop,
    static_open_loop,
)

try:
    from molding.experiments.batch import run_closed_loop_batch
    from molding.press.machine import InjectionMoldingMachine, load_machine_params, run_cycle
except ImportError:  # a tree from before the layers as folders (bench.BASELINE's press)
    from molding.batch import run_closed_loop_batch
    from molding.machine import InjectionMoldingMachine, load_machine_params, run_cycle

N_BATCH = 2000


def best_of(fn, repeat=5):
    fn()  # warm-up (compilation, caches)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main(argv):
    params = load_machine_params()
    if argv:
        params = params.replace(integrator=argv[0], substep=float(argv[1]))
    if len(argv) > 2:
        params = params.replace(tolerance=float(argv[2]))
    machine = InjectionMoldingMachine(params, dt=0.02, seed=0)
    theta0 = default_theta0(0, params)
    out = {}

    def open_loop():
        machine.reset(0)
        run_cycle(machine, 40.0, duration=13.0)

    out["press_open_loop_13s"] = best_of(open_loop)

    def batch(n):
        lam = np.tile([0.75, 0.95], max(n // 2, 1))[:n]
        run_closed_loop_batch(
            n, lam, 0.7, 0.5, 90.0, 3.1, observer_pole=0.6065, duration=13.0,
            theta0=theta0, params=params, metrics=False, progress=False, chunk=n,
        )  # fmt: skip

    out["closed_loop_cycle_650_batch"] = best_of(lambda: batch(1))
    out["closed_loop_cycle_650_classes"] = best_of(
        lambda: closed_loop_cycle(
            0.75,
            0.5,
            90.0,
            3.1,
            observer_pole=0.6065,
            theta0=theta0,
            duration=13.0,
            params=params,
            machine=machine,
        )  # fmt: skip
    )
    # the same cycle as closed_loop_cycle runs it by default (its own press and STR): on the
    # pre-change tree the objects, on this one the compiled cycle of molding.experiments.compiled
    out["closed_loop_cycle_650_default"] = best_of(
        lambda: closed_loop_cycle(
            0.75, 0.5, 90.0, 3.1, observer_pole=0.6065, theta0=theta0, duration=13.0, params=params
        )
    )

    # what a calibration evaluation replays and analyses (molding.calibration.seed_facts): the
    # static staircase at dt = 0.04 s and the dynamic experiment, on three seeds
    def static_facts():
        for seed in (0, 1, 2):
            static_open_loop(TEXT_OPENINGS, 5, dt=0.04, seed=seed, params=params)
            dynamic_open_loop(seed=seed, params=params).mask("filling")

    out["calibration_experiments"] = best_of(static_facts, repeat=3)
    out["batch_2000_cycles"] = best_of(lambda: batch(N_BATCH), repeat=3)
    out["batch_throughput"] = N_BATCH * 650 / out["batch_2000_cycles"]
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1:])
