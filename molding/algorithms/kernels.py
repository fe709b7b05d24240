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


@njit
def rls_update(th, P, phi, y, lam, trace_max, work):
    """One RLS update (eq 19) of ``th`` (n,) and ``P`` (n, n) in place; returns e(k).

    With the trace ceiling of :class:`molding.algorithms.estimation.RecursiveLeastSquares`
    (P scaled down to ``trace_max`` when its trace exceeds it). ``work`` is
    scratch space of shape (2, n) (no allocation per sample).
    """
    n = th.shape[0]
    pphi, gain = work[0], work[1]
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += P[i, j] * phi[j]
        pphi[i] = acc
    r = 0.0
    pred = 0.0
    for i in range(n):
        r += phi[i] * pphi[i]
        pred += phi[i] * th[i]
    inv_den = 1.0 / (lam + r)
    err = y - pred
    for i in range(n):
        gain[i] = pphi[i] * inv_den
        th[i] = th[i] + gain[i] * err
    # (P - gain pphi^T) / lam, symmetrised: each pair (i, j), (j, i) from both halves
    half = 0.5 / lam  # one division per update, not one per element
    tr = 0.0
    for i in range(n):
        for j in range(i, n):
            P[i, j] = P[j, i] = half * (
                (P[i, j] - gain[i] * pphi[j]) + (P[j, i] - gain[j] * pphi[i])
            )
        tr += P[i, i]
    if tr > trace_max:
        P *= trace_max / tr
    return err


@njit
def rls_run(th, P, phis, targets, lam, trace_max, history, errors):
    """:func:`rls_update` over the rows of ``phis``, recording estimates and a-priori errors."""
    work = np.empty((2, th.shape[0]))
    for k in range(phis.shape[0]):
        errors[k] = rls_update(th, P, phis[k], targets[k], lam, trace_max, work)
        history[k] = th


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
