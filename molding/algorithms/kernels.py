"""Scalar kernels of the algorithms: RLS, first-order STR, set-point (no press).

The arithmetic of :class:`molding.algorithms.estimation.RecursiveLeastSquares` (with its
default trace ceiling, eq 19, used by the class itself when no other
safeguard is chosen), of :class:`molding.algorithms.controllers.
SelfTuningRegulator` (eqs 26-31) and of :func:`molding.algorithms.setpoint.
cavity_setpoint` (eqs 32-33), written on scalars so that
numba can compile them for the batch engine (:mod:`molding.experiments.batch`). The
classes stay the reference; ``tests/test_batch.py`` checks that both agree
to 1e-9 over whole closed-loop cycles.
"""

from __future__ import annotations

import math

import numpy as np

from molding.utils.jit import njit

#: Condition number above which the observer design is singular (as solve_diophantine).
COND_MAX = 1e12


#: Slots of the options vector of :func:`rls_update` (NaN: the safeguard is off), as
#: :meth:`molding.algorithms.estimation.RecursiveLeastSquares.kernel_options` fills it.
(OPT_DEAD_ZONE, OPT_OUTLIER, OPT_DIRECTIONAL, OPT_RESET, OPT_CONSTANT_TRACE, OPT_EIG_MAX,
 OPT_EIG_MIN, OPT_WARMUP, OPT_MAX_REJECTED, OPT_SCALE_FORGETTING, N_OPTIONS) = range(11)  # fmt: skip
#: Slots of the state vector of :func:`rls_update`: updates done, the outlier guard's squared
#: scale and current run of rejections, and the updates skipped by the dead zone, by the
#: outlier guard, and the covariance resets.
ST_UPDATES, ST_SCALE2, ST_REJECTED, ST_DEAD, ST_OUTLIERS, ST_RESETS, N_STATE = range(7)
#: The outlier guard's constants: its scale's forgetting factor, the updates always accepted
#: at the start, and the longest run of rejections before a sample is accepted.
OUTLIER_SCALE_FORGETTING, OUTLIER_WARMUP, OUTLIER_MAX_REJECTED = 0.95, 10, 3


@njit
def _outlier(err, opts, state):
    """The outlier guard on the a-priori error ``err``: updates its scale, returns True to
    skip the update."""
    limit2 = opts[OPT_OUTLIER] ** 2 * state[ST_SCALE2]
    warm = state[ST_UPDATES] >= opts[OPT_WARMUP]
    outlier = warm and err * err > limit2 and state[ST_REJECTED] < opts[OPT_MAX_REJECTED]
    if not outlier and state[ST_REJECTED] >= opts[OPT_MAX_REJECTED]:
        state[ST_SCALE2] = err * err  # a persistent change, not an outlier: restart the scale
    else:
        e2 = min(err * err, limit2) if warm else err * err
        a = opts[OPT_SCALE_FORGETTING]
        state[ST_SCALE2] = a * state[ST_SCALE2] + (1.0 - a) * e2
    state[ST_REJECTED] = state[ST_REJECTED] + 1.0 if outlier else 0.0
    return outlier


@njit
def _clip_eigenvalues(P, lo, hi):
    """P with its eigenvalues clipped to ``[lo, hi]`` (NaN: no bound), symmetrised."""
    w, q = np.linalg.eigh(P)
    n = P.shape[0]
    for i in range(n):
        if not math.isnan(lo):
            w[i] = max(w[i], lo)
        if not math.isnan(hi):
            w[i] = min(w[i], hi)
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for m in range(n):
                acc += q[i, m] * w[m] * q[j, m]
            P[i, j] = acc
    for i in range(n):
        for j in range(i + 1, n):
            P[i, j] = P[j, i] = 0.5 * (P[i, j] + P[j, i])


