"""Benchmarks (``make bench``): writes ``results/bench.json`` and ``results/bench.md``.

Never part of ``make test``. Each comparison is measured side by side in this
one run, best of several repeats after a warm-up (numba compiles on first use).

* press: one 13 s injection at dt = 0.02 s (issue 3 target <= 20 ms);
* one 650-sample closed-loop cycle (press + RLS + STR + set-point), batch
  engine with one cycle (target <= 5 ms) and the one-at-a-time classes;
* batch throughput in cycle-samples per second (target >= 1e7 on 2 cores);
* ``identify_arx`` against padasip ``FilterRLS`` on the same 1e5 samples
  (target >= 10x faster, estimates equal to 1e-8);
* the wall time of a full ``make reproduce`` (notebooks run into a temporary
  folder so the committed outputs are untouched).
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from molding import _jit, paths
from molding.batch import run_closed_loop_batch
from molding.estimation import identify_arx
from molding.experiments import closed_loop_cycle, default_theta0
from molding.machine import InjectionMoldingMachine, load_machine_params, run_cycle

ROOT = Path(__file__).resolve().parent.parent


def best_of(fn, repeat=5):
    fn()  # warm-up (compilation, caches)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), float(np.median(times))


def rls_data(n=100_000, seed=0):
    """A second-order ARX plant driven by a random opening (%), with noise (MPa)."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(0.0, 70.0, n)
    y = np.zeros(n)
    for k in range(2, n):
        y[k] = 1.5 * y[k - 1] - 0.6 * y[k - 2] + 0.05 * u[k - 1] + 0.02 * u[k - 2]
    return y + 0.05 * rng.standard_normal(n), u


def padasip_arx(y, u, lam, p0):
    import padasip as pa

    x = np.column_stack([-y[1:-1], -y[:-2], u[1:-1], u[:-2]])
    f = pa.filters.FilterRLS(4, mu=lam, eps=1.0 / p0, w="zeros")
    f.run(y[2:], x)
    return f.w


def main():
    params = load_machine_params()
    machine = InjectionMoldingMachine(params, dt=0.02, seed=0)
    theta0 = default_theta0(0, params)
    out = {
        "python": platform.python_version(),
        "numba": _jit.HAVE_NUMBA,
        "cores": os.cpu_count(),
        "substep_s": params.substep,
        "dt_s": 0.02,
    }
    rows = []

    def record(name, seconds, target, unit="ms", note=""):
        value = 1e3 * seconds if unit == "ms" else seconds
        out[name] = {"value": round(value, 4), "unit": unit, "target": target, "note": note}
        rows.append((name, value, unit, target, note))
        print(f"{name:34s} {value:12.4g} {unit:18s} target {target}  {note}", flush=True)

    def open_loop():
        machine.reset(0)
        run_cycle(machine, 40.0, duration=13.0)

    record("press_open_loop_13s", best_of(open_loop)[0], "<= 20 ms")

    def cycle_batch():
        run_closed_loop_batch(
            1, 0.75, 0.7, 0.5, 90.0, 3.1, observer_pole=0.6065, duration=13.0,
            theta0=theta0, params=params, metrics=False, progress=False,
        )  # fmt: skip

    record("closed_loop_cycle_650_batch", best_of(cycle_batch)[0], "<= 5 ms")

    def cycle_classes():
        closed_loop_cycle(
            0.75, 0.5, 90.0, 3.1, observer_pole=0.6065, theta0=theta0, duration=13.0,
            params=params, machine=machine,
        )  # fmt: skip

    record(
        "closed_loop_cycle_650_classes", best_of(cycle_classes)[0], "reference",
        note="one-at-a-time API",
    )  # fmt: skip

    n_cycles = 2000
    lam = np.tile([0.75, 0.95], n_cycles // 2)

    def many():
        run_closed_loop_batch(
            n_cycles, lam, 0.7, 0.5, 90.0, 3.1, observer_pole=0.6065, duration=13.0,
            theta0=theta0, params=params, metrics=False, progress=False, chunk=n_cycles,
        )  # fmt: skip

    best = best_of(many, repeat=3)[0]
    record(
        "batch_throughput", n_cycles * 650 / best, ">= 1e7", unit="cycle-samples/s",
        note=f"{n_cycles} cycles x 650 samples in {best:.2f} s",
    )  # fmt: skip

    y, u = rls_data()
    lam_id, p0 = 0.99, 1e4
    fit = identify_arx(y, u, 2, 2, forgetting=lam_id, p0=p0)
    w = padasip_arx(y, u, lam_id, p0)
    diff = float(np.max(np.abs(fit.theta - w)))
    t_ours = best_of(lambda: identify_arx(y, u, 2, 2, forgetting=lam_id, p0=p0))[0]
    t_pa = best_of(lambda: padasip_arx(y, u, lam_id, p0), repeat=2)[0]
    record("identify_arx_1e5", t_ours, "reference")
    record("padasip_FilterRLS_1e5", t_pa, "reference")
    record(
        "identify_arx_speedup", t_pa / t_ours, ">= 10", unit="x",
        note=f"max theta diff {diff:.1e} (<= 1e-8)",
    )  # fmt: skip
    out["identify_arx_theta_max_diff"] = diff

    with tempfile.TemporaryDirectory() as tmp:
        notebooks = sorted(str(p) for p in (ROOT / "notebooks").glob("[0-9][0-9]-*.ipynb"))
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "molding.run_notebooks", "--output-dir", tmp, *notebooks],
            check=True, cwd=ROOT, stdout=subprocess.DEVNULL,
        )  # fmt: skip
        record(
            "make_reproduce_wall", time.perf_counter() - t0, "<= 180 s", unit="s",
            note=f"{len(notebooks)} notebooks",
        )  # fmt: skip

    text = json.dumps(out, indent=1, sort_keys=True) + "\n"
    paths.atomic_write_text(paths.results("bench.json"), text)
    lines = ["| benchmark | measured | unit | target | note |", "|---|---|---|---|---|"]
    lines += [f"| {n} | {val:.4g} | {unit} | {t} | {note} |" for n, val, unit, t, note in rows]
    paths.atomic_write_text(paths.results("bench.md"), "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
