"""The paper's claims, their verdicts on the virtual press, and the errata.

:func:`evaluate_claims` reads the JSON written by notebooks 02-04 and returns
one row per claim; :data:`ERRATA` lists every misprint, inconsistency or
unspecified choice found while replicating, with the choice made.
"""

from __future__ import annotations

import json
import math

from molding.experiments import BURN_IN, CLOSED_LOOP_DURATION
from molding.utils import paths

__all__ = [
    "evaluate_claims",
    "claims_markdown",
    "errata_markdown",
    "ERRATA",
    "load_results",
    "forced_saturation",
    "forced_saturation_row",
    "claims_changes",
    "story_markdown",
    "why_markdown",
    "z_score",
    "EQ35_CLAIMS",
    "READING_NAMES",
    "eq35_verdicts",
    "eq35_markdown",
]

REPRODUCED, PARTIAL, NOT = "reproduced", "partially", "not reproduced"


def load_results():
    """The JSON results of notebooks 02-04.

    Returns
    -------
    dict
        ``{file stem: content}`` of ``identification``, ``static``, ``cp_runs`` and
        ``closed_loop`` (``.json`` below :func:`molding.utils.paths.results`).
    """
    out = {}
    for name in ("identification", "static", "cp_runs", "closed_loop"):
        path = paths.results(f"{name}.json")
        if not path.exists():
            raise ValueError(f"results/{name}.json is missing: run notebooks 02-04 first")
        out[name] = json.loads(path.read_text(encoding="utf-8"))
    return out


def _row(cid, statement, source, ours, verdict, reason):
    return {
        "id": cid,
        "paper": statement,
        "source": source,
        "ours": ours,
        "verdict": verdict,
        "reason": reason,
    }


def z_score(mean_sd_n):
    """A paired mean difference over its standard error.

    Parameters
    ----------
    mean_sd_n : tuple
        ``(mean, sd, n)`` of the paired differences.

    Returns
    -------
    float
        ``mean / (sd / sqrt(n))``; NaN when ``n < 2`` or the mean is missing, +-inf for a
        nonzero mean with zero spread.
    """
    mu, sd, n = mean_sd_n
    if mu is None or n is None or n < 2:
        return math.nan
    se = (sd or 0.0) / n**0.5
    return mu / se if se > 0 else math.copysign(math.inf, mu) if mu else 0.0


def _sig(mean_sd_n, sign=+1):
    """Paired mean difference clearly of the given sign (|mean| > 2 standard errors)."""
    return sign * z_score(mean_sd_n) > 2


def _either(res, key):
    """The headline verdict of a Table 4 ordering: reproduced when both the a-priori
    prediction and the final-model simulation show it, partially when one does (the other
    readings of y_e: :func:`eq35_verdicts`)."""
    a, s = res["identification"]["apriori"][key], res["identification"]["simulation"][key]
    if a and s:
        return REPRODUCED, "holds for both headline readings of y_e (a-priori and simulation)"
    if a or s:
        which = "a-priori prediction" if a else "final-model simulation"
        return PARTIAL, f"holds only for the {which} error"
    return NOT, "fails for both headline readings of y_e (a-priori and simulation)"


#: The Table 4 claims and the ordering each reads: ``{claim: (ordering, score)}`` with
#: ``score`` ``"vn"`` (the reading's own object) or ``"fpe"`` (its ``<reading>_fpe``).
EQ35_CLAIMS = {
    "C1": ("first_below_second_all_lambda", "vn"),
    "C2": ("first_below_second_all_lambda", "fpe"),
    "C3": ("first_grows_with_lambda", "vn"),
}
#: How the claims table names each reading of y_e in eq (35)
#: (:data:`molding.experiments.READINGS`).
READING_NAMES = {
    "apriori": "a-priori",
    "aposteriori": "a-posteriori",
    "final_estimate": "final estimate",
    "simulation": "simulation",
}


def eq35_verdicts(ident):
    """C1-C3 under every reading of y_e in eq (35), beside the headline rule.

    The headline verdict (:func:`evaluate_claims`) stays the claims table's rule:
    reproduced when the ordering holds for both the a-priori prediction (the error the
    paper's recursive estimator computes, eq 13) and the simulation of the final model
    (the reading that judges the model's dynamics, not its one-step fit), partially when
    it holds for one (C2: the a-priori FPE). Readings added once the results were known
    cannot move a verdict that way; and the two added are in-sample in a stronger sense:
    the a-posteriori error has already seen the sample it predicts, the final estimate the
    whole record. They are scored here, beside the headline, not in its place.

    Parameters
    ----------
    ident : dict
        ``results/identification.json`` (:func:`molding.studies.summaries.identification_summary`).

    Returns
    -------
    list of dict
        One row per claim and reading present in ``ident``: ``claim, reading, holds``
        (bool) and ``verdict`` (:data:`REPRODUCED` when the ordering holds under that
        reading, else :data:`NOT`).
    """
    rows = []
    for cid, (ordering, score) in EQ35_CLAIMS.items():
        for reading in READING_NAMES:
            key = reading if score == "vn" else f"{reading}_fpe"
            if key not in ident:
                continue
            holds = bool(ident[key][ordering])
            rows.append({"claim": cid, "reading": reading, "holds": holds,
                         "verdict": REPRODUCED if holds else NOT})  # fmt: skip
    return rows


