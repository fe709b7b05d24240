"""The whole benchmark: every entry on every task and scenario, with its paired differences.

:func:`run_benchmark` designs the entries of every task on the tuning presses
(:func:`~molding.benchmark.entries.design_entries`), learns the policy
(:func:`~molding.benchmark.tuning.learn_policy`), runs every entry x task x scenario (a *cell*)
on the first ``n_cycles`` consecutive cycles of every evaluation press with each cycle's
faults drawn (:func:`~molding.benchmark.runs.evaluate_controller`), and reduces each cell to
its summary (:func:`~molding.benchmark.runs.benchmark_summary`) and its paired differences
against the paper's plain STR at lambda 0.75 on the same presses and cycles
(:func:`~molding.benchmark.runs.paired_differences`). It also returns the learning curves:
the ILC's (fault-free RMS per cycle index, mean over the evaluation presses, beside its
feedback alone) and the policy's (per generation). ``make ensemble`` runs it on Dask and saves
it (:mod:`molding.ensemble.leaderboard`); its work goes through ``map_``, whose results come
back in order, so the study does not depend on how it is spread.
"""

from __future__ import annotations

import numpy as np

from molding.benchmark.entries import (
    DESIGN_BUDGET,
    ENTRIES,
    REFERENCE_ENTRY,
    design_entries,
    entry_budgets,
    entry_factories,
)
from molding.benchmark.partition import TUNING_FIRST_CYCLE, split
from molding.benchmark.runs import (
    BENCHMARK_TASKS,
    METRIC_NAMES,
    benchmark_summary,
    evaluate_controller,
    paired_differences,
)
from molding.benchmark.tuning import POLICY_SEARCH, learn_policy
from molding.press.scenarios import SCENARIOS

__all__ = ["BENCHMARK_BUDGET", "COMPARISONS", "POLICY_ENTRY", "run_benchmark", "benchmark_job"]

#: The full benchmark's budget: consecutive cycles per evaluation press and cell (the ILC
#: learns over them: at least 50), the press seed, the designs' tuning budgets, the policy's
#: search and its seed.
BENCHMARK_BUDGET = {"n_cycles": 50, "seed": 0, "design_budget": DESIGN_BUDGET,
                    "policy_search": POLICY_SEARCH, "policy_seed": 0}  # fmt: skip
#: Pairs compared beside the reference, ``(entry, other)``: what the adaptation of a model buys
#: (the MPC), what learning across cycles buys (the ILC over its feedback alone), and notebook
#: 09's PI against the STR's observer form.
COMPARISONS = (
    ("MPC (adaptive model)", "MPC (fixed model)"),
    ("ILC + fixed PI", "PI (fixed gains)"),
    ("PI (fixed gains)", "STR observer, lambda 0.75"),
)
#: The entry whose design is the learned policy.
POLICY_ENTRY = "learned linear policy"


def benchmark_job(kind, *args):
    """One unit of the benchmark's work (what ``map_`` spreads; see :func:`run_benchmark`).

    Parameters
    ----------
    kind : {"design", "policy", "cell"}
        The unit.
    *args
        ``(task, budget)`` of a design, ``(search, seed)`` of the policy's search, ``(entry,
        task, scenario, designs, weights, n_cycles, seed)`` of a cell.

    Returns
    -------
    dict
        The design and its tuning log; the policy (weights, curve) and its log; or the cell's
        :func:`~molding.benchmark.runs.evaluate_controller` result with lists for arrays.
    """
    if kind == "design":
        log = []
        return {"design": design_entries(*args, log=log), "log": log}
    if kind == "policy":
        search, seed = args
        log = []
        out = learn_policy(np.random.default_rng(seed), search, log=log)
        return {**out, "log": log}
    entry, task, scenario, designs, weights, n_cycles, seed = args
    factory = entry_factories(task, designs, weights)[entry]
    res = evaluate_controller(factory, task, scenario, n_cycles=n_cycles, seed=seed)
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in res.items()}


def _arrays(res):
    return {k: (np.array(v, float) if k in (*METRIC_NAMES, "peak_error") else v)
            for k, v in res.items()}  # fmt: skip


def _touched(logs):
    presses, low, high = set(), None, None
    for run in logs:
        presses.update(run["presses"])
        low = run["cycles"][0] if low is None else min(low, run["cycles"][0])
        high = run["cycles"][1] if high is None else max(high, run["cycles"][1])
    return {"presses": sorted(presses), "first_cycle": low, "last_cycle": high,
            "runs": len(logs)}  # fmt: skip


