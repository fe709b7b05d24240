"""Pole-placement design and the self-tuning regulator (eqs 20-31).

The Diophantine solver is hand-written because python-control has none.
Polynomials are in z^-1, leading coefficient first. Valve opening in %,
pressures in MPa, time in s.
"""

from __future__ import annotations

import math

import numpy as np

from molding.algorithms import kernels as SK
from molding.algorithms.estimation import RecursiveLeastSquares
from molding.algorithms.filters import DigitalFilter
from molding.utils import exact
from molding.utils import validation as chk

__all__ = [
    "B1_MIN",
    "pole_from_time_constant",
    "pole_placement_first_order",
    "solve_diophantine",
    "saturate",
    "SelfTuningRegulator",
]

#: Smallest ``|b1|`` the STR designs with (a smaller estimate is clipped to it, keeping its
#: sign): the default ``b1_min`` of :class:`SelfTuningRegulator`.
B1_MIN = 1e-4


def pole_from_time_constant(time_constant, dt):
    """Discrete pole ``exp(-dt / tau)`` of a first-order response (eqs 25, 29).

    Parameters
    ----------
    time_constant : float
        Continuous time constant tau (s), > 0 (beta of eq 25, tau_o of eq 29).
    dt : float
        Sampling interval (s), > 0.

    Returns
    -------
    float
        Pole in (0, 1).

    Examples
    --------
    >>> round(pole_from_time_constant(0.04, 0.02), 4)  # eq 29; the paper prints 0.39
    0.6065
    """
    tau = chk.positive("time_constant", time_constant)
    dt = chk.positive("dt", dt)
    return math.exp(-dt / tau)  # the C library's: numpy's exp rounds differently on AVX-512


def pole_placement_first_order(a1, b1, t1):
    """Controller gains of eq (26) for the first-order model of eq (12).

    ``g0 = -(t1 + a1) / b1`` and ``h = (1 - t1) / b1`` place the closed-loop
    pole of ``y(k) + a1 y(k-1) = b1 u(k-1)`` under ``u = h r - g0 y`` (eq 27)
    at ``t1`` with unit static gain (eq 24).

    Parameters
    ----------
    a1, b1 : float
        Model parameters; ``b1 != 0``.
    t1 : float
        Desired closed-loop pole in [0, 1) (eq 25).

    Returns
    -------
    g0, h : float

    Raises
    ------
    ValueError
        If ``b1 == 0`` or ``t1`` is outside [0, 1).

    Examples
    --------
    >>> g0, h = pole_placement_first_order(-0.9, 0.05, 0.7)
    >>> round(g0, 6), round(h, 6)
    (4.0, 6.0)
    """
    a1 = chk.finite_scalar("a1", a1)
    b1 = chk.finite_scalar("b1", b1)
    t1 = chk.pole("t1", t1)
    if b1 == 0.0:
        raise ValueError("b1 must be non-zero (the model has no input gain)")
    return float(-(t1 + a1) / b1), float((1.0 - t1) / b1)


def solve_diophantine(a, b, t, delay=1):
    """Solve ``F A + z^-delay B G = T`` (eq 23) for F and G.

    The minimal-degree solution with ``deg G = deg A - 1`` and ``f[0] = 1``;
    ``deg F = max(deg B + delay - 1, deg T - deg A)``, so F gains degree when
    T (for instance ``T A_o`` of the observer design) requires it.

    Parameters
    ----------
    a : array_like
        Monic ``A = [1, a1, ..., a_na]``, ``na >= 1``.
    b : array_like
        ``B = [b1, ...]`` (not all zero).
    t : array_like
        Monic desired closed-loop polynomial ``T``.
    delay : int, optional
        Input delay d >= 1 (1 in eq 20).

    Returns
    -------
    f, g : numpy.ndarray
        ``F = [1, f1, ...]`` and ``G = [g0, ..., g_{na-1}]``.

    Raises
    ------
    ValueError
        If A and ``z^-delay B`` share a root (no solution), or the
        polynomials are not of the required form. The test is the condition number of
        the equations with their columns scaled to unit norm, so it does not depend on
        the units of B.

    Examples
    --------
    >>> f, g = solve_diophantine([1, -0.9], [0.05], [1, -0.7])
    >>> f.tolist(), g.round(6).tolist()  # eq 26: g0 = -(t1 + a1) / b1
    ([1.0], [4.0])
    """
    a = chk.polynomial("a", a, monic=True)
    b = chk.polynomial("b", b)
    t = chk.polynomial("t", t, monic=True)
    d = chk.nonneg_int("delay", delay, minimum=1)
    na = len(a) - 1
    if na < 1:
        raise ValueError("a must have degree >= 1 (len(a) >= 2)")
    if np.all(b == 0):
        raise ValueError("b must not be all zero")
    nf = max(len(b) - 1 + d - 1, len(t) - 1 - na)
    size = nf + na  # unknowns f1..f_nf, g0..g_{na-1}; equations for z^-1..z^-size
    matrix = np.zeros((size + 1, size))
    for i in range(1, nf + 1):
        matrix[i : i + na + 1, i - 1] = a
    for m in range(na):
        rows = slice(d + m, d + m + len(b))
        matrix[rows, nf + m] = b[: size + 1 - d - m]
    rhs = np.zeros(size + 1)
    rhs[: len(t)] = t
    rhs[: na + 1] -= a
    matrix, rhs = matrix[1:], rhs[1:]
    # the verdict on the columns scaled to unit norm: the same plant in other units of B
    # (B times any c) is as solvable (SK.str_design applies the same rule)
    if np.linalg.cond(matrix / np.linalg.norm(matrix, axis=0)) > SK.COND_MAX:
        raise ValueError(
            "a and z^-delay * b share a root: the Diophantine equation has no solution"
        )
    x = exact.solve(matrix, rhs)  # the same bits under any BLAS kernel
    return np.concatenate([[1.0], x[:nf]]), x[nf:]


