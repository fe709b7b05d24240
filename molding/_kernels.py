"""Scalar kernels of the algorithms: RLS, first-order STR, set-point (no press), and the
sample loops of the tracking metrics (:func:`tracking_sums`, on numpy's own summation order).

The arithmetic of :class:`molding.estimation.RecursiveLeastSquares` (with its
default trace ceiling, eq 19, used by the class itself when no other
safeguard is chosen), of :class:`molding.controllers.
SelfTuningRegulator` (eqs 26-31) and of :func:`molding.setpoint.
cavity_setpoint` (eqs 32-33), written on scalars so that
numba can compile them for the batch engine (:mod:`molding.batch`). The
classes stay the reference; ``tests/test_batch.py`` checks that both agree
to 1e-9 over whole closed-loop cycles.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import njit

#: Condition number above which the observer design is singular (as solve_diophantine).
COND_MAX = 1e12


@njit
def rls_update(th, P, phi, y, lam, trace_max, work):
    """One RLS update (eq 19) of ``th`` (n,) and ``P`` (n, n) in place; returns e(k).

    With the trace ceiling of :class:`molding.estimation.RecursiveLeastSquares`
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
    den = lam + r
    err = y - pred
    for i in range(n):
        gain[i] = pphi[i] / den
        th[i] = th[i] + gain[i] * err
    # (P - gain pphi^T) / lam, symmetrised: each pair (i, j), (j, i) from both halves
    tr = 0.0
    for i in range(n):
        for j in range(i, n):
            a = (P[i, j] - gain[i] * pphi[j]) / lam
            b = (P[j, i] - gain[j] * pphi[i]) / lam
            P[i, j] = P[j, i] = 0.5 * (a + b)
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


#: numpy's pairwise-summation block (``PW_BLOCKSIZE``): up to this many terms are summed
#: over eight accumulators, longer runs are halved.
PAIRWISE_BLOCK = 128


@njit
def _block_sum(a, lo, n):
    """numpy's sum of at most :data:`PAIRWISE_BLOCK` terms ``a[lo:lo + n]``."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - n % 8:
        k = lo + i
        r0 += a[k]
        r1 += a[k + 1]
        r2 += a[k + 2]
        r3 += a[k + 3]
        r4 += a[k + 4]
        r5 += a[k + 5]
        r6 += a[k + 6]
        r7 += a[k + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit
def pairwise_sum(a, lo, n):
    """Sum of ``a[lo:lo + n]`` (float64) in the order ``numpy.add.reduce`` sums a contiguous
    array: below 8 terms one after the other, up to :data:`PAIRWISE_BLOCK` over eight
    accumulators, a longer run as the sum of its two halves (the first a multiple of 8
    long). So a mean or an RMS compiled here equals numpy's to the last bit
    (``tests/test_kernels.py`` compares them). The halving runs on an explicit stack:
    numba's on-disk cache cannot hold a recursive function.
    """
    if n <= PAIRWISE_BLOCK:
        return _block_sum(a, lo, n)
    # entries (start, length, halves already summed?); at most 3 per halving level
    starts, lengths = np.empty(192, np.int64), np.empty(192, np.int64)
    merge = np.empty(192, np.bool_)
    sums = np.empty(64)
    top, n_sums = 0, 0
    starts[0], lengths[0], merge[0] = lo, n, False
    while top >= 0:
        first, m, done = starts[top], lengths[top], merge[top]
        top -= 1
        if m <= PAIRWISE_BLOCK:
            sums[n_sums] = _block_sum(a, first, m)
            n_sums += 1
        elif done:
            n_sums -= 1
            sums[n_sums - 1] = sums[n_sums - 1] + sums[n_sums]
        else:
            m2 = m // 2
            m2 -= m2 % 8
            starts[top + 1], lengths[top + 1], merge[top + 1] = first, m, True
            starts[top + 2], lengths[top + 2], merge[top + 2] = first + m2, m - m2, False
            starts[top + 3], lengths[top + 3], merge[top + 3] = first, m2, False
            top += 3
    return sums[0]


@njit
def tracking_sums(y, r, u, v, active, sel, u_min, u_max, max_shift):
    """The sample loops of :func:`molding.experiments.tracking_metrics` over the samples
    ``sel`` (at least one).

    Returns ``(rms, shift, saturated, tv)``: the RMS of ``y - r`` (MPa); the shift ``s`` in
    ``0 .. max_shift`` samples minimising the RMS of ``y(k) - r(k - s)`` over the selected
    ``k`` whose ``k - s`` is an ``active`` sample (the search stops at the first shift that
    leaves fewer than 3); the fraction of ``v`` outside ``[u_min, u_max]``; and the sum of
    ``|u(k+1) - u(k)|`` over consecutive selected samples (%). Means are pairwise sums
    (:func:`pairwise_sum`) over the count, as numpy computes them.
    """
    idx = np.flatnonzero(sel)
    n = idx.shape[0]
    work = np.empty(n)
    for i in range(n):
        e = y[idx[i]] - r[idx[i]]
        work[i] = e * e
    rms = math.sqrt(pairwise_sum(work, 0, n) / n)
    best, best_rms = 0, math.inf
    for shift in range(max_shift + 1):
        m = 0
        for i in range(n):
            j = idx[i] - shift
            if j >= 0 and active[j]:
                d = y[idx[i]] - r[j]
                work[m] = d * d
                m += 1
        if m < 3:
            break
        val = math.sqrt(pairwise_sum(work, 0, m) / m)
        if val < best_rms:
            best, best_rms = shift, val
    outside = 0
    for i in range(n):
        if v[idx[i]] > u_max or v[idx[i]] < u_min:
            outside += 1
    for i in range(n - 1):
        work[i] = abs(u[idx[i + 1]] - u[idx[i]])
    return rms, best, outside / n, pairwise_sum(work, 0, n - 1)
