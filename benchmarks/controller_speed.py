"""The controller benchmark's compute rows (``make bench``, or ``python benchmarks/bench.py
controllers``), side by side in one run, each after a warm-up: the seconds per cycle of every
entry of the benchmark (:data:`molding.benchmark.entries.ENTRIES`, with the saved designs when
``make ensemble`` saved the benchmark, else the designs' starting values) on CP-2, fault-free,
over the first cycles of two evaluation presses as the benchmark runs them; the MPC's solves per
cycle; and the CPU time the full benchmark's cells take by those rates (its wall time in
``make ensemble`` is this over the workers, plus the policy's search). The benchmark's own
results hold no time, so that they stay the same bytes on every rerun.
"""

from __future__ import annotations

import time

import numpy as np

from molding.benchmark import BENCHMARK_BUDGET, ENTRIES, entry_factories, evaluate_controller
from molding.benchmark.runs import BENCHMARK_TASKS
from molding.ensemble import saved
from molding.ensemble.leaderboard import SAVED
from molding.experiments.closedloop import default_theta0
from molding.press.scenarios import SCENARIOS

#: Cycles per press of a timing, and its presses.
N_CYCLES, PRESSES = 5, ["s01", "second_order-s01"]


def _designs():
    done = saved.load(SAVED)
    if done and "designs" in done:
        return done["designs"]["CP-2"], done["policy"]["weights"]
    d = {"constant": {"opening": 20.0}, "pi": {"kp": 2.0, "ki": 20.0},
         "mpc_fixed": {"value": 1e-3}, "mpc_adaptive": {"value": 1e-3}, "ilc": {"value": 2.0}}  # fmt: skip
    return d, [2.0, 20.0, 0.0, 0.0, 0.0, 0.0]


def controller_speed(record):
    """Record the benchmark's compute rows (see the module)."""
    designs, weights = _designs()
    factories = entry_factories("CP-2", designs, weights)
    kw = {"task": "CP-2", "presses": PRESSES, "n_cycles": N_CYCLES}
    total = 0.0
    for name, _ in ENTRIES:
        evaluate_controller(factories[name], **{**kw, "n_cycles": 1})  # warm-up (numba)
        t0 = time.perf_counter()
        evaluate_controller(factories[name], **kw)
        per = (time.perf_counter() - t0) / (len(PRESSES) * N_CYCLES)
        total += per
        record(f"benchmark_cycle [{name}]", 1e3 * per, "ms/cycle", "reference",
               "CP-2, fault-free, through the contract")  # fmt: skip
    mpc = factories["MPC (adaptive model)"]()
    from molding.testbed import run_controller

    run_controller(mpc, presses="s01", cycles=np.arange(N_CYCLES), task="CP-2")
    record("benchmark_mpc_solves", mpc.solves / N_CYCLES, "solves/cycle", "reference",
           f"box_quadratic solves per CP-2 cycle (3 moves: 27 active sets each); theta0 "
           f"{np.round(default_theta0(), 3).tolist()}")  # fmt: skip
    cells = len(BENCHMARK_TASKS) * len(SCENARIOS)
    cycles = BENCHMARK_BUDGET["n_cycles"] * 7
    record("benchmark_cells_cpu", total * cycles * cells, "s", "reference",
           f"every entry's cells at these rates: {cells} task x scenario cells x {cycles} "
           "cycles (the policy's search besides)")  # fmt: skip