def eq35_markdown(ident, rows):
    """The table of C1-C3 under every reading of y_e (``results/eq35_readings.md``).

    Parameters
    ----------
    ident : dict
        ``results/identification.json``.
    rows : list of dict
        The claims rows (:func:`evaluate_claims`): their C1-C3 verdicts are the headline.

    Returns
    -------
    str
        Markdown: per claim the headline verdict and whether the ordering holds under each
        reading, then the first-order V_N per lambda under each reading (MPa^2).
    """
    headline = {r["id"]: r["verdict"] for r in rows}
    by = {(r["claim"], r["reading"]): r["holds"] for r in eq35_verdicts(ident)}
    names = [r for r in READING_NAMES if (next(iter(EQ35_CLAIMS)), r) in by]
    lines = [
        "| claim | headline verdict (a-priori and simulation) | "
        + " | ".join(READING_NAMES[r] for r in names)
        + " |",
        "|---|---|" + "---|" * len(names),
    ]
    undefined = {r for r in names
                 if not all(x is not None and math.isfinite(x) for x in ident[r]["vn_MPa2"])}  # fmt: skip
    for cid in EQ35_CLAIMS:
        cells = [("holds" if by[(cid, r)] else "fails") + ("*" if r in undefined else "")
                 for r in names]  # fmt: skip
        lines.append(f"| {cid} | {headline.get(cid, '')} | " + " | ".join(cells) + " |")
    if undefined:
        lines += ["", "\\* a row of this reading has no score (NaN: under the simulation "
                  "reading, a final model unstable on every cycle), and an ordering with a "
                  "missing row counts as failed."]  # fmt: skip
    lam = ident["lambdas"]
    lines += ["", "V_N (MPa^2), mean over the cycles, per row (order, lambda):", "",
              "| reading | " + " | ".join(f"1st, {x:g}" for x in lam)
              + " | " + " | ".join(f"2nd, {x:g}" for x in lam) + " |",
              "|---|" + "---|" * (2 * len(lam))]  # fmt: skip
    for r in names:
        lines.append(f"| {READING_NAMES[r]} | "
                     + " | ".join("–" if x is None else f"{x:.4g}" for x in ident[r]["vn_MPa2"]) + " |")  # fmt: skip
    return "\n".join(lines) + "\n"


def _readings_text(ident, cid):
    """``"; per reading of y_e: a-priori yes, ..."`` for claim ``cid`` (:func:`eq35_verdicts`;
    empty for results saved before every reading existed)."""
    rows = [r for r in eq35_verdicts(ident) if r["claim"] == cid]
    if len(rows) < len(READING_NAMES):
        return ""
    return "; per reading of y_e: " + ", ".join(
        f"{READING_NAMES[r['reading']]} {'yes' if r['holds'] else 'no'}" for r in rows
    )


def _c1(res):
    """C1: First-order V_N below second-order for every lambda (Table 4)."""
    ident = res["identification"]
    v, why = _either(res, "first_below_second_all_lambda")
    return _row(
        "C1",
        "First-order V_N below second-order for every lambda",
        "Table 4",
        f"V_N(1st, 0.75) = {ident['vn_first_order_075']:.3g} MPa^2; "
        f"2nd/1st = {ident['vn_ratio_second_to_first_075']:.2g} "
        f"(paper {ident['paper_vn_ratio_second_to_first_075']:.2g}); after the "
        f"{ident['burn_in_samples']}-sample burn-in V_N(1st, 0.75) = "
        f"{ident['vn_first_order_075_burn']:.3g} MPa^2, ordering holds: "
        f"{ident['apriori_burn']['first_below_second_all_lambda']}" + _readings_text(ident, "C1"),
        v,
        why
        + " over the whole filling record, the rule fixed before the burn-in was added"
        + f" (mean of {ident['n_cycles']} cycles; "
        + f"{100 * ident.get('simulation_unstable_fraction', 0.0):.0f} % of the final models "
        + "could not be simulated: unstable)",
    )


def _c2(res):
    """C2: First-order FPE below second-order for every lambda (Table 4)."""
    ident = res["identification"]
    pf = ident["apriori_fpe"]
    v = REPRODUCED if pf["first_below_second_all_lambda"] else NOT
    return _row(
        "C2",
        "First-order FPE below second-order for every lambda",
        "Table 4",
        f"a-priori FPE ordering holds: {pf['first_below_second_all_lambda']}",
        v,
        "FPE follows V_N with n = 2 vs 4 and N of the filling record",
    )