@njit
def rls_update(th, P, phi, y, lam, trace_max, P0, opts, state, work):
    """One RLS update (eq 19) of ``th`` (n,) and ``P`` (n, n) in place; returns e(k).

    The one implementation of :class:`molding.algorithms.estimation.RecursiveLeastSquares`
    (which documents each safeguard), of the batch engine and of the compiled closed-loop
    cycle. In order: the dead zone and the outlier guard (which skip the update), the update
    with exponential or directional forgetting (P symmetrised), covariance resetting to
    ``P0``, the eigenvalue floor and ceiling, then constant trace or the ceiling
    ``trace_max`` on trace(P). ``opts`` (:data:`N_OPTIONS`, :func:`plain_options` for none)
    selects the safeguards, ``state`` (:data:`N_STATE`) holds their counters, ``work`` is
    scratch space of shape (2, n) (no allocation per sample). Sums run in index order.
    """
    n = th.shape[0]
    pred = 0.0
    for i in range(n):
        pred += phi[i] * th[i]
    err = y - pred
    if not math.isnan(opts[OPT_DEAD_ZONE]) and abs(err) <= opts[OPT_DEAD_ZONE]:
        state[ST_DEAD] += 1.0
        return err
    if not math.isnan(opts[OPT_OUTLIER]) and _outlier(err, opts, state):
        state[ST_OUTLIERS] += 1.0
        return err
    pphi, gain = work[0], work[1]
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += P[i, j] * phi[j]
        pphi[i] = acc
    r = 0.0
    for i in range(n):
        r += phi[i] * pphi[i]
    if opts[OPT_DIRECTIONAL] != 0.0:  # Kulhavy: forget only along phi
        g = err / (1.0 + r)
        for i in range(n):
            th[i] = th[i] + pphi[i] * g
        if r > 0.0:
            eps = lam - (1.0 - lam) / r
            f = eps / (1.0 + eps * r)
            for i in range(n):
                for j in range(n):
                    P[i, j] = P[i, j] - pphi[i] * pphi[j] * f
        for i in range(n):
            for j in range(i + 1, n):
                P[i, j] = P[j, i] = 0.5 * (P[i, j] + P[j, i])
    else:
        inv_den = 1.0 / (lam + r)
        for i in range(n):
            gain[i] = pphi[i] * inv_den
            th[i] = th[i] + gain[i] * err
        # (P - gain pphi^T) / lam, symmetrised: each pair (i, j), (j, i) from both halves
        half = 0.5 / lam  # one division per update, not one per element
        for i in range(n):
            for j in range(i, n):
                P[i, j] = P[j, i] = half * (
                    (P[i, j] - gain[i] * pphi[j]) + (P[j, i] - gain[j] * pphi[i])
                )
    state[ST_UPDATES] += 1.0
    reset = opts[OPT_RESET]
    if reset > 0.0 and state[ST_UPDATES] % reset == 0.0:
        P[:] = P0
        state[ST_RESETS] += 1.0
    tr = 0.0
    for i in range(n):
        tr += P[i, i]
    eig_max, eig_min = opts[OPT_EIG_MAX], opts[OPT_EIG_MIN]
    # trace(P) bounds the largest eigenvalue: no eigendecomposition when it can be skipped
    if not math.isnan(eig_min) or (not math.isnan(eig_max) and tr > eig_max):
        _clip_eigenvalues(P, eig_min, eig_max)
        tr = 0.0
        for i in range(n):
            tr += P[i, i]
    if not math.isnan(opts[OPT_CONSTANT_TRACE]):
        P *= opts[OPT_CONSTANT_TRACE] / tr
    elif tr > trace_max:
        P *= trace_max / tr
    return err


@njit
def rls_run(th, P, phis, targets, lam, trace_max, history, errors):
    """:func:`rls_update` without safeguards over the rows of ``phis``, recording estimates
    and a-priori errors."""
    n = th.shape[0]
    work = np.empty((2, n))
    P0, opts, state = np.zeros((n, n)), plain_options(), np.zeros(N_STATE)
    for k in range(phis.shape[0]):
        errors[k] = rls_update(th, P, phis[k], targets[k], lam, trace_max, P0, opts, state, work)
        history[k] = th


