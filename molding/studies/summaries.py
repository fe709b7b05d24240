"""The summaries behind the claims: what notebooks 02-04 measure, as functions of a press.

:func:`molding.reporting.claims.evaluate_claims` reads four summaries (the JSON files
``results/identification.json``, ``static.json``, ``cp_runs.json`` and
``closed_loop.json``). Notebooks 02-04 build them from these functions, and
:func:`press_results` builds all four for any press (the ensemble of
:mod:`molding.ensemble` evaluates every admissible press with it), so one
press's verdicts do not depend on which of the two paths computed them.
Pressures in MPa, time in s, valve opening in %.
"""

from __future__ import annotations

import json
import math

import numpy as np

from molding import experiments
from molding.algorithms.controllers import pole_from_time_constant
from molding.algorithms.estimation import n_over_N_from_ratio
from molding.experiments.settings import OBSERVER_TIME_CONSTANT
from molding.paper import tables as paper
from molding.press.machine import load_machine_params
from molding.utils import paths

__all__ = [
    "SAMPLE",
    "N_IDENT",
    "CYCLES_PER_OPENING",
    "N_CLOSED",
    "COMPARISON_ARMS",
    "PAIRED",
    "COMPARISON_METRICS",
    "identification_summary",
    "table4_side_by_side",
    "static_summary",
    "cp_runs",
    "cp_summary",
    "closed_loop_comparisons",
    "comparison_columns",
    "closed_loop_summary",
    "press_results",
    "rounded",
]

#: s, the control sample of Table 3.
SAMPLE = 0.02
#: Cycles of the full runs (notebooks 02, 03 per opening, 04 per arm).
N_IDENT, CYCLES_PER_OPENING, N_CLOSED = 10, 5, 20

#: The paired comparisons of notebook 04: ``{comparison: [(arm, settings), (arm, settings)]}``
#: (``observer`` True means the paper's observer, False the plain STR).
COMPARISON_ARMS = {
    "A": [("lambda=0.95", dict(forgetting=0.95, u_max=90.0, slope=3.1, observer=True)),
          ("lambda=0.75", dict(forgetting=0.75, u_max=90.0, slope=3.1, observer=True))],
    "D": [("lambda=0.95", dict(forgetting=0.95, u_max=90.0, slope=1.74, observer=True)),
          ("lambda=0.75", dict(forgetting=0.75, u_max=90.0, slope=1.74, observer=True))],
    "B": [("u_max=90", dict(forgetting=0.75, u_max=90.0, slope=5.19, observer=True)),
          ("u_max=80", dict(forgetting=0.75, u_max=80.0, slope=5.19, observer=True))],
    "C": [("plain", dict(forgetting=0.75, u_max=90.0, slope=3.1, observer=False)),
          ("observer", dict(forgetting=0.75, u_max=90.0, slope=3.1, observer=True))],
}  # fmt: skip

#: The paired differences the claims read: ``{name: (comparison, arm a, arm b, metric)}``, a - b.
PAIRED = {
    "A_lag_095_minus_075": ("A", "lambda=0.95", "lambda=0.75", "lag"),
    "A_rms_095_minus_075": ("A", "lambda=0.95", "lambda=0.75", "rms_error"),
    "D_rms_095_minus_075": ("D", "lambda=0.95", "lambda=0.75", "rms_error"),
    "D_tv_095_minus_075": ("D", "lambda=0.95", "lambda=0.75", "u_tv"),
    "B_tv_90_minus_80": ("B", "u_max=90", "u_max=80", "u_tv"),
    "B_sat_90_minus_80": ("B", "u_max=90", "u_max=80", "saturated"),
    "C_sat_plain_minus_observer": ("C", "plain", "observer", "saturated"),
    "C_rms_plain_minus_observer": ("C", "plain", "observer", "rms_error"),
}

#: The metrics of the comparisons and their units.
COMPARISON_METRICS = {
    "rms_error": "MPa",
    "lag": "s",
    "realized_slope": "MPa/s",
    "saturated": "fraction",
    "u_tv": "%/s",
    "peak_error": "MPa",
}