def saturate(v, u_min, u_max):
    """Saturation function of eq (31): clip ``v`` to ``[u_min, u_max]`` (%).

    Parameters
    ----------
    v : float or array_like
        Preliminary controller output (%), finite.
    u_min, u_max : float
        Bounds in %, ``0 <= u_min < u_max <= 100``.

    Returns
    -------
    float or numpy.ndarray

    Examples
    --------
    >>> saturate(120.0, 0.5, 90.0), saturate(-3.0, 0.5, 90.0)
    (90.0, 0.5)
    """
    lo, hi = chk.valve_bounds(u_min, u_max)
    if type(v) in chk.PLAIN_REALS:  # one sample (the control loop)
        x = float(v)
        if not math.isfinite(x):
            raise ValueError("v must be finite")
        return float(min(max(x, lo), hi))
    arr = np.asarray(v, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError("v must be finite")
    out = np.clip(arr, lo, hi)
    return float(out) if out.ndim == 0 else out


class SelfTuningRegulator:
    """Indirect self-tuning regulator with a first-order model (Fig 2).

    Each :meth:`step` takes the new measurement ``y(k)``, updates the RLS
    estimate of ``theta = [a1, b1]`` with ``phi(k) = [-y(k-1), u(k-1)]``
    (eqs 12, 15-19), redesigns the controller and returns ``u(k)``.

    * ``observer_pole=None``: eq (26)-(27), ``u(k) = sat(h r(k) - g0 y(k))``.
    * ``observer_pole=alpha_o``: the observer form of eqs (28)-(31) in the
      Astrom-Wittenmark sense: ``F A + z^-1 B G = T A_o`` with
      ``T = 1 - t1 z^-1`` and ``A_o = 1 - alpha_o z^-1`` (solved by
      :func:`solve_diophantine`, giving ``F = 1 + f1 z^-1`` and ``G = g0``),
      ``H = h A_o`` with ``h = (1 - t1) / b1``, and::

          v(k) = alpha_o v(k-1) + h [r(k) - alpha_o r(k-1)] - g0 y(k)
                 - (alpha_o + f1) u(k-1)
          u(k) = sat(v(k))

      Eq (30) as printed flips the sign of every ``alpha_o`` term, writes the
      gain as ``(1 - t1)/h1`` and the u(k-1) coefficient as ``alpha_o - h``;
      none of these follows from eqs (28)-(29) (see ``results/errata.md``).
      The minimal-degree solution has ``f1 = t1 alpha_o / a1``: as the
      estimate ``a1`` approaches 0, A and ``z^-1 B`` share the root 0 and the
      design degenerates; a singular design keeps the previous polynomials
      (and raises ``ValueError`` if ``theta0`` itself is singular).

    Parameters
    ----------
    forgetting : float
        RLS forgetting factor lambda in (0, 1].
    t1 : float
        Desired closed-loop pole in [0, 1) (eq 25).
    u_min, u_max : float
        Valve bounds (%), ``0 <= u_min < u_max <= 100`` (eq 31).
    theta0 : array_like
        Initial ``[a1, b1]``.
    p0 : float or array_like, optional
        Initial RLS covariance.
    observer_pole : float, optional
        ``alpha_o`` in [0, 1) (eq 29), or None for the plain STR.
    b1_min : float, optional
        Floor on ``|b1|`` used in the design (MPa per %), sign kept (a zero
        estimate counts as positive), so that the gains stay finite.
    trace_max : float, optional
        Ceiling on trace(P) passed to :class:`RecursiveLeastSquares`.
    rls_options : dict, optional
        Further keyword options of :class:`RecursiveLeastSquares` (the
        estimator safeguards: ``constant_trace``, ``eig_max``, ``eig_min``,
        ``reset_interval``, ``directional``, ``dead_zone``,
        ``outlier_threshold``). Default: none, as in the replication.
    measurement_filter : tuple (b, a), optional
        A digital filter (z^-1 polynomials, e.g. from
        :func:`molding.algorithms.filters.butterworth`) for the measured pressure
        (beyond the paper, its future work). Default none.
    filter_mode : {"loop", "estimator"}
        ``"loop"``: the filtered pressure replaces the measurement for both
        the estimator and the control law (adds lag to the loop).
        ``"estimator"``: only the estimator sees filtered signals, with the
        same filter on ``y`` and on ``u`` so that the ARX parameters are
        unchanged; the control law uses the raw measurement.

    Attributes
    ----------
    rls : RecursiveLeastSquares
        The estimator of ``[a1, b1]``.
    measurement_filter : tuple (b, a) or None
        The measurement filter as given, run in ``filter_mode``.
    kernel_filter : tuple (b, a, zi)
        That filter as the kernel runs it (normalised and padded, ``zi`` its state per unit
        input; ``(0, 0, [])`` without one).
    settings, memory : numpy.ndarray
        The kernel's settings and memory vectors (slots ``CFG_*`` and ``MEM_*`` of
        :mod:`molding.algorithms.kernels`).
    design_vector : numpy.ndarray
        The current design ``[h, g0, f1]`` (eq 26, or the observer form's), updated in place.
    v : float
        Last preliminary controller output before saturation (%).
    n_skipped : int
        Samples with a non-finite measurement (the last u was held).

    Notes
    -----
    The per-sample logic is :func:`molding.algorithms.kernels.str_step`, compiled: the
    class validates and holds the state; the compiled closed-loop cycle and the batch
    engine run the same kernel.

    References
    ----------
    Paper, eqs (20)-(31); P. E. Wellstead and M. B. Zarrop, *Self-Tuning
    Systems*, Wiley, 1991; K. J. Astrom and B. Wittenmark, *Computer-Controlled
    Systems*, 3rd ed., 1997, sec. 9.4 (anti-windup with an observer).

    Examples
    --------
    >>> str_ = SelfTuningRegulator(0.75, 0.7, 0.5, 90.0, theta0=[-0.9, 0.05])
    >>> round(str_.step(r=1.0, y=0.0), 6)  # h r - g0 y = 6
    6.0
    """

    def __init__(
        self,
        forgetting,
        t1,
        u_min,
        u_max,
        theta0,
        p0=1e4,
        observer_pole=None,
        b1_min=B1_MIN,
        trace_max=None,
        rls_options=None,
        measurement_filter=None,
        filter_mode="loop",
    ):
        self.t1 = chk.pole("t1", t1)
        self.u_min, self.u_max = chk.valve_bounds(u_min, u_max)
        self.observer_pole = (
            None if observer_pole is None else chk.pole("observer_pole", observer_pole)
        )
        self.b1_min = chk.positive("b1_min", b1_min)
        self.design_vector = np.zeros(3)  # h, g0, f1
        self._designed = False
        if filter_mode not in ("loop", "estimator"):
            raise ValueError(f"filter_mode must be 'loop' or 'estimator', got {filter_mode!r}")
        self.filter_mode = filter_mode
        self.measurement_filter = measurement_filter
        # the filter as the kernel runs it (normalised, padded), one state each for y and u
        flt = None if measurement_filter is None else DigitalFilter(*measurement_filter)
        self.kernel_filter = (
            (np.zeros(1), np.zeros(1), np.zeros(0)) if flt is None else (flt.b, flt.a, flt.zi)
        )
        self._fz = np.zeros((2, len(self.kernel_filter[2])))
        self._work = np.zeros((3, 2))  # the kernel's scratch
        if rls_options is not None and not isinstance(rls_options, dict):
            raise TypeError(f"rls_options must be a dict, got {type(rls_options).__name__}")
        self.rls = RecursiveLeastSquares(
            2,
            forgetting=forgetting,
            p0=p0,
            theta0=theta0,
            trace_max=trace_max,
            **(rls_options or {}),
        )
        self.settings = np.zeros(SK.N_CFG)  # the kernel's settings vector (slots CFG_*)
        cfg = self.settings
        cfg[SK.CFG_FORGETTING], cfg[SK.CFG_TRACE_MAX] = self.rls.forgetting, self.rls.trace_max
        cfg[SK.CFG_T1], cfg[SK.CFG_B1_MIN] = self.t1, self.b1_min
        cfg[SK.CFG_ALPHA] = math.nan if self.observer_pole is None else self.observer_pole
        cfg[SK.CFG_U_MIN], cfg[SK.CFG_U_MAX] = self.u_min, self.u_max
        cfg[SK.CFG_FILTER] = (
            SK.FILTER_NONE
            if flt is None
            else SK.FILTER_LOOP
            if filter_mode == "loop"
            else SK.FILTER_ESTIMATOR
        )
        self.reset()

    @property
    def forgetting(self):
        """RLS forgetting factor lambda."""
        return self.rls.forgetting

    @property
    def theta(self):
        """Current estimate ``[a1, b1]`` (a copy)."""
        return self.rls.theta

    @property
    def polynomials(self):
        """Current controller polynomials ``(F, G, H)`` of eq (21)/(28)."""
        h, g0, f1 = (float(x) for x in self.design_vector)
        if self.observer_pole is None:
            return np.array([1.0]), np.array([g0]), np.array([h])
        return np.array([1.0, f1]), np.array([g0]), h * np.array([1.0, -self.observer_pole])

    def reset(self):
        """Restart: RLS to ``theta0``/``p0``, no past samples, controller redesigned."""
        self.rls.reset()
        self.memory = np.zeros(SK.N_MEM)  # the kernel's memory (slots MEM_*)
        self.memory[SK.MEM_V_OUT] = np.nan
        self._fz[:] = 0.0
        self._design()

    @property
    def v(self):
        """Last preliminary controller output before saturation (%; NaN before the first)."""
        return float(self.memory[SK.MEM_V_OUT])

    def kernel_arrays(self):
        """The live arrays :func:`molding.algorithms.kernels.str_step` updates in place besides
        the estimator's (:meth:`~molding.algorithms.estimation.RecursiveLeastSquares.kernel_arrays`),
        for a caller that runs this STR's kernel itself (the python-control system of
        :mod:`molding.testbed.iosys`).

        Returns
        -------
        tuple of numpy.ndarray
            ``(memory, design_vector, work, filter_states)``, valid until the next :meth:`reset`.
        """
        return self.memory, self.design_vector, self._work, self._fz

    @property
    def n_skipped(self):
        """Samples with a non-finite measurement (the last u was held)."""
        return int(self.memory[SK.MEM_SKIPPED])

    def restore_estimate(self, theta, P):
        """Set the estimate and its covariance and redesign: a supervisor rolls estimation back to an
        estimate from before a fault.

        Parameters
        ----------
        theta : array_like
            The estimate ``[a1, b1]``.
        P : array_like
            Its covariance (2 x 2).

        Raises
        ------
        ValueError
            If ``theta`` is not 2 finite numbers or ``P`` not a finite 2 x 2 matrix.
        """
        self.rls.restore(theta, P)
        self._design()

    def _design(self):
        a1, b1 = self.rls.theta
        alpha = self.settings[SK.CFG_ALPHA]
        # closed forms of eq (26) and of F A + z^-1 B G = T A_o (checked against
        # solve_diophantine in the tests), shared with the batch engine
        if not SK.str_design(a1, b1, self.t1, alpha, self.b1_min, self.design_vector):
            if self._designed:
                return  # a1 ~ 0 makes A and z^-1 B share a root: keep the last design
            raise ValueError(
                "theta0 gives a singular observer design (a1 ~ 0: A and z^-1 B share a root)"
            )
        self._designed = True

    def step(self, r, y, u_manual=None, adapt=True):
        """Advance one sample and return the valve opening ``u(k)`` (%).

        Parameters
        ----------
        r : float
            Set-point r(k) (MPa), finite.
        y : float
            Measured cavity pressure y(k) (MPa). A non-finite value holds the
            last u, skips the estimator update and is counted in
            :attr:`n_skipped`.
        u_manual : float, optional
            Open-loop (manual) opening in % (0-100). The estimator still
            learns, the controller state tracks this u (bumpless transfer) and
            it is returned unchanged.
        adapt : bool, optional
            False skips the estimator update (and the redesign) for this
            sample: the control law runs on the current estimate. A
            supervisor (:mod:`molding.algorithms.supervision`) freezes estimation this way
            on data it has flagged as bad.

        Returns
        -------
        float
            ``u(k)`` in %; within ``[u_min, u_max]`` unless ``u_manual`` is given.
        """
        r, y, u_manual = chk.step_inputs(r, y, u_manual)
        uk = SK.str_step(
            self.settings, self.memory, self.design_vector, *self.rls.kernel_arrays(), self._work,
            *self.kernel_filter, self._fz, r, y, math.nan if u_manual is None else u_manual, adapt,
        )  # fmt: skip
        if self.memory[SK.MEM_STATUS] == SK.STEP_BAD_OUTPUT:
            raise ValueError("v must be finite")
        return float(uk)
