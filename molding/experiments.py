"""The paper's experiments replayed on the virtual press (Tables 1-3).

This layer composes the press (:mod:`molding.machine`) with the algorithms
(:mod:`molding.estimation`, :mod:`molding.controllers`,
:mod:`molding.setpoint`). Pressures in MPa, time in s, valve opening in %.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import _faultloop, paper
from . import _kernels as SK
from . import _validation as v
from .controllers import SelfTuningRegulator
from .estimation import fpe, identify_arx, loss_vn, simulation_errors
from .machine import CycleRecord, InjectionMoldingMachine, load_machine_params, run_cycle
from .paths import read_cached
from .setpoint import cavity_setpoint, peak_for_slope

__all__ = [
    "square_wave",
    "dynamic_open_loop",
    "static_open_loop",
    "StaticResult",
    "filling_slope",
    "peak_pressure",
    "smoothed_peak",
    "fit_packing_time_constant",
    "packing_fit",
    "fit_peak_slope",
    "PeakSlopeFit",
    "TABLE2_OPENINGS",
    "TEXT_OPENINGS",
    "table3_settings",
    "ClosedLoopResult",
    "default_theta0",
    "closed_loop_cycle",
    "str_controller",
    "T1",
    "tracking_metrics",
    "ORDERS",
    "identification_rows",
    "closed_loop_campaign",
    "summarize",
    "identification_campaign",
    "IDENT_KEYS",
    "BURN_IN",
    "CLOSED_LOOP_DURATION",
]

#: Staircase of Table 2 as printed (10-60 %) and as the text says (10 -> 80 %).
TABLE2_OPENINGS = (10.0, 20.0, 40.0, 60.0)
TEXT_OPENINGS = (10.0, 20.0, 40.0, 60.0, 80.0)


def square_wave(n, dt, low=0.5, high=70.0, period=0.16):
    """Square wave between ``low`` and ``high`` % with ``period`` s (Table 1).

    Starts at ``high`` for the first half period.

    Examples
    --------
    >>> square_wave(8, 0.02).tolist()
    [70.0, 70.0, 70.0, 70.0, 0.5, 0.5, 0.5, 0.5]
    """
    dt = v.positive("dt", dt)
    period = v.positive("period", period)
    lo = v.in_range("low", low, 0.0, 100.0)
    hi = v.in_range("high", high, 0.0, 100.0)
    if lo >= hi:
        raise ValueError(f"low must be < high (both in 0-100 %), got low={lo}, high={hi}")
    k = np.arange(v.nonneg_int("n", n))
    half = int(round(period / 2 / dt))
    if half < 1 or abs(2 * half * dt - period) > 1e-9 * period:
        raise ValueError(f"period must be an even multiple of dt = {dt} s, got {period}")
    return np.where((k // half) % 2 == 0, hi, lo)


def dynamic_open_loop(
    seed=0, cycle=0, dt=0.02, duration=13.0, low=0.5, high=70.0, period=0.16, params=None
):
    """Dynamic open-loop experiment of Table 1 on the press.

    A square wave of ``low``-``high`` % with period ``period`` s drives the
    valve during the injection time; sampled every ``dt`` s.

    Returns
    -------
    CycleRecord
        ``record.mask("filling")`` selects the samples from the arrival of
        the melt at the gate sensor to switch-over.
    """
    params = load_machine_params() if params is None else params
    machine = InjectionMoldingMachine(params, dt=dt, seed=seed)
    machine.reset(cycle)
    n = int(round(v.positive("duration", duration) / dt))
    return run_cycle(machine, square_wave(n, dt, low, high, period), duration=duration)


def _phase_start(record, phase):
    idx = np.flatnonzero(record.phase == phase)
    return int(idx[0]) if len(idx) else None


def filling_slope(record, start=0.2, stop=0.9):
    """Filling slope (MPa/s) of a record: eq (32)'s ``(dp/dt)``.

    Definition: the least-squares slope of the *measured* cavity pressure
    against time over the samples between ``start`` and ``stop`` (fractions)
    of the interval from the arrival of the melt at the gate sensor (first
    'filling' sample) to switch-over (first 'packing' sample). A real press
    takes both instants from the screw position; the window skips the
    arrival transient and the switch-over knee. The window is counted in
    samples, so a sample that lies on its boundary is always inside.

    Returns NaN when the cavity did not fill or the window holds < 3 samples.
    """
    i0, i1 = _phase_start(record, "filling"), _phase_start(record, "packing")
    if i0 is None or i1 is None:
        return float("nan")
    # the window in samples (uniform sampling): a comparison of accumulated
    # times would put a sample on either side of a boundary it lies on by rounding
    k = np.arange(len(record)) - i0
    n = i1 - i0
    sel = (k >= start * n - 1e-9) & (k <= stop * n + 1e-9)
    if sel.sum() < 3:
        return float("nan")
    return float(SK.line_slope(record.t, record.p, sel))  # centred sums in index order


def _smooth(p, width=5):
    width = min(width, len(p))
    kernel = np.ones(width) / width
    return np.convolve(
        np.pad(p, (width // 2, width - 1 - width // 2), mode="edge"), kernel, "valid"
    )


def peak_pressure(record, width=5):
    """Peak cavity pressure (MPa): maximum of the ``width``-sample centred
    moving average of the measured pressure (so the noise does not bias it
    upwards)."""
    return smoothed_peak(record.p, width)


def smoothed_peak(p, width=5):
    """Maximum of the ``width``-sample centred moving average of a pressure trace (MPa)."""
    return float(np.max(_smooth(np.asarray(p, dtype=float), width)))


def fit_packing_time_constant(t, p):
    """Fit eq (33) ``p_ef + (p_pp - p_ef)(1 - exp(-t/tau_p))`` and return tau_p (s).

    Parameters
    ----------
    t : array_like
        Time since the start of packing (s); ``t[0]`` is the origin of eq 33.
    p : array_like
        Cavity pressure (MPa), same length (>= 4).

    Returns
    -------
    float
        tau_p (s), least squares with ``p_ef``, ``p_pp`` and ``tau_p`` free
        (see :func:`packing_fit`).

    Raises
    ------
    ValueError
        For bad input or a fit that does not converge.

    Examples
    --------
    >>> t = np.linspace(0, 1, 50)
    >>> round(fit_packing_time_constant(t, 5 + 15 * (1 - np.exp(-t / 0.1))), 6)
    0.1
    """
    t = v.finite_array("t", t, min_len=4)
    p = v.finite_array("p", p, min_len=4)
    v.same_length(t=t, p=p)
    return packing_fit(t, p)[2]


def packing_fit(t, p):
    """Eq (33) fit returning ``(p_ef, p_pp, tau_p)``; see :func:`fit_packing_time_constant`.

    Least squares by variable projection: for a given ``tau_p`` the model is
    linear in ``(p_ef, p_pp)`` (solved exactly), and the residual is minimised
    over ``log tau_p`` in ``[1e-4 s, 100 x the window]`` by bounded Brent
    search. The same optimum as a three-parameter ``curve_fit`` (to 1e-4
    relative on the static experiment) in a tenth of the time.
    """
    t = np.asarray(t, float) - float(t[0])
    p = np.ascontiguousarray(p, float)
    out = np.empty(4)
    flag = SK.eq33_fit(t, p, math.log(1e-4), math.log(100 * max(t[-1], 1e-6)), 1e-10, 500, out)
    if not (flag == 0 and np.isfinite(out[3])):
        raise ValueError(f"eq 33 fit did not converge: {EQ33_STATUS[flag]}")
    return float(out[0]), float(out[1]), float(out[2])


#: scipy's messages for the status flags of its bounded Brent search (:func:`packing_fit`).
EQ33_STATUS = (
    "Solution found.",
    "Maximum number of function calls reached.",
    "NaN result encountered.",
)


def _packing_window(record, width=5, smoothed=None):
    """Samples from switch-over to the peak (the rise that eq 33 describes); ``smoothed``
    is ``_smooth(record.p, width)`` when the caller has it."""
    i0 = _phase_start(record, "packing")
    if i0 is None:
        return None
    ipk = int(np.argmax(_smooth(record.p, width) if smoothed is None else smoothed))
    if ipk - i0 < 3:
        ipk = i0 + 3
    return slice(max(i0 - 1, 0), min(ipk + 1, len(record)))


@dataclass
class StaticResult:
    """Per-cycle results of :func:`static_open_loop` (arrays of length n_cycles).

    ``opening`` (%), ``slope`` (MPa/s, see :func:`filling_slope`), ``peak``
    (MPa, see :func:`peak_pressure`), ``tau_p`` (s, eq 33 fitted from the
    last sample before switch-over, t = 0, to the peak), ``fill_time`` (s,
    injection start to switch-over), ``cycle``; and ``records``.
    """

    opening: np.ndarray
    slope: np.ndarray
    peak: np.ndarray
    tau_p: np.ndarray
    fill_time: np.ndarray
    cycle: np.ndarray
    records: list = field(repr=False)


def static_open_loop(
    openings=TEXT_OPENINGS, cycles_per_opening=5, dt=0.04, seed=0, duration=13.0, params=None
):
    """Static open-loop experiment of Table 2: a staircase of fixed openings.

    Each opening is held for ``cycles_per_opening`` consecutive cycles
    (cycle indices run on across the staircase, so the melt-temperature
    drift is shared). Table 2 prints the staircase 10-60 %
    (:data:`TABLE2_OPENINGS`); the text says 10 -> 80 %
    (:data:`TEXT_OPENINGS`, the default).

    Returns
    -------
    StaticResult
    """
    openings = v.finite_array("openings", openings, min_len=1)
    if openings.min() <= 0 or openings.max() > 100:
        raise ValueError("openings must be in (0, 100] %")
    cpo = v.nonneg_int("cycles_per_opening", cycles_per_opening, minimum=1)
    params = load_machine_params() if params is None else params
    machine = InjectionMoldingMachine(params, dt=dt, seed=seed)
    rows, records = [], []
    cycle = 0
    for u in openings:
        for _ in range(cpo):
            machine.reset(cycle)
            rec = run_cycle(machine, float(u), duration=duration)
            records.append(rec)
            rows.append((float(u), *_static_metrics(rec), cycle))
            cycle += 1
    cols = np.array(rows, dtype=float).T
    return StaticResult(
        opening=cols[0],
        slope=cols[1],
        peak=cols[2],
        tau_p=cols[3],
        fill_time=cols[4],
        cycle=cols[5].astype(int),
        records=records,
    )


def _static_metrics(rec: CycleRecord):
    i_pack = _phase_start(rec, "packing")
    fill_time = rec.t[i_pack] if i_pack is not None else np.nan
    smoothed = _smooth(np.asarray(rec.p, dtype=float))  # for the peak and the packing window
    win = _packing_window(rec, smoothed=smoothed)
    tau = np.nan
    if win is not None:
        try:
            tau = fit_packing_time_constant(rec.t[win], rec.p[win])
        except ValueError:
            tau = np.nan
    return filling_slope(rec), float(np.max(smoothed)), tau, fill_time  # peak_pressure(rec)


@dataclass(frozen=True)
class PeakSlopeFit:
    """Linear fit ``p_pp = intercept + coefficient * slope`` (eq 34 rearranged).

    ``intercept`` (MPa), ``coefficient`` (s, MPa per MPa/s), ``r2``, their
    standard errors ``intercept_se`` and ``coefficient_se``, and ``n``.
    """

    intercept: float
    coefficient: float
    r2: float
    intercept_se: float
    coefficient_se: float
    n: int

    def confidence_interval(self, level=0.95):
        """``((lo, hi) intercept, (lo, hi) coefficient)`` from Student's t."""
        from scipy import stats  # here: scipy.stats costs half a second to import

        tq = stats.t.ppf(0.5 + level / 2, self.n - 2)
        return (
            (self.intercept - tq * self.intercept_se, self.intercept + tq * self.intercept_se),
            (
                self.coefficient - tq * self.coefficient_se,
                self.coefficient + tq * self.coefficient_se,
            ),
        )