@njit
def plain_options():
    """The options vector of :func:`rls_update` with every safeguard off (the trace ceiling
    alone)."""
    opts = np.full(N_OPTIONS, np.nan)
    opts[OPT_DIRECTIONAL], opts[OPT_RESET] = 0.0, 0.0
    opts[OPT_WARMUP], opts[OPT_MAX_REJECTED] = OUTLIER_WARMUP, OUTLIER_MAX_REJECTED
    opts[OPT_SCALE_FORGETTING] = OUTLIER_SCALE_FORGETTING
    return opts


@njit
def filter_step(b, a, z, x):
    """One sample ``x`` through the causal IIR filter ``A(z^-1) x_f = B(z^-1) x`` (``a[0] = 1``,
    ``b`` and ``a`` of one length, transposed direct form II as :func:`scipy.signal.lfilter`):
    updates the state ``z`` (``len(b) - 1``) in place and returns ``x_f``. The arithmetic of
    :class:`molding.algorithms.filters.DigitalFilter`."""
    n = z.shape[0]
    if n == 0:
        return b[0] * x
    y = b[0] * x + z[0]
    for i in range(n - 1):
        z[i] = b[i + 1] * x - a[i + 1] * y + z[i + 1]
    z[n - 1] = b[n] * x - a[n] * y
    return y


@njit
def _cond2(m00, m01, m10, m11):
    """2-norm condition number of a 2 x 2 matrix (inf if singular)."""
    f2 = m00 * m00 + m01 * m01 + m10 * m10 + m11 * m11
    det = abs(m00 * m11 - m01 * m10)
    if det == 0.0:
        return math.inf
    disc = math.sqrt(max(f2 * f2 - 4.0 * det * det, 0.0))
    smax2 = 0.5 * (f2 + disc)
    smin2 = det * det / smax2
    return math.sqrt(smax2 / smin2)


@njit
def str_design(a1, b1, t1, alpha, b1_min, design):
    """Controller design from ``[a1, b1]`` into ``design = [h, g0, f1]`` (in place).

    Plain STR (``alpha`` NaN): eq (26), ``h = (1 - t1)/b1``, ``g0 = -(t1 + a1)/b1``.
    Observer form: ``F A + z^-1 B G = T A_o`` with ``F = 1 + f1 z^-1``, ``G = g0``;
    a singular design (A and z^-1 B sharing a root) keeps the previous one.
    Returns False when the design was kept.
    """
    if abs(b1) < b1_min:
        b1 = b1_min if b1 >= 0 else -b1_min
    h = (1.0 - t1) / b1
    if math.isnan(alpha):
        design[0], design[1], design[2] = h, -(t1 + a1) / b1, 0.0
        return True
    if _cond2(1.0, b1, a1, 0.0) > COND_MAX:
        return False
    rhs0 = (-alpha - t1) - a1
    f1 = t1 * alpha / a1
    design[0], design[1], design[2] = h, (rhs0 - f1) / b1, f1
    return True


@njit
def str_output(design, alpha, r, y, v_prev, r_prev, u_prev):
    """Preliminary output v(k) (%): eq (27) or the observer form of eqs (28)-(30)."""
    h, g0, f1 = design[0], design[1], design[2]
    if math.isnan(alpha):
        return h * r - g0 * y
    return alpha * v_prev + h * (r - alpha * r_prev) - g0 * y - (alpha + f1) * u_prev


@njit
def setpoint(tau, p_of, slope, t_f, p_pp, tau_p):
    """Eqs (32)-(33): ramp ``p_of + slope tau`` up to ``t_f``, then the packing rise (MPa)."""
    if tau <= t_f:
        return p_of + slope * tau
    p_ef = p_of + slope * t_f
    return p_ef + (p_pp - p_ef) * (1.0 - math.exp(-max(tau - t_f, 0.0) / tau_p))
