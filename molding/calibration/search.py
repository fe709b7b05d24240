"""Calibrate the virtual press on the paper's *static* facts only, across seeds.

Usage::

    python -m molding.calibration [--maxiter N] [--popsize N] [--workers N]
                                  [--output data/machine_params.json]
    python -m molding.calibration --reevaluate [--output data/machine_params.json]

(``--reevaluate``: recompute the saved press's report on the current
integration of the press, parameters unchanged; :func:`reevaluate`.)

What is fitted, and on what (nothing else is tuned). Every target is a fact
the paper states about its press, none is a result under test; all are
*required* (:func:`requirements_met`):

1. eq (34) on the static staircase (Table 2, 10 -> 80 %, 5 cycles each,
   dt = 0.04 s), fitted on the cycles of seeds 0, 1 and 2 pooled (75
   cycles): coefficient 0.6 +- 0.06 s, intercept 18.95 +- 0.6 MPa,
   R^2 >= 0.85. Each seed's own fit is reported (one 25-cycle staircase is
   too noisy to calibrate on).
2. The static filling slopes cover the CP set-points 1.74-5.19 MPa/s, on
   each seed.
3. Every static cycle fills within the 13 s injection time, on each seed.
4. The filling record of the dynamic experiment (Table 1,
   ``dynamic_open_loop(...).mask("filling")``) has 100 +- 25 samples on
   each seed: the record length that Table 4's FPE/V_N ratios imply
   (n/N = 0.02 for n = 2). Its V_N stays a prediction.
5. tau_p of eq (33): the mean per opening lies in 0.05-0.16 s (the text
   after Table 2) at every opening, on each seed.
6. The mean static slope at 80 % lies in 5.5-10 MPa/s on each seed: a
   little above CP-4's 5.19 MPa/s, since the text has CP-4's controller at
   its 80 % bound at times.
7. Every parameter of the press lies in its typical range for a small
   reciprocating-screw machine (``MachineParams`` field metadata
   ``typical`` and ``source``; :func:`implausible_parameters`). The search
   bounds of the calibrated parameters *are* those ranges.

The transducer noise is not calibrated: 0.05 MPa (:data:`REALISTIC_NOISE`),
so every V_N of Table 4 is a prediction.

Search: :func:`scipy.optimize.differential_evolution` (seeded, Sobol
start, in log10 of each parameter since the ranges span decades) on hinge
residuals with a margin inside every band. The objective is step-like (fill
times and record lengths are counted in samples), so no gradient polish.
The result is saved with units, provenance (command, seed, search) and every
target's value per seed.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import math
import multiprocessing
import sys
import time

import numpy as np
from scipy import optimize

from molding.experiments import (
    TEXT_OPENINGS,
    dynamic_open_loop,
    fit_peak_slope,
    static_open_loop,
)
from molding.press.machine import MachineParams, typical_range
from molding.utils import exact
from molding.utils import validation as v
from molding.utils.paths import user_data

__all__ = [
    "CALIBRATED",
    "REALISTIC_NOISE",
    "SEEDS",
    "TARGETS",
    "search_bounds",
    "seed_facts",
    "evaluate",
    "implausible_parameters",
    "parameters_at_bounds",
    "residuals",
    "excess",
    "calibrate",
    "reevaluate",
    "shortfalls",
    "requirements_met",
    "targets_markdown",
    "main",
]

#: The parameters the search moves; its bounds are their typical ranges.
CALIBRATED = (
    "supply_pressure",
    "area_ratio",
    "oil_volume",
    "valve_flow_coefficient",
    "line_conductance",
    "pump_flow",
    "leakage_conductance",
    "oil_bulk_modulus",
    "delivery_resistance",
    "cavity_front_resistance",
    "gate_skin_rate",
    "gate_skin_erosion",
    "gate_thickness",
    "cavity_skin_rate",
)

#: Transducer noise std (MPa): about 0.05 % of a 100 MPa full scale, a
#: typical piezoelectric chain.
REALISTIC_NOISE = 0.05

#: The seeds every target is evaluated on.
SEEDS = (0, 1, 2)

TARGETS = {
    "eq34_coefficient": (0.6, 0.06),
    "eq34_intercept": (18.95, 0.6),
    "r2_min": 0.85,
    "slope_low": 1.74,
    "slope_high": 5.19,
    "injection_time": 13.0,
    "filling_samples": (100, 25),
    "tau_p_range": (0.05, 0.16),
    "slope_80_range": (5.5, 10.0),
}


def search_bounds(start=None, span=None):
    """The search box of :data:`CALIBRATED`: their typical ranges, in log10.

    Parameters
    ----------
    start : MachineParams, optional
        A press to refine around.
    span : float, optional
        With ``start``: each range is narrowed to ``span`` decades either side of the start's
        value.

    Returns
    -------
    list of tuple
        ``[(log10 low, log10 high)]``, one per calibrated parameter.
    """
    out = []
    for name in CALIBRATED:
        # math.log10, the C library's (numpy's rounds differently on AVX-512 CPUs)
        lo, hi = (math.log10(b) for b in typical_range(name))
        if start is not None and span is not None:
            x = math.log10(getattr(start, name))
            lo, hi = max(lo, x - span), min(hi, x + span)
        out.append((float(lo), float(hi)))
    return out


def _with(base, x):
    return base.replace(**{k: float(10.0**xi) for k, xi in zip(CALIBRATED, x, strict=True)})


def seed_facts(params, seed):
    """The static and dynamic facts of the press on one seed.

    Parameters
    ----------
    params : MachineParams
        The press.
    seed : int
        Press seed.

    Returns
    -------
    dict
        The staircase fit (``coefficient``, ``intercept``, ``r2``), ``slope_min`` and
        ``slope_max`` (MPa/s), per opening the mean slope, the mean and sd of tau_p (s) and the
        largest fill time (s), ``short_shots`` and ``filling_samples`` of the dynamic
        experiment; ``slope``/``peak`` hold the cycles for the pooled fit.
    """
    res = static_open_loop(TEXT_OPENINGS, 5, dt=0.04, seed=seed, params=params)
    out = {"short_shots": int(np.sum(~np.isfinite(res.slope) | ~np.isfinite(res.fill_time)))}
    out.update(_eq34(res.slope, res.peak))
    out["by_opening"] = {
        str(u): {
            "slope_MPa_per_s": _finite(np.nanmean, res.slope[sel]),
            "tau_p_s": _finite(np.nanmean, res.tau_p[sel]),
            "tau_p_sd_s": _finite(np.nanstd, res.tau_p[sel]),
            "fill_time_max_s": _finite(np.nanmax, res.fill_time[sel]),
        }
        for u in TEXT_OPENINGS
        for sel in [res.opening == u]
    }
    out["slope_min_MPa_per_s"] = _finite(np.nanmin, res.slope)
    out["slope_max_MPa_per_s"] = _finite(np.nanmax, res.slope)
    out["fill_time_max_s"] = _finite(np.nanmax, res.fill_time)
    out["filling_samples"] = int(dynamic_open_loop(seed=seed, params=params).mask("filling").sum())
    out["slope"], out["peak"] = res.slope, res.peak
    return out


def _eq34(slope, peak):
    """``coefficient``, ``intercept`` and ``r2`` of the eq (34) fit (NaN, NaN, 0
    when too few cycles are finite to fit)."""
    try:
        fit = fit_peak_slope(slope, peak)
    except ValueError:
        return {"coefficient": np.nan, "intercept": np.nan, "r2": 0.0}
    return {"coefficient": fit.coefficient, "intercept": fit.intercept, "r2": fit.r2}


def _finite(reduce, x):
    """``reduce`` (a NaN-ignoring numpy reduction) of ``x``, NaN when nothing is finite."""
    return float(reduce(x)) if np.any(np.isfinite(x)) else np.nan


def evaluate(params, seeds=SEEDS):
    """Every calibration target's value on the press.

    Parameters
    ----------
    params : MachineParams
        The press.
    seeds : sequence of int, default (0, 1, 2)
        The press seeds, pooled for the eq 34 fit.

    Returns
    -------
    dict
        ``{"pooled": fit, "per_seed": {seed: seed_facts}}``.
    """
    facts = {seed: seed_facts(params, seed) for seed in seeds}
    slope = np.concatenate([f.pop("slope") for f in facts.values()])
    peak = np.concatenate([f.pop("peak") for f in facts.values()])
    pooled = _eq34(slope, peak)
    pooled["n"] = int(np.sum(np.isfinite(slope) & np.isfinite(peak)))
    return {
        "seeds": list(seeds),
        "pooled": pooled,
        "per_seed": {str(s): f for s, f in facts.items()},
        "implausible_parameters": implausible_parameters(params),
    }


def implausible_parameters(params):
    """The press parameters outside their typical range (target 7).

    Parameters
    ----------
    params : MachineParams
        The press.

    Returns
    -------
    list of str
        Their names.
    """
    out = []
    for name in MachineParams.units():
        rng = typical_range(name)
        if rng is not None and not rng[0] <= getattr(params, name) <= rng[1]:
            out.append(name)
    return out


def parameters_at_bounds(params, bounds=None):
    """The parameters of :data:`CALIBRATED` within 2 % (of the log10 range) of a bound.

    Parameters
    ----------
    params : MachineParams
        The press.
    bounds : list of tuple, optional
        ``[(log10 low, log10 high)]``, for instance a refining search's (default their typical
        ranges).

    Returns
    -------
    list of str
        Their names.
    """
    bounds = search_bounds() if bounds is None else bounds
    out = []
    for name, (a, b) in zip(CALIBRATED, bounds, strict=True):
        x = math.log10(getattr(params, name))
        if min(x - a, b - x) <= 0.02 * (b - a):
            out.append(name)
    return out


def _bands():
    """The target bands of :data:`TARGETS`, unpacked: eq 34 coefficient and
    intercept (centre, half-width), filling samples (centre, half-width),
    tau_p and 80 % slope (low, high)."""
    keys = ("eq34_coefficient", "eq34_intercept", "filling_samples", "tau_p_range",
            "slope_80_range")  # fmt: skip
    return tuple(x for k in keys for x in TARGETS[k])


def _hinge(x):
    return max(x, 0.0) if np.isfinite(x) else 10.0


def residuals(report):
    """Hinge residuals of every target (0 inside its band with a margin).

    Parameters
    ----------
    report : dict
        A result of :func:`evaluate` (``provenance["residuals"]`` of a calibrated press).

    Returns
    -------
    numpy.ndarray
        One residual per target term.
    """
    c0, cs, i0, is_, n0, ns, tlo, thi, slo, shi = _bands()
    pooled = report["pooled"]
    r = [
        _hinge(abs(pooled["coefficient"] - c0) - 0.6 * cs) / cs,
        _hinge(abs(pooled["intercept"] - i0) - 0.6 * is_) / is_,
        _hinge(TARGETS["r2_min"] + 0.02 - pooled["r2"]) / 0.05,
    ]
    for f in report["per_seed"].values():
        taus = np.array([b["tau_p_s"] for b in f["by_opening"].values()])
        taus = np.where(np.isfinite(taus), taus, 0.0)
        tau_miss = np.maximum(1.1 * tlo - taus, 0) + np.maximum(taus - 0.95 * thi, 0)
        s80 = f["by_opening"]["80.0"]["slope_MPa_per_s"]
        r += [
            f["short_shots"] * 5.0,
            _hinge(f["slope_min_MPa_per_s"] - 0.95 * TARGETS["slope_low"]) / 0.3,
            _hinge(1.05 * TARGETS["slope_high"] - f["slope_max_MPa_per_s"]) / 0.3,
            _hinge(f["fill_time_max_s"] - (TARGETS["injection_time"] - 1.0)),
            _hinge(abs(f["filling_samples"] - n0) - 0.8 * ns) / 10.0,
            tau_miss.max() / 0.01,
            _hinge(slo + 0.4 - s80) / 0.5 + _hinge(s80 - shi + 0.5) / 0.5,
        ]
    return np.array(r)


def _cost(x, base, allowed=None):
    report = evaluate(_with(base, x))
    r = residuals(report) if allowed is None else excess(shortfalls(report), allowed)
    return exact.dot(r, r)


#: The unit each target's shortfall is measured in by :func:`excess` (its band's
#: half-width, or the scale :func:`residuals` uses).
SHORTFALL_SCALES = {
    "1_eq34_coefficient": TARGETS["eq34_coefficient"][1],
    "1_eq34_intercept": TARGETS["eq34_intercept"][1],
    "1_eq34_r2": 0.05,
    "2_slopes_cover_cp": 0.3,
    "3_fills_within_injection_time": 1.0,
    "4_filling_record_100_samples": 10.0,
    "5_tau_p_in_range": 0.01,
    "6_slope_80pct_in_range": 0.5,
    "7_parameters_plausible": 1.0,
}


def excess(miss, allowed):
    """Scaled excess of each :func:`shortfalls` entry over an allowed one.

    Parameters
    ----------
    miss : dict
        :func:`shortfalls` of a press.
    allowed : dict
        The allowed shortfalls (for instance the reference press's).

    Returns
    -------
    numpy.ndarray
        Per target the excess in its scale (0 where ``miss <= allowed``; a non-finite miss
        counts as 100 units).
    """
    return np.array([
        min(max(miss[k] - allowed[k], 0.0) / scale, 100.0) for k, scale in SHORTFALL_SCALES.items()
    ])  # fmt: skip


@contextlib.contextmanager
def _evaluator(workers):
    """The map the search evaluates a generation with: ``map`` in this process, or a pool of
    ``workers`` processes handing out one press at a time (scipy's own pool hands out a
    generation in eight blocks, so a block of slow presses leaves the other worker idle at
    the generation's end). The outcome does not depend on it: the search's updating is
    deferred to the end of each generation."""
    workers = v.nonneg_int("workers", workers, minimum=1)
    if workers == 1:
        yield map
        return
    with multiprocessing.Pool(workers) as pool:
        yield functools.partial(pool.map, chunksize=1)


def calibrate(
    seed=0,
    maxiter=40,
    popsize=8,
    base=None,
    workers=1,
    log=print,
    start=None,
    span=None,
    include_start=True,
    allowed=None,
    stop_at=None,
):
    """Run the whole calibration and return the calibrated :class:`MachineParams`.

    Parameters
    ----------
    seed : int
        Seed of the differential evolution.
    maxiter, popsize : int
        Generations and population size (per parameter) of the search.
    base : MachineParams, optional
        The press whose uncalibrated parameters are kept (default: the
        package defaults with :data:`REALISTIC_NOISE`).
    workers : int
        Processes evaluating the population.
    log : callable or None
        Progress printer.
    start : MachineParams, optional
        A previous calibration: its values join the first population and,
        with ``span`` (decades), narrow the search ranges around it.
    span : float, optional
        Half-width in decades of a refining search around ``start``.
    include_start : bool
        Whether ``start`` joins the first population (False: only the search
        box is centred on it, the population is the seed's own Sobol draw).
    allowed : dict, optional
        :func:`shortfalls` a press may have at no cost: the search then
        minimises the :func:`excess` over them (zero for every press at least
        as good), instead of the hinge :func:`residuals`.
    stop_at : float, optional
        Halt the search after the first generation whose best cost is at or
        below this (e.g. 0 with ``allowed``: the first press found as good).

    Returns
    -------
    MachineParams
        The calibrated press, with the search and every target's value per
        seed in ``provenance``.
    """
    base = MachineParams(pressure_noise=REALISTIC_NOISE) if base is None else base
    if span is not None and (start is None or not span > 0):
        raise ValueError(f"span must be > 0 decades and needs a start press, got span={span!r}")
    bounds = search_bounds(start, span)
    x0 = None
    if start is not None and include_start:
        x0 = np.clip([math.log10(getattr(start, k)) for k in CALIBRATED], *np.array(bounds).T)
    t0 = time.perf_counter()
    log = log or (lambda _: None)

    def progress(intermediate_result):
        log(f"  {time.perf_counter() - t0:6.0f} s: best cost {intermediate_result.fun:.4g}")
        return stop_at is not None and intermediate_result.fun <= stop_at

    with _evaluator(workers) as evaluate_all:
        de = optimize.differential_evolution(
            _cost,
            bounds,
            args=(base, allowed),
            seed=seed,
            maxiter=maxiter,
            popsize=popsize,
            tol=1e-8,
            polish=False,
            init="sobol",
            x0=x0,
            updating="deferred",
            workers=evaluate_all,
            callback=progress,
        )
    log(
        f"global search: cost {de.fun:.4g} after {de.nfev} evaluations ({time.perf_counter() - t0:.0f} s)"
    )
    params = _with(base, de.x)
    report = evaluate(params)
    at_bounds = parameters_at_bounds(params)
    at_search_bounds = parameters_at_bounds(params, bounds)
    params.provenance = {
        "command": "python -m molding.calibration",
        "seed": seed,
        "search": {"maxiter": maxiter, "popsize": popsize, "evaluations": int(de.nfev),
                   "cost": float(de.fun), "space": "log10 of each parameter",
                   "objective": "hinge residuals" if allowed is None else
                   {"excess over the allowed shortfalls": allowed},
                   "stop_at": stop_at,
                   "bounds_log10": dict(zip(CALIBRATED, bounds, strict=True)),
                   "start": None if start is None else {k: getattr(start, k) for k in CALIBRATED}},
        "calibrated": {k: list(typical_range(k)) for k in CALIBRATED},
        "targets": TARGETS,
        "residuals": report,
        "parameters_at_bounds": at_bounds,
        "parameters_at_search_bounds": at_search_bounds,
        "parameters_at_bounds_rule": "within 2 % of the log10 range (typical, or searched) of a bound",
        "requirements_met": requirements_met(report),
        "seconds": round(time.perf_counter() - t0, 1),
    }  # fmt: skip
    return params


def _leaves(tree, key=""):
    """The ``(key, number)`` pairs of a nested report, flattened in key order."""
    if isinstance(tree, dict):
        return [x for k in sorted(tree) for x in _leaves(tree[k], k)]
    if isinstance(tree, (list, tuple)):
        return [x for v in tree for x in _leaves(v, key)]
    return [(key, float(tree))] if isinstance(tree, (int, float)) else []


def reevaluate(params, note="report recomputed on the current integration of the press"):
    """The press with its calibration report recomputed, parameters unchanged.

    For a change of how the press is integrated (not of its equations or
    parameters): ``provenance["residuals"]`` and ``["requirements_met"]`` are
    recomputed with :func:`evaluate`; the search record stays as it was run,
    and ``provenance["reevaluated"]`` gives ``note``, the largest relative
    change of any reported number (and which) and the search's objective at
    the press before and after (an earlier such record kept as its ``earlier``).

    Parameters
    ----------
    params : MachineParams
        A calibrated press (its provenance holds a report of :func:`evaluate`).
    note : str
        Why the report was recomputed.

    Returns
    -------
    MachineParams
    """
    old = params.provenance.get("residuals")
    if not isinstance(old, dict) or "per_seed" not in old:
        raise ValueError(
            "params must be a calibrated press (provenance['residuals'] is its report)"
        )
    report = evaluate(params, seeds=old["seeds"])
    change, at = 0.0, None
    for (key, a), (_, b) in zip(_leaves(old), _leaves(report), strict=True):
        rel = abs(b - a) / max(abs(a), 1e-300) if np.isfinite(a) and np.isfinite(b) else 0.0
        if rel > change:
            change, at = rel, key
    cost = {}
    for when, rep_ in (("before", old), ("after", report)):
        r = residuals(rep_)
        cost[when] = exact.dot(r, r)
    pv = dict(params.provenance)
    pv.update(residuals=report, requirements_met=requirements_met(report))
    pv["reevaluated"] = {"note": note, "largest_relative_change": change, "at": at,
                         "hinge_cost": cost}  # fmt: skip
    if "reevaluated" in params.provenance:  # the record of an earlier re-evaluation is kept
        pv["reevaluated"]["earlier"] = params.provenance["reevaluated"]
    return params.replace(provenance=pv)


def _miss(x, lo, hi):
    """How far ``x`` lies outside ``[lo, hi]`` (0 inside, inf when ``x`` is not finite)."""
    return max(lo - x, x - hi, 0.0) if np.isfinite(x) else np.inf


def shortfalls(report):
    """By how much a report misses each required target 1-7 (0 = met).

    In the target's own unit, the worst seed: eq (34) coefficient (s) and intercept (MPa)
    outside their bands, R^2 below its floor; the slopes' gap to covering the CP set-points
    (MPa/s); short shots (count) plus the largest fill time past the injection time (s);
    filling-record samples outside 100 +- 25; the worst per-opening mean tau_p outside
    0.05-0.16 s; the 80 % slope outside 5.5-10 MPa/s; the number of implausible parameters.
    Non-finite values count as an infinite miss.

    Parameters
    ----------
    report : dict
        A result of :func:`evaluate` (``provenance["residuals"]`` of a calibrated press).

    Returns
    -------
    dict
        ``{target: miss}``.
    """
    c0, cs, i0, is_, n0, ns, tlo, thi, slo, shi = _bands()
    pooled = report["pooled"]
    seeds = list(report["per_seed"].values())
    return {
        "1_eq34_coefficient": _miss(pooled["coefficient"], c0 - cs, c0 + cs),
        "1_eq34_intercept": _miss(pooled["intercept"], i0 - is_, i0 + is_),
        "1_eq34_r2": _miss(pooled["r2"], TARGETS["r2_min"], np.inf),
        "2_slopes_cover_cp": max(
            max(_miss(f["slope_min_MPa_per_s"], -np.inf, TARGETS["slope_low"]),
                _miss(f["slope_max_MPa_per_s"], TARGETS["slope_high"], np.inf))
            for f in seeds
        ),
        "3_fills_within_injection_time": max(
            f["short_shots"] + _miss(f["fill_time_max_s"], -np.inf, TARGETS["injection_time"])
            for f in seeds
        ),
        "4_filling_record_100_samples": max(
            _miss(f["filling_samples"], n0 - ns, n0 + ns) for f in seeds
        ),
        "5_tau_p_in_range": max(
            _miss(b["tau_p_s"], tlo, thi) for f in seeds for b in f["by_opening"].values()
        ),
        "6_slope_80pct_in_range": max(
            _miss(f["by_opening"]["80.0"]["slope_MPa_per_s"], slo, shi) for f in seeds
        ),
        "7_parameters_plausible": float(len(report["implausible_parameters"])),
    }  # fmt: skip


def requirements_met(report):
    """Which of the required targets 1-7 a report meets (all seeds): those whose
    :func:`shortfalls` entry is 0.

    Parameters
    ----------
    report : dict
        A result of :func:`evaluate` (``provenance["residuals"]`` of a calibrated press).

    Returns
    -------
    dict
        ``{target: bool}``.
    """
    return {k: bool(miss == 0) for k, miss in shortfalls(report).items()}


def main(argv=None):
    ap = argparse.ArgumentParser(
        prog="python -m molding.calibration",
        description="Calibrate the virtual press (static facts only).",
    )
    ap.add_argument("--output", default=None,
                    help="default data/machine_params.json (the checkout's; else below the "
                         "current directory)")  # fmt: skip
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--maxiter", type=int, default=40)
    ap.add_argument("--popsize", type=int, default=8)
    ap.add_argument("--workers", type=int, default=1, help="processes for the global search")
    ap.add_argument("--start", help="a previous calibration (JSON) to refine around")
    ap.add_argument("--span", type=float, help="decades either side of --start to search")
    ap.add_argument("--reevaluate", action="store_true",
                    help="recompute the report of the press in --output (no search)")  # fmt: skip
    args = ap.parse_args(argv)
    args.output = args.output or str(user_data("machine_params.json"))
    if args.reevaluate:
        params = reevaluate(MachineParams.from_json(args.output))
        params.to_json(args.output)
        print(json.dumps(params.provenance["reevaluated"], indent=1))
        return 0
    start = MachineParams.from_json(args.start) if args.start else None
    params = calibrate(
        seed=args.seed,
        maxiter=args.maxiter,
        popsize=args.popsize,
        workers=args.workers,
        start=start,
        span=args.span,
    )
    params.provenance["command"] = "python -m molding.calibration " + " ".join(argv or sys.argv[1:])
    params.to_json(args.output)
    print(params.to_json())
    return 0


def targets_markdown(report, at_bounds=None):
    """Markdown table of targets 1-7: required band, value per seed and pooled, met or not.

    Per seed: the seed's own eq (34) fit; the range of the slopes, of the per-opening mean tau_p
    (with the largest per-cycle sd) and the largest fill time; the filling record length; the
    mean slope at 80 %.

    Parameters
    ----------
    report : dict
        A result of :func:`evaluate` (``provenance["residuals"]`` of a calibrated press).
    at_bounds : list of str, optional
        Names (for instance ``provenance["parameters_at_bounds"]``): a last, informative row
        lists the parameters inside but at an end of their typical range.

    Returns
    -------
    str
        The table (``results/calibration_targets.md``).
    """
    met = requirements_met(report)
    per = [report["per_seed"][str(s)] for s in report["seeds"]]
    pooled = report["pooled"]
    c0, cs, i0, is_, n0, ns, tlo, thi, slo, shi = _bands()

    def by(f, key):
        return [b[key] for b in f["by_opening"].values()]

    rows = [
        ("1 eq 34 coefficient (s)", f"{c0:g} ± {cs:g}", [f"{f['coefficient']:.3f}" for f in per],
         f"{pooled['coefficient']:.3f}", met["1_eq34_coefficient"]),
        ("1 eq 34 intercept (MPa)", f"{i0:g} ± {is_:g}", [f"{f['intercept']:.2f}" for f in per],
         f"{pooled['intercept']:.2f}", met["1_eq34_intercept"]),
        ("1 eq 34 R²", f"≥ {TARGETS['r2_min']:g}", [f"{f['r2']:.3f}" for f in per],
         f"{pooled['r2']:.3f}", met["1_eq34_r2"]),
        ("2 static slopes (MPa/s)", f"cover {TARGETS['slope_low']:g} - {TARGETS['slope_high']:g}",
         [f"{f['slope_min_MPa_per_s']:.2f} - {f['slope_max_MPa_per_s']:.2f}" for f in per], "",
         met["2_slopes_cover_cp"]),
        ("3 largest fill time (s)", f"≤ {TARGETS['injection_time']:g}, no short shot",
         [f"{f['fill_time_max_s']:.2f} ({f['short_shots']} short)" for f in per], "",
         met["3_fills_within_injection_time"]),
        ("4 Table 1 filling record (samples)", f"{n0} ± {ns}",
         [str(f["filling_samples"]) for f in per], "", met["4_filling_record_100_samples"]),
        ("5 τ_p, mean per opening (s; largest sd)", f"{tlo:g} - {thi:g} at every opening",
         [f"{min(by(f, 'tau_p_s')):.3f} - {max(by(f, 'tau_p_s')):.3f} "
          f"(sd ≤ {max(by(f, 'tau_p_sd_s')):.3f})" for f in per], "", met["5_tau_p_in_range"]),
        ("6 mean slope at 80 % (MPa/s)", f"{slo:g} - {shi:g}",
         [f"{f['by_opening']['80.0']['slope_MPa_per_s']:.2f}" for f in per], "",
         met["6_slope_80pct_in_range"]),
        ("7 parameters outside their typical range", "none",
         ["", "", ""][: len(per)], ", ".join(report["implausible_parameters"]) or "none",
         met["7_parameters_plausible"]),
    ]  # fmt: skip
    seeds = " | ".join(f"seed {s}" for s in report["seeds"])
    lines = [f"| target | required | {seeds} | pooled | met |",
             "|---|---|" + "---|" * len(per) + "---|---|"]  # fmt: skip
    for name, req, vals, pool, ok in rows:
        lines.append(
            f"| {name} | {req} | {' | '.join(vals)} | {pool} | {'yes' if ok else '**no**'} |"
        )
    if at_bounds is not None:
        blank = " | ".join("" for _ in per)
        lines.append(
            f"| 7 parameters at an end of their typical range (inside) | - | {blank} | "
            f"{', '.join(at_bounds) or 'none'} | - |"
        )
    return "\n".join(lines) + "\n"