def _c3(res):
    """C3: First-order V_N grows with lambda (Table 4)."""
    ident = res["identification"]
    pa = ident["apriori"]
    sim = ident["simulation"]
    v, why = _either(res, "first_grows_with_lambda")
    return _row(
        "C3",
        "First-order V_N grows with lambda (0.75 -> 0.99)",
        "Table 4",
        f"a-priori: {pa['first_grows_with_lambda']}, simulation: {sim['first_grows_with_lambda']}"
        f"; after burn-in: {ident['apriori_burn']['first_grows_with_lambda']}, "
        f"{ident['simulation_burn']['first_grows_with_lambda']}" + _readings_text(ident, "C3"),
        v,
        why,
    )


def _c4(res):
    """C4: Peak pressure linear in filling slope (eq 34)."""
    static = res["static"]
    e = static["eq34"]
    ok_c = abs(e["coefficient"] - 0.6) <= 0.06
    ok_i = abs(e["intercept"] - 18.95) <= 0.6
    v = REPRODUCED if (ok_c and ok_i and e["r2"] >= 0.85) else PARTIAL if e["r2"] >= 0.7 else NOT
    return _row(
        "C4",
        "Peak pressure linear in filling slope: (dp/dt)_sp = (p_pp - 18.95)/0.6",
        "eq 34, Fig 4",
        f"p_pp = {e['intercept']:.2f} + {e['coefficient']:.3f} slope, R^2 = {e['r2']:.2f}",
        v,
        "calibration target (not an independent prediction); tolerance 0.6 +- 0.06, "
        "18.95 +- 0.6, R^2 >= 0.85",
    )


def _c5(res):
    """C5: tau_p in 0.05-0.16 s, t1 = 0.7 inside the implied range."""
    static = res["static"]
    frac = static["fraction_tau_in_paper_range"]
    inside = static["t1_07_inside_our_range"]
    v = REPRODUCED if frac == 1.0 and inside else PARTIAL if frac >= 0.5 or inside else NOT
    return _row(
        "C5",
        "tau_p between 0.05 and 0.16 s; t1 = 0.7 inside the implied 0.67-0.88",
        "text after Table 2",
        f"tau_p {static['tau_p_min']:.3f}-{static['tau_p_max']:.3f} s "
        f"({100 * frac:.0f} % of cycles in range); t1 range "
        f"{static['t1_range'][0]:.2f}-{static['t1_range'][1]:.2f}",
        v,
        "reproduced only if every cycle is in range and 0.7 is inside our t1 range; the mean "
        "tau_p per opening is a calibration target (the per-cycle range is not)",
    )


def _c6(res):
    """C6: CP-1 tracks 3.1 MPa/s but lags more than lambda 0.75."""
    cl = res["closed_loop"]
    a = cl["comparisons"]["A"]
    slope95 = a["lambda=0.95"]["realized_slope"][0]
    tracks = slope95 is not None and abs(slope95 - 3.1) <= 0.2 * 3.1
    slope95 = float("nan") if slope95 is None else slope95
    lags_more = _sig(cl["paired"]["A_lag_095_minus_075"], +1)
    worse = _sig(cl["paired"]["A_rms_095_minus_075"], +1)
    v = REPRODUCED if tracks and lags_more else PARTIAL if tracks or lags_more or worse else NOT
    return _row(
        "C6",
        "CP-1 (lambda 0.95) tracks 3.1 MPa/s but lags behind the set-point more than 0.75",
        "Fig 5, text",
        f"slope {slope95:.2f} MPa/s at 0.95; lag 0.95 - 0.75 = "
        f"{cl['paired']['A_lag_095_minus_075'][0]:.3f} s, RMS diff "
        f"{cl['paired']['A_rms_095_minus_075'][0]:.3f} MPa",
        v,
        "tracks = realised slope within 20 %; lags more = paired lag difference > 2 s.e.",
    )


def _c7(res):
    """C7: At 1.74 MPa/s a lower lambda tracks better but oscillates more."""
    cl = res["closed_loop"]
    better = _sig(cl["paired"]["D_rms_095_minus_075"], +1)
    osc = _sig(cl["paired"]["D_tv_095_minus_075"], -1)
    v = REPRODUCED if better and osc else PARTIAL if better or osc else NOT
    return _row(
        "C7",
        "At 1.74 MPa/s a lower lambda tracks better but oscillates more",
        "Fig 7, text",
        f"RMS 0.95 - 0.75 = {cl['paired']['D_rms_095_minus_075'][0]:.3f} MPa; "
        f"u TV 0.95 - 0.75 = {cl['paired']['D_tv_095_minus_075'][0]:.1f} %/s",
        v,
        "paired differences over shared cycles, > 2 s.e. (the paper compares CP-3 with CP-1, "
        "which also differ in slope)",
    )


