"""Fault table and estimator-safeguard comparison (experiments layer).

Composes the press with faults (:mod:`molding.press.faults`) and the closed loop of
:func:`molding.experiments.closed_loop_cycle`. Pressures in MPa, time in s,
valve opening in %.

The tracking metrics here use the *true* cavity pressure: under a sensor
fault the controller tracks a wrong reading, and what matters for the part
is the pressure in the cavity.
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from molding.algorithms.estimation import RecursiveLeastSquares
from molding.algorithms.supervision import MONITOR, Supervisor, thresholds_from_statistics
from molding.experiments import (
    CLOSED_LOOP_DURATION,
    T1,
    closed_loop_cycle,
    compiled,
    default_theta0,
    str_controller,
    table3_settings,
)
from molding.experiments.batch import run_closed_loop_batch
from molding.press.faults import FaultyMachine
from molding.press.machine import (
    InjectionMoldingMachine,
    admissible_presses,
    load_machine_params,
    saved_presses,
)
from molding.press.scenarios import SCENARIOS, fault_span, make_faults, scenario_span
from molding.utils import exact
from molding.utils import validation as v

__all__ = [
    "SAFEGUARDS",
    "FORMS",
    "fault_cycle",
    "fault_table",
    "synthetic_rls",
    "closed_loop_safeguards",
    "TRAINING_FIRST_CYCLE",
    "RMS_BOUND",
    "supervisor",
    "train_thresholds",
    "supervision_table",
    "paired_comparison",
    "beside_presses",
    "held_out_presses",
    "supervision_presses",
    "upper_confidence",
    "supervision_presses_markdown",
    "HELD_OUT_SEEDS",
    "WORSE_SE",
    "WORSE_CYCLES",
    "WORSE_FACTOR",
    "false_alarm_study",
    "alarm_records",
    "supervision_markdown",
    "FALSE_ALARM_BUDGET",
    "SENSOR_SCENARIOS",
    "supervision_reading",
    "drift_onsets",
    "drift_reading",
    "held_out_reading",
    "setpoint_step_budget",
    "setpoint_step_markdown",
    "false_alarm_verdict",
]

#: First cycle of the fault-free cycles the supervision thresholds are learnt
#: on (:func:`train_thresholds`): disjoint from the cycles the fault table and
#: the false-alarm study evaluate (0, 1, ...).
TRAINING_FIRST_CYCLE = 10_000
#: The bound on the supervised true-pressure RMS error, as a multiple of the
#: fault-free run's.
RMS_BOUND = 3.0

#: The two controller forms: plain STR (eq 26-27) and observer form (eqs 28-31).
FORMS = {"plain": None, "observer": math.exp(-0.5)}

#: Estimator safeguards compared in notebook 11 (options of RecursiveLeastSquares;
#: p0 = 100 as in the closed loop, so trace(P0) = 200).
SAFEGUARDS = {
    "trace ceiling (default)": {},
    "covariance resetting": {"reset_interval": 50},
    "constant trace": {"constant_trace": 200.0},
    "eigenvalue ceiling/floor": {"eig_max": 100.0, "eig_min": 1e-4},
    "directional forgetting": {"directional": True},
    "dead zone": {"dead_zone": 0.1},
    "outlier guard": {"outlier_threshold": 4.0},
    "directional + outlier guard": {"directional": True, "outlier_threshold": 4.0},
}


def _fault_span(faults):
    """:func:`~molding.press.scenarios.fault_span` with a permanent fault ending where it starts
    (for recovery)."""
    start, stop = fault_span(faults)
    return start, stop if math.isfinite(stop) else start


def _true_pressure_at_k(res):
    """True cavity pressure at the control instants (MPa): p_true at the end of interval k-1."""
    p = res.record.p_true
    return np.concatenate([[0.0], p[:-1]])


def _true_rms(res):
    """RMS of true cavity pressure minus set-point over the closed-loop fill (MPa)."""
    fill = res.active & (res.phase == "filling")
    err = _true_pressure_at_k(res) - res.r
    return float(np.sqrt(np.mean(err[fill] ** 2))) if fill.any() else math.nan


#: The time series :func:`fault_cycle` returns beside its numbers (per sample).
_ARRAYS = ("theta", "true_p", "r", "u", "t", "active", "fill")


def fault_cycle(
    scenario,
    observer_pole=None,
    seed=0,
    cycle=0,
    theta0=None,
    experiment="CP-2",
    rls_options=None,
    band=0.5,
    duration=CLOSED_LOOP_DURATION,
    reference=None,
    thresholds=None,
    engine="compiled",
    params=None,
):
    """One closed-loop cycle of ``experiment`` under a fault scenario, and its metrics.

    Parameters
    ----------
    scenario : str
        A key of :data:`SCENARIOS`.
    observer_pole : float or None
        None for the plain STR, ``alpha_o`` for the observer form.
    seed, cycle : int
        Press (and fault) seed and cycle index.
    theta0 : array_like, optional
        Initial estimate (default :func:`~molding.experiments.default_theta0`).
    experiment : str
        Table 3 experiment giving lambda, bounds and slope.
    rls_options : dict, optional
        Estimator safeguards.
    band : float
        Tracking band (MPa): recovered once ``|p - r|`` stays below
        ``max(band, 3 * reference RMS)`` for the rest of the closed-loop fill.
    duration : float
        Seconds simulated.
    reference : dict, optional
        The fault-free result of the same cycle (from this function), for the
        excursion and RMS comparisons.
    thresholds : Thresholds, optional
        Run the STR under a :class:`molding.algorithms.supervision.Supervisor` with these
        thresholds (:func:`supervisor`); default unsupervised.
    engine : {"compiled", "python"}
        ``"compiled"`` (default) runs the cycle as one numba kernel
        (:mod:`molding.experiments.compiled`), bit-identical to the objects and several
        times faster; ``"python"`` steps the objects themselves
        (:class:`~molding.press.faults.FaultyMachine`, the STR, the supervisor) in
        :func:`~molding.experiments.closed_loop_cycle`.
    params : MachineParams, optional
        The press (default the calibrated reference press).

    Returns
    -------
    dict
        ``exception`` (name or ""), ``u_out_of_bounds`` (closed-loop samples
        with u outside [u_min, u_max]), ``nonfinite`` (samples with a
        non-finite theta or P), ``p_norm_peak`` (max ||P||_2),
        ``theta_excursion`` (max ``|theta - theta_reference|`` over the closed
        loop), ``recovery_time`` (s after the fault ends, NaN if not within
        the band by the end of filling), ``rms_error`` (true p vs r over the
        closed-loop fill, MPa) and the arrays ``theta``, ``true_p``, ``r``,
        ``u``, ``t``, ``active`` and ``fill`` (the closed-loop filling samples). Supervised, also ``alarms`` (the alarm
        records), ``n_alarms`` and ``delay_samples`` (samples from the fault's
        start to the first alarm raised while it acts; NaN if none: a missed
        detection, or no fault).
    """
    if engine not in ("compiled", "python"):
        raise ValueError(f"engine must be 'compiled' or 'python', got {engine!r}")
    settings = table3_settings(experiment)
    faults = make_faults(scenario)
    out = {
        "scenario": scenario,
        "form": "plain" if observer_pole is None else "observer",
        "cycle": cycle,
        "exception": "",
    }
    try:
        params = load_machine_params() if params is None else params
        theta0 = default_theta0(seed, params) if theta0 is None else theta0
        ctl = None
        if thresholds is not None:
            ctl = supervisor(experiment, observer_pole, theta0, thresholds, seed, rls_options)
        res = None
        if engine == "compiled":
            res = compiled.run(
                faults, settings, observer_pole, seed, cycle, theta0, params, duration, ctl,
                rls_options=rls_options,
            )  # fmt: skip
        if res is None:  # a case the objects raise on
            res = closed_loop_cycle(
                **settings,
                observer_pole=observer_pole,
                seed=seed,
                cycle=cycle,
                theta0=theta0,
                params=params,
                machine=FaultyMachine(InjectionMoldingMachine(params, seed=seed), faults),
                duration=duration,
                rls_options=rls_options,
                controller=ctl,
            )
    except Exception as exc:  # counted, never hidden: the table must show 0
        out["exception"] = f"{type(exc).__name__}: {exc}"
        return out
    act = res.active
    true_p = _true_pressure_at_k(res)
    fill = act & (res.phase == "filling")
    err = true_p - res.r
    lo, hi = settings["u_min"], settings["u_max"]
    out["u_out_of_bounds"] = int(np.sum(act & ((res.u < lo) | (res.u > hi))))
    finite = np.isfinite(res.theta).all(axis=1) & np.isfinite(res.P).all(axis=(1, 2))
    out["nonfinite"] = int(np.sum(~finite))
    out["p_norm_peak"] = float(np.nanmax(exact.largest_eigenvalue(res.P)))
    out["rms_error"] = _true_rms(res)
    out.update(zip(_ARRAYS, (res.theta, true_p, res.r, res.u, res.t, act, fill), strict=True))
    if reference is not None and "theta" in reference:
        dev = np.abs(res.theta - reference["theta"])[act | reference["active"]]
        out["theta_excursion"] = float(dev.max()) if dev.size else math.nan
        tol = max(band, 3.0 * reference["rms_error"])
    else:
        out["theta_excursion"] = math.nan
        tol = band
    _, end = _fault_span(faults)
    out["recovery_time"] = _recovery(res.t, err, fill, end, tol)
    if ctl is not None:
        start, stop = fault_span(faults)
        alarms = [{k: val for k, val in a.items() if k != "k"} for a in ctl.alarms]
        late = [a["t"] for a in alarms if start - 1e-9 <= a["t"] < stop - 1e-9]
        out["alarms"] = alarms
        out["n_alarms"] = len(alarms)
        out["delay_samples"] = round((late[0] - start) / res.record.dt) if late else math.nan
    return out


def supervisor(
    experiment="CP-2", observer_pole=None, theta0=None, thresholds=MONITOR, seed=0, rls_options=None
):
    """A :class:`~molding.algorithms.supervision.Supervisor` around the STR of ``experiment``.

    Parameters
    ----------
    experiment : str, default "CP-2"
        The Table 3 experiment whose settings the STR takes.
    observer_pole : float, optional
        The observer pole (None: the plain STR).
    theta0 : array_like, optional
        Initial estimate (default :func:`molding.experiments.closedloop.default_theta0` of
        ``seed``).
    thresholds : Thresholds, default MONITOR
        Detector thresholds (the default records alarms and never acts).
    seed : int, default 0
        Press seed of the default ``theta0``.
    rls_options : dict, optional
        Estimator safeguards.

    Returns
    -------
    Supervisor
        A new supervisor with its STR (Table 3 settings, the closed loop's defaults).
    """
    st = table3_settings(experiment)
    theta0 = default_theta0(seed) if theta0 is None else theta0
    ctl = str_controller(
        st["forgetting"],
        st["u_min"],
        st["u_max"],
        observer_pole=observer_pole,
        theta0=theta0,
        rls_options=rls_options,
    )
    return Supervisor(ctl, thresholds)


def _recovery(t, err, fill, end, tol):
    """Time after ``end`` until ``|err| <= tol`` for every later filling sample."""
    if not math.isfinite(end):
        return math.nan
    idx = np.flatnonzero(fill & (t >= end))
    if not idx.size:
        return math.nan
    bad = np.abs(err[idx]) > tol
    if not bad.any():
        return 0.0
    last_bad = np.flatnonzero(bad)[-1]
    if last_bad == idx.size - 1:
        return math.nan  # still outside the band when filling ends
    return float(t[idx[last_bad + 1]] - end)


def _run(job):
    """All scenarios of one (form, cycle), sharing the unsupervised fault-free reference."""
    scenarios, pole, seed, cycle, theta0, experiment, rls_options, thresholds, params = job
    ref = fault_cycle("none", pole, seed, cycle, theta0, experiment, rls_options, params=params)
    rows = []
    for scenario in scenarios:
        if scenario == "none" and thresholds is None:
            row = dict(ref, theta_excursion=0.0)
        else:
            row = fault_cycle(
                scenario, pole, seed, cycle, theta0, experiment, rls_options, reference=ref,
                thresholds=thresholds, params=params,
            )  # fmt: skip
        row["rms_reference"] = ref.get("rms_error", math.nan)
        for key in _ARRAYS:  # the table keeps a cycle's numbers, not its time series
            row.pop(key, None)
        rows.append(row)
    return rows


def _map(fn, jobs, workers, progress):
    """``[fn(job) for job in jobs]``, in ``workers`` processes (same result for any number)."""
    if workers == 1:
        it, pool = map(fn, jobs), None
    else:
        pool = ProcessPoolExecutor(workers)
        it = pool.map(fn, jobs)
    try:
        return list(progress(it, total=len(jobs)) if progress else it)
    finally:
        if pool is not None:
            pool.shutdown()


def fault_table(
    n_cycles,
    seed=0,
    scenarios=None,
    experiment="CP-2",
    rls_options=None,
    workers=1,
    progress=None,
    thresholds=None,
    params=None,
    first_cycle=0,
):
    """The fault table: every scenario x controller form over ``n_cycles`` cycles.

    Parameters
    ----------
    n_cycles : int
        Cycles per scenario and form, >= 1 (cycles 0 to ``n_cycles - 1``).
    seed : int, default 0
        Press seed.
    scenarios : sequence of str, optional
        Keys of :data:`SCENARIOS` (default all).
    experiment : str, default "CP-2"
        The Table 3 experiment whose settings the STR takes.
    rls_options : dict, optional
        Estimator safeguards (:class:`~molding.algorithms.estimation.RecursiveLeastSquares`).
    workers : int, default 1
        Processes the cycles run in (the result does not depend on it).
    progress : callable, optional
        A wrapper of an iterable taking ``total=`` (for instance ``tqdm``).
    thresholds : Thresholds or dict, optional
        With thresholds (one for both forms, or ``{form: Thresholds}`` as
        :func:`train_thresholds` returns) every run is supervised (:func:`supervisor`).
    params : MachineParams, optional
        The press (default the calibrated reference press).
    first_cycle : int, default 0
        First cycle (the cycles are ``first_cycle`` to ``first_cycle + n_cycles - 1``).

    Returns
    -------
    rows : list of dict
        One summary row per (scenario, form) with ``cycles``, ``exceptions``,
        ``u_out_of_bounds``, ``nonfinite`` (sums, to be 0), ``p_norm_peak`` (max),
        ``theta_excursion`` (median and max of ``|theta - theta_reference|``),
        ``recovery_time`` (median of the recovered cycles, s), ``not_recovered`` (count),
        ``rms_error`` and ``rms_reference`` (mean, MPa; the reference is the unsupervised
        fault-free run of the same cycle) and ``rms_ratio``; supervised, also ``detected`` and
        ``missed`` (cycles with and without an alarm raised while the fault acts),
        ``delay_median_samples`` and ``alarms_per_cycle``.
    per_cycle : list of dict
        The per-cycle rows.
    """
    n_cycles = v.nonneg_int("n_cycles", n_cycles, minimum=1)
    workers = v.nonneg_int("workers", workers, minimum=1)
    scenarios = list(SCENARIOS) if scenarios is None else list(scenarios)
    for s in scenarios:
        make_faults(s)
    params = load_machine_params() if params is None else params
    theta0 = default_theta0(seed, params)
    jobs = [
        (
            scenarios,
            pole,
            seed,
            c,
            theta0,
            experiment,
            rls_options,
            _for_form(thresholds, form),
            params,
        )  # fmt: skip
        for form, pole in FORMS.items()
        for c in range(first_cycle, first_cycle + n_cycles)
    ]
    per_cycle = [row for rows in _map(_run, jobs, workers, progress) for row in rows]
    rows = [
        _summary(s, form, [r for r in per_cycle if r["scenario"] == s and r["form"] == form])
        for s in scenarios
        for form in FORMS
    ]
    return rows, per_cycle


def _summary(scenario, form, runs):
    ok = [r for r in runs if not r["exception"]]

    def col(key):
        return np.array([r[key] for r in ok], float)

    def stat(fn, key):
        x = col(key)
        x = x[np.isfinite(x)]
        return float(fn(x)) if x.size else math.nan

    rec = col("recovery_time")
    rms, ref = stat(np.mean, "rms_error"), stat(np.mean, "rms_reference")
    row = {
        "scenario": scenario,
        "description": SCENARIOS[scenario][0],
        "form": form,
        "cycles": len(runs),
        "exceptions": len(runs) - len(ok),
        "u_out_of_bounds": int(col("u_out_of_bounds").sum()),
        "nonfinite": int(col("nonfinite").sum()),
        "p_norm_peak": stat(np.max, "p_norm_peak"),
        "theta_excursion_median": stat(np.median, "theta_excursion"),
        "theta_excursion_max": stat(np.max, "theta_excursion"),
        "recovery_time_median_s": stat(np.median, "recovery_time") if scenario != "none" else 0.0,
        "not_recovered": int(np.sum(~np.isfinite(rec))) if scenario != "none" else 0,
        "rms_error_MPa": rms,
        "rms_reference_MPa": ref,
        "rms_ratio": rms / ref if ref > 0 else math.nan,
    }
    if ok and "alarms" in ok[0]:
        delay = col("delay_samples")
        row["detected"] = int(np.isfinite(delay).sum()) if scenario != "none" else 0
        row["missed"] = int((~np.isfinite(delay)).sum()) if scenario != "none" else 0
        row["delay_median_samples"] = stat(np.median, "delay_samples")
        row["alarms_per_cycle"] = float(col("n_alarms").mean())
    return row


# -- supervision ----------------------------------------------------------------------------------


def _supervised_cycle(job):
    """A fault-free supervised cycle: ``(history as arrays, alarm records, true RMS)``."""
    pole, seed, cycle, theta0, experiment, thresholds, params = job
    ctl = supervisor(experiment, pole, theta0, thresholds, seed)
    settings = table3_settings(experiment)
    res = compiled.run([], settings, pole, seed, cycle, theta0, params, CLOSED_LOOP_DURATION, ctl)
    if res is None:  # a case the objects raise on
        res = closed_loop_cycle(
            **settings, observer_pole=pole, seed=seed, cycle=cycle, theta0=theta0, controller=ctl,
            params=params,
        )  # fmt: skip
    history = {k: np.asarray(val) for k, val in ctl.history.items()}
    return history, [{k: a[k] for k in a if k != "k"} for a in ctl.alarms], _true_rms(res)


def _fault_free_jobs(n_cycles, seed, experiment, first_cycle, thresholds, params):
    params = load_machine_params() if params is None else params
    theta0 = default_theta0(seed, params)
    return [
        (pole, seed, first_cycle + c, theta0, experiment, _for_form(thresholds, form), params)
        for form, pole in FORMS.items()
        for c in range(n_cycles)
    ]


def _for_form(thresholds, form):
    """The thresholds of controller form ``form`` (a Thresholds, a per-form dict or None)."""
    return thresholds[form] if isinstance(thresholds, dict) else thresholds


def train_thresholds(
    n_cycles=100,
    seed=0,
    experiment="CP-2",
    first_cycle=TRAINING_FIRST_CYCLE,
    workers=1,
    progress=None,
):
    """Supervision thresholds per controller form from ``n_cycles`` fault-free cycles each.

    Runs the supervised STR of ``experiment`` in record-only mode
    (:data:`~molding.algorithms.supervision.MONITOR`) on cycles ``first_cycle`` onwards of the
    press seed ``seed`` and applies
    :func:`~molding.algorithms.supervision.thresholds_from_statistics` to each form's cycles
    (the statistics depend on the controller).

    Parameters
    ----------
    n_cycles : int, default 100
        Training cycles per form.
    seed : int, default 0
        Press seed.
    experiment : str, default "CP-2"
        The Table 3 experiment whose settings the STR takes.
    first_cycle : int, default 10000
        First training cycle (far from the evaluated cycles, which start at 0).
    workers : int, default 1
        Processes the cycles run in (the result does not depend on it).
    progress : callable, optional
        A wrapper of an iterable taking ``total=`` (for instance ``tqdm``).

    Returns
    -------
    dict
        Form (a key of :data:`FORMS`) -> Thresholds.
    """
    n_cycles = v.nonneg_int("n_cycles", n_cycles, minimum=1)
    workers = v.nonneg_int("workers", workers, minimum=1)
    first_cycle = v.nonneg_int("first_cycle", first_cycle)
    jobs = _fault_free_jobs(n_cycles, seed, experiment, first_cycle, MONITOR, None)
    runs = _map(_supervised_cycle, jobs, workers, progress)
    return {
        form: thresholds_from_statistics(h for h, _, _ in runs[i * n_cycles : (i + 1) * n_cycles])
        for i, form in enumerate(FORMS)
    }


#: The never-worse rule: supervised no worse than unsupervised beyond this many standard errors
#: of the paired per-cycle difference of the true-pressure RMS error ...
WORSE_SE = 2.0
#: ... and at most this fraction of single cycles worse than unsupervised ...
WORSE_CYCLES = 0.05
#: ... by more than this factor.
WORSE_FACTOR = 1.1


def paired_comparison(unsupervised, supervised):
    """Supervised against unsupervised, cycle by cycle: the never-worse rule.

    Parameters
    ----------
    unsupervised, supervised : list of dict
        The per-cycle rows of :func:`fault_table` without and with ``thresholds``, on the
        same cycles.

    Returns
    -------
    dict
        ``{(scenario, form): row}`` with ``rms_difference_MPa`` (mean of supervised minus
        unsupervised RMS over the cycles), ``rms_difference_se_MPa`` (its standard error),
        ``worse_cycles`` (the fraction of cycles supervised worse than
        :data:`WORSE_FACTOR` times unsupervised) and ``never_worse`` (the mean difference
        at most :data:`WORSE_SE` standard errors and ``worse_cycles`` at most
        :data:`WORSE_CYCLES`).
    """
    plain = {(r["scenario"], r["form"], r["cycle"]): r["rms_error"] for r in unsupervised}
    groups = {}
    for r in supervised:
        u = plain[(r["scenario"], r["form"], r["cycle"])]
        groups.setdefault((r["scenario"], r["form"]), []).append((u, r["rms_error"]))
    out = {}
    for key, pairs in groups.items():
        u, sup = np.array(pairs, float).T
        ok = np.isfinite(u) & np.isfinite(sup)
        d = sup[ok] - u[ok]
        se = float(d.std(ddof=1) / math.sqrt(d.size)) if d.size > 1 else math.nan
        worse = float(np.mean(sup[ok] > WORSE_FACTOR * u[ok])) if d.size else math.nan
        mean = float(d.mean()) if d.size else math.nan
        bound = WORSE_SE * se if d.size > 1 else 0.0  # one cycle: no spread to allow
        out[key] = {
            "rms_difference_MPa": mean,
            "rms_difference_se_MPa": se,
            "worse_cycles": worse,
            "never_worse": bool(mean <= bound and worse <= WORSE_CYCLES),
        }
    return out


def supervision_table(unsupervised, supervised, unsupervised_cycles=None, supervised_cycles=None):
    """Unsupervised and supervised fault-table rows side by side.

    Parameters
    ----------
    unsupervised, supervised : list of dict
        The summary rows of :func:`fault_table` without and with
        ``thresholds``, same scenarios and forms.
    unsupervised_cycles, supervised_cycles : list of dict, optional
        Their per-cycle rows: the table then adds the columns of :func:`paired_comparison`.

    Returns
    -------
    list of dict
        Per (scenario, form): ``rms_ratio_unsupervised``,
        ``rms_ratio_supervised`` (both against the unsupervised fault-free
        run), ``within_bound`` (supervised ratio <= :data:`RMS_BOUND`), the
        detection columns and the supervised safety counts (``exceptions``,
        ``u_out_of_bounds``, ``nonfinite``); with the per-cycle rows also the paired
        comparison.
    """
    plain = {(r["scenario"], r["form"]): r for r in unsupervised}
    paired = (
        paired_comparison(unsupervised_cycles, supervised_cycles)
        if unsupervised_cycles is not None and supervised_cycles is not None
        else {}
    )
    rows = []
    for r in supervised:
        u = plain[(r["scenario"], r["form"])]
        rows.append(
            {
                "scenario": r["scenario"],
                "form": r["form"],
                "cycles": r["cycles"],
                "rms_ratio_unsupervised": u["rms_ratio"],
                "rms_ratio_supervised": r["rms_ratio"],
                "within_bound": bool(r["rms_ratio"] <= RMS_BOUND),
                "detected": r["detected"],
                "missed": r["missed"],
                "delay_median_samples": r["delay_median_samples"],
                "alarms_per_cycle": r["alarms_per_cycle"],
                "exceptions": r["exceptions"],
                "u_out_of_bounds": r["u_out_of_bounds"],
                "nonfinite": r["nonfinite"],
                **paired.get((r["scenario"], r["form"]), {}),
            }
        )
    return rows


def alarm_records(per_cycle):
    """The alarm records of the supervised per-cycle rows of :func:`fault_table`.

    Parameters
    ----------
    per_cycle : list of dict
        The per-cycle rows of a supervised :func:`fault_table`.

    Returns
    -------
    list of dict
        One record per alarm (detector, onset, clearing, response) with its scenario, form and
        cycle.
    """
    return [
        {"scenario": r["scenario"], "form": r["form"], "cycle": r["cycle"], **a}
        for r in per_cycle
        for a in r.get("alarms", [])
    ]


def supervision_markdown(table, false_alarms, held_out=None, held_out_seed=None):
    """Markdown of ``results/supervision.md``.

    The supervised fault table beside the unsupervised one (and, if given, the supervised ratios
    of the same table on another press seed), then the false-alarm study.

    Parameters
    ----------
    table : list of dict
        Rows of :func:`supervision_table`.
    false_alarms : list of dict
        Rows of :func:`false_alarm_study`.
    held_out : list of dict, optional
        Rows of :func:`supervision_table` on another press seed.
    held_out_seed : int, optional
        That press seed (named in the column header).

    Returns
    -------
    str
        The Markdown tables.
    """

    def num(x, fmt):
        return "–" if not math.isfinite(x) else format(x, fmt)

    held = {(r["scenario"], r["form"]): r for r in held_out or []}
    extra = f" seed {held_out_seed}: unsupervised → supervised |" if held else ""
    lines = [
        "| scenario | form | RMS × unsupervised | RMS × supervised | "
        f"≤ {RMS_BOUND:g}× | detected / missed | delay (samples, median) |" + extra,
        "|---|---|---|---|---|---|---|" + ("---|" if held else ""),
    ]
    for r in table:
        if r["scenario"] == "none":
            continue
        h = held.get((r["scenario"], r["form"]))
        lines.append(
            f"| {r['scenario']} | {r['form']} | {r['rms_ratio_unsupervised']:.2f} | "
            f"{r['rms_ratio_supervised']:.2f} | {'yes' if r['within_bound'] else '**no**'} | "
            f"{r['detected']} / {r['missed']} | {num(r['delay_median_samples'], '.0f')} |"
            + (
                f" {h['rms_ratio_unsupervised']:.2f} → {h['rms_ratio_supervised']:.2f} |"
                if h
                else (" – |" if held else "")
            )
        )
    lines += [
        "",
        "| fault-free | cycles | cycles with an alarm | alarms per cycle | "
        "RMS unsupervised (MPa) | RMS supervised (MPa) | per-cycle sd (MPa) | detectors |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in false_alarms:
        lines.append(
            f"| {r['form']} | {r['cycles']} | {r['cycles_with_alarm']} "
            f"({100 * r['alarm_rate']:.1f} %) | {r['alarms_per_cycle']:.3f} | "
            f"{r['rms_unsupervised_MPa']:.4f} | {r['rms_supervised_MPa']:.4f} | "
            f"{r['rms_sd_MPa']:.4f} | {r['detectors'] or '–'} |"
        )
    return "\n".join(lines) + "\n"


#: The press seeds the supervision is rerun on besides seed 0, thresholds unchanged.
HELD_OUT_SEEDS = (1, 2)


def held_out_presses(folder=None, seed=0):
    """The presses the supervision table is rerun on, thresholds trained on the reference.

    Parameters
    ----------
    folder : str or pathlib.Path, optional
        The ensemble's presses (default the bundled ``data/presses``).
    seed : int, default 0
        The press seed of ``"reference"`` and of the ensemble's presses.

    Returns
    -------
    list of tuple
        ``(name, params, seed)``: the reference press on ``seed`` and on each other seed of
        :data:`HELD_OUT_SEEDS`, then on ``seed`` every admissible press of the ensemble of the
        reference's structure and, per structural variant, its first admissible press by file
        name (the variant's own calibration when that is admissible, else the first admissible
        press searched around it), by file name.
    """
    ref = load_machine_params()
    out = [("reference", ref, seed)]
    out += [(f"reference seed {s}", ref, s) for s in HELD_OUT_SEEDS if s != seed]
    presses = admissible_presses(folder)
    out += [(name, press, seed) for name, press in presses if press.structure_name == "reference"]
    variants = {}
    for name, press in presses:
        if press.structure_name == "reference":
            continue
        if _variants_own(press) or press.structure_name not in variants:  # its own comes first
            variants[press.structure_name] = (name, press)
    return out + [(name, press, seed) for name, press in sorted(variants.values())]


def _variants_own(press):
    """Whether ``press`` is a structural variant's own calibration (searched from the
    reference's parameters, not around another press)."""
    return (
        press.structure_name != "reference"
        and press.provenance.get("ensemble", {}).get("centre") == "reference"
    )


def beside_presses(folder=None, seed=0):
    """Each structural variant's own calibration that is not admissible, shown beside the
    supervision across presses (its rows are not counted in the bounds).

    Parameters
    ----------
    folder : str or pathlib.Path, optional
        The ensemble's presses (default the bundled ``data/presses``).
    seed : int, default 0
        Their press seed.

    Returns
    -------
    list of tuple
        ``(name, params, seed)`` by file name: every press searched from the reference's
        parameters for a structure other than the reference's (``provenance["ensemble"]``
        centred on ``"reference"``) that its calibration did not judge admissible.
    """
    return [
        (name, press, seed)
        for name, press in saved_presses(folder)
        if _variants_own(press) and not press.provenance.get("admissible")
    ]


def supervision_presses(
    thresholds, n_cycles, presses=None, workers=1, progress=None, computed=None, beside=()
):
    """The supervision table on every press of :func:`held_out_presses`, thresholds unchanged.

    Parameters
    ----------
    thresholds : dict
        ``{form: Thresholds}`` (:func:`train_thresholds`, on the reference press).
    n_cycles : int
        Cycles per scenario and form on each press (cycles 0 to ``n_cycles - 1``).
    presses : list of tuple, optional
        ``(name, params, seed)`` (default :func:`held_out_presses`).
    workers : int, default 1
        Processes (the result does not depend on it).
    progress : callable, optional
        A wrapper of an iterable taking ``total=`` (for instance ``tqdm``), per press.
    computed : dict, optional
        ``{name: (unsupervised, unsupervised_cycles, supervised, supervised_cycles)}``: the
        two :func:`fault_table` results of a press already run with these thresholds and
        cycles (not run again).
    beside : list of tuple, optional
        More presses run the same way but marked not admissible (:func:`beside_presses`).

    Returns
    -------
    list of dict
        The rows of :func:`supervision_table` with the paired comparison, each with its
        ``press`` and ``admissible`` (False for the presses of ``beside``).
    """
    presses = held_out_presses() if presses is None else presses
    computed = {} if computed is None else computed
    rows = []
    every = [(*p, True) for p in presses] + [(*p, False) for p in beside]
    todo = every if progress is None else progress(every, total=len(every))
    for name, params, seed, admissible in todo:
        if name in computed:
            un, un_cycles, su, su_cycles = computed[name]
        else:
            un, un_cycles = fault_table(n_cycles, seed=seed, workers=workers, params=params)
            su, su_cycles = fault_table(
                n_cycles, seed=seed, workers=workers, thresholds=thresholds, params=params
            )
        table = supervision_table(un, su, un_cycles, su_cycles)
        rows += [{"press": name, **r, "admissible": admissible} for r in table]
    return rows


def upper_confidence(k, n, level=0.95):
    """One-sided upper confidence bound of a rate from ``k`` events in ``n`` trials.

    Parameters
    ----------
    k : int
        Events (cycles with an alarm), 0 <= k <= n.
    n : int
        Trials (cycles), >= 1.
    level : float, default 0.95
        Confidence level, in (0, 1).

    Returns
    -------
    float
        The Clopper-Pearson (exact binomial) upper bound: the rate whose probability of
        ``k`` or fewer events is ``1 - level`` (1 when ``k = n``).

    Examples
    --------
    >>> round(upper_confidence(0, 1000), 5)  # about 3 / n, the "rule of three"
    0.00299
    """
    n = v.nonneg_int("n", n, minimum=1)
    k = v.nonneg_int("k", k)
    if k > n:
        raise ValueError(f"k must be in [0, n = {n}], got {k}")
    level = v.in_range("level", level, 0.0, 1.0, low_open=True, high_open=True)
    from scipy import stats  # here: scipy.stats costs every importer of the studies a second

    return 1.0 if k == n else float(stats.beta.ppf(level, k + 1, n - k))


def false_alarm_study(
    n_cycles, thresholds, seed=0, experiment="CP-2", workers=1, progress=None, first_cycle=0,
    params=None,
):  # fmt: skip
    """False alarms and the cost of supervision over ``n_cycles`` fault-free cycles per form.

    The unsupervised cycles run on the batch engine
    (:func:`molding.experiments.batch.run_closed_loop_batch`), the supervised ones one per
    compiled call (:mod:`molding.experiments.compiled`, bit-identical to the
    :class:`~molding.algorithms.supervision.Supervisor` object).

    Parameters
    ----------
    n_cycles : int
        Fault-free cycles per form.
    thresholds : dict
        ``{form: Thresholds}`` (:func:`train_thresholds`).
    seed : int, default 0
        Press seed.
    experiment : str, default "CP-2"
        The Table 3 experiment whose settings the STR takes.
    workers : int, default 1
        Processes the cycles run in (the result does not depend on it).
    progress : callable, optional
        A wrapper of an iterable taking ``total=`` (for instance ``tqdm``).
    first_cycle : int, default 0
        First cycle evaluated.
    params : MachineParams, optional
        The press (default the calibrated reference press).

    Returns
    -------
    list of dict
        Per form: ``cycles``, ``cycles_with_alarm``, ``alarm_rate`` (their fraction),
        ``alarm_rate_upper95`` (:func:`upper_confidence`), ``alarms_per_cycle``,
        ``rms_unsupervised_MPa`` and ``rms_supervised_MPa`` (mean
        true-pressure RMS error over the closed-loop fill), ``rms_sd_MPa`` (the per-cycle
        spread, unsupervised), ``rms_difference_MPa`` (mean supervised minus unsupervised) and
        ``detectors`` (alarm counts per detector, ``name:count`` joined by spaces).
    """
    n_cycles = v.nonneg_int("n_cycles", n_cycles, minimum=1)
    workers = v.nonneg_int("workers", workers, minimum=1)
    settings = table3_settings(experiment)
    jobs = _fault_free_jobs(n_cycles, seed, experiment, first_cycle, thresholds, params)
    runs = _map(_supervised_cycle, jobs, workers, progress)
    rows = []
    for i, (form, pole) in enumerate(FORMS.items()):
        batch = run_closed_loop_batch(
            n_cycles, **settings, t1=T1, observer_pole=pole, seed=seed,
            duration=CLOSED_LOOP_DURATION, cycles=np.arange(first_cycle, first_cycle + n_cycles),
            theta0=jobs[0][3], metrics=False, progress=False, params=jobs[0][6],
        )  # fmt: skip
        plain = np.array([_true_rms(batch.result(c)) for c in range(n_cycles)])
        mine = runs[i * n_cycles : (i + 1) * n_cycles]
        sup = np.array([rms for _, _, rms in mine])
        alarms = [a for _, recs, _ in mine for a in recs]
        counts = {}
        for a in alarms:
            counts[a["detector"]] = counts.get(a["detector"], 0) + 1
        with_alarm = sum(bool(recs) for _, recs, _ in mine)
        rows.append(
            {
                "form": form,
                "cycles": n_cycles,
                "cycles_with_alarm": with_alarm,
                "alarm_rate": with_alarm / n_cycles,
                "alarm_rate_upper95": upper_confidence(with_alarm, n_cycles),
                "alarms_per_cycle": len(alarms) / n_cycles,
                "rms_unsupervised_MPa": float(plain.mean()),
                "rms_supervised_MPa": float(sup.mean()),
                "rms_sd_MPa": float(plain.std(ddof=1)) if n_cycles > 1 else 0.0,
                "rms_difference_MPa": float((sup - plain).mean()),
                "detectors": " ".join(f"{k}:{counts[k]}" for k in sorted(counts)),
            }
        )
    return rows


# -- safeguard comparison -------------------------------------------------------------------------


def synthetic_rls(
    options,
    forgetting=0.75,
    n_steps=5000,
    excited_steps=50,
    noise=0.05,
    spike_size=0.0,
    spike_rate=0.0,
    seed=0,
    theta=(-0.9, 0.1),
):
    """RLS with safeguard ``options`` on a known first-order ARX plant (eq 12).

    The input is a square wave (10 / 60 %, period 10 samples) for the first ``excited_steps``
    samples and constant (30 %) afterwards, so that with ``excited_steps < n_steps`` the
    regressor ``phi = [-y, u]`` stops moving (lost excitation). The estimator starts at
    ``0.8 a1, 1.2 b1`` with ``P0 = 100 I``.

    Parameters
    ----------
    options : dict
        Safeguard options of :class:`~molding.algorithms.estimation.RecursiveLeastSquares`.
    forgetting : float, default 0.75
        Forgetting factor.
    n_steps : int, default 5000
        Samples.
    excited_steps : int, default 50
        Samples of the square wave before the input stays constant.
    noise : float, default 0.05
        Standard deviation of the Gaussian measurement noise (MPa).
    spike_size : float, default 0
        Size of the spikes (MPa), added with a random sign.
    spike_rate : float, default 0
        Fraction of the samples with a spike.
    seed : int, default 0
        Seed of ``numpy.random.default_rng``, the source of every draw.
    theta : tuple of float, default (-0.9, 0.1)
        The true ``(a1, b1)`` of the plant.

    Returns
    -------
    dict
        ``{"p_max": largest eigenvalue of P per step, "theta": estimates (N x 2),
        "gain": b1 / (1 + a1) per step, "error": max ``|theta - theta_true|`` per step}``.
    """
    n_steps = v.nonneg_int("n_steps", n_steps, minimum=2)
    rng = np.random.default_rng(seed)
    a1, b1 = theta
    k = np.arange(n_steps)
    u = np.where(k < excited_steps, np.where((k // 5) % 2, 60.0, 10.0), 30.0)
    y = np.zeros(n_steps)
    for i in range(1, n_steps):
        y[i] = -a1 * y[i - 1] + b1 * u[i - 1]
    y_meas = y + noise * rng.standard_normal(n_steps)
    hits = rng.random(n_steps) < spike_rate
    y_meas += hits * spike_size * np.where(rng.random(n_steps) < 0.5, 1.0, -1.0)
    rls = RecursiveLeastSquares(
        2, forgetting=forgetting, p0=100.0, theta0=[a1 * 0.8, b1 * 1.2], **options
    )
    th = np.empty((n_steps, 2))
    pmax = np.empty(n_steps)
    th[0], pmax[0] = rls.theta, exact.largest_eigenvalue(rls.P)
    for i in range(1, n_steps):
        rls.update([-y_meas[i - 1], u[i - 1]], y_meas[i])
        th[i], pmax[i] = rls.theta, exact.largest_eigenvalue(rls.P)
    return {
        "p_max": pmax,
        "theta": th,
        "gain": th[:, 1] / (1.0 + th[:, 0]),
        "error": np.abs(th - np.asarray(theta)).max(axis=1),
    }


def closed_loop_safeguards(
    n_cycles, seed=0, experiment="CP-2", safeguards=None, observer_pole=None
):
    """CP runs with each estimator safeguard over ``n_cycles`` cycles.

    Parameters
    ----------
    n_cycles : int
        Cycles per safeguard, >= 1.
    seed : int, default 0
        Press seed.
    experiment : str, default "CP-2"
        The Table 3 experiment.
    safeguards : dict, optional
        ``{name: rls_options}`` (default :data:`SAFEGUARDS`).
    observer_pole : float, optional
        The observer pole (None: the plain STR).

    Returns
    -------
    list of dict
        One row per safeguard: mean and sd of the measured-pressure RMS tracking error and of
        the peak error (MPa), the largest ``|a1|`` and ``|b1|``, the interquartile range of
        ``b1 / (1 + a1)`` (the static gain, which stays put while a1 and b1 wander together),
        the largest eigenvalue of P, and the CP runs themselves under ``"runs"``.
    """
    n_cycles = v.nonneg_int("n_cycles", n_cycles, minimum=1)
    safeguards = SAFEGUARDS if safeguards is None else safeguards
    settings = table3_settings(experiment)
    params = load_machine_params()
    theta0 = default_theta0(seed, params)
    machine = InjectionMoldingMachine(params, seed=seed)
    rows = []
    for name, opts in safeguards.items():
        runs = [
            closed_loop_cycle(
                **settings,
                observer_pole=observer_pole,
                seed=seed,
                cycle=c,
                theta0=theta0,
                params=params,
                machine=machine,
                rls_options=opts,
            )
            for c in range(n_cycles)
        ]
        th = np.concatenate([r.theta[r.active] for r in runs])
        gain = th[:, 1] / (1.0 + th[:, 0])
        rms = np.array([r.metrics["rms_error"] for r in runs])
        peak = np.array([r.metrics["peak_error"] for r in runs])
        pmax = max(float(np.max(exact.largest_eigenvalue(r.P))) for r in runs)
        rows.append(
            {
                "safeguard": name,
                "options": opts,
                "rms_error_MPa": float(np.mean(rms)),
                "rms_error_sd_MPa": float(np.std(rms, ddof=1)) if n_cycles > 1 else 0.0,
                "peak_error_MPa": float(np.mean(peak)),
                "peak_error_sd_MPa": float(np.std(peak, ddof=1)) if n_cycles > 1 else 0.0,
                "a1_abs_max": float(np.max(np.abs(th[:, 0]))),
                "b1_abs_max": float(np.max(np.abs(th[:, 1]))),
                "gain_iqr": float(np.subtract(*np.percentile(gain, [75, 25]))),
                "p_max_eig": pmax,
                "runs": runs,
            }
        )
    return rows


#: The false-alarm budget of the supervisor: at most this fraction of fault-free cycles
#: with an alarm, per controller form.
FALSE_ALARM_BUDGET = 0.01
#: The sensor-fault scenarios.
SENSOR_SCENARIOS = ("dropout", "spikes", "stuck_sensor", "drift")


def _name(scenario):
    return scenario.replace("_", " ")


def _beyond(rows):
    """``"."`` or ``"; beyond it: <scenario> (<form>, <ratio>x), ..."`` for rows over the bound."""
    if not rows:
        return "."
    return (
        "; beyond it: "
        + ", ".join(f"{_name(r['scenario'])} ({r['form']}, {r['rms_ratio_supervised']:.2f}×)" for r in rows)
        + "."
    )  # fmt: skip


def supervision_presses_markdown(rows, false_alarms, budget=None):
    """Markdown of ``results/supervision_presses.md``: the bounds across presses.

    Parameters
    ----------
    rows : list of dict
        :func:`supervision_presses` (its rows not ``admissible`` in a table of their own).
    false_alarms : list of dict
        Rows of :func:`false_alarm_study`, each with its ``press``.
    budget : float, optional
        The false-alarm budget (default :data:`FALSE_ALARM_BUDGET`).

    Returns
    -------
    str
        Per scenario and form: the largest supervised RMS ratio over the presses, the
        presses within :data:`RMS_BOUND`, the presses where supervision is never worse
        (:func:`paired_comparison`) and the largest fraction of cycles worse by more than
        :data:`WORSE_FACTOR`; then per press and form the false-alarm rate, its 95 % upper
        confidence bound and the margin of both to the budget.
    """
    budget = FALSE_ALARM_BUDGET if budget is None else budget
    rows, beside = [r for r in rows if r["admissible"]], [r for r in rows if not r["admissible"]]
    n_press = len(dict.fromkeys(r["press"] for r in rows))
    lines = [
        f"{n_press} presses (thresholds trained on the reference press, seed 0); "
        f"never worse: mean paired difference <= {WORSE_SE:g} s.e. and at most "
        f"{100 * WORSE_CYCLES:g} % of cycles worse than {WORSE_FACTOR:g}x unsupervised.",
        "",
        "| scenario | form | largest RMS × supervised | presses ≤ "
        f"{RMS_BOUND:g}× | presses never worse | largest share of cycles worse |",
        "|---|---|---|---|---|---|",
    ]
    groups = {}
    for r in rows:
        if r["scenario"] != "none":
            groups.setdefault((r["scenario"], r["form"]), []).append(r)
    for (scenario, form), rs in groups.items():
        within = sum(r["within_bound"] for r in rs)
        never = sum(r["never_worse"] for r in rs)
        lines.append(
            f"| {scenario} | {form} | {max(r['rms_ratio_supervised'] for r in rs):.2f} | "
            + (f"{within} / {len(rs)}" if within == len(rs) else f"**{within} / {len(rs)}**")
            + " | "
            + (f"{never} / {len(rs)}" if never == len(rs) else f"**{never} / {len(rs)}**")
            + f" | {max(r['worse_cycles'] for r in rs):.2f} |"
        )
    if beside:
        lines += [
            "",
            "Shown beside, not counted: each structural variant's own calibration that is not "
            "admissible (the same scenarios, cycles and thresholds).",
            "",
            f"| press | rows ≤ {RMS_BOUND:g}× | rows never worse | largest RMS × supervised |",
            "|---|---|---|---|",
        ]
        for name in dict.fromkeys(r["press"] for r in beside):
            rs = [r for r in beside if r["press"] == name and r["scenario"] != "none"]
            top = max(rs, key=lambda r: r["rms_ratio_supervised"])
            lines.append(
                f"| {name} | {sum(r['within_bound'] for r in rs)} / {len(rs)} | "
                f"{sum(r['never_worse'] for r in rs)} / {len(rs)} | "
                f"{top['rms_ratio_supervised']:.2f} ({top['scenario']}, {top['form']}) |"
            )
    lines += [
        "",
        f"| false alarms | form | cycles | with an alarm | rate | 95 % upper bound | "
        f"margin to {100 * budget:g} % (rate; upper bound) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in false_alarms:
        rate, up = r["alarm_rate"], r["alarm_rate_upper95"]
        mark = "" if rate <= budget else "**"
        lines.append(
            f"| {r['press']} | {r['form']} | {r['cycles']} | {r['cycles_with_alarm']} | "
            f"{mark}{100 * rate:.1f} %{mark} | {100 * up:.2f} % | "
            f"{100 * (budget - rate):+.1f}; {100 * (budget - up):+.2f} points |"
        )
    return "\n".join(lines) + "\n"


def supervision_reading(table, experiment="CP-2", step_budget=None):
    """The reading of a :func:`supervision_table`, every number from ``table``.

    The sensor faults' cost supervised against unsupervised, the rows within
    :data:`RMS_BOUND`, lost excitation, the rows where supervision costs more than it saves and
    the faults mostly undetected.

    Parameters
    ----------
    table : list of dict
        Rows of :func:`supervision_table`.
    experiment : str, default "CP-2"
        The Table 3 experiment whose settings the STR takes.
    step_budget : list of dict, optional
        Rows of :func:`setpoint_step_budget` of the same press and cycles (one per form): how
        much of the bound lost excitation's set-point step takes as designed.

    Returns
    -------
    str
        Markdown.
    """
    by = {(r["scenario"], r["form"]): r for r in table}
    faulty = [r for r in table if r["scenario"] != "none"]
    over = [r for r in faulty if not r["within_bound"]]
    worse = [r for r in faulty if r["rms_ratio_supervised"] > r["rms_ratio_unsupervised"]]
    start, stop = scenario_span("lost_excitation")
    settings = table3_settings(experiment)
    step = settings["slope"] * (stop - start)
    missed = sorted({r["scenario"] for r in faulty if r["missed"] > r["detected"]})
    acted = [s for s in dict.fromkeys(r["scenario"] for r in faulty)
             if any(by[(s, f)]["rms_ratio_supervised"] != by[(s, f)]["rms_ratio_unsupervised"]
                    for f in FORMS)]  # fmt: skip

    def pair(s):
        return " / ".join(
            f"{by[(s, f)]['rms_ratio_unsupervised']:.1f}× → {by[(s, f)]['rms_ratio_supervised']:.1f}×"
            for f in FORMS
        )

    text = (
        "**Reading the table** (generated from it; plain / observer STR). "
        + "The supervisor changes the loop under "
        + ", ".join(_name(s) for s in acted)
        + " and records the other faults without touching it. "
        + "Supervised, the sensor faults cost "
        + "; ".join(f"{_name(s)} {pair(s)}" for s in SENSOR_SCENARIOS)
        + f". {len(faulty) - len(over)} of the {len(faulty)} faulty rows stay within "
        f"{RMS_BOUND:g}× the fault-free error" + _beyond(over)
    )
    if ("lost_excitation", "plain") in by:
        text += (
            f" Lost excitation is the set-point's own fault: frozen for {stop - start:g} s, the "
            f"ramp resumes with a step of {step:.1f} MPa that no loop can follow within a sample "
            "(unsupervised "
            + " / ".join(f"{by[('lost_excitation', f)]['rms_ratio_unsupervised']:.2f}×" for f in FORMS)
            + ")"
        )  # fmt: skip
        if step_budget:
            sb = {r["form"]: r for r in step_budget}
            text += (
                f". Followed as designed (pole t1 = {T1:g}), that step alone makes "
                + " / ".join(f"{sb[f]['as_designed_ratio']:.2f}×" for f in FORMS)
                + " the fault-free error, and "
                + " / ".join(f"{100 * sb[f]['share_after_step']:.0f} %" for f in FORMS)
                + " of the scenario's squared error comes from the step on; the rest is the STR's "
                f"re-adaptation after {stop - start:g} s without excitation at "
                f"λ = {settings['forgetting']:g}"
            )
        text += (
            ". The supervisor records the frozen set-point and leaves the loop alone: the "
            "set-point is the operator's and the step response the design's."
        )
    if worse:
        text += (
            " Supervision costs more than it saves in: "
            + ", ".join(
                f"{_name(r['scenario'])} ({r['form']}, {r['rms_ratio_unsupervised']:.2f}× → "
                f"{r['rms_ratio_supervised']:.2f}×)"
                for r in worse
            )
            + "."
        )
    if missed:
        text += " Mostly undetected: " + ", ".join(_name(s) for s in missed)
        if set(missed) <= {"slow_valve", "viscosity_jump", "gate_jump"}:
            text += (
                ". They leave the reading consistent with the nozzle pressure, and the estimator "
                f"(λ = {settings['forgetting']:g}) absorbs them within a few samples: there is "
                "little to see, and little to gain."
            )
        else:
            text += "."
    return text


def setpoint_step_budget(presses, n_cycles, experiment="CP-2"):
    """How much of the RMS bound the lost-excitation scenario's own set-point step takes.

    The set-point freezes for the fault's span and the ramp resumes with a step of
    ``slope * span`` MPa. A loop that follows the step exactly as designed (the closed-loop
    pole ``t1`` of eq 25: the error ``s t1^k`` at the ``k``-th sample after a step ``s``) and
    tracks as in the fault-free cycle otherwise has the RMS error
    ``sqrt(rms_ff^2 + s^2 sum_k t1^(2k) / N)`` over the ``N`` samples of the closed-loop
    fill: the error the paper's specification itself makes, before any adaptation.

    Parameters
    ----------
    presses : list of tuple
        ``(name, params, seed)`` (:func:`held_out_presses`).
    n_cycles : int
        Cycles per press and form (cycles 0 to ``n_cycles - 1``), >= 1.
    experiment : str, default "CP-2"
        The Table 3 experiment whose settings the STR takes.

    Returns
    -------
    list of dict
        Per press and form: ``press``, ``form``, ``cycles``, ``step_MPa`` (mean step),
        ``as_designed_ratio`` (the designed response's RMS over the fault-free RMS, means over
        the cycles as in :func:`supervision_table`), ``rms_ratio_unsupervised`` (the
        scenario's own, unsupervised) and ``share_after_step`` (of the squared error over the
        closed-loop fill, the part from the step on).

    Raises
    ------
    ValueError
        If ``n_cycles`` < 1, or a cycle of a press fails (its exception named).
    """
    n_cycles = v.nonneg_int("n_cycles", n_cycles, minimum=1)
    t_step = scenario_span("lost_excitation")[1]
    rows = []
    for name, params, seed in presses:
        theta0 = default_theta0(seed, params)
        for form, pole in FORMS.items():
            ff, designed, faulty, steps, after, total = [], [], [], [], 0.0, 0.0
            for c in range(n_cycles):
                ref = fault_cycle("none", pole, seed, c, theta0, experiment, params=params)
                run = fault_cycle("lost_excitation", pole, seed, c, theta0, experiment,
                                  params=params)  # fmt: skip
                failed = ref["exception"] or run["exception"]
                if failed:
                    raise ValueError(f"presses: cycle {c} of {name!r} ({form}) failed: {failed}")
                t, fill = run["t"], run["fill"]
                k = int(np.searchsorted(t, t_step - 1e-9))
                step = float(run["r"][k] - run["r"][k - 1])
                n_after = int(np.count_nonzero(fill[k:]))
                tail = step * step * (1.0 - T1 ** (2 * n_after)) / (1.0 - T1 * T1)
                ff.append(ref["rms_error"])
                designed.append(math.sqrt(ref["rms_error"] ** 2 + tail / np.count_nonzero(fill)))
                faulty.append(run["rms_error"])
                err2 = (run["true_p"] - run["r"]) ** 2
                after += float(err2[fill & (t >= t_step - 1e-9)].sum())
                total += float(err2[fill].sum())
                steps.append(step)
            rows.append({
                "press": name,
                "form": form,
                "cycles": n_cycles,
                "step_MPa": float(np.mean(steps)),
                "as_designed_ratio": float(np.mean(designed) / np.mean(ff)),
                "rms_ratio_unsupervised": float(np.mean(faulty) / np.mean(ff)),
                "share_after_step": after / total,
            })  # fmt: skip
    return rows


def setpoint_step_markdown(rows, supervised=None):
    """Markdown of ``results/supervision_setpoint_step.md``: :func:`setpoint_step_budget` by form.

    Parameters
    ----------
    rows : list of dict
        Rows of :func:`setpoint_step_budget`.
    supervised : list of dict, optional
        Rows of :func:`supervision_presses` (its ``lost_excitation`` rows of the same presses
        give the supervised ratios and the presses within :data:`RMS_BOUND`).

    Returns
    -------
    str
    """
    presses = list(dict.fromkeys(r["press"] for r in rows))
    cycles = sorted({r["cycles"] for r in rows})
    by = {}
    for r in supervised or ():
        if r["scenario"] == "lost_excitation" and r["press"] in presses:
            by.setdefault(r["form"], []).append(r)

    def span(xs, fmt="{:.2f}"):
        lo, hi = fmt.format(min(xs)), fmt.format(max(xs))
        return lo if lo == hi else f"{lo}–{hi}"

    out = [
        f"Lost excitation on {len(presses)} presses ({'/'.join(map(str, cycles))} cycles each): "
        f"the set-point's step followed as designed (pole t1 = {T1:g}), as a multiple of the "
        "fault-free RMS, beside the scenario's own (min–max over the presses).",
        "",
        "| form | step (MPa) | as designed | unsupervised | supervised | presses ≤ "
        f"{RMS_BOUND:g}× | share of error² from the step on |",
        "|---|---|---|---|---|---|---|",
    ]
    for form in FORMS:
        rs = [r for r in rows if r["form"] == form]
        if not rs:
            continue
        sup = by.get(form, [])
        within = f"{sum(r['within_bound'] for r in sup)} / {len(sup)}" if sup else "–"
        out.append(
            f"| {form} | {span([r['step_MPa'] for r in rs], '{:.1f}')} | "
            f"{span([r['as_designed_ratio'] for r in rs])} | "
            f"{span([r['rms_ratio_unsupervised'] for r in rs])} | "
            f"{span([r['rms_ratio_supervised'] for r in sup]) if sup else '–'} | {within} | "
            f"{span([r['share_after_step'] for r in rs])} |"
        )
    return "\n".join(out) + "\n"


def drift_onsets(per_cycle, dt=0.02):
    """The drift cycles' error ratios, split by whether the drift was flagged at its start.

    Parameters
    ----------
    per_cycle : list of dict
        Per-cycle rows of a supervised :func:`fault_table` with the ``drift`` scenario.
    dt : float, default 0.02
        Sampling interval (s): a ``relation`` alarm within two samples of the drift's start
        counts as caught.

    Returns
    -------
    dict
        ``{form: (caught, late)}``: lists of RMS ratios (over the fault-free RMS).
    """
    d_start, _ = scenario_span("drift")
    out = {}
    for form in FORMS:
        runs = [r for r in per_cycle if r["scenario"] == "drift" and r["form"] == form]
        onset = {
            r["cycle"]
            for r in runs
            for a in r["alarms"]
            if a["detector"] == "relation" and d_start - 1e-9 <= a["t"] <= d_start + 2 * dt
        }
        ratio = {r["cycle"]: r["rms_error"] / r["rms_reference"] for r in runs}
        out[form] = (
            [ratio[c] for c in ratio if c in onset],
            [ratio[c] for c in ratio if c not in onset],
        )
    return out


def _mean(x):
    return sum(x) / len(x) if x else float("nan")


def drift_reading(onsets):
    """The reading of :func:`drift_onsets`: how many cycles flag the drift at its start, their
    error, and why a missed start costs more.

    Parameters
    ----------
    onsets : dict
        :func:`drift_onsets`.

    Returns
    -------
    str
        Markdown.
    """
    text = "**Drift, cycle by cycle** (generated from the alarm records). " + "; ".join(
        f"{form}: {len(hit)} of {len(hit) + len(miss)} cycles flag the drift within two samples "
        f"of its start (mean {_mean(hit):.2f}× the fault-free error), {len(miss)} do not"
        + (f" ({_mean(miss):.2f}×)" if miss else "")
        for form, (hit, miss) in onsets.items()
    )
    return text + (
        ". A `relation` alarm is an alarm record only: the supervisor names the drift and leaves "
        "the loop to the reading, because a changed melt path moves the relation alike, and a "
        "virtual reading on a relation that had learnt the drift's start made the drift worse."
    )


def held_out_reading(held, seed):
    """The reading of the supervision table of a held-out press seed.

    Parameters
    ----------
    held : list of dict
        Rows of :func:`supervision_table` on that press seed.
    seed : int
        The press seed.

    Returns
    -------
    str
        Markdown.
    """
    faulty = [r for r in held if r["scenario"] != "none"]
    over = [r for r in faulty if not r["within_bound"]]
    return (
        f"**Held out** (generated): on press seed {seed}, {len(faulty) - len(over)} of the "
        f"{len(faulty)} faulty rows stay within {RMS_BOUND:g}×" + _beyond(over)
    )


def false_alarm_verdict(false_alarms, budget=FALSE_ALARM_BUDGET):
    """Whether the false-alarm study keeps its budget and costs no tracking.

    Parameters
    ----------
    false_alarms : list of dict
        Rows of :func:`false_alarm_study`.
    budget : float, default 0.01
        The largest fraction of fault-free cycles with an alarm (:data:`FALSE_ALARM_BUDGET`).

    Returns
    -------
    within_budget : bool
        Every form keeps the budget.
    no_cost : bool
        Supervision costs no tracking beyond the cycle-to-cycle spread.
    text : str
        The verdict (Markdown).
    """
    ok_rate = all(r["alarm_rate"] <= budget for r in false_alarms)
    ok_cost = all(abs(r["rms_difference_MPa"]) <= r["rms_sd_MPa"] for r in false_alarms)
    text = (
        "**Verdict** (generated). False alarms: "
        + ", ".join(f"{r['form']} {100 * r['alarm_rate']:.1f} % of {r['cycles']} cycles" for r in false_alarms)
        + (
            f" — within the budget of {100 * budget:g} % per cycle. "
            if ok_rate
            else f" — **over the budget of {100 * budget:g} % per cycle**. "
        )
        + "Fault-free tracking: supervised minus unsupervised RMS "
        + ", ".join(
            f"{r['form']} {r['rms_difference_MPa']:+.4f} MPa (spread {r['rms_sd_MPa']:.4f})"
            for r in false_alarms
        )
        + (" — no worse beyond the spread." if ok_cost else " — **worse beyond the spread**.")
    )  # fmt: skip
    return ok_rate, ok_cost, text
