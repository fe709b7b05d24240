"""Benchmark: one 13 s injection of the virtual press at dt = 0.02 s (target <= 20 ms).

Run with ``make bench``; writes ``results/bench.json``. Never part of ``make test``.
"""

from __future__ import annotations

import json
import platform
import time

import numpy as np

from molding import paths
from molding.experiments import closed_loop_cycle, default_theta0
from molding.machine import InjectionMoldingMachine, load_machine_params, run_cycle


def best_of(fn, repeat=7):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), float(np.median(times))


def main():
    params = load_machine_params()
    machine = InjectionMoldingMachine(params, dt=0.02, seed=0)

    def open_loop():
        machine.reset(0)
        run_cycle(machine, 40.0, duration=13.0)

    def square():
        machine.reset(0)
        run_cycle(machine, np.where((np.arange(650) // 4) % 2 == 0, 70.0, 0.5), duration=13.0)

    theta0 = default_theta0(0, params)

    def closed():
        closed_loop_cycle(
            0.75,
            0.5,
            90.0,
            3.1,
            observer_pole=0.6065,
            theta0=theta0,
            duration=13.0,
            params=params,
            machine=machine,
        )

    out = {"python": platform.python_version(), "substep_s": params.substep, "dt_s": 0.02}
    for name, fn in [
        ("open_loop_40pct_13s", open_loop),
        ("square_wave_13s", square),
        ("closed_loop_str_13s", closed),
    ]:
        best, median = best_of(fn)
        out[name] = {"best_ms": round(1e3 * best, 2), "median_ms": round(1e3 * median, 2)}
        print(
            f"{name:24s} best {1e3 * best:7.2f} ms  median {1e3 * median:7.2f} ms  (target 20 ms)"
        )
    path = paths.results("bench.json")
    path.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
