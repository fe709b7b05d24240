"""Digital filters for the measured pressure, applied one sample at a time.

Beyond the paper (its "future work"): the measured cavity pressure can be
filtered before the controller and/or only before the estimator. Designs come
from :mod:`scipy.signal`; :class:`DigitalFilter` runs them causally, sample by
sample, in transposed direct form II. Time in s, pressures in MPa.
"""

from __future__ import annotations

import math

import numpy as np

from molding.algorithms.kernels import filter_step
from molding.utils import exact
from molding.utils import validation as chk

__all__ = ["DigitalFilter", "butterworth", "first_order_filter"]


class DigitalFilter:
    """Causal IIR filter ``A(z^-1) x_f = B(z^-1) x`` run one sample at a time.

    Parameters
    ----------
    b, a : array_like
        Numerator and denominator in z^-1 (``a[0] != 0``; normalised to 1).
        The poles must lie inside the unit circle.

    Attributes
    ----------
    b, a : ndarray
        The normalised polynomials, padded to one length.
    zi : ndarray
        The state per unit input at steady state (``len(b) - 1``).
    z : ndarray or None
        The state (the filter's memory; None until the first sample sets it to ``zi x``).

    Notes
    -----
    The arithmetic is :func:`molding.algorithms.kernels.filter_step`. The state starts at the steady state of the first sample
    (:func:`scipy.signal.lfilter_zi`'s equations, solved by :func:`molding.utils.exact.solve`
    so that no BLAS kernel enters), so a filter switched on at a non-zero
    pressure adds no start-up transient.

    Examples
    --------
    >>> f = DigitalFilter(*first_order_filter(0.04, 0.02))
    >>> [round(f.step(x), 4) for x in (1.0, 1.0, 2.0, 2.0)]
    [1.0, 1.0, 1.3935, 1.6321]
    """

    def __init__(self, b, a):
        b = chk.polynomial("b", b)
        a = chk.polynomial("a", a)
        if a[0] == 0:
            raise ValueError("a[0] must be non-zero")
        self.b, self.a = b / a[0], a / a[0]
        if len(self.a) > 1 and np.any(np.abs(np.roots(self.a)) >= 1):
            raise ValueError("a must have its roots inside the unit circle (a stable filter)")
        n = max(len(self.b), len(self.a))
        self.b = np.concatenate([self.b, np.zeros(n - len(self.b))])
        self.a = np.concatenate([self.a, np.zeros(n - len(self.a))])
        self.zi = _steady_state(self.b, self.a)
        self.reset()

    def reset(self):
        """Forget the past (the next sample initialises the state)."""
        self.z = None

    def step(self, x):
        """Filter one sample.

        Parameters
        ----------
        x : float
            The input sample (finite).

        Returns
        -------
        float
            The output sample.
        """
        x = chk.finite_scalar("x", x)
        if self.z is None:
            self.z = self.zi * x
        return float(filter_step(self.b, self.a, self.z, x))


def butterworth(order, cutoff, dt):
    """Low-pass Butterworth design (scipy) for a sampled measurement.

    Parameters
    ----------
    order : int
        Filter order, >= 1.
    cutoff : float
        Cutoff frequency (Hz), below the Nyquist frequency ``1 / (2 dt)``.
    dt : float
        Sampling interval (s), > 0.

    Returns
    -------
    b, a : numpy.ndarray
        Numerator and denominator in z^-1.

    Examples
    --------
    >>> b, a = butterworth(2, 5.0, 0.02)
    >>> round(float(np.sum(b) / np.sum(a)), 12)  # unit static gain
    1.0
    """
    order = chk.nonneg_int("order", order, minimum=1)
    dt = chk.positive("dt", dt)
    nyquist = 0.5 / dt
    cutoff = chk.in_range("cutoff", cutoff, 0.0, nyquist, low_open=True, high_open=True)
    from scipy import signal

    b, a = signal.butter(order, cutoff / nyquist)
    return b, a


def _steady_state(b, a):
    """The transposed-direct-form state per unit input at steady state
    (:func:`scipy.signal.lfilter_zi`: ``(I - companion(a)^T) zi = b[1:] - a[1:] b[0]``)."""
    m = len(a) - 1
    if m == 0:
        return np.zeros(0)
    i_minus_a = np.eye(m)
    i_minus_a[:, 0] += a[1:]
    i_minus_a[np.arange(m - 1), np.arange(1, m)] -= 1.0
    return exact.solve(i_minus_a, b[1:] - a[1:] * b[0])


def first_order_filter(tau, dt):
    """First-order low pass ``(1 - alpha) / (1 - alpha z^-1)``, ``alpha = exp(-dt/tau)``.

    Parameters
    ----------
    tau : float
        Time constant (s), > 0.
    dt : float
        Sampling interval (s), > 0.

    Returns
    -------
    b, a : numpy.ndarray
        Numerator and denominator in z^-1 (unit static gain), for
        :class:`DigitalFilter` or the STR's ``measurement_filter``.

    Examples
    --------
    >>> b, a = first_order_filter(0.04, 0.02)
    >>> round(float(b.sum() / a.sum()), 12)
    1.0
    """
    alpha = math.exp(-chk.positive("dt", dt) / chk.positive("tau", tau))
    return np.array([1.0 - alpha]), np.array([1.0, -alpha])
