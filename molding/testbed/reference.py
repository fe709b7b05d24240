"""Reference scores on the testbed: the paper's STR and notebook 09's fixed PI through the
contract, so that a user knows what a good score of their own controller is.

The controllers are designed once on the reference press (the STR's initial estimate
:func:`~molding.experiments.default_theta0` and the PI's pole placement on it, as notebook 09
designs them) and run unchanged on every press: the STR adapts, the PI does not. Scores on
the true cavity pressure (:meth:`~molding.testbed.stepper.Rollout.score`). Pressures in MPa.
"""

from __future__ import annotations

import math

import numpy as np

from molding.algorithms.controllers import pole_from_time_constant
from molding.algorithms.rst import RSTController, pi_design
from molding.experiments.closedloop import default_theta0, str_controller
from molding.experiments.settings import LOOP, OBSERVER_TIME_CONSTANT, table3_settings
from molding.press.machine import admissible_presses
from molding.testbed import contract as C
from molding.testbed.contract import ControllerAdapter
from molding.testbed.stepper import run_controller
from molding.utils import validation as v

__all__ = ["paper_controllers", "score_table", "scores_markdown", "ExamplePI", "cvar"]


class ExamplePI:
    """A PI on the contract in a few lines of numpy: the shape a user's controller takes.

    ``u = u_start + kp e + x`` with ``e = r - p`` and the integral ``x`` (``ki dt e`` summed
    from take-over on; 0 before, where ``e`` is 0 anyway). Batch form; with ``batch = False``
    on an instance (or a subclass) it takes single observations (as a batch of one).

    Parameters
    ----------
    kp : float, default 2
        Proportional gain (%/MPa).
    ki : float, default 20
        Integral gain (%/(MPa s)).
    """

    batch = True
    name = "example PI"

    def __init__(self, kp=2.0, ki=20.0):
        self.kp, self.ki = kp, ki

    def reset(self, info):
        """Start a cycle.

        Parameters
        ----------
        info : dict
            The contract's ``info`` (its ``dt`` and ``u_start`` are read).
        """
        self.dt, self.u0, self.x = info["dt"], info["u_start"], None

    def step(self, obs):
        """One sample.

        Parameters
        ----------
        obs : numpy.ndarray
            Observations, ``(N, N_OBS)``, or one of ``N_OBS`` fields when not in the batch form.

        Returns
        -------
        numpy.ndarray or float
            The openings (%).
        """
        batch = np.atleast_2d(obs)
        e = batch[:, C.R] - batch[:, C.P]
        if self.x is None:
            self.x = np.zeros(len(e))
        self.x = np.where(batch[:, C.CLOSED] == 1.0, self.x + self.ki * self.dt * e, 0.0)
        u = self.u0 + self.kp * e + self.x
        return u if self.batch else float(u[0])


def cvar(values, level=0.9):
    """Conditional value at risk: the mean of the worst ``1 - level`` of the values (the
    highest: the values are errors), NaN left out.

    Parameters
    ----------
    values : array_like
        Errors over cycles (e.g. one per press x cycle).
    level : float, default 0.9
        In ``[0, 1)``: 0.9 averages the worst tenth (at least one value).

    Returns
    -------
    float
        NaN when no value is finite.

    Raises
    ------
    ValueError
        If ``level`` is outside ``[0, 1)``.
    """
    level = v.in_range("level", level, 0.0, 1.0, high_open=True)
    x = np.sort(np.asarray(values, float).reshape(-1))
    x = x[np.isfinite(x)]
    if not x.size:
        return math.nan
    k = max(1, math.ceil(round((1.0 - level) * x.size, 9)))
    return float(np.mean(x[-k:]))