def _c8(res):
    """C8: u_max 90 % oscillates more than 80 %; CP-4 within bounds."""
    cp = res["cp_runs"]
    cl = res["closed_loop"]
    more_osc = _sig(cl["paired"]["B_tv_90_minus_80"], +1)
    sat4 = cp["CP-4"]["saturated"]
    within = sat4 is not None and sat4 < 0.5
    sat4 = float("nan") if sat4 is None else sat4
    v = REPRODUCED if more_osc and within else PARTIAL if more_osc or within else NOT
    return _row(
        "C8",
        "u_max 90 % oscillates more than 80 %; CP-4 stays within bounds most of the filling",
        "Fig 8, text",
        f"u TV 90 - 80 = {cl['paired']['B_tv_90_minus_80'][0]:.1f} %/s; CP-4 saturated "
        f"{100 * sat4:.0f} % of filling samples",
        v,
        "oscillation = total variation of u per second; 'most' = saturated < 50 %; the second "
        "half is not an independent prediction: the press was calibrated on the slope at 80 % "
        "that the paper's CP-4 bound implies",
    )


def _c9(res):
    """C9: The observer reduces controller saturation."""
    cl = res["closed_loop"]
    c = cl["paired"]["C_sat_plain_minus_observer"]
    v = REPRODUCED if _sig(c, +1) else NOT
    return _row(
        "C9",
        "The observer and state feedback reduce controller saturation",
        "abstract, conclusions",
        f"saturated fraction plain - observer = {c[0]:.3f} +- {c[1]:.3f} (n={c[2]})",
        v,
        "paired difference over shared cycles > 2 s.e.",
    )


def _c10(res):
    """C10: A first-order model is adequate."""
    ident = res["identification"]
    cp = res["cp_runs"]
    pa = ident["apriori"]
    rms2 = cp["CP-2"]["rms_error"]
    first_ok = pa["first_below_second_all_lambda"]
    tracks_all = all(
        cp[k]["realized_slope"] is not None
        and abs(cp[k]["realized_slope"] - cp[k]["settings"]["slope"])
        <= 0.2 * cp[k]["settings"]["slope"]
        for k in cp
    )
    v = REPRODUCED if first_ok and tracks_all else PARTIAL if first_ok or tracks_all else NOT
    return _row(
        "C10",
        "A first-order model is adequate (identification and control)",
        "Table 4, conclusions",
        f"1st below 2nd (a-priori): {first_ok}; all CP slopes within 20 %: {tracks_all}; "
        f"CP-2 RMS {rms2:.2f} MPa",
        v,
        "needs both the Table 4 ordering and ramp tracking in every CP run",
    )


#: One rule per claim, in order: each takes the results (:func:`load_results`) and returns the
#: claim's row.
CLAIM_RULES = (_c1, _c2, _c3, _c4, _c5, _c6, _c7, _c8, _c9, _c10)


def evaluate_claims(res=None):
    """One row per claim C1-C10 with our figure and a verdict.

    Verdict rules are stated in each row's ``reason``; "partially" marks a
    claim whose direction holds but not all of it, or (C1, C3) holds under one of the
    two headline readings of y_e, the a-priori prediction and the simulation (every reading:
    :func:`eq35_verdicts`). Each claim is one rule of :data:`CLAIM_RULES`.

    Parameters
    ----------
    res : dict, optional
        The results (default :func:`load_results`).

    Returns
    -------
    list of dict
        ``id, paper, source, ours, verdict, reason`` per claim.
    """
    res = load_results() if res is None else res
    return [rule(res) for rule in CLAIM_RULES]


def forced_saturation(n_cycles=200, u_maxes=(15.0, 20.0), seed=0, slope=5.19, params=None):
    """C9 where the valve does saturate: the CP-4 ramp with lowered bounds, plain vs observer.

    Paired over the same seeded cycles (batch engine, lambda 0.75, t1 0.7, tau_o 0.04 s).

    Parameters
    ----------
    n_cycles : int, default 200
        Cycles per bound and form.
    u_maxes : sequence of float, default (15, 20)
        The lowered upper bounds (%).
    seed : int, default 0
        Press seed.
    slope : float, default 5.19
        The ramp (MPa/s), CP-4's.
    params : MachineParams, optional
        The press (default the calibrated one).

    Returns
    -------
    dict
        ``{u_max: {"plain", "observer", "diff": (mean, sd, n)}}`` of the saturated fraction of
        the closed-loop fill.
    """
    import numpy as np

    from molding.algorithms.controllers import pole_from_time_constant
    from molding.experiments import default_theta0
    from molding.experiments.batch import run_closed_loop_batch

    theta0 = default_theta0(seed, params)
    out = {}
    for u_max in u_maxes:
        sat = {}
        for name, pole in (("plain", None), ("observer", pole_from_time_constant(0.04, 0.02))):
            b = run_closed_loop_batch(
                n_cycles, 0.75, 0.7, 0.5, u_max, slope, observer_pole=pole, seed=seed,
                duration=CLOSED_LOOP_DURATION, theta0=theta0, progress=False, params=params,
            )  # fmt: skip
            sat[name] = b.metrics["saturated"]
        d = sat["plain"] - sat["observer"]
        d = d[np.isfinite(d)]
        out[float(u_max)] = {
            "plain": float(np.mean(sat["plain"])),
            "observer": float(np.mean(sat["observer"])),
            "diff": (float(d.mean()), float(d.std(ddof=1)), int(d.size)),
        }
    return out


