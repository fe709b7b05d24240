"""One closed-loop cycle's result (:class:`ClosedLoopResult`) and its tracking metrics,
whichever engine ran it. Pressures in MPa, time in s, valve opening in %.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from molding.experiments import kernels as SK
from molding.experiments.openloop import peak_pressure
from molding.press.machine import (
    CycleRecord,
)
from molding.utils import exact

__all__ = [
    "ClosedLoopResult",
    "cycle_settings",
    "tracking_metrics",
]


@dataclass
class ClosedLoopResult:
    """One closed-loop cycle.

    Arrays are per control instant ``k`` (time ``t[k]``, the start of interval ``k``).

    Parameters
    ----------
    record : CycleRecord
        The press's record of the cycle.
    t : numpy.ndarray
        Control instants (s).
    y : numpy.ndarray
        The measurement the controller saw (MPa).
    u : numpy.ndarray
        The valve opening applied (%).
    phase : numpy.ndarray of str
        Phase of each instant.
    r : numpy.ndarray
        The set-point (MPa).
    v : numpy.ndarray
        The preliminary output (%, NaN in open loop).
    theta : numpy.ndarray
        Estimates (N x 2: a1, b1 after the update at ``k``).
    active : numpy.ndarray of bool
        Closed loop at ``k``.
    settings : dict
        :func:`cycle_settings`.
    metrics : dict
        :func:`tracking_metrics`.
    n_skipped : int, default 0
        Non-finite measurements the controller held through.
    P : numpy.ndarray, optional
        The covariance (N x 2 x 2).
    engine : {"compiled", "batch", "objects"}
        The engine that ran the cycle: one compiled call (:mod:`molding.experiments.compiled`),
        the batch engine (:mod:`molding.experiments.batch`) or the press, controller and faults
        stepped one sample at a time (for a controller or fault the compiled cycle does not
        know).
    """

    record: CycleRecord
    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    phase: np.ndarray
    r: np.ndarray
    v: np.ndarray
    theta: np.ndarray
    active: np.ndarray
    settings: dict
    metrics: dict
    n_skipped: int = 0
    P: np.ndarray | None = None
    engine: str = "objects"


def cycle_settings(
    forgetting, u_min, u_max, slope, t1, observer_pole, seed, cycle, p0, u_start, start_fill, p_pp,
    rls_options=None,
):  # fmt: skip
    """The ``settings`` of a :class:`ClosedLoopResult`.

    Parameters
    ----------
    forgetting, u_min, u_max, slope, t1, observer_pole, seed, cycle, p0, u_start, start_fill
        As :func:`~molding.experiments.closedloop.closed_loop_cycle` takes them.
    p_pp : float
        The eq 34 peak target (MPa), stored as ``p_pp_target``.
    rls_options : dict, optional
        Estimator safeguards, stored when given.

    Returns
    -------
    dict
        The settings.
    """
    settings = {
        "forgetting": forgetting,
        "u_min": u_min,
        "u_max": u_max,
        "slope": slope,
        "t1": t1,
        "observer_pole": observer_pole,
        "seed": seed,
        "cycle": cycle,
        "p0": p0,
        "u_start": u_start,
        "start_fill": start_fill,
        "p_pp_target": p_pp,
    }
    if rls_options:
        settings["rls_options"] = dict(rls_options)
    return settings


def tracking_metrics(res, max_lag=0.5):
    """Metrics of a :class:`ClosedLoopResult` over the closed-loop filling samples.

    Parameters
    ----------
    res : ClosedLoopResult
        A closed-loop cycle.
    max_lag : float, default 0.5
        Largest lag searched (s).

    Returns
    -------
    dict
        * ``rms_error`` (MPa): RMS of ``p - r``;
        * ``lag`` (s): the shift ``s`` in ``[0, max_lag]`` minimising the RMS of
          ``p(t) - r(t - s)`` (how far the pressure runs behind the ramp);
        * ``realized_slope`` (MPa/s): least-squares slope of the measured pressure;
        * ``saturated`` (fraction): samples with ``v`` outside ``[u_min, u_max]``;
        * ``u_tv`` (%/s): total variation of u per second (oscillation index);
        * ``peak`` (MPa, smoothed as :func:`~molding.experiments.openloop.peak_pressure`) and
          ``peak_error`` = peak - eq (34) target;
        * ``n_samples`` in the window;
        * ``takeover_s`` and ``switchover_s`` (s from injection start): the first closed-loop
          instant and the first packing instant (NaN when the run ends before switch-over: its
          ``duration`` is too short).
    """
    rec, s = res.record, res.settings
    sel = res.active & (res.phase == "filling")
    n = int(sel.sum())
    out = {"n_samples": n, "peak": peak_pressure(rec)}
    for key, mask in (("takeover_s", res.active), ("switchover_s", res.phase == "packing")):
        out[key] = float(res.t[mask][0]) if mask.any() else np.nan
    out["peak_error"] = out["peak"] - s["p_pp_target"]
    if n < 3:
        out.update(
            rms_error=np.nan, lag=np.nan, realized_slope=np.nan, saturated=np.nan, u_tv=np.nan
        )
        return out
    rms, shift, saturated, tv = SK.tracking_sums(
        *(np.ascontiguousarray(x, dtype=float) for x in (res.y, res.r, res.u, res.v)),
        np.ascontiguousarray(res.active, dtype=bool), sel, float(s["u_min"]), float(s["u_max"]),
        int(round(max_lag / rec.dt)),
    )  # fmt: skip
    out["rms_error"] = float(rms)
    out["lag"] = shift * rec.dt
    out["realized_slope"] = exact.linear_fit(res.t[sel], res.y[sel]).slope
    out["saturated"] = float(saturated)
    out["u_tv"] = float(tv / (n * rec.dt))
    return out
