"""The benchmark's entries: every controller with its design, found on the tuning presses, and
its tuning budget.

:func:`design_entries` tunes every entry that has something to tune for one task (the tuning runs of
:mod:`molding.benchmark.tuning`, guarded and logged); :func:`entry_factories` turns the designs
into contract controllers' factories. The paper's STR (plain and observer form, at the
forgetting factors 0.75 and 0.95 of Table 3) and notebook 09's fixed PI are designed on the
reference press alone, as the replication designs them (the STR's start
:func:`~molding.experiments.default_theta0`, the PI's pole placement on it), with no tuning
budget. Pressures in MPa, opening in %.
"""

from __future__ import annotations

import math

import numpy as np

from molding.algorithms.controllers import pole_from_time_constant
from molding.benchmark.controllers import (
    BoundedPI,
    ConstantOpening,
    IterativeLearning,
    LinearPolicy,
    PredictiveController,
)
from molding.benchmark.partition import split
from molding.benchmark.tuning import (
    POLICY_SEARCH,
    TUNING_CYCLES,
    tune_choice,
    tune_constant,
    tune_pi,
)
from molding.experiments.closedloop import default_theta0, str_controller
from molding.experiments.settings import OBSERVER_TIME_CONSTANT, table3_settings
from molding.testbed import ControllerAdapter, make_task, paper_controllers

__all__ = [
    "REFERENCE_ENTRY",
    "ENTRIES",
    "DESIGN_BUDGET",
    "design_entries",
    "entry_factories",
    "entry_budgets",
]

#: The entry every other is compared with: the paper's plain STR at Table 3's forgetting
#: factor of the task (0.75).
REFERENCE_ENTRY = "STR plain, lambda 0.75"
#: The entries in table order: ``(name, family)``.
ENTRIES = (
    ("constant opening", "open-loop baseline"),
    ("STR plain, lambda 0.75", "the paper"),
    ("STR plain, lambda 0.95", "the paper"),
    ("STR observer, lambda 0.75", "the paper"),
    ("STR observer, lambda 0.95", "the paper"),
    ("PI (fixed gains)", "notebook 09"),
    ("PI (optimised gains)", "tuned"),
    ("MPC (fixed model)", "tuned"),
    ("MPC (adaptive model)", "tuned"),
    ("ILC + fixed PI", "learns across cycles"),
    ("learned linear policy", "learned"),
)
#: The tuning budgets of :func:`design_entries`: the constant openings' grid step (%), the
#: PI's Nelder-Mead evaluations, the MPC's candidate move weights (MPa^2/%^2), the ILC's
#: candidate learning gains (%/MPa) and the consecutive tuning cycles per tuning press of an
#: ILC candidate's score (it learns over them), and the tuning cycles per press of every
#: other candidate's score.
DESIGN_BUDGET = {
    "opening_step": 2.0,
    "pi_evaluations": 40,
    "mpc_weights": (1e-4, 1e-3, 1e-2, 1e-1),
    "ilc_gains": (1.0, 2.0, 5.0, 10.0),
    "ilc_cycles": 20,
    "tuning_cycles": TUNING_CYCLES,
}


def _theta0():
    return default_theta0()


def design_entries(task, budget=None, log=None):
    """Tune every entry of one task that has a design to find (not the learned policy).

    Parameters
    ----------
    task : str or Task
        The task.
    budget : dict, optional
        The tuning budgets (default :data:`DESIGN_BUDGET`).
    log : list, optional
        Gets every tuning run's presses and cycles.

    Returns
    -------
    dict
        ``{"constant", "pi", "mpc_fixed", "mpc_adaptive", "ilc"}``: the results of
        :func:`~molding.benchmark.tuning.tune_constant`, :func:`~molding.benchmark.tuning.tune_pi`
        and :func:`~molding.benchmark.tuning.tune_choice`.
    """
    b = {**DESIGN_BUDGET, **(budget or {})}
    t = make_task(task)
    theta0 = _theta0()
    lam = table3_settings(t.name)["forgetting"]
    pi_fixed = paper_controllers(t.name)["PI (fixed gains)"]
    n = b["tuning_cycles"]
    grid = np.arange(math.ceil(t.u_min), t.u_max + 1e-9, b["opening_step"])
    return {
        "constant": tune_constant(t, grid, n_cycles=n, log=log),
        "pi": tune_pi(t, maxfev=b["pi_evaluations"], n_cycles=n, log=log),
        "mpc_fixed": tune_choice(
            lambda w: PredictiveController(theta0, rho=w), b["mpc_weights"], t, n, log=log
        ),  # fmt: skip
        "mpc_adaptive": tune_choice(
            lambda w: PredictiveController(theta0, rho=w, forgetting=lam),
            b["mpc_weights"],
            t,
            n,
            log=log,
        ),  # fmt: skip
        "ilc": tune_choice(
            lambda g: IterativeLearning(pi_fixed(), g), b["ilc_gains"], t, b["ilc_cycles"], log=log
        ),  # fmt: skip
    }


