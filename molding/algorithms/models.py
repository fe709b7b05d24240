"""Process models of the cavity pressure: eq (7) and its ARX forms (eqs 8-14).

Conventions: polynomials in the backward shift z^-1 are 1-D arrays, leading
coefficient first, ``A = [1, a1, ...]``; the ARX model is
``A(z^-1) y(k) = B(z^-1) u(k-1) + e(k)`` (eq 13) with ``B = [b1, b2, ...]``.
Valve opening ``u`` in %, pressure ``y`` in MPa, time in s.
"""

from __future__ import annotations

import math

import numpy as np

from molding.utils import validation as v

__all__ = [
    "first_order_zoh",
    "first_order_zoh_as_printed",
    "cavity_pressure_tf",
    "discretize",
    "tf_to_arx",
    "simulate_arx",
]


def first_order_zoh(gain, tau, dt):
    """Exact zero-order-hold discretisation of ``K / (tau s + 1)``.

    Implements eqs (10)-(12) with the corrected eq (11):
    ``a1 = -exp(-dt/tau)`` and ``b1 = (1 + a1) K``.

    Parameters
    ----------
    gain : float
        Static gain K (MPa per % of valve opening).
    tau : float
        Time constant (s), > 0.
    dt : float
        Sampling interval (s), > 0.

    Returns
    -------
    a1, b1 : float
        Coefficients of ``y(k) + a1 y(k-1) = b1 u(k-1)`` (eq 12).

    Raises
    ------
    ValueError
        If ``tau`` or ``dt`` is not > 0 or ``gain`` is not finite.

    Notes
    -----
    Eq (11) as printed reads ``b1 = (1 + a1) K / tau``; the extra ``1/tau``
    gives a DC gain ``b1 / (1 + a1) = K / tau`` instead of ``K`` and does not
    match :func:`control.sample_system` (see ``results/errata.md``). The
    printed form is kept in :func:`first_order_zoh_as_printed` for comparison.

    References
    ----------
    Paper, eqs (10)-(12).

    Examples
    --------
    >>> a1, b1 = first_order_zoh(0.3, 0.1, 0.02)
    >>> round(a1, 4), round(b1, 4)
    (-0.8187, 0.0544)
    """
    k = v.finite_scalar("gain", gain)
    tau = v.positive("tau", tau)
    dt = v.positive("dt", dt)
    a1 = -math.exp(-dt / tau)  # the C library's (numpy's rounds differently on AVX-512)
    return float(a1), float((1.0 + a1) * k)


def first_order_zoh_as_printed(gain, tau, dt):
    """Eq (11) exactly as printed: ``b1 = (1 + a1) K / tau`` (a misprint).

    Kept only to show the discrepancy; do not use it for design.

    Parameters
    ----------
    gain : float
        Static gain K (MPa per % of valve opening).
    tau : float
        Time constant (s), > 0.
    dt : float
        Sampling interval (s), > 0.

    Returns
    -------
    a1, b1 : float
        The printed coefficients (``b1`` is ``1 / tau`` times the correct one).

    Examples
    --------
    >>> ratio = first_order_zoh_as_printed(0.3, 0.1, 0.02)[1] / first_order_zoh(0.3, 0.1, 0.02)[1]
    >>> round(ratio, 9)
    10.0
    """
    a1, b1 = first_order_zoh(gain, tau, dt)
    return a1, b1 / tau


def cavity_pressure_tf(k_p, tau_1, tau_2, tau_a=0.0):
    """Continuous cavity-pressure transfer function P(s)/U(s) of eq (7).

    ``K_p (tau_a s + 1) / ((1 + tau_1 s)(1 + tau_2 s))``.

    Parameters
    ----------
    k_p : float
        Static gain (MPa per %). Eq (7) prints ``K_p = A_h/A_n``; with eq (1)
        the gain is ``K_h A_h / A_n`` (see errata).
    tau_1, tau_2 : float
        Time constants (s), > 0: ``tau_1 = tau_h`` (hydraulics, eq 1) and
        ``tau_2 = 1/c`` (melt compressibility, eqs 5-6).
    tau_a : float, optional
        Zero time constant (s), >= 0.

    Returns
    -------
    control.TransferFunction

    Raises
    ------
    ValueError
        For non-positive time constants or a negative ``tau_a``.

    Examples
    --------
    >>> sys = cavity_pressure_tf(0.3, 0.1, 0.05)
    >>> round(float(sys.dcgain()), 6)
    0.3
    """
    import control  # here: python-control costs a second to import

    k_p = v.finite_scalar("k_p", k_p)
    tau_1 = v.positive("tau_1", tau_1)
    tau_2 = v.positive("tau_2", tau_2)
    tau_a = v.in_range("tau_a", tau_a, 0.0, np.inf)
    num = [k_p * tau_a, k_p] if tau_a > 0 else [k_p]
    den = np.polymul([tau_1, 1.0], [tau_2, 1.0])
    return control.tf(num, den)