def rounded(obj, digits=6):
    """``obj`` as it reads back from the results JSON, so a summary gives the same verdicts in
    memory and on disk.

    Parameters
    ----------
    obj : object
        Nested dicts, lists, tuples and numbers.
    digits : int, default 6
        Significant digits of every float; non-finite floats become None.

    Returns
    -------
    object
        The rounded copy.
    """
    return json.loads(paths.json_text(obj, digits))


def _alpha_o():
    return pole_from_time_constant(OBSERVER_TIME_CONSTANT, SAMPLE)


def identification_summary(camp, seed=0, lambdas=(0.75, 0.90, 0.95, 0.99)):
    """The orderings of Table 4 and the V_N figures the claims read (``identification.json``).

    Parameters
    ----------
    camp : dict
        An :func:`molding.experiments.identification_campaign` result for ``lambdas``.
    seed : int
        Its press seed (recorded).
    lambdas : sequence of float
        The forgetting factors of the campaign, increasing.

    Returns
    -------
    dict
        Per reading of y_e (:data:`molding.experiments.READINGS`, ``apriori_fpe`` and the
        readings' ``_burn`` versions): whether first order stays below second for
        every lambda, first order grows and second order falls with lambda, and the mean
        V_N (``vn_MPa2``; FPE, ``fpe_MPa2``, for ``apriori_fpe``) of every row;
        V_N of first order at lambda 0.75 (MPa^2) and the paper's, the second-
        to-first ratio, the filling record length and the paper's implied N;
        the mean a-priori V_N and FPE of every row (first order by lambda,
        then second order; MPa^2).
    """
    keys = list(experiments.IDENT_KEYS)
    mean, vals = camp["mean"], camp["values"]
    n_l = len(lambdas)
    t4 = paper.table4()
    ratio = [n_over_N_from_ratio(f, v) for f, v in zip(t4["fpe_MPa2"], t4["vn_MPa2"], strict=True)]
    n_par = np.where(np.asarray(t4["model_order"]) == 1, 2, 4)

    def ordering(key):
        m1, m2 = mean[:n_l, keys.index(key)], mean[n_l:, keys.index(key)]
        return {
            "first_below_second_all_lambda": bool(np.all(m1 < m2)),
            "first_grows_with_lambda": bool(np.all(np.diff(m1) > 0)),
            "second_falls_with_lambda": bool(np.all(np.diff(m2) < 0)),
            f"{key.split('_')[0]}_MPa2": [float(x) for x in mean[:, keys.index(key)]],
        }

    readings = {r: ordering(f"vn_{r}") for r in experiments.READINGS}
    return {
        "n_cycles": int(vals.shape[0]),
        "seed": seed,
        "lambdas": list(lambdas),
        **readings,
        **{f"{r}_fpe": ordering(f"fpe_{r}") for r in experiments.READINGS},
        **{f"{r}_burn": ordering(f"vn_{r}_burn") for r in experiments.READINGS},
        "burn_in_samples": experiments.BURN_IN,
        "vn_first_order_075_burn": float(mean[0, 4]),
        "paper": dict.fromkeys(
            (
                "first_below_second_all_lambda",
                "first_grows_with_lambda",
                "second_falls_with_lambda",
            ),
            True,
        ),  # fmt: skip
        "vn_first_order_075": float(mean[0, 0]),
        "paper_vn_first_order_075": float(t4["vn_MPa2"][0]),
        "vn_ratio_second_to_first_075": float(mean[n_l, 0] / mean[0, 0]),
        "paper_vn_ratio_second_to_first_075": float(t4["vn_MPa2"][n_l] / t4["vn_MPa2"][0]),
        "n_samples_filling_cycle0": int(camp["record"].mask("filling").sum()),
        "paper_implied_N": [float(x) for x in n_par / np.asarray(ratio)],
        "simulation_unstable_fraction": float(np.isnan(vals[:, :, 2]).mean()),
        "apriori_vn_MPa2": mean[:, keys.index("vn_apriori")],
        "apriori_fpe_MPa2": mean[:, keys.index("fpe_apriori")],
    }


