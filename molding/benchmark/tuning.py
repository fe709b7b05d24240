"""Designs and hyperparameters of the benchmark's controllers, found on the tuning presses only.

Every routine scores a candidate by :func:`tuning_score`: the mean RMS tracking error on the
true cavity pressure over the closed-loop fill (the benchmark's first metric), fault-free, on
every tuning press (:func:`~molding.benchmark.partition.split`) and tuning cycles
(:func:`~molding.benchmark.partition.benchmark_cycles`), after
:func:`~molding.benchmark.partition.guard` has checked them; each run is written to the
``log`` it is given, so that a saved benchmark shows what its tuning touched. Each budget is
a count (candidates, evaluations, generations), not seconds:

* :func:`tune_constant`: the best of a grid of constant openings;
* :func:`tune_pi`: :class:`~molding.benchmark.controllers.BoundedPI`'s gains by
  Nelder-Mead (``scipy.optimize.minimize``) on their logarithms;
* :func:`tune_choice`: the best of a few values of one hyperparameter (the MPC's move
  weight, the ILC's learning gain);
* :func:`learn_policy`: :class:`~molding.benchmark.controllers.LinearPolicy`'s weights by a
  cross-entropy search on the vector environment
  (:class:`~molding.testbed.envs.CavityPressureVectorEnv`), numpy only.

Pressures in MPa, opening in %.
"""

from __future__ import annotations

import math

import numpy as np

from molding.benchmark.controllers import BoundedPI, ConstantOpening, LinearPolicy
from molding.benchmark.partition import benchmark_cycles, guard, split
from molding.testbed import make_task, run_controller

__all__ = [
    "TUNING_CYCLES",
    "tuning_score",
    "tune_constant",
    "tune_pi",
    "tune_choice",
    "POLICY_SEARCH",
    "learn_policy",
]

#: Tuning cycles per tuning press of one candidate's score.
TUNING_CYCLES = 4


def tuning_score(factory, task, n_cycles=TUNING_CYCLES, first=0, log=None):
    """Mean RMS tracking error (MPa) of a controller on the tuning presses and cycles.

    Parameters
    ----------
    factory : callable
        Returns a new contract controller; one per press, run over the press's cycles.
    task : str or Task
        The task.
    n_cycles : int, default TUNING_CYCLES
        Cycles per press.
    first : int, default 0
        Offset of the first cycle within the tuning cycles.
    log : list, optional
        Gets ``{"presses", "cycles"}`` of the run.

    Returns
    -------
    float
    """
    presses = split()["tuning"]
    cycles = benchmark_cycles("tuning", first + n_cycles)[first:]
    guard(presses, cycles)
    if log is not None:
        log.append({"presses": presses, "cycles": [int(cycles[0]), int(cycles[-1])]})
    rms = [
        run_controller(factory(), presses=p, cycles=cycles, task=task).metrics["rms_error"]
        for p in presses
    ]
    return float(np.mean(rms))


def tune_constant(task, openings=None, n_cycles=TUNING_CYCLES, log=None):
    """The constant opening of least :func:`tuning_score` on a grid.

    Parameters
    ----------
    task : str or Task
        The task (its bounds limit the grid).
    openings : array_like, optional
        The grid (%): default every 2 % from ``u_min`` to ``u_max``.
    n_cycles : int, default TUNING_CYCLES
        As :func:`tuning_score`'s.
    log : list, optional
        As :func:`tuning_score`'s.

    Returns
    -------
    dict
        ``opening`` (%), ``score`` (MPa), ``evaluations``.
    """
    t = make_task(task)
    grid = np.arange(math.ceil(t.u_min), t.u_max + 1e-9, 2.0) if openings is None else openings
    scores = [tuning_score(lambda u=u: ConstantOpening(u), t, n_cycles, log=log) for u in grid]
    best = int(np.argmin(scores))
    return {"opening": float(grid[best]), "score": float(scores[best]), "evaluations": len(grid)}


def tune_pi(task, start=(2.0, 20.0), maxfev=40, n_cycles=TUNING_CYCLES, log=None):
    """:class:`~molding.benchmark.controllers.BoundedPI`'s gains of least :func:`tuning_score`.

    Nelder-Mead (``scipy.optimize.minimize``, at most ``maxfev`` evaluations) over
    ``(log kp, log ki)`` from ``start``.

    Parameters
    ----------
    task : str or Task
        The task.
    start : tuple of float, default (2, 20)
        ``(kp, ki)`` to start from (%/MPa, %/(MPa s)): the testbed's example PI.
    maxfev : int, default 40
        The budget of evaluations.
    n_cycles : int, default TUNING_CYCLES
        As :func:`tuning_score`'s.
    log : list, optional
        As :func:`tuning_score`'s.

    Returns
    -------
    dict
        ``kp``, ``ki``, ``score`` (MPa), ``evaluations``.
    """
    from scipy.optimize import minimize

    seen = []

    def f(z):
        kp, ki = np.exp(z)
        seen.append(1)
        return tuning_score(lambda: BoundedPI(kp, ki), task, n_cycles, log=log)

    res = minimize(f, np.log(start), method="Nelder-Mead",
                   options={"maxfev": int(maxfev), "xatol": 1e-3, "fatol": 1e-5})  # fmt: skip
    kp, ki = np.exp(res.x)
    return {"kp": float(kp), "ki": float(ki), "score": float(res.fun), "evaluations": len(seen)}


