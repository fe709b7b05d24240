"""Benchmarks (``make bench``): writes ``results/bench.json`` and ``results/bench.md``,
and the integrator accuracy table ``results/integrator_accuracy.csv`` / ``.md``.

Never part of ``make test``. Every comparison is measured side by side in this
one run, best of several repeats after a warm-up (numba compiles on first use):

* the press, closed-loop and calibration-evaluation timings of ``benchmarks/press_speed.py`` (:data:`ROUNDS`
  interleaved rounds, the best kept) on three presses: the **pre-change press** (a
  git worktree of :data:`BASELINE`, the last commit with the first-order Euler
  press), this tree's first-order Euler kept as the ``integrator="euler"`` option
  (same arithmetic as the baseline, this tree's loops), and this tree's default
  (TR-BDF2); ``closed_loop_cycle_650_default`` is the cycle as ``closed_loop_cycle``
  runs it with its own press and STR (the objects on the pre-change press, the
  compiled cycle on this tree);
* a supervised fault cycle (notebooks 11 and 13) on the objects and as the compiled
  cycle of :mod:`molding.experiments.compiled`;
* ``identify_arx`` against padasip's ``FilterRLS`` and sysidentpy's
  ``RecursiveLeastSquares`` on the same 1e5 samples (agreement and speed);
* the wall time of ``python -m molding.calibration`` (the search it runs by
  default) and of a full ``make reproduce`` (both into temporary folders, so
  the committed outputs are untouched);
* the accuracy of the integrations on every press structure (:func:`molding.studies.accuracy.structures_accuracy`);
* what a looser error tolerance of the default scheme would buy (:data:`LOOSER`): the
  batch throughput and the accuracy table at 10 and 100 times the tolerance;
* the ensemble engine (:func:`molding.ensemble.run`): the same task set (4
  calibrations of a small budget, then the claim evaluations of the reference
  and of the admissible presses at the quick cycle counts) on a LocalCluster
  of 1 and of 2 workers, side by side, and whether the outputs are identical;
* the testbed's environments, press step and contract controllers against the batch engine
  (``benchmarks/testbed_speed.py``);
* the controller benchmark's seconds per cycle of every entry and the MPC's solves per cycle
  (``benchmarks/controller_speed.py``);
* ``make test`` on a fresh ``git clone`` of HEAD, venv bootstrap included.

``python benchmarks/bench.py NAME`` with NAME ``reproduce``, ``ensemble``, ``fresh-clone``,
``calibration``, ``accuracy``, ``testbed`` or ``controllers`` runs only that benchmark and updates its rows in
``results/bench.json`` / ``bench.md``, keeping the others.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import peers
from controller_speed import controller_speed
from press_speed import best_of
from testbed_speed import testbed_speed

from molding.algorithms.estimation import identify_arx
from molding.press.machine import load_machine_params
from molding.studies.accuracy import integrator_accuracy, structures_accuracy, write_accuracy
from molding.utils import jit as _jit
from molding.utils import paths

ROOT = Path(__file__).resolve().parent.parent
#: The last commit whose press is the first-order Euler at 0.25 ms (before TR-BDF2).
BASELINE = "3f2836311e007ddf7b464b073973fb14801f33db"
#: The last commit before notebook 16 (the controller benchmark) joined ``make reproduce``
#: (the ``[before]`` rows of ``make reproduce``).
REPRODUCE_BASELINE = "d44b2d7d924882bc3254c3c30eccbf08263768fc"


#: Factors on the TR-BDF2 error tolerance for the tolerance rows of the bench.
LOOSER = (10, 100)


#: Rounds of the press timings, each on every press in turn (the best of all rounds is kept).
ROUNDS = 2


def _best(a, b):
    """Per key the faster of two ``press_speed`` results (None: the other)."""
    if a is None:
        return b
    best = {k: min(a[k], b[k]) for k in a}
    best["batch_throughput"] = max(a["batch_throughput"], b["batch_throughput"])
    return best


def press_speed(tree, *args):
    """Run ``press_speed.py`` with ``tree`` first on the path; returns its JSON."""
    env = dict(os.environ, PYTHONPATH=str(tree), MPLBACKEND="Agg")
    with tempfile.TemporaryDirectory() as tmp:
        env["MOLDING_RESULTS"] = env["MOLDING_FIGURES"] = tmp
        out = subprocess.run(
            [sys.executable, str(ROOT / "benchmarks" / "press_speed.py"), *args],
            cwd=tree, env=env, check=True, capture_output=True, text=True,
        )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def baseline_tree(tmp, commit=BASELINE, name="baseline"):
    """A worktree of ``commit`` in ``tmp`` (None when git cannot make one)."""
    path = Path(tmp) / name
    done = subprocess.run(
        ["git", "worktree", "add", "--detach", str(path), commit],
        cwd=ROOT, capture_output=True, text=True,
    )  # fmt: skip
    return path if done.returncode == 0 else None


#: The task set of the ensemble benchmark: the engine's cost, not the science's (no
#: structural variant: a variant's own search alone is a quarter of an hour).
ENSEMBLE_TASKS = {"k": 4, "maxiter": 2, "popsize": 1, "span": 0.1, "variants": ()}


def ensemble_speed(record):
    """Time :data:`ENSEMBLE_TASKS` on 1 and 2 LocalCluster workers; record both and the ratio."""
    from molding import ensemble

    walls, outputs = {}, {}
    for n in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            ensemble.run(**ENSEMBLE_TASKS, presses=Path(tmp) / "p", results=Path(tmp) / "r",
                         budget=ensemble.QUICK["budget"], workers=n, log=lambda _: None)  # fmt: skip
            walls[n] = time.perf_counter() - t0
            outputs[n] = {f.relative_to(tmp).as_posix(): f.read_bytes()
                          for f in sorted(Path(tmp).rglob("*.json"))}  # fmt: skip
    tasks = (
        f"{ENSEMBLE_TASKS['k']} calibrations (maxiter {ENSEMBLE_TASKS['maxiter']}) + evaluations"
    )
    for n in (1, 2):
        record(f"ensemble_wall [{n} worker{'s' if n > 1 else ''}]", walls[n], "s", "", tasks)
    same = "outputs identical" if outputs[1] == outputs[2] else "OUTPUTS DIFFER"
    record("ensemble speed-up 2 vs 1 workers", walls[1] / walls[2], "x", "reference",
           f"{same}; cluster start-up included")  # fmt: skip


#: One cell with the imports of the heaviest notebook: what every notebook pays before its work.
STARTUP_CELL = (
    "from molding import experiments, reporting, studies\n"
    "from molding.algorithms import supervision\nfrom molding.utils import paths"
)


def reproduce_run(tree, env, tmp):
    """``(wall seconds, {notebook: seconds})`` of one ``make reproduce`` of ``tree``'s notebooks
    into ``tmp`` (a fresh clone's: no timings of an earlier run)."""
    notebooks = sorted(str(p) for p in (tree / "notebooks").glob("[0-9][0-9]-*.ipynb"))
    timings = Path(tmp) / "timings.json"
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "molding.reporting.run_notebooks", "--output-dir", str(Path(tmp) / "out"),
         "--timings", str(timings), *notebooks],
        check=True, cwd=tree, stdout=subprocess.DEVNULL, env=dict(env, PYTHONPATH=str(tree)),
    )  # fmt: skip
    return time.perf_counter() - t0, json.loads(timings.read_text())


