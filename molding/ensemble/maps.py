"""Notebook 06's tuning maps, computed by ``make ensemble`` and saved with their inputs.

The maps of :func:`molding.studies.sweeps.tuning_map` (λ × t1 and λ × τo on the reference
press, CP-2's set-point) change only with the press, the paper's tables or the code that runs
them, so ``make ensemble`` computes them (:func:`update`, one Dask task per map) and saves them
as ``results/ensemble/tuning_maps.json`` (:data:`SAVED`, :mod:`molding.ensemble.saved`: the
sha256 of the press, of the tables and of every module :mod:`molding.studies.sweeps`
imports). :func:`tuning_maps` returns them saved when the grids, cycles and inputs are
today's, and computes them otherwise (another grid, the quick runs).
"""

from __future__ import annotations

import numpy as np

from molding.ensemble import saved
from molding.press.machine import load_machine_params
from molding.studies import sweeps

__all__ = ["SAVED", "MODULE", "BUDGET", "compute", "update", "tuning_maps"]

#: Where ``make ensemble`` saves the maps.
SAVED = saved.FOLDER / "tuning_maps.json"
#: The module whose imports are the maps' sources.
MODULE = "molding.studies.sweeps"
#: Notebook 06's full grids: forgetting factors, closed-loop poles t1, observer time constants
#: (s; 0 for the plain STR), seeded cycles per cell, the press seed.
BUDGET = {
    "lambdas": [0.6, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 0.99],
    "t1s": [0.5, 0.6, 0.67, 0.7, 0.75, 0.8, 0.88],
    "tau_os": [0.0, 0.02, 0.04, 0.08, 0.16],
    "n_per_cell": 200,
    "seed": 0,
}


def _presses():
    return [("reference", load_machine_params())]


def _grids(budget):
    return [
        ("forgetting", budget["lambdas"], "t1", budget["t1s"]),
        ("forgetting", budget["lambdas"], "tau_o", budget["tau_os"]),
    ]


def _map(axis_x, xs, axis_y, ys, n_per_cell, seed, progress=None):
    return sweeps.tuning_map(axis_x, xs, axis_y, ys, n_per_cell, seed=seed, progress=progress)


def _arrays(m):
    """A map read back from JSON: its grids and metrics as arrays again."""
    out = dict(m, x=np.asarray(m["x"], float), y=np.asarray(m["y"], float), axes=tuple(m["axes"]))
    for stat in ("mean", "sd"):
        out[stat] = {k: np.asarray(v, float) for k, v in m[stat].items()}
    return out


def compute(budget, map_=None, progress=None):
    """The two maps of ``budget`` (:data:`BUDGET`'s keys).

    Parameters
    ----------
    budget : dict
        Grids, cycles per cell and press seed.
    map_ : callable, optional
        ``map_(fn, argument tuples)`` returning the results in order (``make ensemble``
        passes its Dask client's); default one after the other here.
    progress : bool or None, optional
        Progress bars of a computation here (:func:`molding.studies.sweeps.tuning_map`).

    Returns
    -------
    tuple of dict
        The λ × t1 map and the λ × τo map, as :func:`~molding.studies.sweeps.tuning_map`
        returns them.
    """
    n, seed = budget["n_per_cell"], budget["seed"]
    if map_ is None:
        return tuple(_map(*g, n, seed, progress) for g in _grids(budget))
    return tuple(
        _arrays(saved.plain(m)) for m in map_(_map, [(*g, n, seed) for g in _grids(budget)])
    )


def update(client, log=print, key=str):
    """Compute and save the maps at :data:`BUDGET` on a Dask ``client`` (one task per map)
    unless the saved ones are today's; as :func:`molding.ensemble.supervision.update`."""
    why = saved.stale(saved.load(SAVED), BUDGET, _presses(), MODULE)
    if not why:
        log(f"tuning maps: {saved.relative(SAVED)} is current")
        return False
    log(f"tuning maps: computing ({why})")

    lt, lo = compute(BUDGET, saved.client_map(client, key))
    saved.save(SAVED, BUDGET, _presses(), MODULE, {"lambda_t1": lt, "lambda_tau_o": lo})
    log(f"tuning maps: saved {saved.relative(SAVED)}")
    return True


def tuning_maps(lambdas, t1s, tau_os, n_per_cell, seed=0, progress=None, log=print):
    """Notebook 06's maps: the saved ones when they are today's, else computed here.

    Parameters
    ----------
    lambdas, t1s, tau_os : sequence of float
        The grids: forgetting factors, closed-loop poles, observer time constants (s).
    n_per_cell : int
        Seeded cycles per cell.
    seed : int, default 0
        Press seed.
    progress : bool or None, optional
        Progress bars of a computation here.
    log : callable, default print
        Told whether the maps were read or computed, and why.

    Returns
    -------
    tuple of dict
        The λ × t1 map and the λ × τo map (:func:`molding.studies.sweeps.tuning_map`).
    """
    budget = saved.plain({"lambdas": lambdas, "t1s": t1s, "tau_os": tau_os,
                          "n_per_cell": n_per_cell, "seed": seed})  # fmt: skip
    done = saved.load(SAVED)
    why = saved.stale(done, budget, _presses(), MODULE, imports=False)
    if not why:
        log(f"tuning maps: read from {saved.relative(SAVED)} (their inputs are today's)")
        return _arrays(done["lambda_t1"]), _arrays(done["lambda_tau_o"])
    log(f"tuning maps: computed here ({why}; make ensemble saves them)")
    return compute(budget, progress=progress)
