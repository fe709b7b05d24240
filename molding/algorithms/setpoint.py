"""Cavity-pressure set-point profiles (eqs 32-34). Pressures in MPa, time in s."""

from __future__ import annotations

import math

import numpy as np

from molding.algorithms import kernels as K
from molding.utils import validation as v

__all__ = [
    "filling_setpoint",
    "packing_setpoint",
    "slope_for_peak",
    "peak_for_slope",
    "cavity_setpoint",
]

#: Eq (34) as printed: p_pp = 18.95 MPa + 0.6 s * (dp/dt)_sp.
EQ34_INTERCEPT = 18.95
EQ34_COEFFICIENT = 0.6


def _time(t):
    if type(t) in v.PLAIN_REALS and math.isfinite(t):
        return float(t)
    arr = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError("t must be finite (s)")
    return arr


def _out(x):
    return float(x) if type(x) in v.PLAIN_REALS or np.ndim(x) == 0 else x


def filling_setpoint(t, p_of, slope):
    """Linear filling ramp ``p_sp(t) = p_of + (dp/dt)_sp t`` (eq 32).

    Parameters
    ----------
    t : float or array_like
        Time since the start of the ramp (s).
    p_of : float
        Initial pressure (MPa).
    slope : float
        Slope set-point (MPa/s).

    Returns
    -------
    float or numpy.ndarray
        Set-point (MPa).

    Examples
    --------
    >>> filling_setpoint(2.0, 1.0, 3.1)
    7.2
    """
    p_of = v.finite_scalar("p_of", p_of)
    slope = v.finite_scalar("slope", slope)
    return _out(p_of + slope * _time(t))


def packing_setpoint(t, p_ef, p_pp, tau_p):
    """Packing rise ``p_ef + (p_pp - p_ef)(1 - exp(-t / tau_p))`` (eq 33).

    Parameters
    ----------
    t : float or array_like
        Time since the end of filling (s), >= 0 for the physical branch.
    p_ef : float
        Pressure at the end of filling (MPa).
    p_pp : float
        Peak (packing) pressure (MPa).
    tau_p : float
        Packing time constant (s), > 0.

    Returns
    -------
    float or numpy.ndarray
        Set-point (MPa).

    Examples
    --------
    >>> round(packing_setpoint(0.16, 5.0, 20.0, 0.16), 3)
    14.482
    """
    p_ef = v.finite_scalar("p_ef", p_ef)
    p_pp = v.finite_scalar("p_pp", p_pp)
    tau_p = v.positive("tau_p", tau_p)
    x = -_time(t) / tau_p
    # the C library's exp, as the compiled loops (numpy's rounds differently on AVX-512 CPUs)
    if type(x) is float:
        return p_ef + (p_pp - p_ef) * (1.0 - math.exp(x))
    e = np.fromiter(map(math.exp, x.ravel()), float, x.size).reshape(x.shape)
    return _out(p_ef + (p_pp - p_ef) * (1.0 - e))


def slope_for_peak(p_pp, intercept=EQ34_INTERCEPT, coefficient=EQ34_COEFFICIENT):
    """Filling-slope set-point for a required peak pressure (eq 34).

    ``(dp/dt)_sp = (p_pp - intercept) / coefficient``.

    Parameters
    ----------
    p_pp : float or array_like
        Required peak pressure (MPa).
    intercept : float, optional
        MPa (18.95 as printed).
    coefficient : float, optional
        s, i.e. MPa per MPa/s (0.6 as printed), non-zero.

    Returns
    -------
    float or numpy.ndarray
        Slope (MPa/s).

    Examples
    --------
    >>> round(slope_for_peak(20.81), 6)
    3.1
    """
    intercept = v.finite_scalar("intercept", intercept)
    coefficient = v.finite_scalar("coefficient", coefficient)
    if coefficient == 0:
        raise ValueError("coefficient must be non-zero (s)")
    p = np.asarray(p_pp, dtype=float)
    if not np.all(np.isfinite(p)):
        raise ValueError("p_pp must be finite (MPa)")
    return _out((p - intercept) / coefficient)


def peak_for_slope(slope, intercept=EQ34_INTERCEPT, coefficient=EQ34_COEFFICIENT):
    """Peak pressure predicted by eq (34): ``intercept + coefficient * slope``.

    Parameters
    ----------
    slope : float or array_like
        Filling-slope set-point (MPa/s), finite.
    intercept : float
        Eq (34)'s intercept (MPa; default as printed, 18.95).
    coefficient : float
        Eq (34)'s coefficient (s; default as printed, 0.6).

    Returns
    -------
    float or numpy.ndarray
        Peak pressure (MPa).

    Examples
    --------
    >>> round(peak_for_slope(3.1), 6)
    20.81
    """
    intercept = v.finite_scalar("intercept", intercept)
    coefficient = v.finite_scalar("coefficient", coefficient)
    s = np.asarray(slope, dtype=float)
    if not np.all(np.isfinite(s)):
        raise ValueError("slope must be finite (MPa/s)")
    return _out(intercept + coefficient * s)


def cavity_setpoint(t, p_of, slope, t_f, p_pp, tau_p):
    """Whole cavity-pressure profile: eq (32) up to ``t_f``, then eq (33).

    Parameters
    ----------
    t : float or array_like
        Time since the start of the ramp (s).
    p_of : float
        Initial pressure (MPa).
    slope : float
        Filling slope (MPa/s).
    t_f : float
        Filling time (s), > 0; ``p_ef = p_of + slope t_f``.
    p_pp : float
        Peak pressure (MPa).
    tau_p : float
        Packing time constant (s), > 0.

    Returns
    -------
    float or numpy.ndarray
        Set-point (MPa).

    Notes
    -----
    Evaluates :func:`molding.algorithms.kernels.setpoint`, the profile every closed-loop
    engine uses (through :func:`~molding.algorithms.kernels.setpoint_schedule`).

    Examples
    --------
    >>> cavity_setpoint([0.0, 1.0], 0.0, 3.0, 1.0, 20.0, 0.16).tolist()
    [0.0, 3.0]
    """
    t = _time(t)
    args = (
        v.finite_scalar("p_of", p_of),
        v.finite_scalar("slope", slope),
        v.positive("t_f", t_f),
        v.finite_scalar("p_pp", p_pp),
        v.positive("tau_p", tau_p),
    )
    if type(t) is float:  # one sample (the control loop): no array round trip
        return K.setpoint(t, *args)
    out = np.fromiter((K.setpoint(float(x), *args) for x in t.ravel()), float, t.size)
    return _out(out.reshape(t.shape))