def table4_side_by_side(camp):
    """Table 4 beside the paper's: ``results/table4_comparison.csv``.

    Parameters
    ----------
    camp : dict
        An :func:`molding.experiments.identification_campaign` result on Table 4's rows.

    Returns
    -------
    dict
        Columns (lists, one entry per row: first order by lambda, then second order):
        ``model_order, forgetting``, the paper's V_N and FPE and the ``n/N`` its ratio
        implies; per reading of y_e (:data:`molding.experiments.READINGS`) the mean V_N
        and FPE over the cycles (``<reading>_vn_MPa2``, ``<reading>_fpe_MPa2``) and after
        the burn-in (``<reading>_vn_burn_MPa2``, ...), the a-priori V_N's sd; the burn-in,
        the cycles whose final model is unstable, and the filling record length of cycle 0.
    """
    mean, sd, rows = camp["mean"], camp["sd"], camp["rows"]
    keys = list(experiments.IDENT_KEYS)
    t4 = paper.table4()

    def col(key, stat=mean):
        return [float(x) for x in stat[:, keys.index(key)]]

    table = {
        "model_order": [r["model_order"] for r in rows],
        "forgetting": [r["forgetting"] for r in rows],
        "paper_vn_MPa2": list(t4["vn_MPa2"]),
        "paper_fpe_MPa2": list(t4["fpe_MPa2"]),
        "paper_implied_n_over_N": [
            n_over_N_from_ratio(f, v) for f, v in zip(t4["fpe_MPa2"], t4["vn_MPa2"], strict=True)
        ],
        "apriori_vn_MPa2": col("vn_apriori"),
        "apriori_vn_sd_MPa2": col("vn_apriori", sd),
        "apriori_fpe_MPa2": col("fpe_apriori"),
        "simulation_vn_MPa2": col("vn_simulation"),
        "simulation_fpe_MPa2": col("fpe_simulation"),
        "apriori_vn_burn_MPa2": col("vn_apriori_burn"),
        "apriori_vn_burn_sd_MPa2": col("vn_apriori_burn", sd),
        "apriori_fpe_burn_MPa2": col("fpe_apriori_burn"),
        "simulation_vn_burn_MPa2": col("vn_simulation_burn"),
        "simulation_fpe_burn_MPa2": col("fpe_simulation_burn"),
        "burn_in_samples": [experiments.BURN_IN] * len(rows),
        "simulation_unstable_cycles": [int(x) for x in camp["unstable"]],
        "n_samples_cycle0": [r["n_samples"] for r in rows],
    }
    for reading in ("aposteriori", "final_estimate"):
        for burn in ("", "_burn"):
            for score in ("vn", "fpe"):
                table[f"{reading}_{score}{burn}_MPa2"] = col(f"{score}_{reading}{burn}")
    return table