def discretize(sys, dt):
    """Zero-order-hold discretisation via :func:`control.sample_system` (eq 8).

    Parameters
    ----------
    sys : control.TransferFunction
        Continuous-time SISO system (timebase 0, or unspecified: None).
    dt : float
        Sampling interval (s), > 0.

    Returns
    -------
    control.TransferFunction
        Discrete system with sampling time ``dt``.

    Raises
    ------
    ValueError
        If ``sys`` is not a continuous-time transfer function or ``dt`` is not > 0.

    Examples
    --------
    >>> sysd = discretize(cavity_pressure_tf(0.3, 0.1, 0.05), 0.02)
    >>> sysd.dt
    0.02
    """
    import control  # here: python-control costs a second to import

    dt = v.positive("dt", dt)
    # continuous: dt = 0, or unspecified (None), as control.sample_system takes it
    if not isinstance(sys, control.TransferFunction) or not sys.isctime():
        raise ValueError("sys must be a continuous-time control.TransferFunction")
    return control.sample_system(sys, dt, method="zoh")


def tf_to_arx(sysd):
    """ARX polynomials ``(a, b)`` of a strictly proper discrete transfer function.

    Writes ``y/u = z^-1 B(z^-1) / A(z^-1)`` (eqs 8, 13-14): ``a = [1, a1, ...]``
    and ``b = [b1, ...]`` with ``len(b) == len(a) - 1``. For the second-order
    model of eq (8) the paper names ``b = [b0, b1]``.

    Parameters
    ----------
    sysd : control.TransferFunction
        Discrete SISO system (``sysd.dt`` set), strictly proper.

    Returns
    -------
    a, b : numpy.ndarray

    Raises
    ------
    ValueError
        If the system is continuous, not SISO or not strictly proper.

    Examples
    --------
    >>> a, b = tf_to_arx(discretize(cavity_pressure_tf(0.3, 0.1, 1.0), 0.02))
    >>> a.shape, b.shape
    ((3,), (2,))
    """
    import control  # here: python-control costs a second to import

    if not isinstance(sysd, control.TransferFunction) or not sysd.isdtime(strict=True):
        raise ValueError("sysd must be a discrete-time control.TransferFunction (dt set)")
    if sysd.ninputs != 1 or sysd.noutputs != 1:
        raise ValueError("sysd must be SISO")
    num = np.atleast_1d(np.squeeze(sysd.num[0][0])).astype(float)
    den = np.atleast_1d(np.squeeze(sysd.den[0][0])).astype(float)
    n = len(den) - 1
    if n < 1 or len(num) > n or np.all(num == 0):
        raise ValueError("sysd must be strictly proper with a non-zero numerator")
    num = np.concatenate([np.zeros(n - len(num)), num]) / den[0]
    return den / den[0], num


def simulate_arx(a, b, u, y0=0.0, noise=None):
    """Simulate ``A(z^-1) y(k) = B(z^-1) u(k-1) + e(k)`` (eq 13).

    Parameters
    ----------
    a : array_like
        ``[1, a1, ..., a_na]``.
    b : array_like
        ``[b1, ..., b_nb]``.
    u : array_like
        Input sequence (valve opening, %), length N.
    y0 : float, optional
        Output before the first sample (MPa): ``y(k) = y0`` for ``k < 0``;
        ``u(k) = 0`` for ``k < 0``.
    noise : array_like, optional
        Equation error ``e(k)`` (MPa), length N. Draw it from a seeded
        :class:`numpy.random.Generator`.

    Returns
    -------
    numpy.ndarray
        Output ``y`` (MPa), length N.

    Raises
    ------
    ValueError
        For a non-monic ``a``, non-finite values or mismatched lengths.

    Examples
    --------
    >>> simulate_arx([1, -0.5], [1.0], [1, 1, 1, 1]).round(3).tolist()
    [0.0, 1.0, 1.5, 1.75]
    """
    from scipy import signal

    a = v.polynomial("a", a, monic=True)
    b = v.polynomial("b", b)
    u = v.finite_array("u", u)
    y0 = v.finite_scalar("y0", y0)
    w = signal.lfilter(np.concatenate([[0.0], b]), [1.0], u)
    if noise is not None:
        e = v.finite_array("noise", noise)
        v.same_length(u=u, noise=e)
        w = w + e
    na = len(a) - 1
    if na == 0:
        return w
    zi = signal.lfiltic([1.0], a, y=np.full(na, y0))
    y, _ = signal.lfilter([1.0], a, w, zi=zi)
    return y