def run_benchmark(n_cycles=50, seed=0, design_budget=None, policy_search=None, policy_seed=0,
                  tasks=None, scenarios=None, map_=None, progress=None):  # fmt: skip
    """Run the benchmark.

    Parameters
    ----------
    n_cycles : int, default 50
        Consecutive cycles per evaluation press and cell.
    seed : int, default 0
        Press seed.
    design_budget : dict, optional
        The designs' tuning budgets (default :data:`~molding.benchmark.entries.DESIGN_BUDGET`).
    policy_search : dict, optional
        The policy's search (default :data:`~molding.benchmark.tuning.POLICY_SEARCH`).
    policy_seed : int, default 0
        Seed of the search's draws.
    tasks, scenarios : list of str, optional
        Default every task of :data:`~molding.benchmark.runs.BENCHMARK_TASKS` and every
        scenario of :data:`~molding.press.scenarios.SCENARIOS` (``"none"`` first).
    map_ : callable, optional
        ``map_(fn, argument tuples)`` returning the results in order (``make ensemble``
        passes its Dask client's); default one after the other here.
    progress : callable, optional
        Told each phase's size.

    Returns
    -------
    dict
        ``designs`` (per task), ``policy`` (weights and learning curve), ``budgets`` (per
        task: the bounds limit the constant openings' grid),
        ``tuning_touched`` (every press and the cycle range the tuning runs used),
        ``evaluation`` (presses, cycles per press), ``cells`` (entry, task, scenario,
        ``summary``, ``vs_reference``), ``comparisons`` (the paired differences of
        :data:`COMPARISONS` per task and scenario), ``ilc_curve`` (per task).
    """
    map_ = map_ or (lambda fn, args: [fn(*a) for a in args])
    say = progress or (lambda text: None)
    tasks = list(BENCHMARK_TASKS) if tasks is None else list(tasks)
    scenarios = list(SCENARIOS) if scenarios is None else list(scenarios)
    search = dict(POLICY_SEARCH if policy_search is None else policy_search)
    names = [name for name, _ in ENTRIES]
    say(f"designs of {len(tasks)} tasks")
    designed = map_(benchmark_job, [("design", t, design_budget) for t in tasks])
    designs = {t: d["design"] for t, d in zip(tasks, designed, strict=True)}
    cells = [(e, t, sc) for t in tasks for sc in scenarios for e in names]
    first = [c for c in cells if c[0] != POLICY_ENTRY]
    say(f"the policy's search and {len(first)} cells")
    jobs = [("policy", search, policy_seed)] + [
        ("cell", e, t, sc, designs[t], None, n_cycles, seed) for e, t, sc in first
    ]
    out = map_(benchmark_job, jobs)
    policy, results = out[0], dict(zip(first, out[1:], strict=True))
    rest = [c for c in cells if c[0] == POLICY_ENTRY]
    say(f"{len(rest)} cells of the learned policy")
    jobs = [("cell", e, t, sc, designs[t], policy["weights"], n_cycles, seed) for e, t, sc in rest]
    results.update(zip(rest, map_(benchmark_job, jobs), strict=True))
    results = {c: _arrays(r) for c, r in results.items()}
    rows = []
    for e, t, sc in cells:
        mine, ref = results[e, t, sc], results[REFERENCE_ENTRY, t, sc]
        rows.append({"entry": e, "task": t, "scenario": sc, "summary": benchmark_summary(mine),
                     "vs_reference": paired_differences(mine, ref)})  # fmt: skip
    pairs = [{"entry": e, "other": o, "task": t, "scenario": sc,
               "difference": paired_differences(results[e, t, sc], results[o, t, sc])}
              for e, o in COMPARISONS for t in tasks for sc in scenarios]  # fmt: skip
    curves = {}
    for t in tasks:
        if "none" in scenarios:
            curves[t] = {e: [float(x) for x in results[e, t, "none"]["rms_error"].mean(axis=0)]
                         for e in ("ILC + fixed PI", "PI (fixed gains)")}  # fmt: skip
    logs = [run for d in designed for run in d["log"]] + policy.pop("log")
    return {
        "designs": designs,
        "policy": policy,
        "budgets": {t: entry_budgets(designs[t], design_budget, search) for t in tasks},
        "tuning_touched": {**_touched(logs), "tuning_first_cycle": TUNING_FIRST_CYCLE},
        "evaluation": {"presses": split()["evaluation"], "cycles": n_cycles},
        "tasks": tasks,
        "scenarios": scenarios,
        "cells": rows,
        "comparisons": pairs,
        "ilc_curve": curves,
    }
