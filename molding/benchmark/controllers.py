"""The benchmark's controllers beyond the paper's, each on the testbed's contract.

* :class:`ConstantOpening`: the open-loop baseline, one opening from take-over on.
* :class:`BoundedPI`: a PI with conditional integration (no windup at the valve's bounds),
  the form whose gains the benchmark optimises on the tuning presses.
* :class:`PredictiveController`: a model-predictive controller on the first-order ARX model
  ``y(k) + a1 y(k-1) = b1 u(k-1)`` of the paper's eq (14), the valve bounds as constraints,
  with a fixed model or the STR's recursive estimate (eq 19, the same forgetting and ``P0``).
  Its quadratic cost over the horizon is a box-constrained least-squares problem, solved
  exactly by :func:`box_quadratic` (see there why not ``scipy.optimize.lsq_linear``).
* :class:`IterativeLearning`: a feed-forward valve profile learnt from cycle to cycle (the
  previous cycle's error through a zero-phase Q-filter) on top of a feedback controller.
* :class:`LinearPolicy`: a linear policy on a few features of the observation, the form the
  benchmark learns on the vector environment (:mod:`molding.benchmark.tuning`).

Pressures in MPa, time in s, valve opening in %.
"""

from __future__ import annotations

import math

import numpy as np

from molding.algorithms.controllers import B1_MIN
from molding.algorithms.estimation import RecursiveLeastSquares
from molding.experiments.settings import LOOP
from molding.testbed import contract as C
from molding.utils import validation as v
from molding.utils.jit import njit

__all__ = [
    "ConstantOpening",
    "BoundedPI",
    "PredictiveController",
    "box_quadratic",
    "IterativeLearning",
    "zero_phase_lowpass",
    "POLICY_FEATURES",
    "LinearPolicy",
]


class _Batch:
    """The batch form's common start of a cycle: the task's dt, bounds and held opening."""

    batch = True

    def reset(self, info):
        """Start a cycle.

        Parameters
        ----------
        info : dict
            The contract's ``info`` (``dt``, ``u_start``, ``u_min``, ``u_max`` are read).
        """
        self.dt, self.u0 = float(info["dt"]), float(info["u_start"])
        self.lo, self.hi = float(info["u_min"]), float(info["u_max"])
        self.x = None


class ConstantOpening(_Batch):
    """One valve opening from take-over on: the open-loop baseline.

    Parameters
    ----------
    opening : float
        The opening (%), in [0, 100].
    """

    name = "constant opening"

    def __init__(self, opening):
        self.opening = v.in_range("opening", opening, 0.0, 100.0)

    def step(self, obs):
        """The opening for every cycle of the batch.

        Parameters
        ----------
        obs : numpy.ndarray
            Observations ``(N, N_OBS)``.

        Returns
        -------
        numpy.ndarray
            ``(N,)`` openings (%).
        """
        return np.full(len(obs), self.opening)


def _integrate(x, e, unclipped, lo, hi, closed, dt):
    """Conditional integration: the integral of ``e`` grows unless the output sits at a
    bound and ``e`` pushes it further out; 0 before take-over."""
    free = ((unclipped > lo) | (e > 0.0)) & ((unclipped < hi) | (e < 0.0))
    return np.where(closed, np.where(free, x + dt * e, x), 0.0)


class BoundedPI(_Batch):
    """``u = u_start + kp e + ki * integral(e)`` from take-over on, ``e = r - p``, with
    conditional integration at the valve's bounds (anti-windup).

    Parameters
    ----------
    kp : float
        Proportional gain (%/MPa), >= 0.
    ki : float
        Integral gain (%/(MPa s)), >= 0.
    """

    name = "PI (optimised gains)"

    def __init__(self, kp, ki):
        self.kp = v.in_range("kp", kp, 0.0, math.inf)
        self.ki = v.in_range("ki", ki, 0.0, math.inf)

    def step(self, obs):
        """One sample of every cycle of the batch.

        Parameters
        ----------
        obs : numpy.ndarray
            Observations ``(N, N_OBS)``.

        Returns
        -------
        numpy.ndarray
            ``(N,)`` openings (%).
        """
        e = obs[:, C.R] - obs[:, C.P]
        x = np.zeros(len(e)) if self.x is None else self.x
        u = self.u0 + self.kp * e + self.ki * x
        self.x = _integrate(x, e, u, self.lo, self.hi, obs[:, C.CLOSED] == 1.0, self.dt)
        return u