def tune_choice(make, values, task, n_cycles=TUNING_CYCLES, first=0, log=None):
    """The value of one hyperparameter of least :func:`tuning_score`.

    Parameters
    ----------
    make : callable
        ``make(value)`` returns a new contract controller.
    values : sequence of float
        The candidates.
    task : str or Task
        The task.
    n_cycles, first : int
        As :func:`tuning_score`'s (a learning controller runs its cycles in order).
    log : list, optional
        As :func:`tuning_score`'s.

    Returns
    -------
    dict
        ``value``, ``score`` (MPa), ``evaluations``, ``scores`` (one per candidate).
    """
    scores = [tuning_score(lambda x=x: make(x), task, n_cycles, first, log) for x in values]
    best = int(np.argmin(scores))
    return {"value": float(values[best]), "score": float(scores[best]),
            "evaluations": len(values), "scores": [float(s) for s in scores]}  # fmt: skip


#: The cross-entropy search's budget and start: generations, candidates per generation (the
#: mean besides), elite, cycles per tuning press and task of a candidate's score, and the
#: start's mean and spread per weight of :data:`~molding.benchmark.controllers.POLICY_FEATURES`.
POLICY_SEARCH = {
    "generations": 100,
    "population": 32,
    "elite": 8,
    "cycles": 4,
    "tasks": ("CP-2", "CP-3", "CP-4"),
    "mean": (2.0, 20.0, 0.0, 0.0, 0.0, 0.0),
    "spread": (2.0, 20.0, 5.0, 1.0, 1.0, 5.0),
}


def _policy_rms(weights, task, cycle, n_cycles, log):
    """RMS (MPa) per candidate: every candidate on every tuning press, ``n_cycles`` episodes."""
    from molding.testbed.envs import CavityPressureVectorEnv

    presses = split()["tuning"]
    guard(presses, np.arange(cycle, cycle + n_cycles))
    n_cand = len(weights)
    env = CavityPressureVectorEnv(n_cand * len(presses), press=presses * n_cand, task=task)
    obs, info = env.reset(seed=[0] * env.num_envs, options={"cycle": int(cycle)})
    w = np.repeat(weights, len(presses), axis=0)
    sq, count = np.zeros(env.num_envs), np.zeros(env.num_envs)
    t = make_task(task)
    for _ in range(n_cycles):
        policy = LinearPolicy(w)
        policy.reset(t.info())
        for _k in range(t.n_samples):
            obs, reward, term, trunc, info = env.step(policy.step(obs))
            sq -= reward
            count += reward != 0.0
        obs, reward, term, trunc, info = env.step(np.zeros(env.num_envs))  # the autoreset
    env.close()
    rms = np.sqrt(sq / np.maximum(count, 1.0)).reshape(n_cand, len(presses))
    log.append({"presses": presses, "cycles": [int(cycle), int(cycle + n_cycles - 1)]})
    return rms.mean(axis=1)


def learn_policy(rng, search=None, log=None, progress=None):
    """A linear policy learnt by a cross-entropy search on the vector environment.

    Each generation draws ``population`` weight vectors from a normal distribution (its mean
    and spread per weight), scores them and the mean itself by the mean RMS tracking error
    over every tuning press and task on ``cycles`` consecutive tuning cycles (the same cycles
    for every candidate of the generation, fresh cycles every generation), and moves the
    distribution to the ``elite`` best (spread floored at 1 % of the start's).

    Parameters
    ----------
    rng : numpy.random.Generator
        The draws.
    search : dict, optional
        Budget and start (default :data:`POLICY_SEARCH`).
    log : list, optional
        As :func:`tuning_score`'s.
    progress : callable, optional
        ``progress(generation, rms of the mean)``.

    Returns
    -------
    dict
        ``weights`` (the final mean), ``curve`` (per generation: the mean's RMS and the best
        candidate's, MPa), ``evaluations`` (candidate-scores).
    """
    s = dict(POLICY_SEARCH if search is None else search)
    mean, spread = np.array(s["mean"], float), np.array(s["spread"], float)
    floor = 0.01 * spread
    curve = []
    first = benchmark_cycles("tuning", 1)[0] + 1000
    log = [] if log is None else log
    for g in range(int(s["generations"])):
        cand = np.vstack([mean, mean + spread * rng.standard_normal((s["population"], mean.size))])
        cycle = first + g * s["cycles"]
        rms = np.mean([_policy_rms(cand, t, cycle, s["cycles"], log) for t in s["tasks"]], axis=0)
        elite = cand[np.argsort(rms, kind="stable")[: s["elite"]]]
        curve.append(
            {"generation": g, "mean_rms_MPa": float(rms[0]), "best_rms_MPa": float(rms.min())}
        )
        if progress is not None:
            progress(g, float(rms[0]))
        mean = elite.mean(axis=0)
        spread = np.maximum(elite.std(axis=0), floor)
    return {"weights": [float(w) for w in mean], "curve": curve,
            "evaluations": int(s["generations"]) * (int(s["population"]) + 1)}  # fmt: skip
