"""The controller benchmark's fixed split of the presses into *tuning* and *evaluation* ones
(``data/benchmark/split.csv``), and of the cycles.

The split was made once by a rule, not by looking at results: the reference press is a tuning
press (notebook 09's PI and the supervision thresholds were designed on it); every admissible
press of the ensemble, in name order within its structure, alternates evaluation, tuning,
evaluation, ... (first-order valve: five evaluation, four tuning; second-order valve: two and
one). A controller's design and hyperparameters may see only tuning presses, on cycles from
:data:`TUNING_FIRST_CYCLE` on; evaluation runs use the first cycles of the evaluation presses.
Learning *during* an evaluation run (an STR's estimate, an ILC's profile) is the controller's own.

The supervision study's "held-out" presses (:func:`molding.studies.reliability.held_out_presses`)
are every admissible press, held out from the supervision thresholds, which are trained on the
reference press alone: a supervised STR's design saw only a tuning press.
"""

from __future__ import annotations

import csv

import numpy as np

from molding.press.machine import admissible_presses
from molding.studies.reliability import TRAINING_FIRST_CYCLE
from molding.utils.paths import DATA

__all__ = [
    "SPLIT_FILE",
    "TUNING_FIRST_CYCLE",
    "ROLES",
    "split",
    "split_rule",
    "benchmark_cycles",
    "guard",
]

#: The split's file.
SPLIT_FILE = DATA / "benchmark" / "split.csv"
#: The first cycle index a tuning run may use (the supervision thresholds' training cycles).
TUNING_FIRST_CYCLE = TRAINING_FIRST_CYCLE
#: The two roles.
ROLES = ("tuning", "evaluation")


def split(path=None):
    """The presses of each role, as the split file lists them.

    Parameters
    ----------
    path : str or pathlib.Path, optional
        The file (default :data:`SPLIT_FILE`).

    Returns
    -------
    dict
        ``{"tuning": [names], "evaluation": [names]}`` in the file's order.
    """
    with open(SPLIT_FILE if path is None else path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    return {role: [r["press"] for r in rows if r["role"] == role] for role in ROLES}


def split_rule(folder=None):
    """The split the rule gives for the saved ensemble (the file must equal it).

    Parameters
    ----------
    folder : str or pathlib.Path, optional
        The ensemble's presses (default the bundled ones).

    Returns
    -------
    list of tuple
        ``(press, role, structure)`` rows, the reference first.
    """
    rows = [("reference", "tuning", "reference")]
    by_structure = {}
    for name, params in admissible_presses(folder):
        by_structure.setdefault(params.structure_name, []).append(name)
    for structure in sorted(by_structure, key=lambda s: (s != "reference", s)):
        for j, name in enumerate(sorted(by_structure[structure])):
            rows.append((name, ROLES[(j + 1) % 2], structure))
    return rows


def benchmark_cycles(role, n):
    """The cycle indices of a role's runs.

    Parameters
    ----------
    role : {"tuning", "evaluation"}
        The role.
    n : int
        How many.

    Returns
    -------
    numpy.ndarray
        ``TUNING_FIRST_CYCLE + 0 .. n - 1`` for tuning, ``0 .. n - 1`` for evaluation.

    Raises
    ------
    ValueError
        If ``role`` is neither.
    """
    if role not in ROLES:
        raise ValueError(f"role must be one of {list(ROLES)}, got {role!r}")
    return (TUNING_FIRST_CYCLE if role == "tuning" else 0) + np.arange(int(n))


def guard(presses, cycles):
    """Refuse a tuning run that would touch an evaluation press or cycle.

    Every tuning routine of the benchmark calls it before it runs a cycle.

    Parameters
    ----------
    presses : sequence of str
        The run's press names.
    cycles : array_like of int
        Its cycle indices.

    Raises
    ------
    ValueError
        Naming the evaluation press or the cycle below :data:`TUNING_FIRST_CYCLE`.
    """
    evaluation = set(split()["evaluation"])
    seen = sorted(set(presses) & evaluation)
    if seen:
        raise ValueError(f"a tuning run may not use evaluation presses, got {seen}")
    low = np.asarray(cycles)[np.asarray(cycles) < TUNING_FIRST_CYCLE]
    if low.size:
        raise ValueError(
            f"a tuning run uses cycles from {TUNING_FIRST_CYCLE} on, got cycle {int(low.min())}"
        )