def fit_peak_slope(slope, peak):
    """Least-squares line of peak pressure on filling slope (eq 34).

    Parameters
    ----------
    slope : array_like
        Filling slopes (MPa/s); NaN entries (short shots) are dropped with
        their peaks.
    peak : array_like
        Peak pressures (MPa).

    Returns
    -------
    PeakSlopeFit

    Examples
    --------
    >>> fit = fit_peak_slope([1, 2, 3, 4], [19.55, 20.15, 20.75, 21.35])
    >>> round(fit.intercept, 6), round(fit.coefficient, 6), round(fit.r2, 6)
    (18.95, 0.6, 1.0)
    """
    s = np.asarray(slope, dtype=float)
    p = np.asarray(peak, dtype=float)
    v.same_length(slope=s, peak=p)
    ok = np.isfinite(s) & np.isfinite(p)
    if ok.sum() < 3:
        raise ValueError(f"slope/peak need >= 3 finite pairs, got {int(ok.sum())}")
    from scipy import stats

    res = stats.linregress(s[ok], p[ok])
    return PeakSlopeFit(
        intercept=float(res.intercept),
        coefficient=float(res.slope),
        r2=float(res.rvalue**2),
        intercept_se=float(res.intercept_stderr),
        coefficient_se=float(res.stderr),
        n=int(ok.sum()),
    )


