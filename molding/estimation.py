"""Recursive least squares with exponential forgetting (eqs 15-19) and the
model-evaluation criteria of eq (35).

Hand-written because python-control has no recursive estimator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _validation as v

__all__ = [
    "RecursiveLeastSquares",
    "arx_regressor",
    "identify_arx",
    "ArxFit",
    "loss_vn",
    "fpe",
    "simulation_errors",
    "n_over_N_from_ratio",
]


def _initial_covariance(p0, n):
    if np.ndim(p0) == 0:
        p = v.positive("p0", p0) * np.eye(n)
    else:
        p = v.finite_array("p0", p0, ndim=2)
        if p.shape != (n, n):
            raise ValueError(f"p0 must be a scalar or an ({n}, {n}) matrix, got shape {p.shape}")
        if not np.allclose(p, p.T) or np.any(np.linalg.eigvalsh(p) <= 0):
            raise ValueError("p0 must be symmetric positive definite")
    return p


class RecursiveLeastSquares:
    """Recursive least squares with exponential forgetting (eq 19).

    Minimises ``J = 1/2 sum_i lambda^(k-i) [y(i) - phi(i)^T theta]^2`` (eq 18,
    with the summation index written correctly) recursively::

        e(k)     = y(k) - phi(k)^T theta(k-1)
        K(k)     = P(k-1) phi(k) / (lambda + phi(k)^T P(k-1) phi(k))
        theta(k) = theta(k-1) + K(k) e(k)
        P(k)     = (I - K(k) phi(k)^T) P(k-1) / lambda

    Parameters
    ----------
    n_params : int
        Number of parameters n (>= 1).
    forgetting : float, optional
        Forgetting factor lambda in (0, 1].
    p0 : float or array_like, optional
        Initial covariance: a scalar (times identity) or an n x n symmetric
        positive definite matrix.
    theta0 : array_like, optional
        Initial estimate (default zeros).
    trace_max : float, optional
        Ceiling on trace(P). Without excitation and lambda < 1 the covariance
        grows like ``lambda^-k``; whenever trace(P) exceeds the ceiling, P is
        scaled down to it. Default: ``trace(P0)``, so that P never exceeds the
        initial uncertainty. This is the only guard (beyond symmetrisation and
        skipping non-finite data) used for the replication.

    Attributes
    ----------
    n_skipped : int
        Number of updates skipped because ``y`` or ``phi`` was not finite.
    n_updates : int
        Number of updates performed.

    Raises
    ------
    ValueError
        For ``forgetting`` outside (0, 1], a non-positive ``p0``, or a
        ``theta0`` of the wrong length.

    Examples
    --------
    >>> rls = RecursiveLeastSquares(2, forgetting=1.0)
    >>> for k in range(20):
    ...     phi = np.array([1.0, k])
    ...     _ = rls.update(phi, 2.0 + 0.5 * k)
    >>> rls.theta.round(4).tolist()
    [2.0, 0.5]

    References
    ----------
    Paper, eqs (15)-(19); K. J. Astrom and B. Wittenmark, *Adaptive Control*,
    2nd ed., Addison-Wesley, 1995, sec. 2.2.
    """

    def __init__(self, n_params, forgetting=1.0, p0=1e4, theta0=None, trace_max=None):
        self.n_params = v.nonneg_int("n_params", n_params, minimum=1)
        self.forgetting = v.forgetting_factor(forgetting)
        self._p0 = _initial_covariance(p0, self.n_params)
        self._theta0 = self._check_theta(theta0)
        self.trace_max = (
            float(np.trace(self._p0)) if trace_max is None else v.positive("trace_max", trace_max)
        )
        self.reset()

    def _check_theta(self, theta0):
        if theta0 is None:
            return np.zeros(self.n_params)
        theta = v.finite_array("theta0", theta0)
        if theta.shape != (self.n_params,):
            raise ValueError(f"theta0 must have length n_params={self.n_params}, got {theta.shape}")
        return theta

    def reset(self, theta0=None, p0=None):
        """Restart the estimator from ``theta0`` and ``p0`` (defaults: the constructor's)."""
        if theta0 is not None:
            self._theta0 = self._check_theta(theta0)
        if p0 is not None:
            self._p0 = _initial_covariance(p0, self.n_params)
        self._theta = self._theta0.copy()
        self._P = self._p0.copy()
        self.n_skipped = 0
        self.n_updates = 0

    @property
    def theta(self):
        """Current estimate theta(k) (a copy)."""
        return self._theta.copy()

    @property
    def P(self):
        """Current covariance P(k) (a copy)."""
        return self._P.copy()

    def _phi(self, phi):
        phi = np.asarray(phi, dtype=float)
        if phi.shape != (self.n_params,):
            raise ValueError(f"phi must have shape ({self.n_params},), got {phi.shape}")
        return phi

    def predict(self, phi):
        """One-step prediction ``phi^T theta`` (eq 15 without e)."""
        return float(self._phi(phi) @ self._theta)

    def update(self, phi, y):
        """Process one sample and return the a-priori error ``y - phi^T theta(k-1)``.

        If ``y`` or any element of ``phi`` is not finite, the update is skipped,
        counted in :attr:`n_skipped` and NaN is returned.
        """
        phi = self._phi(phi)
        y = float(y)
        if not (np.isfinite(y) and np.all(np.isfinite(phi))):
            self.n_skipped += 1
            return float("nan")
        P, lam = self._P, self.forgetting
        p_phi = P @ phi
        gain = p_phi / (lam + phi @ p_phi)
        err = y - phi @ self._theta
        self._theta = self._theta + gain * err
        P = (P - np.outer(gain, p_phi)) / lam
        P = 0.5 * (P + P.T)
        tr = np.trace(P)
        if tr > self.trace_max:
            P *= self.trace_max / tr
        self._P = P
        self.n_updates += 1
        return float(err)


def arx_regressor(y, u, k, na, nb):
    """Regressor ``phi(k)`` of eq (16) for the ARX model of eqs (13)-(14).

    ``phi(k) = [-y(k-1), ..., -y(k-na), u(k-1), ..., u(k-nb)]`` so that
    ``y(k) = phi(k)^T theta`` with ``theta = [a1..a_na, b1..b_nb]`` (eq 17).

    Eq (16) as printed drops the minus sign on ``y(k-na)`` and runs ``u`` to
    ``u(k-nb-1)`` (nb + 1 entries for nb parameters); both are misprints.

    Parameters
    ----------
    y, u : array_like
        Output (MPa) and input (%) sequences of equal length N.
    k : int
        Sample index, ``max(na, nb) <= k <= N``.
    na, nb : int
        Orders of A and B (na >= 0, nb >= 1).

    Returns
    -------
    numpy.ndarray
        ``phi(k)``, length ``na + nb``.

    Examples
    --------
    >>> arx_regressor([1.0, 2.0, 3.0], [10.0, 20.0, 30.0], 2, 2, 1).tolist()
    [-2.0, -1.0, 20.0]
    """
    y = np.asarray(y, dtype=float)
    u = np.asarray(u, dtype=float)
    na = v.nonneg_int("na", na)
    nb = v.nonneg_int("nb", nb, minimum=1)
    n = v.same_length(y=y, u=u)
    k = v.nonneg_int("k", k)
    if not max(na, nb) <= k <= n:
        raise ValueError(f"k must be in [max(na, nb), N] = [{max(na, nb)}, {n}], got {k}")
    return np.concatenate([-y[k - na : k][::-1] if na else [], u[k - nb : k][::-1]])


def _regressor_matrix(y, u, na, nb):
    """All regressors phi(k), k = max(na, nb) .. N-1, as rows."""
    n0 = max(na, nb)
    n = len(y)
    cols = [-y[n0 - i : n - i] for i in range(1, na + 1)]
    cols += [u[n0 - j : n - j] for j in range(1, nb + 1)]
    return np.column_stack(cols), y[n0:]


def loss_vn(errors):
    """Loss ``V_N = (1/N) sum 1/2 e(k)^2`` of eq (35), in MPa^2.

    Examples
    --------
    >>> loss_vn([1.0, -1.0])
    0.5
    """
    e = v.finite_array("errors", errors, min_len=1)
    return float(0.5 * np.mean(e**2))


def fpe(vn, n_params, n_samples):
    """Akaike's final prediction error ``(1 + n/N) / (1 - n/N) V_N`` (eq 35).

    Raises
    ------
    ValueError
        If ``n_params >= n_samples`` or ``vn < 0``.

    Examples
    --------
    >>> round(fpe(0.147, 2, 100), 4)
    0.153
    """
    vn = v.in_range("vn", vn, 0.0, np.inf)
    n = v.nonneg_int("n_params", n_params, minimum=1)
    big_n = v.nonneg_int("n_samples", n_samples, minimum=1)
    if n >= big_n:
        raise ValueError(f"n_params must be < n_samples, got n_params={n}, n_samples={big_n}")
    r = n / big_n
    return float((1 + r) / (1 - r) * vn)


@dataclass(frozen=True)
class ArxFit:
    """Result of :func:`identify_arx`.

    Attributes
    ----------
    theta : ndarray
        Final estimate ``[a1..a_na, b1..b_nb]``.
    theta_history : ndarray
        Estimate after each update, shape (n_samples, n_params).
    prediction_errors : ndarray
        A-priori errors ``y(k) - phi(k)^T theta(k-1)`` (MPa), length n_samples.
    vn, fpe : float
        Eq (35) criteria of the a-priori errors (MPa^2).
    n_params, n_samples : int
        n and N of eq (35); ``n_samples = len(y) - max(na, nb)``.
    na, nb : int
        Model orders.
    """

    theta: np.ndarray
    theta_history: np.ndarray
    prediction_errors: np.ndarray
    vn: float
    fpe: float
    n_params: int
    n_samples: int
    na: int
    nb: int

    @property
    def a(self):
        """``A = [1, a1, ..., a_na]`` of the final estimate."""
        return np.concatenate([[1.0], self.theta[: self.na]])

    @property
    def b(self):
        """``B = [b1, ..., b_nb]`` of the final estimate."""
        return self.theta[self.na :].copy()


def identify_arx(y, u, na, nb, forgetting=1.0, p0=1e4, theta0=None):
    """Fit an ARX model recursively (eqs 13-19) and score it (eq 35).

    Parameters
    ----------
    y : array_like
        Measured output (cavity pressure, MPa), length N.
    u : array_like
        Input (valve opening, %), length N.
    na, nb : int
        Orders: first-order model (eq 12) is ``na=1, nb=1``; the second-order
        model of eq (9) is ``na=2, nb=2``.
    forgetting : float, optional
        Forgetting factor lambda in (0, 1].
    p0 : float or array_like, optional
        Initial covariance.
    theta0 : array_like, optional
        Initial estimate (default zeros).

    Returns
    -------
    ArxFit

    Raises
    ------
    ValueError
        For non-finite or mismatched data, or fewer samples than parameters + 1.

    Examples
    --------
    >>> from molding.models import simulate_arx
    >>> rng = np.random.default_rng(0)
    >>> u = rng.uniform(0, 70, 400)
    >>> y = simulate_arx([1, -0.8], [0.05], u)
    >>> fit = identify_arx(y, u, 1, 1)
    >>> fit.theta.round(6).tolist()
    [-0.8, 0.05]
    """
    y = v.finite_array("y", y)
    u = v.finite_array("u", u)
    v.same_length(y=y, u=u)
    na = v.nonneg_int("na", na)
    nb = v.nonneg_int("nb", nb, minimum=1)
    n = na + nb
    if len(y) - max(na, nb) <= n:
        raise ValueError(
            f"y must have more than na + nb + max(na, nb) = {n + max(na, nb)} samples, got {len(y)}"
        )
    rls = RecursiveLeastSquares(n, forgetting=forgetting, p0=p0, theta0=theta0)
    phis, targets = _regressor_matrix(y, u, na, nb)
    history = np.empty_like(phis)
    errors = np.empty(len(targets))
    for i, (phi, yk) in enumerate(zip(phis, targets, strict=True)):
        errors[i] = rls.update(phi, yk)
        history[i] = rls._theta
    vn = loss_vn(errors)
    big_n = len(errors)
    return ArxFit(
        theta=rls.theta,
        theta_history=history,
        prediction_errors=errors,
        vn=vn,
        fpe=fpe(vn, n, big_n),
        n_params=n,
        n_samples=big_n,
        na=na,
        nb=nb,
    )


def simulation_errors(y, u, a, b):
    """Output-error ``y(k) - y_e(k)`` of a fixed model simulated on the input.

    The second reading of ``y_e(k, theta)`` in eq (35): the model ``(a, b)`` is
    run open loop on ``u`` from ``y_e(k) = y(k)`` for the first ``len(a) - 1``
    samples, and compared with the measurement.

    Parameters
    ----------
    y, u : array_like
        Measured output (MPa) and input (%), length N.
    a, b : array_like
        ARX polynomials (``a`` monic).

    Returns
    -------
    numpy.ndarray
        Errors for ``k = max(na, nb) .. N-1`` (MPa), aligned with
        :attr:`ArxFit.prediction_errors`.

    Examples
    --------
    >>> u = np.ones(10)
    >>> y = np.r_[0.0, np.cumsum(0.5 ** np.arange(9))]  # y(k) = 0.5 y(k-1) + u(k-1)
    >>> bool(np.abs(simulation_errors(y, u, [1, -0.5], [1.0])).max() < 1e-12)
    True
    """
    y = v.finite_array("y", y)
    u = v.finite_array("u", u)
    v.same_length(y=y, u=u)
    a = v.polynomial("a", a, monic=True)
    b = v.polynomial("b", b)
    na, nb = len(a) - 1, len(b)
    n0 = max(na, nb)
    if na and np.max(np.abs(np.roots(a))) >= 1.0:
        raise ValueError("a must be stable (roots inside the unit circle) to simulate the model")
    ye = y.astype(float).copy()
    for k in range(n0, len(y)):
        ye[k] = -a[1:] @ ye[k - na : k][::-1] + b @ u[k - nb : k][::-1]
    return y[n0:] - ye[n0:]


def n_over_N_from_ratio(fpe_value, vn):
    """The ratio n/N that eq (35) implies for a printed pair (V_N, FPE).

    ``FPE / V_N = (1 + x) / (1 - x)`` gives ``x = n/N = (rho - 1) / (rho + 1)``.

    Examples
    --------
    >>> round(n_over_N_from_ratio(0.1530, 0.147), 4)  # Table 4, first order, lambda 0.75
    0.02
    """
    vn = v.positive("vn", vn)
    rho = v.positive("fpe_value", fpe_value) / vn
    return float((rho - 1.0) / (rho + 1.0))
