"""Recursive least squares with exponential forgetting (eqs 15-19) and the
model-evaluation criteria of eq (35).

Hand-written because python-control has no recursive estimator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from molding.algorithms import kernels as SK
from molding.utils import exact
from molding.utils import validation as v

__all__ = [
    "RecursiveLeastSquares",
    "arx_regressor",
    "identify_arx",
    "ArxFit",
    "loss_vn",
    "fpe",
    "simulation_errors",
    "one_step_errors",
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
    """Recursive least squares with exponential forgetting (eq 19) and optional safeguards.

    Minimises ``J = 1/2 sum_i lambda^(k-i) [y(i) - phi(i)^T theta]^2`` (eq 18,
    with the summation index written correctly) recursively::

        e(k)     = y(k) - phi(k)^T theta(k-1)
        K(k)     = P(k-1) phi(k) / (lambda + phi(k)^T P(k-1) phi(k))
        theta(k) = theta(k-1) + K(k) e(k)
        P(k)     = (I - K(k) phi(k)^T) P(k-1) / lambda

    Without excitation and ``lambda < 1``, P grows like ``lambda^-k``
    ("estimator windup") and the estimate becomes hypersensitive. The
    replication uses only a ceiling on trace(P) (the default); the other
    safeguards below are opt-in and compose in this order: dead zone and
    outlier guard (which skip an update), the update (exponential or
    directional forgetting), covariance resetting, then constant trace or the
    eigenvalue ceiling/floor and the trace ceiling.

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
        Ceiling on trace(P): whenever trace(P) exceeds it, P is scaled down
        to it. Default: ``trace(P0)``, so that P never exceeds the initial
        uncertainty; ``numpy.inf`` for none. This is the only guard (beyond
        symmetrisation and skipping non-finite data) used for the replication.
    constant_trace : float, optional
        Constant-trace scaling: after every update P is scaled so that
        ``trace(P) = constant_trace`` (Goodwin and Sin 1984, sec. 3.7). Then
        ``trace_max`` is not applied.
    eig_max, eig_min : float, optional
        Ceiling and floor on the eigenvalues of P (``0 < eig_min < eig_max``):
        eigenvalues outside are clipped (Astrom and Wittenmark 1995,
        sec. 11.2). The ceiling bounds P in every direction, the floor keeps
        the estimator alert.
    reset_interval : int, optional
        Covariance resetting: every ``reset_interval`` updates P is set back
        to P0 (Goodwin and Sin 1984, sec. 3.7).
    directional : bool, optional
        Directional forgetting (Kulhavy 1987): information is forgotten only
        in the direction of the current regressor, with
        ``K = P phi / (1 + phi^T P phi)`` and
        ``P <- P - P phi phi^T P / (1/eps + phi^T P phi)``,
        ``eps = lambda - (1 - lambda) / (phi^T P phi)``. Unexcited directions
        keep their covariance, so P stays bounded without excitation.
    dead_zone : float, optional
        Skip the update when ``|e(k)| <= dead_zone`` (units of y, e.g. MPa;
        Egardt 1979): noise alone then cannot make the estimate drift.
    outlier_threshold : float, optional
        Outlier guard: skip the update when ``|e(k)| > outlier_threshold * s``
        with ``s`` a running RMS of the accepted a-priori errors
        (exponentially weighted with factor 0.95, updated with the error
        clipped at the threshold). The first 10 updates are always accepted,
        and after 3 consecutive rejections the next sample is accepted and
        restarts the scale from its error (a persistent change is real, not
        an outlier).

    Attributes
    ----------
    theta, P : ndarray
        Current estimate and covariance (copies; :meth:`restore` sets them).
    theta0, p0 : ndarray
        Initial estimate and covariance (copies; :meth:`reset` takes new ones).
    n_skipped : int
        Number of updates skipped because ``y`` or ``phi`` was not finite.
    n_updates : int
        Number of updates performed.
    n_dead : int
        Updates skipped by the dead zone.
    n_outliers : int
        Updates skipped by the outlier guard.
    n_resets : int
        Covariance resets performed.

    Raises
    ------
    ValueError
        For ``forgetting`` outside (0, 1], a non-positive ``p0``, a ``theta0``
        of the wrong length, or a safeguard parameter outside its range.

    Notes
    -----
    The arithmetic is :func:`molding.algorithms.kernels.rls_update`, compiled: the class
    validates and holds the state; the batch engine and the compiled closed-loop cycle
    call the same kernel (:meth:`kernel_options` hands them these safeguards).

    References
    ----------
    Paper, eqs (15)-(19); K. J. Astrom and B. Wittenmark, *Adaptive Control*,
    2nd ed., Addison-Wesley, 1995, secs. 2.2 and 11.2; G. C. Goodwin and
    K. S. Sin, *Adaptive Filtering, Prediction and Control*, Prentice-Hall,
    1984; R. Kulhavy, "Restricted exponential forgetting in real-time
    identification", *Automatica* 23 (1987) 589-600; B. Egardt, *Stability
    of Adaptive Controllers*, Springer, 1979.

    Examples
    --------
    >>> rls = RecursiveLeastSquares(2, forgetting=1.0)
    >>> for k in range(20):
    ...     phi = np.array([1.0, k])
    ...     _ = rls.update(phi, 2.0 + 0.5 * k)
    >>> rls.theta.round(4).tolist()
    [2.0, 0.5]

    Constant trace keeps trace(P) fixed whatever the data:

    >>> rls = RecursiveLeastSquares(2, forgetting=0.75, p0=10.0, constant_trace=5.0)
    >>> _ = rls.update([1.0, 0.0], 1.0)
    >>> round(float(np.trace(rls.P)), 12)
    5.0
    """

    def __init__(
        self,
        n_params,
        forgetting=1.0,
        p0=1e4,
        theta0=None,
        trace_max=None,
        *,
        constant_trace=None,
        eig_max=None,
        eig_min=None,
        reset_interval=None,
        directional=False,
        dead_zone=None,
        outlier_threshold=None,
    ):
        self.n_params = v.nonneg_int("n_params", n_params, minimum=1)
        self.forgetting = v.forgetting_factor(forgetting)
        self._p0 = _initial_covariance(p0, self.n_params)
        self._theta0 = self._check_theta(theta0)
        if trace_max is None:
            self.trace_max = float(np.trace(self._p0))
        elif np.isposinf(trace_max):
            self.trace_max = np.inf  # no ceiling
        else:
            self.trace_max = v.positive("trace_max", trace_max)

        def opt(check, name, value, *args):
            return None if value is None else check(name, value, *args)

        self.constant_trace = opt(v.positive, "constant_trace", constant_trace)
        self.eig_max = opt(v.positive, "eig_max", eig_max)
        self.eig_min = opt(v.positive, "eig_min", eig_min)
        if self.eig_max is not None and self.eig_min is not None and self.eig_min >= self.eig_max:
            raise ValueError(
                f"eig_min must be < eig_max (both > 0), got eig_min={self.eig_min}, "
                f"eig_max={self.eig_max}"
            )
        self.reset_interval = opt(v.nonneg_int, "reset_interval", reset_interval, 1)
        if not isinstance(directional, (bool, np.bool_)):
            raise TypeError(f"directional must be True or False, got {directional!r}")
        self.directional = bool(directional)
        self.dead_zone = opt(v.in_range, "dead_zone", dead_zone, 0.0, np.inf)
        self.outlier_threshold = opt(v.positive, "outlier_threshold", outlier_threshold)
        self._work = np.empty((2, self.n_params))  # the kernel's scratch space
        self._opts = self.kernel_options()
        self.reset()

    @property
    def safeguarded(self):
        """Whether any safeguard beyond the trace ceiling is on."""
        return self.directional or any(
            x is not None
            for x in (
                self.constant_trace,
                self.eig_max,
                self.eig_min,
                self.reset_interval,
                self.dead_zone,
                self.outlier_threshold,
            )
        )

    def kernel_options(self):
        """The safeguards as the options vector of :func:`molding.algorithms.kernels.rls_update`.

        Returns
        -------
        numpy.ndarray
            One value per slot ``OPT_*`` of the kernel; NaN: off.
        """
        opts = SK.plain_options()
        for slot, value in (
            (SK.OPT_DEAD_ZONE, self.dead_zone),
            (SK.OPT_OUTLIER, self.outlier_threshold),
            (SK.OPT_CONSTANT_TRACE, self.constant_trace),
            (SK.OPT_EIG_MAX, self.eig_max),
            (SK.OPT_EIG_MIN, self.eig_min),
        ):
            if value is not None:
                opts[slot] = value
        opts[SK.OPT_DIRECTIONAL] = float(self.directional)
        opts[SK.OPT_RESET] = float(self.reset_interval or 0)
        return opts

    def _check_theta(self, theta0):
        if theta0 is None:
            return np.zeros(self.n_params)
        theta = v.finite_array("theta0", theta0)
        if theta.shape != (self.n_params,):
            raise ValueError(f"theta0 must have length n_params={self.n_params}, got {theta.shape}")
        return theta

    def reset(self, theta0=None, p0=None):
        """Restart the estimator.

        Parameters
        ----------
        theta0 : array_like, optional
            New initial estimate (default the constructor's).
        p0 : float or array_like, optional
            New initial covariance (default the constructor's).
        """
        if theta0 is not None:
            self._theta0 = self._check_theta(theta0)
        if p0 is not None:
            self._p0 = _initial_covariance(p0, self.n_params)
        self._theta = self._theta0.copy()
        self._P = self._p0.copy()
        self.n_skipped = 0
        self._state = np.zeros(SK.N_STATE)  # the kernel's counters (its slots ST_*)

    def restore(self, theta, P):
        """Set the estimate and its covariance (for instance back to those of an earlier sample).

        Parameters
        ----------
        theta : array_like
            The estimate, ``n_params`` finite numbers.
        P : array_like
            Its covariance, a finite ``n_params x n_params`` matrix.

        Raises
        ------
        ValueError
            If ``theta`` is not ``n_params`` finite numbers or ``P`` not a finite
            ``n_params x n_params`` matrix.
        """
        theta = v.finite_array("theta", theta)
        P = np.array(P, dtype=float)
        n = self.n_params
        if theta.shape != (n,) or P.shape != (n, n) or not np.isfinite(P).all():
            raise ValueError(f"theta must be {n} finite numbers and P a finite {n} x {n} matrix")
        self._theta, self._P = theta.copy(), P

    def kernel_arrays(self):
        """The live arrays :func:`molding.algorithms.kernels.rls_update` updates in place, for a
        compiled caller that runs this estimator.

        Returns
        -------
        tuple of numpy.ndarray
            ``(theta, P, P0, options, state)``, valid until the next :meth:`reset` or
            :meth:`restore`.
        """
        return self._theta, self._P, self._p0, self._opts, self._state

    @property
    def theta(self):
        """Current estimate theta(k) (a copy)."""
        return self._theta.copy()

    @property
    def P(self):
        """Current covariance P(k) (a copy)."""
        return self._P.copy()

    @property
    def theta0(self):
        """Initial estimate (a copy)."""
        return self._theta0.copy()

    @property
    def p0(self):
        """Initial covariance P0 (a copy)."""
        return self._p0.copy()

    @property
    def n_updates(self):
        """Updates performed."""
        return int(self._state[SK.ST_UPDATES])

    @property
    def n_dead(self):
        """Updates skipped by the dead zone."""
        return int(self._state[SK.ST_DEAD])

    @property
    def n_outliers(self):
        """Updates skipped by the outlier guard."""
        return int(self._state[SK.ST_OUTLIERS])

    @property
    def n_resets(self):
        """Covariance resets performed."""
        return int(self._state[SK.ST_RESETS])

    def _phi(self, phi):
        phi = np.asarray(phi, dtype=float)
        if phi.shape != (self.n_params,):
            raise ValueError(f"phi must have shape ({self.n_params},), got {phi.shape}")
        return phi

    def predict(self, phi):
        """One-step prediction ``phi^T theta`` (eq 15 without e).

        Parameters
        ----------
        phi : array_like
            Regressor, ``n_params`` numbers.

        Returns
        -------
        float
            The prediction.
        """
        return exact.dot(self._phi(phi), self._theta)

    def update(self, phi, y):
        """Process one sample (eq 19).

        If ``y`` or any element of ``phi`` is not finite, the update is skipped, counted in
        ``n_skipped`` and NaN is returned. Samples skipped by the dead zone or the outlier guard
        return their error.

        Parameters
        ----------
        phi : array_like
            Regressor ``phi(k)``, ``n_params`` numbers.
        y : float
            Measurement ``y(k)``.

        Returns
        -------
        float
            The a-priori error ``y - phi^T theta(k-1)``.
        """
        phi = self._phi(phi)
        y = float(y)
        if not (math.isfinite(y) and all(map(math.isfinite, phi.tolist()))):  # one sample: no ufunc
            self.n_skipped += 1
            return float("nan")
        return SK.rls_update(
            self._theta, self._P, phi, y, self.forgetting, self.trace_max, self._p0, self._opts,
            self._state, self._work,
        )  # fmt: skip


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
    """Loss ``V_N = (1/N) sum 1/2 e(k)^2`` of eq (35).

    Parameters
    ----------
    errors : array_like
        Prediction errors ``y(k) - y_e(k, theta)`` (MPa), at least one, finite.

    Returns
    -------
    float
        V_N (MPa^2).

    Examples
    --------
    >>> loss_vn([1.0, -1.0])
    0.5
    """
    e = v.finite_array("errors", errors, min_len=1)
    return float(0.5 * np.mean(e**2))


def fpe(vn, n_params, n_samples):
    """Akaike's final prediction error ``(1 + n/N) / (1 - n/N) V_N`` (eq 35).

    Parameters
    ----------
    vn : float
        V_N (MPa^2), >= 0.
    n_params : int
        n, the number of estimated parameters.
    n_samples : int
        N, the number of errors, > n_params.

    Returns
    -------
    float
        FPE (MPa^2).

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

    Parameters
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


def identify_arx(y, u, na, nb, forgetting=1.0, p0=1e4, theta0=None, trace_max=None):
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
    trace_max : float, optional
        Trace ceiling of the covariance (default the trace of ``P0``, as
        :class:`RecursiveLeastSquares`; ``numpy.inf`` turns it off).

    Returns
    -------
    ArxFit

    Raises
    ------
    ValueError
        For non-finite or mismatched data, or fewer samples than parameters + 1.

    Examples
    --------
    >>> from molding.algorithms.models import simulate_arx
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
    rls = RecursiveLeastSquares(n, forgetting=forgetting, p0=p0, theta0=theta0, trace_max=trace_max)
    phis, targets = _regressor_matrix(y, u, na, nb)
    phis = np.ascontiguousarray(phis)
    history = np.empty_like(phis)
    errors = np.empty(len(targets))
    # the data are finite (checked above): the whole recursion in one compiled call
    SK.rls_run(rls._theta, rls._P, phis, targets, rls.forgetting, rls.trace_max, history, errors)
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


def one_step_errors(y, u, na, nb, theta):
    """One-step prediction errors ``y(k) - phi(k)^T theta`` of an ARX model on a record.

    Two readings of ``y_e(k, theta)`` in eq (35) besides the a-priori errors of
    :attr:`ArxFit.prediction_errors` and the :func:`simulation_errors`: with
    ``theta = fit.theta_history`` (one estimate per sample), the *a-posteriori* errors
    ``y(k) - phi(k)^T theta(k)`` of the estimate just updated with sample ``k``; with
    ``theta = fit.theta`` (one estimate), the errors of the final estimate ``theta_N`` on
    the whole record, whose V_N is Ljung's criterion ``V_N(theta_N)`` at the estimate.

    Parameters
    ----------
    y, u : array_like
        Measured output (MPa) and input (%), length N.
    na, nb : int
        Model orders.
    theta : array_like
        ``[a1..a_na, b1..b_nb]``, shape (na + nb,), or one row per error, shape
        (N - max(na, nb), na + nb).

    Returns
    -------
    numpy.ndarray
        Errors for ``k = max(na, nb) .. N-1`` (MPa), aligned with
        :attr:`ArxFit.prediction_errors`.

    Raises
    ------
    ValueError
        When ``y`` and ``u`` differ in length or are not finite, or ``theta`` has the wrong
        shape.

    Examples
    --------
    >>> u = np.ones(10)
    >>> y = np.r_[0.0, np.cumsum(0.5 ** np.arange(9))]  # y(k) = 0.5 y(k-1) + u(k-1)
    >>> bool(np.abs(one_step_errors(y, u, 1, 1, [-0.5, 1.0])).max() < 1e-12)
    True
    """
    y = v.finite_array("y", y)
    u = v.finite_array("u", u)
    v.same_length(y=y, u=u)
    na, nb = v.nonneg_int("na", na), v.nonneg_int("nb", nb)
    phis, targets = _regressor_matrix(y, u, na, nb)
    theta = np.asarray(theta, dtype=float)
    if theta.shape not in ((na + nb,), phis.shape):
        raise ValueError(f"theta must have shape ({na + nb},) or {phis.shape}, got {theta.shape}")
    return targets - exact.rowdot(phis, theta)  # the same bits under any BLAS kernel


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
        ye[k] = exact.dot(b, u[k - nb : k][::-1]) - exact.dot(a[1:], ye[k - na : k][::-1])
    return y[n0:] - ye[n0:]


def n_over_N_from_ratio(fpe_value, vn):
    """The ratio n/N that eq (35) implies for a printed pair (V_N, FPE).

    ``FPE / V_N = (1 + x) / (1 - x)`` gives ``x = n/N = (rho - 1) / (rho + 1)``.

    Parameters
    ----------
    fpe_value, vn : float
        FPE and V_N as printed (MPa^2), ``vn > 0``.

    Returns
    -------
    float
        n/N.

    Examples
    --------
    >>> round(n_over_N_from_ratio(0.1530, 0.147), 4)  # Table 4, first order, lambda 0.75
    0.02
    """
    vn = v.positive("vn", vn)
    fpe_value = v.positive("fpe_value", fpe_value)
    if fpe_value < vn:
        raise ValueError(
            f"fpe_value must be >= vn (eq 35 gives FPE >= V_N), got fpe_value={fpe_value}, vn={vn}"
        )
    rho = fpe_value / vn
    return float((rho - 1.0) / (rho + 1.0))
