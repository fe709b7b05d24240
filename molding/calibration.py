"""Calibrate the virtual press on the paper's *static* facts only.

Usage::

    python -m molding.calibration [--quick] [--output data/machine_params.json]

What is fitted, and on what (nothing else is tuned):

1. The static staircase (Table 2, 10 -> 80 %, 5 cycles each, dt = 0.04 s)
   must give eq (34): coefficient 0.6 +- 0.06 s, intercept 18.95 +- 0.6 MPa,
   R^2 >= 0.85; its filling slopes must cover 1.74-5.19 MPa/s; every cycle
   must fill within 13 s (we ask <= 8 s at 10 %). Aimed for (soft, lower
   weight): tau_p in 0.05-0.16 s at every opening and a slope at 80 % above
   5.19 MPa/s by 20 %.
2. The transducer noise, the single parameter allowed from dynamic data:
   the first-order a-priori V_N at lambda = 0.75 on the dynamic open-loop
   experiment (Table 1; estimator started when the melt reaches the sensor,
   window = filling phase up to switch-over, mean over cycles 0-4) equal to
   Table 4's 0.147 MPa^2.

Fitted physical parameters (:data:`CALIBRATED`, with physical bounds): the
supply pressure, the servo-valve flow coefficient, the oil leakage
conductance, the zero-shear resistances of the delivery path and of the
cavity front, the gate gap, the gate-skin growth and erosion rates and the
cavity-skin growth rate. A global search
(:func:`scipy.optimize.differential_evolution`, seeded) is followed by
:func:`scipy.optimize.least_squares`. The result is saved with units,
provenance (command, seed) and the residual of each target.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from scipy import optimize

from .estimation import identify_arx
from .experiments import TEXT_OPENINGS, dynamic_open_loop, fit_peak_slope, static_open_loop
from .machine import MachineParams
from .paths import DATA

#: name -> (lower, upper) physical bounds of the calibrated parameters.
CALIBRATED = {
    "supply_pressure": (4.0, 21.0),
    "valve_flow_coefficient": (40.0, 1000.0),
    "leakage_conductance": (0.0, 60.0),
    "delivery_resistance": (0.02, 5.0),
    "cavity_front_resistance": (1.0, 2000.0),
    "gate_skin_rate": (2e-4, 0.02),
    "gate_skin_erosion": (0.01, 10.0),
    "gate_thickness": (0.05, 0.3),
    "cavity_skin_rate": (5e-5, 2e-3),
}

#: Transducer noise std (MPa) used when the physics alone exceeds the V_N target
#: (about 0.05 % of a 100 MPa full scale, a typical piezoelectric chain).
REALISTIC_NOISE = 0.05

TARGETS = {
    "eq34_coefficient": (0.6, 0.06),
    "eq34_intercept": (18.95, 0.6),
    "r2_min": 0.85,
    "slope_low": 1.74,
    "slope_high": 5.19,
    "fill_time_max_10pct": 8.0,
    "tau_p_range": (0.05, 0.16),
    "vn_first_order_075": 0.147,
}


def _with(base, x):
    return base.replace(**dict(zip(CALIBRATED, map(float, x), strict=True)))


def static_targets(params, cycles_per_opening=5, seed=0):
    """Evaluate the static calibration targets; returns a dict of numbers."""
    res = static_open_loop(TEXT_OPENINGS, cycles_per_opening, dt=0.04, seed=seed, params=params)
    out = {"short_shots": int(np.sum(~np.isfinite(res.slope)))}
    try:
        fit = fit_peak_slope(res.slope, res.peak)
        out.update(coefficient=fit.coefficient, intercept=fit.intercept, r2=fit.r2)
    except ValueError:
        out.update(coefficient=np.nan, intercept=np.nan, r2=0.0)
    by_u = {}
    for u in TEXT_OPENINGS:
        sel = res.opening == u
        by_u[u] = {
            "slope": _finite(np.nanmean, res.slope[sel]),
            "tau_p": _finite(np.nanmean, res.tau_p[sel]),
            "fill_time": _finite(np.nanmax, res.fill_time[sel]),
        }
    out["by_opening"] = by_u
    out["slope_min"] = _finite(np.nanmin, res.slope)
    out["slope_max"] = _finite(np.nanmax, res.slope)
    return out


def _finite(reduce, x):
    """``reduce`` (a NaN-ignoring numpy reduction) of ``x``, NaN when nothing is finite."""
    return float(reduce(x)) if np.any(np.isfinite(x)) else np.nan


def _cost(x, base, cycles_per_opening):
    r = _static_residuals(x, base, cycles_per_opening)
    return float(r @ r)


def _static_residuals(x, base, cycles_per_opening):
    params = _with(base, x)
    t = static_targets(params, cycles_per_opening)
    if t["short_shots"] or not np.isfinite(t["coefficient"]):
        return np.full(9, 50.0 + 10.0 * t["short_shots"])
    c0, cs = TARGETS["eq34_coefficient"]
    i0, is_ = TARGETS["eq34_intercept"]
    lo, hi = TARGETS["tau_p_range"]
    taus = np.array([b["tau_p"] for b in t["by_opening"].values()])
    taus = np.where(np.isfinite(taus), taus, 0.0)
    tau_miss = np.maximum(lo - taus, 0) + np.maximum(taus - hi, 0)
    return np.array(
        [
            (t["coefficient"] - c0) / cs,
            (t["intercept"] - i0) / is_,
            max(TARGETS["r2_min"] - t["r2"], 0.0) / 0.05,
            max(t["slope_min"] - TARGETS["slope_low"], 0.0) / 0.3,
            max(1.2 * TARGETS["slope_high"] - t["by_opening"][80.0]["slope"], 0.0) / 1.0,
            max(t["by_opening"][10.0]["fill_time"] - TARGETS["fill_time_max_10pct"], 0.0),
            0.3 * tau_miss.max() / 0.02,
            0.3 * tau_miss.mean() / 0.02,
            0.0,
        ]
    )


def dynamic_vn(params, cycles=range(5), seed=0):
    """Mean first-order a-priori V_N (MPa^2) at lambda = 0.75 over the filling
    phase of the dynamic open-loop experiment (Table 1)."""
    vns = []
    for c in cycles:
        rec = dynamic_open_loop(seed=seed, cycle=c, params=params)
        sel = rec.mask("filling")
        vns.append(identify_arx(rec.p[sel], rec.u[sel], 1, 1, forgetting=0.75).vn)
    return float(np.mean(vns))


def calibrate_noise(params, target=TARGETS["vn_first_order_075"]):
    """Transducer noise std (MPa) giving the target V_N (brentq on [0, 2])."""

    def f(sd):
        return dynamic_vn(params.replace(pressure_noise=sd)) - target

    if f(REALISTIC_NOISE) > 0:
        return REALISTIC_NOISE  # the physics alone exceeds the target: keep a realistic noise
    return float(optimize.brentq(f, 0.0, 2.0, xtol=1e-4))


def calibrate(seed=0, maxiter=15, popsize=6, cycles_search=5, base=None, workers=1, log=print):
    """Run the whole calibration and return the calibrated :class:`MachineParams`."""
    base = MachineParams() if base is None else base
    bounds = list(CALIBRATED.values())
    t0 = time.perf_counter()

    de = optimize.differential_evolution(
        _cost,
        bounds,
        args=(base, cycles_search),
        seed=seed,
        maxiter=maxiter,
        popsize=popsize,
        tol=1e-6,
        polish=False,
        init="sobol",
        updating="deferred",
        workers=workers,
    )
    log(
        f"global search: cost {de.fun:.4g} after {de.nfev} evaluations ({time.perf_counter() - t0:.0f} s)"
    )
    lo, hi = np.array(bounds).T
    ls = optimize.least_squares(
        _static_residuals,
        np.clip(de.x, lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo)),
        bounds=(lo, hi),
        args=(base, 5),
        diff_step=1e-2,
        x_scale="jac",
        max_nfev=20,
    )
    r_de = _static_residuals(de.x, base, 5)
    x = ls.x if 2 * ls.cost <= r_de @ r_de else de.x
    log(f"least squares: cost {2 * ls.cost:.4g} ({time.perf_counter() - t0:.0f} s)")
    params = _with(base, x)
    sd = calibrate_noise(params)
    log(f"noise: {sd:.4f} MPa ({time.perf_counter() - t0:.0f} s)")
    if sd != base.pressure_noise:
        # the static targets were searched with another noise: polish again with this one
        base = base.replace(pressure_noise=sd)
        ls2 = optimize.least_squares(
            _static_residuals,
            x,
            bounds=(lo, hi),
            args=(base, 5),
            diff_step=1e-2,
            x_scale="jac",
            max_nfev=20,
        )
        r_x = _static_residuals(x, base, 5)
        x = ls2.x if 2 * ls2.cost <= r_x @ r_x else x
        params = _with(base, x)
        log(f"re-polished with the calibrated noise: cost {2 * ls2.cost:.4g}")
    report = report_targets(params)
    at_bounds = [
        name
        for name, (a, b) in CALIBRATED.items()
        if min(getattr(params, name) - a, b - getattr(params, name)) <= 0.02 * (b - a)
    ]
    params.provenance = {
        "command": "python -m molding.calibration",
        "seed": seed,
        "search": {"maxiter": maxiter, "popsize": popsize, "cycles_per_opening": cycles_search},
        "calibrated": {k: list(b) for k, b in CALIBRATED.items()},
        "targets": TARGETS,
        "residuals": report,
        "parameters_at_bounds": at_bounds,
        "parameters_at_bounds_rule": "within 2 % of the search range of a bound",
        "requirements_met": requirements_met(report),
        "seconds": round(time.perf_counter() - t0, 1),
    }
    return params


def requirements_met(report):
    """Which of the required targets 1-3 (and the aimed-for 4-6) a report meets."""
    c0, cs = TARGETS["eq34_coefficient"]
    i0, is_ = TARGETS["eq34_intercept"]
    return {
        "1_eq34_coefficient": abs(report["eq34_coefficient"] - c0) <= cs,
        "1_eq34_intercept": abs(report["eq34_intercept"] - i0) <= is_,
        "1_eq34_r2": report["eq34_r2"] >= TARGETS["r2_min"],
        "2_slopes_cover_cp": report["slope_min_MPa_per_s"] <= TARGETS["slope_low"]
        and report["slope_max_MPa_per_s"] >= TARGETS["slope_high"],
        "3_fills_within_8s": report["short_shots"] == 0
        and report["fill_time_at_10pct_s"] <= TARGETS["fill_time_max_10pct"],
        "4_tau_p_in_range": report["tau_p_in_range"],
        "5_slope_80pct_above_5p19": report["slope_at_80pct_MPa_per_s"] > TARGETS["slope_high"],
        "6_vn_within_30pct": abs(report["vn_relative_error"]) <= 0.30,
    }


def report_targets(params):
    """Each calibration target with its achieved value (JSON-friendly)."""
    t = static_targets(params, 5)
    vn = dynamic_vn(params)
    lo, hi = TARGETS["tau_p_range"]
    return {
        "eq34_coefficient": t["coefficient"],
        "eq34_intercept": t["intercept"],
        "eq34_r2": t["r2"],
        "slope_min_MPa_per_s": t["slope_min"],
        "slope_max_MPa_per_s": t["slope_max"],
        "slope_at_80pct_MPa_per_s": t["by_opening"][80.0]["slope"],
        "fill_time_at_10pct_s": t["by_opening"][10.0]["fill_time"],
        "tau_p_by_opening_s": {str(u): b["tau_p"] for u, b in t["by_opening"].items()},
        "tau_p_in_range": all(lo <= b["tau_p"] <= hi for b in t["by_opening"].values()),
        "short_shots": t["short_shots"],
        "vn_first_order_075_MPa2": vn,
        "vn_relative_error": vn / TARGETS["vn_first_order_075"] - 1.0,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description="Calibrate the virtual press (static facts only).")
    ap.add_argument("--output", default=str(DATA / "machine_params.json"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--maxiter", type=int, default=15)
    ap.add_argument("--popsize", type=int, default=6)
    ap.add_argument("--workers", type=int, default=1, help="processes for the global search")
    args = ap.parse_args(argv)
    params = calibrate(
        seed=args.seed, maxiter=args.maxiter, popsize=args.popsize, workers=args.workers
    )
    params.provenance["command"] = "python -m molding.calibration " + " ".join(argv or sys.argv[1:])
    params.to_json(args.output)
    print(params.to_json())
    return 0


if __name__ == "__main__":
    sys.exit(main())
