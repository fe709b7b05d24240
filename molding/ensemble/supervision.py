"""The supervision study across presses, computed by ``make ensemble`` and saved with its inputs.

Notebook 13 judges the supervisor with thresholds trained on fault-free cycles of the
reference press (:func:`~molding.studies.reliability.train_thresholds`); the same supervisor
then runs, thresholds unchanged, on every press of
:func:`~molding.studies.reliability.held_out_presses` and
:func:`~molding.studies.reliability.beside_presses` (the fault table without and with
supervision, the never-worse rule), the false-alarm study runs on the reference press's seeds
(its own and :data:`~molding.studies.reliability.HELD_OUT_SEEDS`) and the lost-excitation
set-point budget on every admissible press. Those runs change only with the presses, the
supervisor or the code that runs them, so ``make ensemble`` computes them (:func:`compute`, on
its Dask cluster) and saves them as ``results/ensemble/supervision.json`` (:data:`SAVED`) with
the sha256 of every input (:mod:`molding.ensemble.saved`): each press, the paper's tables, and every module of
molding that :mod:`molding.studies.reliability` imports (:func:`molding.ensemble.saved.sources`: the
press, the faults, the STR, the supervisor, the compiled cycle, the study itself). :func:`study` returns
the saved study when its budget and inputs are today's, and computes it otherwise (a notebook
run with other parameters, the quick runs); :func:`check` holds the saved rows of a press to
the ones a notebook computes itself, and ``tests/test_saved_results.py`` fails when a saved
input differs from today's.
"""

from __future__ import annotations

import dataclasses
import json

from molding.algorithms.supervision import Thresholds
from molding.ensemble import saved
from molding.studies import reliability

__all__ = ["SAVED", "MODULE", "BUDGET", "compute", "save", "load", "stale", "update", "study",
           "check"]  # fmt: skip

#: Where ``make ensemble`` saves the study (beside the claim evaluations).
SAVED = saved.FOLDER / "supervision.json"
#: The module whose imports are the study's sources.
MODULE = "molding.studies.reliability"
#: Notebook 13's full budget: training cycles per form of the thresholds, cycles per scenario
#: and form on each press, fault-free cycles per form of each false-alarm study, the press seed.
BUDGET = {"n_train": 2000, "n_cycles": 50, "n_false": 1000, "seed": 0}


def _press_task(thresholds, n_cycles, name, params, seed, admissible):
    press = [(name, params, seed)]
    rows = reliability.supervision_presses(thresholds, n_cycles, press if admissible else [],
                                           beside=() if admissible else press)  # fmt: skip
    step = reliability.setpoint_step_budget(press, n_cycles) if admissible else []
    return saved.plain({"rows": rows, "step": step})


def _false_alarm_task(thresholds, n_false, seed):
    return saved.plain(reliability.false_alarm_study(n_false, thresholds, seed=seed))


def _presses(seed):
    return [(*p, True) for p in reliability.held_out_presses(seed=seed)] + [
        (*p, False) for p in reliability.beside_presses(seed=seed)
    ]


def _seeds(seed):
    return [seed, *(s for s in reliability.HELD_OUT_SEEDS if s != seed)]


def compute(n_train, n_cycles, n_false, seed=0, map_=None, train=None):
    """Run the study.

    Parameters
    ----------
    n_train, n_cycles, n_false : int
        Training cycles per form of the thresholds; cycles per scenario and form on each
        press; fault-free cycles per form of each false-alarm study.
    seed : int, default 0
        The press seed (the reference press also runs its other seeds' false alarms).
    map_ : callable, optional
        ``map_(fn, argument tuples)`` returning the results in order (``make ensemble``
        passes its Dask client's); default one after the other here.
    train : callable, optional
        ``train(n_train, seed)`` returning the thresholds (default
        :func:`~molding.studies.reliability.train_thresholds` here).

    Returns
    -------
    dict
        ``{"thresholds", "rows", "step", "false_alarms"}``: ``{form: Thresholds}``, the
        supervision rows of every press (with their ``press`` and ``admissible``), the
        set-point budget rows, and ``{seed: rows}`` of the reference press's false alarms.
    """
    map_ = map_ or (lambda fn, args: [fn(*a) for a in args])
    train = train or (lambda n, s: reliability.train_thresholds(n, seed=s))
    thresholds = train(n_train, seed)
    per_press = map_(_press_task, [(thresholds, n_cycles, *p) for p in _presses(seed)])
    alarms = map_(_false_alarm_task, [(thresholds, n_false, s) for s in _seeds(seed)])
    return {
        "thresholds": thresholds,
        "rows": [r for p in per_press for r in p["rows"]],
        "step": [r for p in per_press for r in p["step"]],
        "false_alarms": dict(zip(_seeds(seed), alarms, strict=True)),
    }