def paper_controllers(experiment="CP-2", dt=0.02):
    """Factories of the package's controllers on the contract.

    Parameters
    ----------
    experiment : str, default "CP-2"
        Table 3 experiment: forgetting factor and valve bounds.
    dt : float, default 0.02
        Sampling interval (s) of the PI's design.

    Returns
    -------
    dict
        ``{name: factory}``, each factory returning a new contract controller: ``"STR
        plain"``, ``"STR observer"`` (eqs 26-31, at the experiment's forgetting factor) and
        ``"PI (fixed gains)"`` (:func:`~molding.algorithms.rst.pi_design`, a double pole at
        ``t1``, anti-windup observer), all designed on the reference press.
    """
    s = table3_settings(experiment)
    theta0 = default_theta0()
    alpha = pole_from_time_constant(OBSERVER_TIME_CONSTANT, dt)
    d = pi_design(theta0[0], theta0[1], dt, LOOP.t1)

    def stc(pole, name):
        return lambda: ControllerAdapter(
            str_controller(s["forgetting"], s["u_min"], s["u_max"], observer_pole=pole,
                           theta0=theta0), name)  # fmt: skip

    return {
        "STR plain": stc(None, "STR plain"),
        "STR observer": stc(alpha, "STR observer"),
        "PI (fixed gains)": lambda: ControllerAdapter(
            RSTController(d["f"], d["g"], d["h"], s["u_min"], s["u_max"], observer=[1.0, -alpha]),
            "PI (fixed gains)",
        ),
    }


def score_table(controllers, presses=None, n_cycles=10, seed=0, task="CP-2"):
    """Score controllers on the first cycles of several presses.

    Parameters
    ----------
    controllers : dict
        ``{name: factory}``: each factory returns a new contract controller (one per press,
        so that an adaptive one starts afresh on each).
    presses : list, optional
        Presses (:func:`~molding.testbed.contract.resolve_press`); default the reference press
        and every admissible press.
    n_cycles : int, default 10
        Cycles ``0 .. n_cycles - 1`` of every press.
    seed : int, default 0
        Press seed.
    task : str or Task, default "CP-2"
        The task.

    Returns
    -------
    list of dict
        One row per controller: ``controller``, ``presses``, ``cycles`` (per press),
        ``rms_MPa`` (mean true-pressure RMS error over the closed-loop fill, all cycles),
        ``worst_press_rms_MPa`` (the press with the highest mean, and ``worst_press``),
        ``return`` (mean episode return of the default reward, MPa^2), ``peak_error_MPa``
        (mean ``|peak - p_pp|``) and ``clipped`` (samples, total).
    """
    presses = (
        ["reference", *(name for name, _ in admissible_presses())] if presses is None else presses
    )
    cycles = np.arange(n_cycles)
    rows = []
    for name, factory in controllers.items():
        per = {}
        for press in presses:
            roll = run_controller(factory(), presses=press, seeds=seed, cycles=cycles, task=task)
            sel = roll.scored
            ret = -np.where(sel, (roll.p_true - roll.r) ** 2, 0.0).sum(axis=1)
            per[roll.press[0]] = (roll.metrics, ret)
        rms = {p: float(np.mean(m["rms_error"])) for p, (m, _) in per.items()}
        worst = max(rms, key=rms.get)
        rows.append({
            "controller": name, "presses": len(per), "cycles": n_cycles,
            "rms_MPa": float(np.mean([m["rms_error"] for m, _ in per.values()])),
            "worst_press": worst, "worst_press_rms_MPa": rms[worst],
            "return": float(np.mean([r for _, r in per.values()])),
            "peak_error_MPa": float(np.mean([np.abs(m["peak_error"]) for m, _ in per.values()])),
            "clipped": int(sum(m["clipped"].sum() for m, _ in per.values())),
        })  # fmt: skip
    return rows


def scores_markdown(rows):
    """The score table as Markdown.

    Parameters
    ----------
    rows : list of dict
        From :func:`score_table`.

    Returns
    -------
    str
        A Markdown table with a header line.
    """
    lines = [
        "| controller | presses x cycles | RMS error (MPa) | worst press (RMS, MPa) | "
        "episode return (MPa²) | abs peak error (MPa) | clipped samples |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['controller']} | {r['presses']} x {r['cycles']} | {r['rms_MPa']:.3f} | "
            f"{r['worst_press']} ({r['worst_press_rms_MPa']:.3f}) | {r['return']:.1f} | "
            f"{r['peak_error_MPa']:.3f} | {r['clipped']} |"
        )
    return "\n".join(lines) + "\n"
