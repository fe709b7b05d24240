"""Settings of the closed-loop experiments: Table 3's rows, the pole t1 and what the paper
leaves unspecified (:class:`LoopSettings`). Valve opening in %, slopes in MPa/s, time in s.
"""

from __future__ import annotations

from dataclasses import dataclass

from molding.paper import tables as paper
from molding.utils.paths import read_cached

__all__ = [
    "table3_settings",
    "T1",
    "CLOSED_LOOP_DURATION",
    "LoopSettings",
    "LOOP",
    "OBSERVER_TIME_CONSTANT",
]


def table3_settings(experiment):
    """Settings of a Table 3 experiment, read from ``data/paper/table3_experiments.csv`` as printed.

    Parameters
    ----------
    experiment : {"CP-1", "CP-2", "CP-3", "CP-4"}
        The experiment.

    Returns
    -------
    dict
        Keyword arguments of :func:`~molding.experiments.closedloop.closed_loop_cycle`:
        ``forgetting``, ``u_min`` and ``u_max`` (%), ``slope`` (MPa/s).

    Raises
    ------
    ValueError
        If ``experiment`` is not in Table 3.
    """
    t3 = read_cached(paper.PAPER / "table3_experiments.csv", paper.table3_experiments)  # read-only
    names = [str(name) for name in t3["experiment"]]
    if experiment not in names:
        raise ValueError(f"experiment must be one of {names}, got {experiment!r}")
    i = names.index(experiment)
    return {
        "forgetting": float(t3["forgetting"][i]),
        "u_min": float(t3["u_min_percent"][i]),
        "u_max": float(t3["u_max_percent"][i]),
        "slope": float(t3["slope_MPa_per_s"][i]),
    }


#: The desired closed-loop pole t1 (eq 25) of every Table 3 run, as the paper
#: chose it (``data/paper/constants.csv``).
T1 = paper.constant("t1")


#: Seconds simulated in every closed-loop run from injection start: the whole
#: fill of every Table 3 experiment on the calibrated press (seeds 0-2, both
#: controller forms) and at least one second of packing after switch-over
#: (``tests/test_experiments.py`` checks it).
CLOSED_LOOP_DURATION = 5.0


@dataclass(frozen=True)
class LoopSettings:
    """The closed loop's settings that Table 3 does not give, as every closed-loop run uses
    them by default (:func:`~molding.experiments.closedloop.closed_loop_cycle`, the compiled
    cycle and the batch engine read them from :data:`LOOP`).

    Parameters
    ----------
    t1 : float
        Desired closed-loop pole (eq 25), :data:`T1`.
    u_start : float
        Valve opening (%) held in open loop until take-over.
    start_fill : float
        Fraction of the cavity filled at take-over (the STR starts then).
    tau_p : float
        Time constant (s) of the packing set-point, eq (33) (Table 3: 0.16 s).
    p0 : float
        Initial RLS covariance ``P0 = p0 I`` (not given in the paper); the estimator's trace
        ceiling is ``trace(P0) = 2 p0``.
    """

    t1: float = T1
    u_start: float = 10.0
    start_fill: float = 0.25
    tau_p: float = 0.16
    p0: float = 100.0


#: The default :class:`LoopSettings`.
LOOP = LoopSettings()

#: s, the observer time constant of the paper (alpha_o = exp(-0.02/0.04)): the observer form
#: of the STR and the fixed PI's anti-windup as the notebooks and the testbed run them.
OBSERVER_TIME_CONSTANT = 0.04