def reproduce_profile(record, env):
    """Where ``make reproduce``'s seconds go: its wall time and each notebook's, here and on
    :data:`REPRODUCE_BASELINE` (``[before]``, side by side in this run), a kernel that only
    imports the package, and the numba on-disk cache against the steady state."""
    import nbformat

    with tempfile.TemporaryDirectory() as tmp:
        before_tree = baseline_tree(tmp, REPRODUCE_BASELINE, "before")
        if before_tree is None:
            print(f"bench: no worktree of {REPRODUCE_BASELINE}: no [before] rows", file=sys.stderr)
        try:
            before = None
            if before_tree:
                # numba's on-disk cache is keyed by the source file's path: the worktree's first
                # run compiles every kernel, so it warms the cache and the second is timed
                reproduce_run(before_tree, env, Path(tmp) / "warm")
                before = reproduce_run(before_tree, env, Path(tmp) / "b")
        finally:
            if before_tree:
                subprocess.run(["git", "worktree", "remove", "--force", str(before_tree)], cwd=ROOT)
        wall, seconds = reproduce_run(ROOT, env, tmp)
        note = f"{len(seconds)} notebooks, {os.cpu_count()} at a time"
        record("make_reproduce_wall", wall, "s", "<= 60 s", note)
        if before is not None:
            record("make_reproduce_wall [before]", before[0], "s", "",
                   f"{len(before[1])} notebooks at {REPRODUCE_BASELINE[:7]}")  # fmt: skip
        for name, sec in sorted(seconds.items(), key=lambda kv: -kv[1]):
            stem = name.removesuffix(".ipynb")
            record(f"reproduce [{stem}]", sec, "s", "",
                   f"{100 * sec / sum(seconds.values()):.0f} % of the notebook-seconds")  # fmt: skip
            if before is not None and name in before[1]:
                record(f"reproduce [{stem}] [before]", before[1][name], "s", "",
                       f"{before[1][name] / sec:.2f}x this tree's")  # fmt: skip
        nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(STARTUP_CELL)])
        nb.metadata["kernelspec"] = {
            "name": "python3",
            "display_name": "Python 3",
            "language": "python",
        }
        nbformat.write(nb, Path(tmp) / "00-startup.ipynb")
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "molding.reporting.run_notebooks", str(Path(tmp) / "00-startup.ipynb")],
            check=True, cwd=ROOT, stdout=subprocess.DEVNULL, env=env,
        )  # fmt: skip
        record("notebook_startup", time.perf_counter() - t0, "s", "",
               "papermill + kernel start + the package's imports, no work")  # fmt: skip
    warm = first_cycle(ROOT, env)
    with tempfile.TemporaryDirectory() as tmp:  # a copy of the package: no numba cache yet
        shutil.copytree(
            ROOT / "molding", Path(tmp) / "molding", ignore=shutil.ignore_patterns("__pycache__")
        )
        shutil.copytree(ROOT / "data", Path(tmp) / "data")
        cold = first_cycle(Path(tmp), env)
    record("numba_first_cycle [cold]", 1e3 * cold[0], "ms", "",
           "first 13 s cycle in a fresh process, the kernels compiled (a fresh clone)")  # fmt: skip
    record("numba_first_cycle [cached]", 1e3 * warm[0], "ms", "",
           f"the same with the on-disk cache; the next cycle {1e3 * warm[1]:.2f} ms")  # fmt: skip


