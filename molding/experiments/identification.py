"""Table 4 on the press: RLS fits of both model orders at each forgetting factor, scored by
eq (35) under every reading of y_e (:data:`READINGS`). Pressures in MPa, losses in MPa^2.
"""

from __future__ import annotations

import numpy as np

from molding.algorithms.estimation import (
    fpe,
    identify_arx,
    loss_vn,
    one_step_errors,
    simulation_errors,
)
from molding.experiments.openloop import dynamic_open_loop
from molding.utils import validation as v

__all__ = [
    "READINGS",
    "ORDERS",
    "BURN_IN",
    "identification_rows",
    "summarize",
    "IDENT_KEYS",
    "identification_campaign",
]


#: The readings of ``y_e(k, theta)`` in eq (35) that Table 4 is scored under: the recursive
#: a-priori prediction ``phi(k)^T theta(k-1)``, the a-posteriori one ``phi(k)^T theta(k)``,
#: the one-step prediction of the final estimate ``phi(k)^T theta_N`` (Ljung's
#: ``V_N(theta_N)``) and the simulation of the final model on the input.
READINGS = ("apriori", "aposteriori", "final_estimate", "simulation")

#: Model orders of Table 4: first order (eq 12) and second order (eq 9).
ORDERS = {1: (1, 1), 2: (2, 2)}


#: Burn-in of the Table 4 scores (samples): fixed before any number was looked
#: at, as 10 % of the record length Table 4 implies (N = 100) and 2.5 times the
#: largest number of parameters (n = 4): the samples in which the estimator,
#: started at theta0 = 0 with P0 = 10^4 I, has not yet seen enough data.
BURN_IN = 10


def identification_rows(
    record, lambdas=(0.75, 0.90, 0.95, 0.99), phases=("filling",), p0=1e4, burn_in=BURN_IN
):
    """Table 4 on one record: RLS fits of both model orders at each lambda.

    The estimator starts at the first sample in ``phases`` (the melt at the
    gate sensor) with ``theta0 = 0`` and ``P0 = p0 I``; the first error scored
    is that of sample ``max(na, nb)`` of the record. Every reading of
    ``y_e(k, theta)`` in eq (35) (:data:`READINGS`) is scored:

    * ``apriori``: the recursive one-step prediction ``phi^T(k) theta(k-1)``;
    * ``aposteriori``: ``phi^T(k) theta(k)``, the estimate updated with sample ``k``;
    * ``final_estimate``: ``phi^T(k) theta_N``, the final estimate's one-step prediction;
    * ``simulation``: the final model run open loop on the input
      (NaN when the final model is unstable);

    each over the whole record and, as ``*_burn``, without its first
    ``burn_in`` errors (:data:`BURN_IN`; N of eq 35 is then the number of
    errors kept).

    Parameters
    ----------
    record : CycleRecord
        The open-loop cycle (Table 1's experiment, or a recorded cycle).
    lambdas : sequence of float, default (0.75, 0.9, 0.95, 0.99)
        Forgetting factors of Table 4.
    phases : sequence of str, default ("filling",)
        The phases whose samples are fitted.
    p0 : float, default 1e4
        Initial covariance ``P0 = p0 I``.
    burn_in : int, default 10
        Errors left out of the ``*_burn`` readings.

    Returns
    -------
    rows : list of dict
        ``model_order, forgetting``, ``vn_<reading>``, ``fpe_<reading>`` and their
        ``_burn`` versions for every reading (MPa^2), ``n_params, n_samples``.
    fits : dict
        ``{(order, lambda): ArxFit}``.
    """
    burn_in = v.nonneg_int("burn_in", burn_in)
    sel = record.mask(*phases)
    y, u = record.p[sel], record.u[sel]
    rows, fits = [], {}
    for order, (na, nb) in ORDERS.items():
        for lam in lambdas:
            fit = identify_arx(y, u, na, nb, forgetting=lam, p0=p0)
            fits[(order, lam)] = fit
            try:
                e_sim = simulation_errors(y, u, fit.a, fit.b)
            except ValueError:
                e_sim = np.full(fit.n_samples, np.nan)
            row = {"model_order": order, "forgetting": float(lam)}
            errors = {
                "apriori": fit.prediction_errors,
                "aposteriori": one_step_errors(y, u, na, nb, fit.theta_history),
                "final_estimate": one_step_errors(y, u, na, nb, fit.theta),
                "simulation": e_sim,
            }
            for name, e in errors.items():
                for suffix, kept in (("", e), ("_burn", e[burn_in:])):
                    row[f"vn_{name}{suffix}"], row[f"fpe_{name}{suffix}"] = _scores(
                        kept, fit.n_params
                    )
            row.update(n_params=fit.n_params, n_samples=fit.n_samples)
            rows.append(row)
    return rows, fits