# -- closed loop (Table 3) ----------------------------------------------------------------------


def table3_settings(experiment):
    """Settings of a Table 3 experiment ('CP-1' .. 'CP-4') as keyword arguments
    (``forgetting``, ``u_min`` and ``u_max`` in %, ``slope`` in MPa/s), read from
    ``data/paper/table3_experiments.csv`` as printed."""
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


@dataclass
class ClosedLoopResult:
    """One closed-loop cycle.

    Per control instant ``k`` (time ``t[k]``, the start of interval ``k``):
    the measurement the controller saw ``y`` (MPa), the set-point ``r``
    (MPa), the valve opening applied ``u`` (%), the preliminary output ``v``
    (%, NaN in open loop), the estimates ``theta`` (N x 2: a1, b1 after the
    update at ``k``), the covariance ``P`` (N x 2 x 2), ``active`` (closed
    loop) and ``phase``. Also the press
    ``record``, the ``settings`` and the :func:`tracking_metrics`.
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


def default_theta0(seed=0, params=None):
    """Initial ``[a1, b1]`` for the STR: the lambda = 1 first-order RLS fit of
    the filling phase of the dynamic open-loop experiment (the paper does not
    say how it initialised the estimator)."""
    rec = dynamic_open_loop(seed=seed, cycle=0, params=params)
    sel = rec.mask("filling")
    return identify_arx(rec.p[sel], rec.u[sel], 1, 1, forgetting=1.0).theta


#: The desired closed-loop pole t1 (eq 25) of every Table 3 run, as the paper
#: chose it (``data/paper/constants.csv``).
T1 = paper.constant("t1")


def str_controller(
    forgetting,
    u_min,
    u_max,
    t1=None,
    observer_pole=None,
    theta0=None,
    p0=100.0,
    rls_options=None,
    str_options=None,
):
    """The STR of :func:`closed_loop_cycle` (same defaults), e.g. to wrap it in a
    :class:`molding.supervision.Supervisor`; ``theta0`` default
    :func:`default_theta0` of seed 0, ``t1`` default :data:`T1`)."""
    return SelfTuningRegulator(
        forgetting,
        T1 if t1 is None else t1,
        u_min,
        u_max,
        theta0=default_theta0() if theta0 is None else theta0,
        p0=p0,
        observer_pole=observer_pole,
        rls_options=rls_options,
        **(str_options or {}),
    )


#: Seconds simulated in every closed-loop run from injection start: the whole
#: fill of every Table 3 experiment on the calibrated press (seeds 0-2, both
#: controller forms) and at least one second of packing after switch-over
#: (``tests/test_experiments.py`` checks it).
CLOSED_LOOP_DURATION = 5.0


def closed_loop_cycle(
    forgetting,
    u_min,
    u_max,
    slope,
    t1=T1,
    observer_pole=None,
    seed=0,
    cycle=0,
    dt=0.02,
    duration=CLOSED_LOOP_DURATION,
    u_start=10.0,
    start_fill=0.25,
    tau_p=0.16,
    theta0=None,
    p0=100.0,
    params=None,
    machine=None,
    rls_options=None,
    str_options=None,
    controller=None,
):
    """One closed-loop cycle of Table 3 on the press.

    The valve is held at ``u_start`` % (open loop, the estimator learning)
    until the screw has filled ``start_fill`` of the cavity; then the STR
    takes over bumplessly and tracks ``p_of + slope (t - t_start)`` (eq 32,
    ``p_of`` the measured pressure at take-over) until switch-over, then eq
    (33) towards ``p_pp`` from eq (34) with ``tau_p`` (Table 3: 0.16 s).

    Parameters
    ----------
    forgetting, t1, u_min, u_max, observer_pole
        See :class:`molding.controllers.SelfTuningRegulator`.
    slope : float
        Slope set-point (MPa/s), > 0.
    seed, cycle : int
        Press seed and cycle index.
    duration : float
        Seconds simulated from injection start.
    theta0 : array_like, optional
        Initial ``[a1, b1]``; default :func:`default_theta0`.
    p0 : float
        Initial RLS covariance (not given in the paper).
    params : MachineParams, optional
        Press parameters (default the calibrated ones).
    machine : InjectionMoldingMachine, optional
        A press to use instead of a new one, e.g. a
        :class:`molding.faults.FaultyMachine`. If it has a ``setpoint(t, r)``
        method, the set-point passes through it (set-point faults such as
        lost excitation).
    rls_options : dict, optional
        Estimator safeguards, see :class:`molding.controllers.SelfTuningRegulator`.
    str_options : dict, optional
        Further keyword arguments of the STR (e.g. ``measurement_filter``).
    controller : object, optional
        Any controller with ``step(r, y, u_manual=None) -> u``, ``v`` and
        ``theta`` (e.g. :class:`molding.rst.RSTController`) to run instead of
        the STR; ``forgetting``, ``t1``, ``observer_pole``, ``theta0`` and
        ``p0`` are then unused. It is reset first if it has ``reset()``. If it
        has ``observe(t, p_n, filling)`` (a
        :class:`molding.supervision.Supervisor`), that is called before every
        step with the time, the last nozzle reading (MPa) and whether the
        press is filling.

    Returns
    -------
    ClosedLoopResult

    Notes
    -----
    With its own press and STR (no ``machine`` or ``controller``; a
    ``measurement_filter`` in ``str_options`` and every estimator safeguard but
    the eigenvalue bounds are fine) the cycle runs as one compiled call
    (:mod:`molding._faultloop`), bit-identical to stepping the objects
    (``tests/test_faultloop.py``) and several times faster; otherwise the
    objects are stepped one sample at a time.
    """
    slope = v.positive("slope", slope)
    start_fill = v.in_range("start_fill", start_fill, 0.0, 1.0, high_open=True)
    u_start = v.in_range("u_start", u_start, 0.0, 100.0)
    params = load_machine_params() if params is None else params
    if controller is not None:
        ctl = controller
        if hasattr(ctl, "reset"):
            ctl.reset()
    else:
        if theta0 is None:
            theta0 = default_theta0(seed, params)
        ctl = str_controller(
            forgetting, u_min, u_max, t1, observer_pole, theta0, p0, rls_options, str_options
        )
    duration, tau_p = v.positive("duration", duration), v.positive("tau_p", tau_p)
    if controller is None and machine is None:
        # the same cycle in one compiled call (molding._faultloop; bit-identical to the objects)
        res = _faultloop.run(
            [], {"forgetting": forgetting, "u_min": u_min, "u_max": u_max, "slope": slope},
            observer_pole, seed, cycle, theta0, params, duration, str_options=str_options,
            rls_options=rls_options, dt=dt, metrics=True, t1=t1, u_start=u_start,
            start_fill=start_fill, tau_p=tau_p, p0=p0,
        )  # fmt: skip
        if res is not None:
            return res
    if machine is None:
        machine = InjectionMoldingMachine(params, dt=dt, seed=seed)
    machine.reset(cycle)
    p_pp = peak_for_slope(slope)
    n = int(round(v.positive("duration", duration) / dt))
    r = np.full(n, np.nan)
    vv = np.full(n, np.nan)
    theta = np.empty((n, 2))
    cov = np.empty((n, 2, 2))
    active = np.zeros(n, bool)
    t_k, y_k, u_k = np.empty(n), np.empty(n), np.empty(n)
    phase = np.empty(n, dtype="<U8")
    state = {"t_start": None, "p_of": 0.0, "t_f": None}

    def policy(k, t, y):
        st = machine.state
        t_k[k], y_k[k], phase[k] = t, y, st.phase
        if state["t_start"] is None and st.fill >= start_fill:
            state["t_start"], state["p_of"] = t, y
        if state["t_f"] is None and st.phase in ("packing", "holding") and state["t_start"]:
            state["t_f"] = max(t - state["t_start"], machine.dt)
        if hasattr(ctl, "observe"):  # a supervisor reads the nozzle transducer and the phase
            ctl.observe(t, getattr(machine, "last_nozzle", math.nan), st.phase == "filling")
        if state["t_start"] is None:
            r[k] = y
            u = ctl.step(y, y, u_manual=u_start)
        else:
            tau = t - state["t_start"]
            t_f = state["t_f"] if state["t_f"] is not None else np.inf
            r[k] = cavity_setpoint(tau, state["p_of"], slope, min(t_f, 1e6), p_pp, tau_p)
            if hasattr(machine, "setpoint"):
                r[k] = machine.setpoint(t, r[k])
            u = ctl.step(r[k], y)
            vv[k] = ctl.v
            active[k] = True
        theta[k] = ctl.theta
        cov[k] = ctl.rls._P if getattr(ctl, "rls", None) is not None else np.nan
        u_k[k] = u
        return u

    rec = run_cycle(machine, policy, duration=duration)
    settings = cycle_settings(
        forgetting, u_min, u_max, slope, t1, observer_pole, seed, cycle, p0, u_start, start_fill,
        p_pp, rls_options,
    )  # fmt: skip
    res = ClosedLoopResult(
        rec,
        t_k,
        y_k,
        u_k,
        phase,
        r,
        vv,
        theta,
        active,
        settings,
        {},
        getattr(ctl, "n_skipped", 0),
        cov,
    )
    res.metrics = tracking_metrics(res)
    return res


def cycle_settings(
    forgetting, u_min, u_max, slope, t1, observer_pole, seed, cycle, p0, u_start, start_fill, p_pp,
    rls_options=None,
):  # fmt: skip
    """The ``settings`` of a :class:`ClosedLoopResult` (``p_pp`` as ``p_pp_target``, MPa)."""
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

    * ``rms_error`` (MPa): RMS of ``p - r``;
    * ``lag`` (s): the shift ``s`` in ``[0, max_lag]`` minimising the RMS of
      ``p(t) - r(t - s)`` (how far the pressure runs behind the ramp);
    * ``realized_slope`` (MPa/s): least-squares slope of the measured pressure;
    * ``saturated`` (fraction): samples with ``v`` outside ``[u_min, u_max]``;
    * ``u_tv`` (%/s): total variation of u per second (oscillation index);
    * ``peak`` (MPa, smoothed as :func:`peak_pressure`) and
      ``peak_error`` = peak - eq (34) target;
    * ``n_samples`` in the window;
    * ``takeover_s`` and ``switchover_s`` (s from injection start): the
      first closed-loop instant and the first packing instant (NaN when the
      run ends before switch-over: its ``duration`` is too short).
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
    out["realized_slope"] = float(np.polyfit(res.t[sel], res.y[sel], 1)[0])
    out["saturated"] = float(saturated)
    out["u_tv"] = float(tv / (n * rec.dt))
    return out


# -- identification (Table 4) ---------------------------------------------------------------------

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
    is that of sample ``max(na, nb)`` of the record. Two readings of
    ``y_e(k, theta)`` in eq (35) are scored:

    * ``apriori``: the recursive one-step prediction ``phi^T(k) theta(k-1)``;
    * ``simulation``: the final model run open loop on the input
      (NaN when the final model is unstable);

    each over the whole record and, as ``*_burn``, without its first
    ``burn_in`` errors (:data:`BURN_IN`; N of eq 35 is then the number of
    errors kept).

    Returns
    -------
    rows : list of dict
        ``model_order, forgetting, vn_apriori, fpe_apriori, vn_simulation,
        fpe_simulation, vn_apriori_burn, fpe_apriori_burn, vn_simulation_burn,
        fpe_simulation_burn, n_params, n_samples`` (MPa^2).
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
            for name, e in (("apriori", fit.prediction_errors), ("simulation", e_sim)):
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


def closed_loop_campaign(n_cycles, seed=0, first_cycle=0, **settings):
    """Run :func:`closed_loop_cycle` on cycles ``first_cycle .. first_cycle + n_cycles - 1``.

    Returns ``{metric: array over cycles}`` plus ``"results"`` (the list of
    :class:`ClosedLoopResult`). The STR's initial estimate is computed once.
    """
    n_cycles = v.nonneg_int("n_cycles", n_cycles, minimum=1)
    params = settings.pop("params", None) or load_machine_params()
    if settings.get("theta0") is None:
        settings["theta0"] = default_theta0(seed, params)
    machine = InjectionMoldingMachine(params, dt=settings.get("dt", 0.02), seed=seed)
    results = [
        closed_loop_cycle(
            seed=seed, cycle=first_cycle + i, params=params, machine=machine, **settings
        )
        for i in range(n_cycles)
    ]
    out = {k: np.array([r.metrics[k] for r in results]) for k in results[0].metrics}
    out["results"] = results
    return out


def summarize(values):
    """``(mean, std, n)`` of the finite values (NaN-safe)."""
    x = np.asarray(values, float)
    x = x[np.isfinite(x)]
    if not len(x):
        return float("nan"), float("nan"), 0
    return float(x.mean()), float(x.std(ddof=1)) if len(x) > 1 else 0.0, int(len(x))


IDENT_KEYS = (
    "vn_apriori",
    "fpe_apriori",
    "vn_simulation",
    "fpe_simulation",
    "vn_apriori_burn",
    "fpe_apriori_burn",
    "vn_simulation_burn",
    "fpe_simulation_burn",
)


def identification_campaign(n_cycles, seed=0, lambdas=(0.75, 0.90, 0.95, 0.99), params=None):
    """:func:`identification_rows` on cycles ``0 .. n_cycles-1`` of the dynamic experiment.

    Returns a dict with ``record`` and ``fits`` of cycle 0, ``rows`` (cycle 0),
    ``values`` (cycle x row x :data:`IDENT_KEYS`), ``mean`` and ``sd`` over
    the cycles of the finite values (NaN where none), and ``unstable`` (per
    row, the number of cycles whose final model could not be simulated).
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
