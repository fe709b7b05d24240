"""The controller benchmark, computed by ``make ensemble`` and saved with its inputs.

The full benchmark (:func:`molding.benchmark.study.run_benchmark` at
:data:`~molding.benchmark.study.BENCHMARK_BUDGET`: 11 entries x 3 tasks x 10 scenarios, 7
evaluation presses x 50 consecutive cycles per cell, the designs on the tuning presses and the
policy's search) changes only with the presses, the paper's tables or the code that runs it, so
``make ensemble`` computes it on its Dask cluster (:func:`update`: the designs, then the
policy's search beside the other entries' cells, then the policy's cells, one task each) and
saves it as ``results/ensemble/benchmark.json`` (:data:`SAVED`) with the sha256 of every input
(:mod:`molding.ensemble.saved`: the 13 presses of the split, the paper's tables, and every
module of molding that :mod:`molding.benchmark.study` imports). A finished task is also kept
in a cache beside the virtual environment (:data:`CACHE`, keyed by the task and the inputs),
so an interrupted run resumes where it stopped. :func:`benchmark_study` returns the saved
benchmark when its budget and inputs are today's (notebook 16, ``make reproduce``) and
computes it otherwise; ``tests/test_saved_results.py`` fails when a saved input differs from
today's.
"""

from __future__ import annotations

import hashlib
import json

from molding.benchmark import partition, study
from molding.ensemble import saved
from molding.press.machine import load_machine_params, saved_presses
from molding.utils import paths

__all__ = ["SAVED", "MODULE", "CACHE", "benchmark_presses", "update", "benchmark_study"]

#: Where ``make ensemble`` saves the benchmark.
SAVED = saved.FOLDER / "benchmark.json"
#: The module whose imports are the benchmark's sources.
MODULE = "molding.benchmark.study"
#: Finished tasks of an interrupted computation (not committed).
CACHE = paths.output_root() / ".venv" / "benchmark-cache"


def benchmark_presses():
    """``(name, params)`` of every press of the split (the reference press first)."""
    bundled = dict(saved_presses())
    names = [n for role in partition.ROLES for n in partition.split()[role]]
    return [(n, load_machine_params() if n == "reference" else bundled[n]) for n in names]


def _cached_map(client, key, digest):
    """``map_(fn, argument tuples)`` on a Dask ``client`` that keeps each finished result in
    :data:`CACHE` as it arrives, under a key of its arguments and ``digest`` (the inputs), and
    reads a kept one back instead of recomputing it: an interrupted run resumes."""
    from distributed import as_completed

    def cached_map(fn, args):
        keys = [hashlib.sha256(json.dumps([digest, saved.plain(list(a))], sort_keys=True)
                               .encode()).hexdigest() for a in args]  # fmt: skip
        files = [CACHE / f"{k}.json" for k in keys]
        todo = {client.submit(fn, *args[i], key=key(fn.__name__)): i
                for i, f in enumerate(files) if not f.exists()}  # fmt: skip
        CACHE.mkdir(parents=True, exist_ok=True)
        for fut in as_completed(list(todo)):
            paths.atomic_write_text(files[todo[fut]], json.dumps(saved.plain(fut.result())))
        return [json.loads(f.read_text(encoding="utf-8")) for f in files]

    return cached_map


def update(client, log=print, key=str):
    """Compute and save the benchmark on a Dask ``client`` unless the saved one is today's.

    Parameters
    ----------
    client : distributed.Client
        ``make ensemble``'s client.
    log : callable, default print
        Told what is done and why.
    key : callable, default str
        Names a task from a label (unique keys for the dashboard).

    Returns
    -------
    bool
        Whether the benchmark was computed.
    """
    budget = study.BENCHMARK_BUDGET
    why = saved.stale(saved.load(SAVED), budget, benchmark_presses(), MODULE)
    if not why:
        log(f"controller benchmark: {saved.relative(SAVED)} is current")
        return False
    log(f"controller benchmark: computing ({why})")
    digest = saved.inputs(benchmark_presses(), saved.sources(MODULE))
    map_ = _cached_map(client, key, digest)
    result = study.run_benchmark(**budget, map_=map_, progress=lambda s: log(f"  benchmark: {s}"))
    saved.save(SAVED, budget, benchmark_presses(), MODULE, result)
    log(f"controller benchmark: saved {saved.relative(SAVED)}")
    return True


def benchmark_study(budget=None, log=print, **subset):
    """The benchmark for notebook 16: the saved one when it is today's, else computed here.

    Parameters
    ----------
    budget : dict, optional
        Default :data:`~molding.benchmark.study.BENCHMARK_BUDGET` (the saved one's).
    log : callable, default print
        Told whether the benchmark was read or computed, and why.
    **subset
        ``tasks`` and ``scenarios`` of a smaller computation (never read from the saved one).

    Returns
    -------
    dict
        As :func:`~molding.benchmark.study.run_benchmark`.
    """
    budget = dict(study.BENCHMARK_BUDGET if budget is None else budget)
    done = saved.load(SAVED)
    why = "a subset of tasks or scenarios" if subset else ""
    why = why or saved.stale(done, budget, benchmark_presses(), MODULE, imports=False)
    if not why:
        log(f"controller benchmark: read from {saved.relative(SAVED)} (its inputs are today's)")
        return {k: v for k, v in done.items() if k not in ("budget", "inputs")}
    log(f"controller benchmark: computed here ({why}; make ensemble saves the full one)")
    return study.run_benchmark(**budget, **subset)