def static_summary(res, noise):
    """The eq (34) fit and the tau_p facts of the static experiment (``static.json``).

    Parameters
    ----------
    res : StaticResult
        A :func:`molding.experiments.static_open_loop` run on the text's openings.
    noise : float
        The press's transducer noise (MPa), recorded.

    Returns
    -------
    dict
        ``eq34`` (intercept MPa, coefficient s, R^2, 95 % intervals, n) on
        every opening and ``eq34_10_60`` on 10-60 %, slope range (MPa/s), mean
        tau_p per opening and its range (s), the t1 range it implies at 20 ms
        and whether the paper's t1 = 0.7 lies inside it, the fraction of
        cycles with tau_p in 0.05-0.16 s, the largest fill time (s).
    """
    fit = experiments.fit_peak_slope(res.slope, res.peak)
    (ilo, ihi), (clo, chi) = fit.confidence_interval(0.95)
    sel = res.opening <= 60
    fit60 = experiments.fit_peak_slope(res.slope[sel], res.peak[sel])
    openings = list(dict.fromkeys(res.opening.tolist()))
    tau_all = res.tau_p[np.isfinite(res.tau_p)]
    t1_range = (pole_from_time_constant(tau_all.min(), SAMPLE),
                pole_from_time_constant(tau_all.max(), SAMPLE))  # fmt: skip
    return {
        "eq34": {
            "intercept": fit.intercept,
            "coefficient": fit.coefficient,
            "r2": fit.r2,
            "intercept_ci95": [ilo, ihi],
            "coefficient_ci95": [clo, chi],
            "n": fit.n,
        },
        "eq34_10_60": {
            "intercept": fit60.intercept,
            "coefficient": fit60.coefficient,
            "r2": fit60.r2,
        },  # fmt: skip
        "slope_min": float(np.nanmin(res.slope)),
        "slope_max": float(np.nanmax(res.slope)),
        "slope_at_80_mean": float(np.nanmean(res.slope[res.opening == 80])),
        "tau_p_by_opening": {f"{u:g}": np.nanmean(res.tau_p[res.opening == u]) for u in openings},
        "tau_p_min": float(tau_all.min()),
        "tau_p_max": float(tau_all.max()),
        "t1_range": [float(t1_range[0]), float(t1_range[1])],
        "beta_for_t1_07": -SAMPLE / math.log(0.7),
        "t1_07_inside_our_range": bool(min(t1_range) <= 0.7 <= max(t1_range)),
        "fraction_tau_in_paper_range": float(np.mean((tau_all >= 0.05) & (tau_all <= 0.16))),
        "fill_time_max": float(np.nanmax(res.fill_time)),
        "calibrated_on_this_experiment": True,
        "machine_noise_MPa": noise,
    }


def cp_runs(params=None, seed=0, theta0=None):
    """CP-1 .. CP-4 of Table 3, cycle 0, with the paper's observer.

    Parameters
    ----------
    params : MachineParams, optional
        Press parameters (default the calibrated reference press).
    seed : int, default 0
        Press seed.
    theta0 : array_like, optional
        The STR's initial estimate (default :func:`~molding.experiments.closedloop.default_theta0`
        of ``seed``).

    Returns
    -------
    dict
        ``{name: ClosedLoopResult}``.
    """
    theta0 = experiments.default_theta0(seed, params) if theta0 is None else theta0
    return {
        name: experiments.closed_loop_cycle(
            **experiments.table3_settings(name),
            observer_pole=_alpha_o(),
            seed=seed,
            cycle=0,
            theta0=theta0,
            params=params,
        )  # fmt: skip
        for name in ("CP-1", "CP-2", "CP-3", "CP-4")
    }


def cp_summary(cp):
    """The content of ``cp_runs.json``: per run its tracking metrics, settings and final estimate.

    Parameters
    ----------
    cp : dict
        :func:`cp_runs`.

    Returns
    -------
    dict
        ``{name: {metric: value, "settings": dict, "theta_final": [a1, b1]}}``.
    """
    return {
        name: {**r.metrics, "settings": r.settings, "theta_final": r.theta[-1]}
        for name, r in cp.items()
    }


def closed_loop_comparisons(n_cycles=N_CLOSED, seed=0, params=None, theta0=None):
    """Run every arm of :data:`COMPARISON_ARMS` on the same ``n_cycles`` cycles.

    Parameters
    ----------
    n_cycles : int, default 20
        Cycles per arm (shared by the arms, so differences are paired).
    seed : int, default 0
        Press seed.
    params : MachineParams, optional
        Press parameters (default the calibrated reference press).
    theta0 : array_like, optional
        The STR's initial estimate (default :func:`~molding.experiments.closedloop.default_theta0`
        of ``seed``).

    Returns
    -------
    dict
        ``{(comparison, arm): closed_loop_campaign result}``.
    """
    theta0 = experiments.default_theta0(seed, params) if theta0 is None else theta0
    out = {}
    for comp, pair in COMPARISON_ARMS.items():
        for arm, s in pair:
            s = dict(s)
            pole = _alpha_o() if s.pop("observer") else None
            out[(comp, arm)] = experiments.closed_loop_campaign(
                n_cycles, seed=seed, u_min=0.5, t1=experiments.T1, theta0=theta0,
                observer_pole=pole, params=params, **s,
            )  # fmt: skip
    return out


