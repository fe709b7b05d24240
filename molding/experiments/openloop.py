"""The open-loop experiments of Tables 1 and 2 on the press, and their analysis: the filling
slope, the peak, the eq (33) fit of the packing rise and the eq (34) line of peak on slope.
Pressures in MPa, time in s, valve opening in %.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from molding.experiments import kernels as SK
from molding.press.machine import (
    CycleRecord,
    InjectionMoldingMachine,
    load_machine_params,
    run_cycle,
)
from molding.utils import exact
from molding.utils import validation as v

__all__ = [
    "TABLE2_OPENINGS",
    "TEXT_OPENINGS",
    "square_wave",
    "dynamic_open_loop",
    "phase_start",
    "filling_slope",
    "peak_pressure",
    "smoothed_peak",
    "fit_packing_time_constant",
    "packing_fit",
    "EQ33_STATUS",
    "StaticResult",
    "static_open_loop",
    "static_metrics",
    "PeakSlopeFit",
    "fit_peak_slope",
]


#: Staircase of Table 2 as printed (10-60 %) and as the text says (10 -> 80 %).
TABLE2_OPENINGS = (10.0, 20.0, 40.0, 60.0)


TEXT_OPENINGS = (10.0, 20.0, 40.0, 60.0, 80.0)


def square_wave(n, dt, low=0.5, high=70.0, period=0.16):
    """Square wave between ``low`` and ``high`` % with ``period`` s (Table 1).

    Starts at ``high`` for the first half period.

    Parameters
    ----------
    n : int
        Samples.
    dt : float
        Sampling interval (s).
    low, high : float, default 0.5 and 70
        The two openings (%).
    period : float, default 0.16
        Period (s).

    Returns
    -------
    numpy.ndarray
        The openings (%), one per sample.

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

    A square wave of ``low``-``high`` % with period ``period`` s drives the valve during the
    injection time; sampled every ``dt`` s.

    Parameters
    ----------
    seed : int, default 0
        Press seed.
    cycle : int, default 0
        Cycle number.
    dt : float, default 0.02
        Sampling interval (s), Table 1.
    duration : float, default 13
        Injection time simulated (s).
    low, high : float, default 0.5 and 70
        The openings of the square wave (%).
    period : float, default 0.16
        Its period (s).
    params : MachineParams, optional
        Press parameters (default the calibrated reference press).

    Returns
    -------
    CycleRecord
        ``record.mask("filling")`` selects the samples from the arrival of the melt at the gate
        sensor to switch-over.
    """
    params = load_machine_params() if params is None else params
    machine = InjectionMoldingMachine(params, dt=dt, seed=seed)
    machine.reset(cycle)
    n = int(round(v.positive("duration", duration) / dt))
    return run_cycle(machine, square_wave(n, dt, low, high, period), duration=duration)


def phase_start(record, phase):
    """Index of the first sample of ``record`` in ``phase``.

    Parameters
    ----------
    record : CycleRecord
        A cycle of the press or a record read from a file.
    phase : str
        A phase name, for instance ``"packing"``.

    Returns
    -------
    int or None
        The index, None if no sample is in ``phase``.
    """
    idx = np.flatnonzero(record.phase == phase)
    return int(idx[0]) if len(idx) else None


def filling_slope(record, start=0.2, stop=0.9):
    """Filling slope of a record: eq (32)'s ``(dp/dt)``.

    Definition: the least-squares slope of the *measured* cavity pressure against time over the
    samples between ``start`` and ``stop`` (fractions) of the interval from the arrival of the
    melt at the gate sensor (first 'filling' sample) to switch-over (first 'packing' sample). A
    real press takes both instants from the screw position; the window skips the arrival
    transient and the switch-over knee. The window is counted in samples, so a sample that lies
    on its boundary is always inside.

    Parameters
    ----------
    record : CycleRecord
        A cycle of the press or a record read from a file.
    start, stop : float, default 0.2 and 0.9
        The window, as fractions of the filling interval.

    Returns
    -------
    float
        The slope (MPa/s); NaN when the cavity did not fill or the window holds fewer than 3
        samples.
    """
    i0, i1 = phase_start(record, "filling"), phase_start(record, "packing")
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
    """Peak cavity pressure: maximum of the ``width``-sample centred moving average of the
    measured pressure (so the noise does not bias it upwards).

    Parameters
    ----------
    record : CycleRecord
        A cycle of the press or a record read from a file.
    width : int, default 5
        Samples of the moving average.

    Returns
    -------
    float
        The peak (MPa).
    """
    return smoothed_peak(record.p, width)


def smoothed_peak(p, width=5):
    """Maximum of the ``width``-sample centred moving average of a pressure trace.

    Parameters
    ----------
    p : numpy.ndarray
        Pressure trace (MPa).
    width : int, default 5
        Samples of the moving average.

    Returns
    -------
    float
        The peak (MPa).
    """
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
    """Eq (33) fit; see :func:`fit_packing_time_constant`.

    Least squares by variable projection: for a given ``tau_p`` the model is linear in
    ``(p_ef, p_pp)`` (solved exactly), and the residual is minimised over ``log tau_p`` in
    ``[1e-4 s, 100 x the window]`` by bounded Brent search. The same optimum as a
    three-parameter ``curve_fit`` (to 1e-4 relative on the static experiment) in a tenth of
    the time.

    Parameters
    ----------
    t : numpy.ndarray
        Times from the start of the packing rise (s).
    p : numpy.ndarray
        Cavity pressure (MPa).

    Returns
    -------
    tuple of float
        ``(p_ef, p_pp, tau_p)``: pressure at the start (MPa), the final pressure (MPa) and the
        time constant (s).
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
    i0 = phase_start(record, "packing")
    if i0 is None:
        return None
    ipk = int(np.argmax(_smooth(record.p, width) if smoothed is None else smoothed))
    if ipk - i0 < 3:
        ipk = i0 + 3
    return slice(max(i0 - 1, 0), min(ipk + 1, len(record)))