def entry_factories(task, designs, policy_weights):
    """Every entry of :data:`ENTRIES` as a factory of contract controllers.

    Parameters
    ----------
    task : str or Task
        A Table 3 task (its bounds and forgetting factor).
    designs : dict
        :func:`design_entries`'s for the task.
    policy_weights : array_like
        The learned policy's weights (:func:`~molding.benchmark.tuning.learn_policy`).

    Returns
    -------
    dict
        ``{name: factory}`` in :data:`ENTRIES`'s order.
    """
    t = make_task(task)
    theta0 = _theta0()
    lam = table3_settings(t.name)["forgetting"]
    alpha = pole_from_time_constant(OBSERVER_TIME_CONSTANT, t.dt)
    pi_fixed = paper_controllers(t.name)["PI (fixed gains)"]

    def stc(forgetting, pole, name):
        return lambda: ControllerAdapter(
            str_controller(forgetting, t.u_min, t.u_max, observer_pole=pole, theta0=theta0), name
        )

    d = designs
    out = {
        "constant opening": lambda: ConstantOpening(d["constant"]["opening"]),
        **{f"STR {form}, lambda {f}": stc(f, pole, f"STR {form}, lambda {f}")
           for form, pole in (("plain", None), ("observer", alpha)) for f in (0.75, 0.95)},
        "PI (fixed gains)": pi_fixed,
        "PI (optimised gains)": lambda: BoundedPI(d["pi"]["kp"], d["pi"]["ki"]),
        "MPC (fixed model)": lambda: PredictiveController(theta0, rho=d["mpc_fixed"]["value"]),
        "MPC (adaptive model)": lambda: PredictiveController(
            theta0, rho=d["mpc_adaptive"]["value"], forgetting=lam
        ),
        "ILC + fixed PI": lambda: IterativeLearning(pi_fixed(), d["ilc"]["value"]),
        "learned linear policy": lambda: LinearPolicy(policy_weights),
    }  # fmt: skip
    return {name: out[name] for name, _ in ENTRIES}


def entry_budgets(designs, budget=None, search=None):
    """The tuning budget of every entry, in words with its counts.

    Parameters
    ----------
    designs : dict
        :func:`design_entries`'s for one task.
    budget : dict, optional
        :func:`design_entries`'s budget (default :data:`DESIGN_BUDGET`).
    search : dict, optional
        The policy's search (default :data:`~molding.benchmark.tuning.POLICY_SEARCH`).

    Returns
    -------
    dict
        ``{name: str}``.
    """
    b = {**DESIGN_BUDGET, **(budget or {})}
    s = POLICY_SEARCH if search is None else search
    per = f"{len(split()['tuning'])} tuning presses x {b['tuning_cycles']} cycles"
    none = "none (designed on the reference press)"
    return {
        "constant opening": f"{designs['constant']['evaluations']} openings x {per}",
        **{name: none for name, fam in ENTRIES if fam in ("the paper", "notebook 09")},
        "PI (optimised gains)": f"{designs['pi']['evaluations']} Nelder-Mead evaluations x {per}",
        "MPC (fixed model)": f"{len(b['mpc_weights'])} move weights x {per}",
        "MPC (adaptive model)": f"{len(b['mpc_weights'])} move weights x {per}",
        "ILC + fixed PI": f"{len(b['ilc_gains'])} learning gains x {len(split()['tuning'])} "
        f"tuning presses x {b['ilc_cycles']} cycles",
        "learned linear policy": f"{s['generations']} generations x {s['population'] + 1} "
        f"candidates x {len(s['tasks'])} tasks x {len(split()['tuning'])} tuning presses x "
        f"{s['cycles']} cycles",
    }