def comparison_columns(campaigns):
    """The columns of ``comparisons.csv``.

    Parameters
    ----------
    campaigns : dict
        :func:`closed_loop_comparisons`.

    Returns
    -------
    dict
        Columns ``comparison, arm, metric, unit, mean, sd, n`` (lists).
    """
    cols = {"comparison": [], "arm": [], "metric": [], "unit": [], "mean": [], "sd": [], "n": []}
    for (comp, arm), out in campaigns.items():
        for k, unit in COMPARISON_METRICS.items():
            row = (comp, arm, k, unit, *experiments.summarize(out[k]))
            for col, val in zip(cols, row, strict=True):
                cols[col].append(val)
    return cols


def closed_loop_summary(campaigns, seed=0):
    """The content of ``closed_loop.json``.

    Parameters
    ----------
    campaigns : dict
        :func:`closed_loop_comparisons`.
    seed : int, default 0
        Press seed (recorded).

    Returns
    -------
    dict
        Per comparison and arm the (mean, sd, n) of every metric, and the paired differences
        of :data:`PAIRED` over the shared cycles.
    """
    comparisons = {}
    for (comp, arm), out in campaigns.items():
        comparisons.setdefault(comp, {})[arm] = {
            k: experiments.summarize(out[k]) for k in COMPARISON_METRICS
        }
    paired = {
        name: experiments.summarize(campaigns[(c, a)][k] - campaigns[(c, b)][k])
        for name, (c, a, b, k) in PAIRED.items()
    }
    n_cycles = len(next(iter(campaigns.values()))["results"])
    return {"n_cycles": n_cycles, "seed": seed, "alpha_o": _alpha_o(),
            "comparisons": comparisons, "paired": paired}  # fmt: skip


def press_results(params=None, seed=0, n_ident=N_IDENT, cycles_per_opening=CYCLES_PER_OPENING,
                  n_closed=N_CLOSED):  # fmt: skip
    """The four summaries of notebooks 02-04 for one press, as the JSON files hold them.

    Parameters
    ----------
    params : MachineParams, optional
        The press (default: the calibrated one, ``data/machine_params.json``).
    seed : int
        The press seed of every run.
    n_ident, cycles_per_opening, n_closed : int
        Cycles of the identification campaign, of each static opening, of each
        closed-loop arm (the notebooks' full runs by default).

    Returns
    -------
    dict
        ``{"identification", "static", "cp_runs", "closed_loop"}``, rounded as
        :func:`rounded` (what :func:`molding.reporting.claims.evaluate_claims` reads).

    Examples
    --------
    >>> from molding.reporting.claims import evaluate_claims
    >>> res = press_results(n_ident=1, cycles_per_opening=1, n_closed=2)  # doctest: +SKIP
    >>> [r["verdict"] for r in evaluate_claims(res)][:1]  # doctest: +SKIP
    ['partially']
    """
    params = load_machine_params() if params is None else params
    camp = experiments.identification_campaign(n_ident, seed=seed, params=params)
    static = experiments.static_open_loop(
        experiments.TEXT_OPENINGS, cycles_per_opening, dt=0.04, seed=seed, params=params
    )
    theta0 = experiments.default_theta0(seed, params)
    return rounded({
        "identification": identification_summary(camp, seed),
        "static": static_summary(static, params.pressure_noise),
        "cp_runs": cp_summary(cp_runs(params, seed, theta0)),
        "closed_loop": closed_loop_summary(
            closed_loop_comparisons(n_closed, seed, params, theta0), seed),
    })  # fmt: skip