@dataclass
class StaticResult:
    """Per-cycle results of :func:`static_open_loop` (arrays of length n_cycles).

    Parameters
    ----------
    opening : numpy.ndarray
        Valve opening (%).
    slope : numpy.ndarray
        Filling slope (MPa/s, :func:`filling_slope`).
    peak : numpy.ndarray
        Peak pressure (MPa, :func:`peak_pressure`).
    tau_p : numpy.ndarray
        Eq 33 time constant (s), fitted from the last sample before switch-over (t = 0) to the
        peak.
    fill_time : numpy.ndarray
        Injection start to switch-over (s).
    cycle : numpy.ndarray
        Cycle numbers.
    records : list of CycleRecord
        The cycles.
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

    Each opening is held for ``cycles_per_opening`` consecutive cycles (cycle indices run on
    across the staircase, so the melt-temperature drift is shared). Table 2 prints the staircase
    10-60 % (:data:`TABLE2_OPENINGS`); the text says 10 -> 80 % (:data:`TEXT_OPENINGS`, the
    default).

    Parameters
    ----------
    openings : sequence of float, default (10, 20, 40, 60, 80)
        The staircase (%).
    cycles_per_opening : int, default 5
        Cycles at each opening.
    dt : float, default 0.04
        Sampling interval (s), Table 2.
    seed : int, default 0
        Press seed.
    duration : float, default 13
        Injection time simulated (s).
    params : MachineParams, optional
        Press parameters (default the calibrated reference press).

    Returns
    -------
    StaticResult
        The per-cycle slopes, peaks, tau_p and fill times.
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
            rows.append((float(u), *static_metrics(rec), cycle))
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


def static_metrics(rec: CycleRecord):
    """The static experiment's quantities of one cycle, as :class:`StaticResult` holds them.

    Parameters
    ----------
    rec : CycleRecord
        A cycle at a fixed opening.

    Returns
    -------
    tuple of float
        ``(slope, peak, tau_p, fill_time)`` in MPa/s, MPa, s, s; NaN where the cycle has no
        such value.
    """
    i_pack = phase_start(rec, "packing")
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

    Parameters
    ----------
    intercept : float
        Intercept (MPa).
    coefficient : float
        Coefficient (s: MPa of peak per MPa/s of slope).
    r2 : float
        Coefficient of determination.
    intercept_se, coefficient_se : float
        Their standard errors.
    n : int
        Cycles fitted.
    """

    intercept: float
    coefficient: float
    r2: float
    intercept_se: float
    coefficient_se: float
    n: int

    def confidence_interval(self, level=0.95):
        """Confidence intervals of the intercept and the coefficient from Student's t.

        Parameters
        ----------
        level : float, default 0.95
            Confidence level, in (0, 1).

        Returns
        -------
        tuple
            ``((lo, hi) of the intercept, (lo, hi) of the coefficient)``.
        """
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
    res = exact.linear_fit(s[ok], p[ok])  # the same bits under any BLAS kernel
    return PeakSlopeFit(
        intercept=res.intercept,
        coefficient=res.slope,
        r2=res.rvalue**2,
        intercept_se=res.intercept_stderr,
        coefficient_se=res.stderr,
        n=int(ok.sum()),
    )