def _scores(errors, n_params):
    """``(V_N, FPE)`` of eq (35) on ``errors``; NaNs when they are not finite
    or too few for ``n_params``."""
    if len(errors) <= n_params or not np.all(np.isfinite(errors)):
        return float("nan"), float("nan")
    vn = loss_vn(errors)
    return vn, fpe(vn, n_params, len(errors))


def summarize(values):
    """Mean, standard deviation and count of the finite values (NaN-safe).

    Parameters
    ----------
    values : array_like
        Values, NaN or infinite ones ignored.

    Returns
    -------
    tuple
        ``(mean, std, n)``; NaN for the mean and sd when no value is finite.
    """
    x = np.asarray(values, float)
    x = x[np.isfinite(x)]
    if not len(x):
        return float("nan"), float("nan"), 0
    return float(x.mean()), float(x.std(ddof=1)) if len(x) > 1 else 0.0, int(len(x))


#: The scores of one Table 4 row, in the order of a campaign's ``values`` (the readings
#: added after the first two at the end, so the first eight columns keep their places).
IDENT_KEYS = (
    "vn_apriori",
    "fpe_apriori",
    "vn_simulation",
    "fpe_simulation",
    "vn_apriori_burn",
    "fpe_apriori_burn",
    "vn_simulation_burn",
    "fpe_simulation_burn",
    *(f"{score}_{reading}{burn}" for reading in ("aposteriori", "final_estimate")
      for burn in ("", "_burn") for score in ("vn", "fpe")),
)  # fmt: skip


def identification_campaign(n_cycles, seed=0, lambdas=(0.75, 0.90, 0.95, 0.99), params=None):
    """:func:`identification_rows` on cycles 0 to ``n_cycles - 1`` of the dynamic experiment.

    Parameters
    ----------
    n_cycles : int
        Cycles, >= 1.
    seed : int, default 0
        Press seed.
    lambdas : sequence of float, default (0.75, 0.9, 0.95, 0.99)
        Forgetting factors of Table 4.
    params : MachineParams, optional
        Press parameters (default the calibrated reference press).

    Returns
    -------
    dict
        ``record`` and ``fits`` of cycle 0, ``rows`` (cycle 0), ``values`` (cycle x row x
        :data:`IDENT_KEYS`), ``mean`` and ``sd`` over the cycles of the finite values (NaN
        where none), and ``unstable`` (per row, the number of cycles whose final model could
        not be simulated).
    """
    n_cycles = v.nonneg_int("n_cycles", n_cycles, minimum=1)
    record = fits = rows0 = None
    values = []
    for c in range(n_cycles):
        rec = dynamic_open_loop(seed=seed, cycle=c, params=params)
        rows, fits_c = identification_rows(rec, lambdas)
        if c == 0:
            record, fits, rows0 = rec, fits_c, rows
        values.append([[r[k] for k in IDENT_KEYS] for r in rows])
    values = np.array(values)
    stats_ = np.array(
        [
            [summarize(values[:, i, j])[:2] for j in range(values.shape[2])]
            for i in range(values.shape[1])
        ]
    )
    return {
        "record": record,
        "fits": fits,
        "rows": rows0,
        "values": values,
        "mean": stats_[:, :, 0],
        "sd": stats_[:, :, 1],
        "unstable": np.isnan(values[:, :, 2]).sum(axis=0),
    }