def first_cycle(tree, env):
    """Seconds of the first and of the second 13 s open-loop cycle in a new process on ``tree``."""
    code = (
        "import time\n"
        "from molding.press.machine import InjectionMoldingMachine, run_cycle\n"
        "m = InjectionMoldingMachine(); t0 = time.perf_counter(); run_cycle(m, 40.0)\n"
        "t1 = time.perf_counter(); m.reset(0); run_cycle(m, 40.0)\n"
        "print(t1 - t0, time.perf_counter() - t1)"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, cwd=tree,
                         env=dict(env, PYTHONPATH=str(tree)), capture_output=True, text=True)  # fmt: skip
    return tuple(float(x) for x in out.stdout.split())


def _write(out, rows):
    text = json.dumps(out, indent=1, sort_keys=True) + "\n"
    paths.atomic_write_text(paths.results("bench.json"), text)
    lines = ["| benchmark | measured | unit | target | note |", "|---|---|---|---|---|"]
    lines += [f"| {n} | {val:.4g} | {unit} | {t} | {note} |" for n, val, unit, t, note in rows]
    paths.atomic_write_text(paths.results("bench.md"), "\n".join(lines) + "\n")


def _recorder(out, rows):
    def record(name, value, unit, target, note=""):
        out[name] = {"value": round(value, 4), "unit": unit, "target": target, "note": note}
        rows[:] = [r for r in rows if r[0] != name] + [(name, value, unit, target, note)]
        print(f"{name:40s} {value:12.4g} {unit:18s} target {target}  {note}", flush=True)

    return record