@njit
def box_quadratic(h, g, lo, hi):
    """``argmin 0.5 u' H u - g' u`` subject to ``lo <= u <= hi`` (every entry), exactly.

    Every one of the ``3**n`` assignments of the entries to free, at ``lo`` or at ``hi`` is
    solved for its free entries (Gaussian elimination with partial pivoting), clipped into the
    box, and the feasible point of least cost is returned: the optimum is among them (its
    own active set is one), so the answer is exact up to rounding, for a positive definite
    ``H``. Only element-wise IEEE arithmetic in a fixed order, so every machine computes the
    same bits: ``scipy.optimize.lsq_linear`` solves the same problem through LAPACK, whose
    last bits follow the BLAS kernel (measured: 300 small problems gave another sha256 under
    ``OPENBLAS_CORETYPE=Prescott``), and the benchmark's results must not. Meant for the few
    moves of :class:`PredictiveController` (``n <= 4``).

    Parameters
    ----------
    h : numpy.ndarray
        ``(n, n)`` symmetric positive definite.
    g : numpy.ndarray
        ``(n,)``.
    lo, hi : float
        The bounds, ``lo < hi``.

    Returns
    -------
    numpy.ndarray
        ``(n,)`` the minimiser.
    """
    n = g.shape[0]
    best = np.empty(n)
    u = np.empty(n)
    m = np.empty((n, n + 1))
    best_cost = np.inf
    for code in range(3**n):
        c = code
        free = np.empty(n, np.int64)
        nf = 0
        for i in range(n):
            s = c % 3
            c //= 3
            if s == 0:
                free[nf] = i
                nf += 1
                u[i] = 0.0
            else:
                u[i] = lo if s == 1 else hi
        for a in range(nf):  # H_FF u_F = g_F - H_FA u_A
            i = free[a]
            rhs = g[i]
            for j in range(n):
                if j != i and not _is_free(free, nf, j):
                    rhs -= h[i, j] * u[j]
            for b in range(nf):
                m[a, b] = h[i, free[b]]
            m[a, nf] = rhs
        for col in range(nf):
            piv = col
            for row in range(col + 1, nf):
                if abs(m[row, col]) > abs(m[piv, col]):
                    piv = row
            if piv != col:
                for j in range(nf + 1):
                    m[col, j], m[piv, j] = m[piv, j], m[col, j]
            if m[col, col] == 0.0:  # singular: not a candidate (H is positive definite)
                break
            for row in range(col + 1, nf):
                f = m[row, col] / m[col, col]
                for j in range(col, nf + 1):
                    m[row, j] -= f * m[col, j]
        singular = False
        for a in range(nf):
            singular = singular or m[a, a] == 0.0
        if singular:
            continue
        for a in range(nf - 1, -1, -1):
            s = m[a, nf]
            for b in range(a + 1, nf):
                s -= m[a, b] * u[free[b]]
            u[free[a]] = s / m[a, a]
        for a in range(nf):
            u[free[a]] = min(hi, max(lo, u[free[a]]))
        cost = 0.0
        for i in range(n):
            hu = 0.0
            for j in range(n):
                hu += h[i, j] * u[j]
            cost += u[i] * (0.5 * hu - g[i])
        if cost < best_cost:
            best_cost = cost
            best[:] = u
    return best


@njit
def _is_free(free, nf, j):
    for a in range(nf):
        if free[a] == j:
            return True
    return False