def save(result, budget, path=None):
    """Write :func:`compute`'s ``result`` with its ``budget`` and inputs (atomically)."""
    thresholds = {f: dataclasses.asdict(t) for f, t in result["thresholds"].items()}
    return saved.save(SAVED if path is None else path, budget, _presses(budget["seed"]), MODULE,
                      {**result, "thresholds": thresholds})  # fmt: skip


def load(path=None):
    """The saved study as :func:`compute` returns it, with ``budget`` and ``inputs``, or None."""
    out = saved.load(SAVED if path is None else path)
    try:
        out["thresholds"] = {f: Thresholds(**t) for f, t in out["thresholds"].items()}
        out["false_alarms"] = {int(s): rows for s, rows in out["false_alarms"].items()}
    except (TypeError, KeyError, AttributeError, ValueError):  # none, or another layout
        return None
    return out


def stale(result, budget=None, imports=True):
    """Why ``result`` (:func:`load`'s) is not today's study at ``budget`` (default
    :data:`BUDGET`), or ``""`` (:func:`molding.ensemble.saved.stale`)."""
    budget = dict(BUDGET if budget is None else budget)
    return saved.stale(result, budget, _presses(budget["seed"]), MODULE, imports)


def update(client, log=print, key=str):
    """Compute and save the study on a Dask ``client`` unless the saved one is today's.

    Parameters
    ----------
    client : distributed.Client
        ``make ensemble``'s client: the thresholds, then every press and seed, one task each.
    log : callable, default print
        Told what is done and why.
    key : callable, default str
        Names a task from a label (unique keys for the dashboard).

    Returns
    -------
    bool
        Whether the study was computed.
    """
    why = stale(load())
    if not why:
        log(f"supervision across presses: {saved.relative(SAVED)} is current")
        return False
    log(f"supervision across presses: computing ({why})")

    def train(n, seed):
        return client.submit(reliability.train_thresholds, n, seed=seed,
                             key=key("thresholds")).result()  # fmt: skip

    save(compute(**BUDGET, map_=saved.client_map(client, key), train=train), BUDGET)
    log(f"supervision across presses: saved {saved.relative(SAVED)}")
    return True


def study(n_train, n_cycles, n_false, seed=0, workers=1, log=print):
    """The study for notebook 13: the saved one when it is today's, else computed here.

    Parameters
    ----------
    n_train, n_cycles, n_false : int
        As :func:`compute`.
    seed : int, default 0
        As :func:`compute`.
    workers : int, default 1
        Processes of a computation here (the result does not depend on it).
    log : callable, default print
        Told whether the study was read or computed, and why.

    Returns
    -------
    dict
        As :func:`compute`.
    """
    budget = {"n_train": n_train, "n_cycles": n_cycles, "n_false": n_false, "seed": seed}
    done = load()
    why = stale(done, budget, imports=False)  # the import set: tests/test_saved_results.py
    if not why:
        log(f"supervision study: read from {saved.relative(SAVED)} (its inputs are today's)")
        return {k: done[k] for k in ("thresholds", "rows", "step", "false_alarms")}
    log(f"supervision study: computed here ({why}; make ensemble saves it)")
    map_, train = None, None
    if workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        def map_(fn, args):
            with ProcessPoolExecutor(workers) as pool:
                return list(pool.map(fn, *zip(*args, strict=True)))

        def train(n, s):
            return reliability.train_thresholds(n, seed=s, workers=workers)

    return compute(n_train, n_cycles, n_false, seed, map_=map_, train=train)


def check(result, name, rows):
    """Raise ``ValueError`` unless the study's rows of press ``name`` are ``rows``.

    Parameters
    ----------
    result : dict
        :func:`study`'s result.
    name : str
        A press of the study (notebook 13: ``"reference"``).
    rows : list of dict
        That press's :func:`~molding.studies.reliability.supervision_table` with its
        per-cycle rows, as this run computed it.
    """
    mine = [r for r in result["rows"] if r["press"] == name]
    ours = [{"press": name, **r, "admissible": True} for r in rows]
    if json.dumps(saved.plain(mine)) != json.dumps(saved.plain(ours)):  # NaN equals NaN here
        raise ValueError(f"the study's rows of press {name!r} differ from this run's: "
                         "rerun make ensemble")  # fmt: skip