def forced_saturation_row(fs):
    """Claim row C9b from :func:`forced_saturation`: reproduced if the observer saturates
    significantly less at every bound, partially at some.

    Parameters
    ----------
    fs : dict
        :func:`forced_saturation`.

    Returns
    -------
    dict
        The claims row.
    """
    hits = [_sig(r["diff"], +1) for r in fs.values()]
    v = REPRODUCED if all(hits) else PARTIAL if any(hits) else NOT
    ours = "; ".join(
        f"u_max {u:g} %: plain {r['plain']:.3f}, observer {r['observer']:.3f}, "
        f"diff {r['diff'][0]:+.4f} +- {r['diff'][1] / r['diff'][2] ** 0.5:.4f} (n={r['diff'][2]})"
        for u, r in fs.items()
    )
    return _row(
        "C9b",
        "C9 where the valve saturates (beyond the paper's runs): CP-4 ramp with lowered u_max",
        "abstract, conclusions (our test)",
        ours,
        v,
        "paired difference of the saturated fraction > 2 s.e. at each bound",
    )


def claims_markdown(rows):
    """The claims table as Markdown (with the ``robust`` column when the rows have one).

    Parameters
    ----------
    rows : list of dict
        Rows of :func:`evaluate_claims` (and C9b).

    Returns
    -------
    str
        The table (``results/claims.md``).
    """
    keys = ["id", "paper", "source", "ours", "verdict", "reason"]
    keys += ["robust"] if rows and "robust" in rows[0] else []
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        lines.append("| " + " | ".join(str(r[k]) for k in keys) + " |")
    return "\n".join(lines) + "\n"