@njit
def mpc_move(a1, b1, y, dy, u_prev, r, dr, lo, hi, horizon, moves, rho):
    """The first move of the predictive controller (see :class:`PredictiveController`).

    The prediction runs the model in increments, ``dy(k+1) = -a1 dy(k) + b1 du(k)``, from the
    last measured increment ``dy`` (offset-free: a constant disturbance cancels), with
    ``moves`` free openings ``u_0 .. u_{m-1}`` (held after the last); the cost is
    ``sum_j (y(k+j) - r - j dr)^2 + rho sum_i (u_i - u_{i-1})^2``, ``j = 1 .. horizon``,
    ``u_{-1} = u_prev``; the openings lie in ``[lo, hi]``.

    Returns
    -------
    float
        ``u_0`` (%).
    """
    a = -a1
    # s[j, i]: effect of the increment du_i on y(k+j) (j = 1 .. horizon, i < moves)
    s = np.zeros((horizon + 1, moves + 1))
    free = np.zeros(horizon + 1)
    for j in range(1, horizon + 1):
        acc = 0.0
        p = 1.0
        for _ in range(j):
            p *= a
        for l_ in range(1, j + 1):
            q = 1.0
            for _ in range(l_):
                q *= a
            acc += q
        free[j] = y + dy * acc
        for i in range(moves):
            t = 0.0
            for l_ in range(i + 1, j + 1):
                q = b1
                for _ in range(l_ - 1 - i):
                    q *= a
                t += q
            s[j, i] = t
    h = np.zeros((moves, moves))
    g = np.zeros(moves)
    for j in range(1, horizon + 1):
        c = free[j] - u_prev * s[j, 0]
        target = r + j * dr
        for i in range(moves):
            gi = s[j, i] - s[j, i + 1]
            g[i] += gi * (target - c)
            for k in range(moves):
                h[i, k] += gi * (s[j, k] - s[j, k + 1])
    for i in range(moves):  # rho * D'D, D the first difference with u_{-1} = u_prev
        h[i, i] += rho * (2.0 if i + 1 < moves else 1.0)
        if i + 1 < moves:
            h[i, i + 1] -= rho
            h[i + 1, i] -= rho
    g[0] += rho * u_prev
    return box_quadratic(h, g, lo, hi)[0]