def calibration_wall(record):
    """The wall time of ``python -m molding.calibration --workers 2`` (its default search)."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "molding.calibration", "--workers", "2",
             "--output", str(Path(tmp) / "machine_params.json")],
            check=True, cwd=ROOT, stdout=subprocess.DEVNULL, env=dict(os.environ, MPLBACKEND="Agg"),
        )  # fmt: skip
        record(
            "calibration_wall", time.perf_counter() - t0, "s", "<= 180 s",
            "python -m molding.calibration --workers 2 (default search)",
        )  # fmt: skip


def fresh_clone_test(record):
    """``make test`` on a fresh ``git clone`` of HEAD, timed: the venv bootstrap (with pip's
    download cache as this machine has it), the kernels compiled, the unit tests, the quick
    papermill runs, nbval and the browser test when Chromium is installed."""
    env = {k: val for k, val in os.environ.items() if not k.startswith("MAKE") and k != "MFLAGS"}
    with tempfile.TemporaryDirectory() as tmp:
        clone = Path(tmp) / "molding"
        subprocess.run(["git", "clone", "--quiet", str(ROOT), str(clone)], check=True)
        t0 = time.perf_counter()
        done = subprocess.run(["make", "test"], cwd=clone, env=env, capture_output=True)
        wall = time.perf_counter() - t0
    browser = "with" if shutil.which("chromium") or shutil.which("chromium-browser") else "WITHOUT"
    status = "green" if done.returncode == 0 else f"FAILED (exit {done.returncode})"
    record("fresh_clone_make_test", wall, "s", "<= 240 s",
           f"git clone of HEAD, venv bootstrap included, {browser} the browser test: {status}")  # fmt: skip


def accuracy_table(record):
    """The integrator-accuracy table on every press structure, written to
    ``results/integrator_accuracy.*``, and how many of its rows are within tolerance."""
    t0 = time.perf_counter()
    table = structures_accuracy(load_machine_params())
    write_accuracy(
        table, paths.results("integrator_accuracy.csv"), paths.results("integrator_accuracy.md")
    )
    within = sum(r["new_within"] for r in table)
    record(
        "integrator_accuracy", within, "rows within", f"{len(table)} of {len(table)}",
        f"results/integrator_accuracy.md, {len({r['structure'] for r in table})} structures "
        f"({time.perf_counter() - t0:.0f} s)",
    )  # fmt: skip


#: The benchmarks ``python benchmarks/bench.py NAME`` reruns alone.
ALONE = {
    "reproduce": lambda record: reproduce_profile(record, dict(os.environ, MPLBACKEND="Agg")),
    "ensemble": ensemble_speed,
    "fresh-clone": fresh_clone_test,
    "calibration": calibration_wall,
    "accuracy": accuracy_table,
    "testbed": testbed_speed,
    "controllers": controller_speed,
}


def only(name):
    """Rerun one benchmark of :data:`ALONE`, keeping the other rows of the saved bench."""
    out = json.loads(paths.results("bench.json").read_text(encoding="utf-8"))
    order = [line.split(" | ")[0].lstrip("| ")
             for line in paths.results("bench.md").read_text(encoding="utf-8").splitlines()[2:]]  # fmt: skip
    rows = [(k, out[k]["value"], out[k]["unit"], out[k]["target"], out[k]["note"])
            for k in order if k in out]  # fmt: skip
    ALONE[name](_recorder(out, rows))
    _write(out, rows)


def main():
    params = load_machine_params()
    out = {
        "python": platform.python_version(),
        "numba": _jit.HAVE_NUMBA,
        "cores": os.cpu_count(),
        "integrator": params.integrator,
        "max_step_s": params.substep,
        "tolerance_MPa": params.tolerance,
        "baseline_commit": BASELINE,
    }
    rows = []
    record = _recorder(out, rows)

    with tempfile.TemporaryDirectory() as tmp:
        base_tree = baseline_tree(tmp)
        try:
            runs = {
                "pre-change": (base_tree,) if base_tree else None,
                "euler option": (ROOT, "euler", "0.00025"),
                "trbdf2": (ROOT,),
            }
            speeds = {name: None for name in runs}
            for _ in range(ROUNDS):  # interleaved, so a change of the machine's load hits all
                for name, args in runs.items():
                    if args is not None:
                        speeds[name] = _best(speeds[name], press_speed(*args))
        finally:
            if base_tree:
                subprocess.run(["git", "worktree", "remove", "--force", str(base_tree)], cwd=ROOT)
    out["press_speed"] = speeds
    base = speeds["pre-change"] or speeds["euler option"]
    base_name = "pre-change press" if speeds["pre-change"] else "euler option (no worktree)"
    for key, label, target in (
        ("press_open_loop_13s", "press_open_loop_13s", ">= 4x faster"),
        ("closed_loop_cycle_650_batch", "closed_loop_cycle_650_batch", "reference"),
        ("closed_loop_cycle_650_classes", "closed_loop_cycle_650_classes", "reference"),
        ("closed_loop_cycle_650_default", "closed_loop_cycle_650_default", "reference"),
        ("calibration_experiments", "calibration_experiments", "reference"),
    ):
        for name, s in speeds.items():
            if s is not None:
                record(f"{label} [{name}]", 1e3 * s[key], "ms", target if name == "trbdf2" else "")
        record(f"{label} speed-up", base[key] / speeds["trbdf2"][key], "x", target, base_name)
    for name, s in speeds.items():
        if s is not None:
            record(f"batch_throughput [{name}]", s["batch_throughput"], "cycle-samples/s", "")
    record(
        "batch_throughput speed-up",
        speeds["trbdf2"]["batch_throughput"] / base["batch_throughput"],
        "x", ">= 4x (aim 1e7 cycle-samples/s)", f"{base_name}, 2000 cycles x 650 samples, 2 cores",
    )  # fmt: skip

    y, u = peers.rls_data()
    lam_id, p0 = 0.99, 1e4
    fit = identify_arx(y, u, 2, 2, forgetting=lam_id, p0=p0, trace_max=np.inf)
    diffs = {
        "padasip": float(np.max(np.abs(fit.theta - peers.padasip_arx(y, u, 2, 2, lam_id, p0)))),
        "sysidentpy": float(
            np.max(np.abs(fit.theta - peers.sysidentpy_arx(y, u, 2, 2, lam_id, p0)))
        ),
    }
    t_ours = best_of(lambda: identify_arx(y, u, 2, 2, forgetting=lam_id, p0=p0))
    t_pa = best_of(lambda: peers.padasip_arx(y, u, 2, 2, lam_id, p0), repeat=2)
    t_sy = best_of(lambda: peers.sysidentpy_arx(y, u, 2, 2, lam_id, p0), repeat=2)
    record("identify_arx_1e5", 1e3 * t_ours, "ms", "reference")
    record("padasip_FilterRLS_1e5", 1e3 * t_pa, "ms", "reference")
    record("sysidentpy_RLS_1e5", 1e3 * t_sy, "ms", "reference")
    record(
        "identify_arx_speedup_vs_padasip", t_pa / t_ours, "x", ">= 10",
        f"max theta diff {diffs['padasip']:.1e} (<= 1e-8)",
    )  # fmt: skip
    record(
        "identify_arx_speedup_vs_sysidentpy", t_sy / t_ours, "x", "reference",
        f"max theta diff {diffs['sysidentpy']:.1e} (<= 1e-10)",
    )  # fmt: skip
    out["identify_arx_theta_max_diff"] = diffs
    supervised_cycle(record)
    testbed_speed(record)
    controller_speed(record)

    calibration_wall(record)
    reproduce_profile(record, dict(os.environ, MPLBACKEND="Agg"))

    accuracy_table(record)

    looser_tolerance(record, params, speeds["trbdf2"]["batch_throughput"])
    ensemble_speed(record)
    fresh_clone_test(record)
    _write(out, rows)


def supervised_cycle(record):
    """A supervised 5 s CP-2 cycle under a sensor drift (the unit of notebooks 11 and 13):
    the objects (FaultyMachine, STR, Supervisor) against the compiled cycle."""
    from molding.algorithms.supervision import MONITOR
    from molding.experiments import default_theta0
    from molding.studies import reliability

    theta0 = default_theta0(0)
    times = {
        engine: best_of(
            lambda e=engine: reliability.fault_cycle(
                "drift", None, 0, 0, theta0, thresholds=MONITOR, engine=e
            ),
            repeat=20,
        )
        for engine in ("python", "compiled")
    }
    for engine, sec in times.items():
        record(f"supervised_fault_cycle_250 [{engine}]", 1e3 * sec, "ms", "reference")
    record("supervised_fault_cycle_250 speed-up", times["python"] / times["compiled"], "x",
           "reference", "bit-identical (tests/test_faultloop.py)")  # fmt: skip


def looser_tolerance(record, params, throughput):
    """Batch throughput and accuracy of the default scheme at :data:`LOOSER` times its error
    tolerance: whether the closed loop's cost is the integration's accuracy."""
    for factor in LOOSER:
        tol = factor * params.tolerance
        fast = press_speed(ROOT, params.integrator, str(params.substep), str(tol))
        record(f"batch_throughput [tolerance x{factor}]", fast["batch_throughput"],
               "cycle-samples/s", "", f"{fast['batch_throughput'] / throughput:.2f}x the default's")  # fmt: skip
        table = integrator_accuracy(params.replace(tolerance=tol))
        worst = max(
            (r for r in table if r["unit"] != "s.e."),
            key=lambda r: r["new_default"] / r["tolerance"],
        )
        record(
            f"integrator_accuracy [tolerance x{factor}]", sum(r["new_within"] for r in table),
            "rows within", "", f"of {len(table)}; worst {worst['experiment']} {worst['quantity']}: "
            f"{worst['new_default'] / worst['tolerance']:.1f}x its tolerance",
        )  # fmt: skip


if __name__ == "__main__":
    if len(sys.argv) == 2 and sys.argv[1] in ALONE:
        only(sys.argv[1])
    else:
        main()