#: Misprints, inconsistencies and unspecified choices: where, printed, what follows, our choice.
ERRATA = [
    (
        "eq 2",
        "A_n p_h - p_h A_b = K dp_h/dt",
        "A_h p_h - A_n p_n = m K dp_h/dt (A_b undefined; assumption 2 puts the ram acceleration K dp_h/dt times the mass m on the right)",
        "corrected form in notebook 01",
    ),
    (
        "eq 7",
        "K_p = A_h/A_n, tau_a = m K / A_h",
        "K_p = K_h A_h/A_n (eq 1's gain is missing); with the corrected eq 2 the zero is tau_a = -m K/A_h (right half plane); m is never defined",
        "structure only (two poles, one zero) is used",
    ),
    (
        "eq 8 vs eq 14",
        "numerator b0 z^-1 + b1 z^-2",
        "eq 14 names the same coefficients b1, b2",
        "molding uses eq 14's B = [b1, b2, ...]",
    ),
    (
        "eq 9",
        "difference equation 'for a constant input'",
        "the ZOH difference equation holds for any piecewise-constant input",
        "none needed",
    ),
    (
        "eq 11",
        "b1 = (1 + a1) K / tau",
        "b1 = (1 + a1) K (exact ZOH; the printed form has DC gain K/tau); checked against control.sample_system",
        "first_order_zoh implements the correct form",
    ),
    (
        "text before eq 15",
        "coefficients of the polynomials in equation (6), equation (5) is written",
        "equations (14) and (13)",
        "none needed",
    ),
    (
        "eq 16",
        "phi^T = [-y(k-1) ... y(k-na)  u(k-1) ... u(k-nb-1)]",
        "[-y(k-1) ... -y(k-na)  u(k-1) ... u(k-nb)] (nb parameters b1..b_nb)",
        "arx_regressor",
    ),
    (
        "eq 18",
        "sum_i lambda^(k-i) [y(k) - phi^T(k) theta]^2",
        "summand in the summation index: [y(i) - phi^T(i) theta]^2",
        "RecursiveLeastSquares, tested against weighted batch LS",
    ),
    (
        "eq 19",
        "'The least-squares solution [13]'",
        "the reference list has 10 entries; [7] (Astrom and Wittenmark) is meant",
        "none needed",
    ),
    (
        "text before eq 22",
        "substituting u(k) from equation (13) into equation (12)",
        "(21) into (20)",
        "none needed",
    ),
    (
        "eq 24",
        "[B H / K]_{z=1} = 1",
        "[B H / T]_{z=1} = 1 (unit static gain of eq 22), giving h = T(1)/B(1) = (1 - t1)/b1 as in eq 26",
        "pole_placement_first_order",
    ),
    ("eq 25, text", "t_1 written t_l and t_I", "the same pole t1", "none needed"),
    (
        "eq 30",
        "v(k) = -alpha_o v(k-1) + (1-t1)/h1 [r(k) + alpha_o r(k-1)] - g_o y(k) + (alpha_o - h) u(k-1)",
        "from eqs 28-29 with F A + z^-1 B G = T A_o: v(k) = alpha_o v(k-1) + h [r(k) - alpha_o r(k-1)] - g0 y(k) - (alpha_o + f1) u(k-1), f1 = t1 alpha_o / a1, g0 = -(t1 + alpha_o + f1 + a1)/b1; h1 undefined; the printed g_o and h are the plain-STR ones",
        "SelfTuningRegulator(observer_pole=...) implements the derived form",
    ),
    (
        "text after Table 2",
        "'tau_p = 0.04 s, which corresponds to alpha_o = 0.39 s'",
        "the observer time constant is tau_o; eq 29 gives alpha_o = exp(-0.02/0.04) = 0.607 (dimensionless); 0.39 = 1 - 0.607",
        "alpha_o = 0.607 from eq 29",
    ),
    (
        "text after Table 2 vs Table 3",
        "t1 = 0.7 chosen; Table 3 'set-point tau_p = 0.16'",
        "t1 = 0.7 means beta = 0.056 s; beta = 0.16 s would give t1 = 0.88",
        "t1 = 0.7 for the controller; tau_p = 0.16 s for the eq 33 packing set-point",
    ),
    (
        "Table 2 vs text",
        "staircase 10, 20, 40, 60 % (20 cycles)",
        "text: 'from 10% to 80% every 5 cycles'",
        "both run; the 10-80 % staircase is the default and the calibration target",
    ),
    (
        "Table 3",
        "barrel temperature 240/220/200/190 °C",
        "250/220/200/190 °C in Tables 1-2",
        "the press has one melt temperature (220 °C nominal) for all experiments",
    ),
    ("Table 3", "time constants 0.16 and 0.04 without unit", "seconds", "seconds"),
    (
        "Table 4",
        "second order, lambda 0.95: FPE 2.4002",
        "the other rows give FPE/V_N = 1.083 (n/N = 0.040, N = 100); 2.3617 x 1.0834 = 2.559",
        "transcribed as printed in data/paper; flagged",
    ),
    (
        "Table 4",
        "first order, lambda 0.75: 0.147 (3 digits)",
        "other entries have 4 decimals",
        "as printed",
    ),
    (
        "Table 4 and eq 35",
        "N not given",
        "the FPE/V_N ratios imply n/N = 0.020 (n = 2) and 0.040 (n = 4), i.e. N ~ 100 samples (2 s at 0.02 s)",
        "the press is calibrated to a filling record of 100 +- 25 samples (its V_N stays a prediction)",
    ),
    (
        "eq 35",
        "V_N called 'the minimum values of the summation of square error'",
        "defined as a mean (1/N) sum 1/2 e^2; y_e(k, theta) can be read as the a-priori or the "
        "a-posteriori one-step prediction, the final estimate's one-step prediction or the "
        "simulation of the final model",
        "all four readings computed (notebook 02), over the whole record and after a burn-in of "
        f"{BURN_IN} samples fixed in advance; C1-C3's verdict under each beside the headline rule "
        "(a-priori and simulation, kept from before the other two were scored; "
        "results/eq35_readings.md)",
    ),
    (
        "text after Table 2, text on CP-4",
        "tau_p 0.05-0.16 s; CP-4's controller at its 80 % bound at times",
        "a press of that regime: slow packing, and a slope at 80 % a little above 5.19 MPa/s",
        "both are calibration targets of the press (molding.calibration, targets 5 and 6)",
    ),
    (
        "text, CP-1",
        "'A value of lambda = 0.75 was used ... as suggested from results in Table 3'",
        "Table 4 holds the lambda comparison",
        "none needed",
    ),
    (
        "text, CP-3/CP-4",
        "lower lambda 'performs better' (Fig 7 vs Fig 5); u_max 90 % 'too high' (Fig 8)",
        "CP-3 differs from CP-1 in lambda and slope; CP-4 differs from CP-2/3 in u_max and slope; the text also calls CP-4 both oscillatory because the bound is too high and less oscillatory at 80 %",
        "controlled comparisons with one factor changed (notebook 04)",
    ),
    ("Fig 6", "CP-2 figure", "never discussed in the text", "shown and compared with CP-1"),
    (
        "abstract",
        "'first-order observer and state feedback'",
        "eqs 28-31 are an input-output controller with an observer polynomial; no state feedback gain appears",
        "implemented as eqs 28-31",
    ),
    (
        "unspecified",
        "theta0, P0, start of estimation, open-loop duration, set-point origin, slope and peak definitions",
        "not given",
        "theta0 = lambda-1 fit of the dynamic record, P0 = 100 I in closed loop (1e4 I in identification), STR after 25 % fill at 10 %, ramp from the measured pressure at take-over; definitions in molding.experiments",
    ),
]