class PredictiveController:
    """Model-predictive control of the cavity pressure on the first-order ARX model.

    At every closed-loop sample with a valid reading it solves :func:`mpc_move` for the model
    ``theta = [a1, b1]``, the set-point extrapolated along its last increment (the task's ramp
    at take-over), and applies the first opening; a missing reading holds the last opening.
    With ``forgetting`` the model is the STR's recursive estimate (eq 19, reset to
    ``theta0`` at every cycle's start and updated at every sample with two valid readings,
    as the STR's is), else ``theta0`` throughout. ``b1`` is kept at least ``B1_MIN`` (the
    STR's guard).

    Parameters
    ----------
    theta0 : array_like
        ``[a1, b1]``: the model (or the estimate's start).
    horizon : int, default 10
        Prediction horizon (samples).
    moves : int, default 3
        Free openings over the horizon, 1 to 4 (held after the last).
    rho : float, default 1e-3
        Weight of a squared move (MPa^2/%^2), > 0.
    forgetting : float, optional
        The estimator's forgetting factor in (0, 1] (None: the fixed model).
    p0 : float, default 100
        The estimator's initial covariance ``p0 I`` (the STR's).
    name : str, optional
        Its name in results.
    """

    batch = False

    def __init__(self, theta0, horizon=10, moves=3, rho=1e-3, forgetting=None, p0=LOOP.p0,
                 name=None):  # fmt: skip
        self.theta0 = np.array(theta0, float)
        if self.theta0.shape != (2,) or not np.all(np.isfinite(self.theta0)):
            raise ValueError(f"theta0 must be two finite numbers [a1, b1], got {theta0!r}")
        self.horizon = v.nonneg_int("horizon", horizon, 1)
        if not 1 <= int(moves) <= 4 or int(moves) > self.horizon:
            raise ValueError(f"moves must be in [1, min(4, horizon)], got {moves!r}")
        self.moves = int(moves)
        self.rho = v.positive("rho", rho)
        self.adaptive = forgetting is not None
        self.rls = None
        if self.adaptive:
            forgetting = v.forgetting_factor(forgetting)
            self.rls = RecursiveLeastSquares(2, forgetting, p0=p0, theta0=self.theta0)
        self.name = name or ("MPC (adaptive model)" if self.adaptive else "MPC (fixed model)")
        self.solves = 0

    @property
    def theta(self):
        """The model ``[a1, b1]`` in use (a copy)."""
        return self.rls.theta if self.adaptive else self.theta0.copy()

    def reset(self, info):
        """Start a cycle (the estimate back at ``theta0``).

        Parameters
        ----------
        info : dict
            The contract's ``info``.
        """
        self.slope_step = float(info["slope"]) * float(info["dt"])
        self.lo, self.hi = float(info["u_min"]), float(info["u_max"])
        self.u0 = float(info["u_start"])
        self.y_prev = self.r_prev = None
        if self.adaptive:
            self.rls.reset(self.theta0)

    def step(self, obs):
        """One sample.

        Parameters
        ----------
        obs : numpy.ndarray
            One observation.

        Returns
        -------
        float
            The valve opening (%).
        """
        y, u_last, r = float(obs[C.P]), float(obs[C.U_LAST]), float(obs[C.R])
        valid = obs[C.P_VALID] == 1.0
        y_prev, r_prev = self.y_prev, self.r_prev
        if valid:
            if self.adaptive and y_prev is not None:
                self.rls.update(np.array([-y_prev, u_last]), y)
            self.y_prev = y
        if obs[C.CLOSED] != 1.0:
            self.r_prev = None
            return self.u0
        self.r_prev = r
        if not valid or y_prev is None:
            return u_last
        a1, b1 = self.theta
        if not (math.isfinite(a1) and math.isfinite(b1)):  # a lost estimate: hold
            return u_last
        dr = self.slope_step if r_prev is None else r - r_prev
        self.solves += 1
        u = mpc_move(float(a1), max(float(b1), B1_MIN), y, y - y_prev, u_last, r, dr,
                     self.lo, self.hi, self.horizon, self.moves, self.rho)  # fmt: skip
        return u if math.isfinite(u) else u_last


def zero_phase_lowpass(x, pole):
    """The first-order low-pass ``y(k) = pole y(k-1) + (1 - pole) x(k)`` run forward, then
    backward (no phase lag), each started at its first input.

    Parameters
    ----------
    x : array_like
        The signal.
    pole : float
        In [0, 1): 0 passes ``x`` unchanged.

    Returns
    -------
    numpy.ndarray
    """
    pole = v.in_range("pole", pole, 0.0, 1.0, high_open=True)
    y = np.array(x, float)
    for order in (range(len(y)), range(len(y) - 1, -1, -1)):
        last = None
        for k in order:
            last = y[k] if last is None else pole * last + (1.0 - pole) * y[k]
            y[k] = last
    return y


