"""Compiled sample loops of the experiments' analysis: the tracking metrics
(:func:`tracking_sums`, summed in numpy's own order, :func:`pairwise_sum`), the eq (33) fit of
the packing rise (:func:`eq33_fit`, scipy's bounded Brent search step for step) and the
filling slope (:func:`line_slope`). The same numbers on every CPU: sums in a fixed order, the
C library's ``exp`` and ``expm1``.
"""

from __future__ import annotations

import math

import numpy as np

from molding.utils.jit import njit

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


# -- the static experiment's analysis: eq (33) and the filling slope ----------------------------


@njit
def eq33_cost(t, p, log_tau, g, coef):
    """Residual sum of squares of eq (33) at ``tau_p = exp(log_tau)``, with ``(p_ef, p_pp)``
    solved exactly (variable projection) into ``coef``; ``inf`` (``coef`` NaN) when the
    two-column basis is singular. ``t`` starts at 0; ``g`` is scratch of ``t``'s length.

    The sums run in index order, and ``expm1`` is the C library's: the same on every CPU
    (numpy's dot products go through BLAS and its ``expm1`` through SIMD code that differ
    in the last bit between CPUs, which moves a minimiser on a flat cost by ~1e-7).
    """
    tau = math.exp(log_tau)
    a11 = a12 = a22 = b1 = b2 = 0.0
    for i in range(t.shape[0]):
        gi = -math.expm1(-t[i] / tau)  # p = p_ef (1 - g) + p_pp g
        hi = 1.0 - gi
        g[i] = gi
        a11 += hi * hi
        a12 += hi * gi
        a22 += gi * gi
        b1 += hi * p[i]
        b2 += gi * p[i]
    det = a11 * a22 - a12 * a12
    if not det > 1e-12 * a11 * a22:
        coef[0] = coef[1] = np.nan
        return np.inf
    coef[0] = (a22 * b1 - a12 * b2) / det
    coef[1] = (a11 * b2 - a12 * b1) / det
    cost = 0.0
    for i in range(t.shape[0]):
        r = coef[0] * (1.0 - g[i]) + coef[1] * g[i] - p[i]
        cost += r * r
    return cost


@njit
def _sign1(x):
    """``np.sign(x) + (x == 0)``: the direction of a Brent step (+1 at 0)."""
    return 1.0 if x >= 0.0 else (-1.0 if x < 0.0 else np.nan)


@njit
def eq33_fit(t, p, x1, x2, xatol, maxfun, out):
    """Minimise :func:`eq33_cost` over ``log_tau`` in ``[x1, x2]``: scipy's bounded Brent
    (``minimize_scalar(method="bounded")``, ``_minimize_scalar_bounded`` of scipy 1.x)
    step for step. Writes ``(p_ef, p_pp, tau_p, cost)`` into ``out``; returns scipy's
    status flag (0 converged, 1 out of evaluations, 2 NaN)."""
    g, coef = np.empty(t.shape[0]), np.empty(2)
    sqrt_eps = math.sqrt(2.2e-16)
    golden_mean = 0.5 * (3.0 - math.sqrt(5.0))
    a, b = x1, x2
    fulc = a + golden_mean * (b - a)
    nfc, xf = fulc, fulc
    rat = e = 0.0
    x = xf
    fx = eq33_cost(t, p, x, g, coef)
    num = 1
    fu = np.inf
    ffulc = fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = sqrt_eps * abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    flag = 0
    while abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        golden = True
        if abs(e) > tol1:  # a parabolic fit
            golden = False
            r = (xf - nfc) * (fx - ffulc)
            q = (xf - fulc) * (fx - fnfc)
            pp = (xf - fulc) * q - (xf - nfc) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                pp = -pp
            q = abs(q)
            r = e
            e = rat
            if (abs(pp) < abs(0.5 * q * r)) and (pp > q * (a - xf)) and (pp < q * (b - xf)):
                rat = (pp + 0.0) / q
                x = xf + rat
                if ((x - a) < tol2) or ((b - x) < tol2):
                    rat = tol1 * _sign1(xm - xf)
            else:
                golden = True
        if golden:
            e = (a - xf) if xf >= xm else (b - xf)
            rat = golden_mean * e
        step = abs(rat)
        x = xf + _sign1(rat) * (step if (step >= tol1 or step != step) else tol1)  # np.maximum
        fu = eq33_cost(t, p, x, g, coef)
        num += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc, ffulc = nfc, fnfc
            nfc, fnfc = xf, fx
            xf, fx = x, fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if (fu <= fnfc) or (nfc == xf):
                fulc, ffulc = nfc, fnfc
                nfc, fnfc = x, fu
            elif (fu <= ffulc) or (fulc == xf) or (fulc == nfc):
                fulc, ffulc = x, fu
        xm = 0.5 * (a + b)
        tol1 = sqrt_eps * abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        if num >= maxfun:
            flag = 1
            break
    if np.isnan(xf) or np.isnan(fx) or np.isnan(fu):
        flag = 2
    out[3] = eq33_cost(t, p, xf, g, coef)
    out[0], out[1], out[2] = coef[0], coef[1], math.exp(xf)
    return flag


@njit
def line_slope(t, p, sel):
    """Least-squares slope of ``p`` against ``t`` over the samples where ``sel`` is true
    (centred sums in index order)."""
    n, st, sp = 0, 0.0, 0.0
    for i in range(t.shape[0]):
        if sel[i]:
            n += 1
            st += t[i]
            sp += p[i]
    tm, pm = st / n, sp / n
    stt = stp = 0.0
    for i in range(t.shape[0]):
        if sel[i]:
            dt = t[i] - tm
            stt += dt * dt
            stp += dt * (p[i] - pm)
    return stp / stt