def claims_changes(before, after):
    """Markdown table of each claim's verdict before and after a change of the press.

    Parameters
    ----------
    before, after : list of dict
        Rows of :func:`evaluate_claims` (or of ``claims.csv``); a claim present in only one is
        listed with a dash.

    Returns
    -------
    str
        The table (``results/claims_changes.md``).
    """
    old = {r["id"]: r for r in before}
    new = {r["id"]: r for r in after}
    lines = [
        "| id | verdict before | verdict now | changed | our figure before | our figure now |",
        "|---|---|---|---|---|---|",
    ]
    for cid in list(old) + [c for c in new if c not in old]:
        a, b = old.get(cid, {}), new.get(cid, {})
        va, vb = a.get("verdict", "-"), b.get("verdict", "-")
        lines.append(
            f"| {cid} | {va} | {vb} | {'**yes**' if va != vb else 'no'} | "
            f"{a.get('ours', '-')} | {b.get('ours', '-')} |"
        )
    return "\n".join(lines) + "\n"


def _lower_first(text):
    """``text`` with a capital first letter lowered, unless it starts a name ("CP-1")."""
    return text[0].lower() + text[1:] if text[1:2].islower() else text


def story_markdown(rows):
    """The claims as prose: what reproduced, what partially, what did not, each claim with our
    figure and the rule that decided.

    Parameters
    ----------
    rows : list of dict
        Rows of :func:`evaluate_claims`.

    Returns
    -------
    str
        Markdown rendered from ``rows``.
    """
    heads = {
        REPRODUCED: "What reproduced",
        PARTIAL: "What reproduced only in part",
        NOT: "What did not reproduce",
    }
    out = []
    for verdict, head in heads.items():
        group = [r for r in rows if r["verdict"] == verdict]
        if not group:
            continue
        out.append(f"**{head}** ({len(group)} of {len(rows)} claims).")
        out += [
            f"- *{r['id']}*: the paper says {_lower_first(r['paper'])} "
            f"({r['source']}). On the press: {r['ours']}. Rule: {r['reason']}."
            for r in group
        ]
        out.append("")
    return "\n".join(out).strip() + "\n"