class IterativeLearning:
    """Iterative learning control on top of a feedback controller.

    ``u(k) = u_fb(k) + f(j)`` with ``j`` the samples since take-over and ``f`` the learnt
    feed-forward profile (0 before take-over and after the fill). After every cycle, with
    ``e(j) = r - p`` its filling errors (0 where the reading is missing), the profile becomes
    ``Q(f(j) + gain e(j + 1))`` (one sample ahead: the valve acts on the next reading), ``Q``
    :func:`zero_phase_lowpass` of pole ``q_pole``. A new object (the benchmark makes one per
    press) starts from ``f = 0``; one object learns over the consecutive cycles it runs.

    Parameters
    ----------
    feedback : object
        A single-form contract controller (the benchmark uses notebook 09's fixed PI).
    gain : float
        Learning gain (%/MPa), >= 0.
    q_pole : float, default 0.7
        The Q-filter's pole, in [0, 1).
    name : str, optional
        Its name in results.

    Attributes
    ----------
    profile : numpy.ndarray or None
        The feed-forward profile (%), one entry per sample after take-over.
    """

    batch = False

    def __init__(self, feedback, gain, q_pole=0.7, name=None):
        self.feedback = feedback
        self.gain = v.in_range("gain", gain, 0.0, math.inf)
        self.q_pole = v.in_range("q_pole", q_pole, 0.0, 1.0, high_open=True)
        self.name = name or "ILC + fixed PI"
        self.profile = None
        self._errors = None

    def reset(self, info):
        """Learn from the last cycle (if any), then start the next.

        Parameters
        ----------
        info : dict
            The contract's ``info``.
        """
        n = int(info["n_samples"])
        if self.profile is None:
            self.profile = np.zeros(n)
        elif self._errors is not None:
            ahead = np.append(self._errors[1:], 0.0)
            self.profile = zero_phase_lowpass(self.profile + self.gain * ahead, self.q_pole)
        self._errors = np.zeros(n)
        self._j = -1
        self.feedback.reset(info)

    def step(self, obs):
        """One sample.

        Parameters
        ----------
        obs : numpy.ndarray
            One observation.

        Returns
        -------
        float
            The valve opening (%).
        """
        u = float(self.feedback.step(obs))
        if obs[C.CLOSED] != 1.0:
            return u
        self._j += 1
        if obs[C.PHASE] != C.FILLING:
            return u
        if obs[C.P_VALID] == 1.0:
            self._errors[self._j] = obs[C.R] - obs[C.P]
        return u + self.profile[self._j]


#: The features of :class:`LinearPolicy` in order: ``(name, unit, meaning)``.
POLICY_FEATURES = (
    ("e", "MPa", "r - p"),
    ("integral", "MPa s", "integral of e from take-over (conditional, as BoundedPI's)"),
    ("de", "MPa", "e minus the last sample's e"),
    ("r", "MPa", "the set-point"),
    ("p_n", "MPa", "the nozzle reading / 10"),
    ("bias", "1", "1"),
)


class LinearPolicy(_Batch):
    """``u = u_start + sum_i w_i phi_i`` over :data:`POLICY_FEATURES` from take-over on.

    The features are summed one after the other in their order (no BLAS: the same bits on
    every machine).

    Parameters
    ----------
    weights : array_like
        One finite weight per feature (%/unit of the feature), or one such row per cycle of
        the batch (``(N, features)``: a population scored at once).
    name : str, default "learned linear policy"
        Its name in results.
    """

    def __init__(self, weights, name="learned linear policy"):
        w = np.array(weights, float)
        if (
            w.ndim not in (1, 2)
            or w.shape[-1] != len(POLICY_FEATURES)
            or not np.all(np.isfinite(w))
        ):
            raise ValueError(
                f"weights must be {len(POLICY_FEATURES)} finite numbers (or rows of them), "
                f"got shape {w.shape}"
            )
        self.weights, self.name = w, name

    def reset(self, info):
        """Start a cycle.

        Parameters
        ----------
        info : dict
            The contract's ``info``.
        """
        super().reset(info)
        self.e_prev = None

    def step(self, obs):
        """One sample of every cycle of the batch.

        Parameters
        ----------
        obs : numpy.ndarray
            Observations ``(N, N_OBS)``.

        Returns
        -------
        numpy.ndarray
            ``(N,)`` openings (%).
        """
        closed = obs[:, C.CLOSED] == 1.0
        e = np.where(closed, obs[:, C.R] - obs[:, C.P], 0.0)
        x = np.zeros(len(e)) if self.x is None else self.x
        de = e - (e if self.e_prev is None else self.e_prev)
        w = self.weights.T  # w[i]: feature i's weight (one per row when 2-D)
        u = self.u0 + w[0] * e
        for wi, fi in zip(w[1:], (x, de, obs[:, C.R], obs[:, C.P_N] / 10.0, 1.0), strict=True):
            u = u + wi * fi
        u = np.where(closed, u, self.u0)
        self.x = _integrate(x, e, u, self.lo, self.hi, closed, self.dt)
        self.e_prev = e
        return u