def why_markdown(res, fs, met):
    """Why the verdicts came out as they did, in prose rendered from the numbers.

    Every number and every "holds / does not hold" is taken from the arguments, so the text
    follows a rerun on another press.

    Parameters
    ----------
    res : dict
        :func:`load_results`.
    fs : dict
        :func:`forced_saturation`.
    met : dict
        The press's ``provenance["requirements_met"]`` (calibration targets 1-7).

    Returns
    -------
    str
        Markdown (``results/claims_why.md``).
    """
    ident, static, cp = res["identification"], res["static"], res["cp_runs"]
    paired = res["closed_loop"]["paired"]
    whole = ident["apriori"]["first_below_second_all_lambda"]
    burn = ident["apriori_burn"]["first_below_second_all_lambda"]
    ident_text = (
        f"**Identification (C1-C3).** Over the whole filling record (cycle 0: "
        f"{ident['n_samples_filling_cycle0']} samples, the paper's record implies about 100) the "
        f"a-priori V_N of the first-order model at lambda = 0.75 is "
        f"{ident['vn_first_order_075']:.3g} MPa^2 against the paper's "
        f"{ident['paper_vn_first_order_075']:.3g}: the estimator starts at theta0 = 0 with "
        "P0 = 10^4 I, so its first predictions are made before it has seen the plant, and one of "
        "them can be as large as the pressure itself (notebook 02 plots every term). After the "
        f"{ident['burn_in_samples']}-sample burn-in it is {ident['vn_first_order_075_burn']:.3g} "
        "MPa^2. "
    )
    if whole and not burn:
        ident_text += (
            "The first-order model is below the second at every lambda over the whole record but "
            "not after the burn-in: the V_N ordering of C1 is made in the start-up samples, "
            "where the model with four parameters to learn errs more; once both have started, "
            "the second order predicts as well or better at some lambda. "
        )
    elif whole and burn:
        ident_text += "The V_N ordering of C1 holds over the whole record and after the burn-in. "
    else:
        ident_text += "The first-order model is not below the second at every lambda. "
    ident_text += (
        "The paper's trend of V_N with lambda (C3) "
        + ("appears" if ident["apriori"]["first_grows_with_lambda"] else "does not appear")
        + " in the a-priori errors"
        + (
            ""
            if ident["apriori"]["first_grows_with_lambda"]
            == ident["apriori_burn"]["first_grows_with_lambda"]
            else " (the burn-in changes it)"
        )
        + "; the paper does not say which reading of y_e in eq 35 it scored."
    )
    verdicts = eq35_verdicts(ident)
    if {r["reading"] for r in verdicts} == set(READING_NAMES):

        def holding(cid=None):
            return [name for key, name in READING_NAMES.items()
                    if all(r["holds"] for r in verdicts
                           if r["reading"] == key and cid in (None, r["claim"]))]  # fmt: skip

        every = holding()
        ident_text += (
            " Of its four readings (`results/eq35_readings.md`), C1's ordering holds under "
            f"{', '.join(holding('C1')) or 'none'}, C2's under {', '.join(holding('C2')) or 'none'}"
            f" and C3's trend under {', '.join(holding('C3')) or 'none'}; "
            + (f"all three hold under {', '.join(every)}." if every else "none gives all three.")
        )
    e = static["eq34"]
    static_text = (
        "**Static experiment (C4, C5).** Both are calibration targets, so agreement is by "
        f"construction where it occurs. Seed 0's staircase gives p_pp = {e['intercept']:.2f} + "
        f"{e['coefficient']:.3f} slope (R^2 = {e['r2']:.2f}); the calibration's target on the "
        "fit pooled over seeds 0-2 is "
        + ("met" if all(met[k] for k in met if k.startswith("1_")) else "not met in full")
        + " (notebook 03)"
        + (
            "; its R^2 falls short because the press's line bends: the peak pressure levels off "
            "at large openings, where the relief setting caps the pressure and the pump the flow. "
            if not met["1_eq34_r2"]
            else ". "
        )
        + "Every per-opening mean tau_p lies in the paper's 0.05-0.16 s "
        + ("" if met["5_tau_p_in_range"] else "(not on every seed) ")
        + f"but {100 * (1 - static['fraction_tau_in_paper_range']):.0f} % of single cycles fall "
        "outside, which the rule of C5 counts."
    )
    sat4 = cp["CP-4"]["saturated"]
    d = paired["C_sat_plain_minus_observer"]
    control_text = (
        "**Control (C6-C10).** Every CP ramp is followed "
        + (
            "within 20 % of its slope"
            if all(
                abs(r["realized_slope"] / r["settings"]["slope"] - 1) <= 0.2 for r in cp.values()
            )
            else "but not every one within 20 % of its slope"
        )
        + f" (CP-2 RMS error {cp['CP-2']['rms_error']:.2f} MPa). The differences the paper draws "
        "between lambda = 0.95 and 0.75 and between the 90 % and 80 % bounds are judged by paired "
        "differences over shared cycles against twice their standard error (C6-C8; each row "
        "gives the direction and size on the press). "
        f"In CP-4 the valve sits at a bound for {100 * sat4:.0f} % of the closed-loop fill, and in "
        f"the paper's runs the paired plain - observer difference of the saturated fraction is "
        f"{d[0]:+.3f} (standard error {d[1] / max(d[2], 1) ** 0.5:.3f})"
        + (
            ": with the valve so rarely at its bounds the observer has little to act on, so C9 "
            "can hardly show in the paper's own runs. "
            if sat4 < 0.1
            else ". "
        )
        + "Where the bound is lowered (C9b) the plain STR's valve is saturated for "
        + " and ".join(f"{100 * r['plain']:.0f} %" for r in fs.values())
        + " of the fill and the observer form "
        + (
            "saturates significantly less at every bound"
            + (
                ": the paper's mechanism is there, only not in its own runs on this press."
                if not _sig(d, +1)
                else "."
            )
            if all(_sig(r["diff"], +1) for r in fs.values())
            else "does not saturate significantly less at every bound."
        )
    )
    return "\n\n".join([ident_text, static_text, control_text]) + "\n"


def errata_markdown():
    """The errata list as Markdown.

    Returns
    -------
    str
        ``results/errata.md``: every misprint and unspecified choice with the choice made.
    """
    lines = [
        "# Errata and replication notes",
        "",
        "Every misprint, inconsistency or unspecified choice met while replicating the paper:",
        "where it is, what is printed, what follows from the paper's own equations, and the",
        "choice this replication made.",
        "",
        "| # | where | printed | follows | our choice |",
        "|---|---|---|---|---|",
    ]
    for i, (where, printed, follows, choice) in enumerate(ERRATA, 1):
        lines.append(f"| {i} | {where} | {printed} | {follows} | {choice} |")
    return "\n".join(lines) + "\n"
