"""Small linear algebra whose last bits do not depend on the machine's BLAS kernel.

numpy's ``@``, ``dot``, ``linalg`` and the functions built on them (``polyfit``,
``cov``, ``scipy.stats.linregress``, ``scipy.linalg``) call OpenBLAS and LAPACK, which
pick a kernel for the processor at run time (or the one ``OPENBLAS_CORETYPE`` forces):
the kernels sum in other orders and some fuse multiply and add, so the last bits of a
result differ from one machine to the next. Those bits reach committed files through
figures (an SVG clip-path id is a hash of full-precision coordinates, an anti-aliased
PNG pixel follows a sub-pixel position) and through rounding at a boundary.

The functions here use only element-wise IEEE arithmetic and correctly rounded sums
(``math.fsum``), so every machine computes the same bits. They serve the small
problems of this package (a line through a few hundred points, a 2-4 unknown
system); they are not fast linear algebra. ``make check-kernels`` runs the quick
notebooks under two OpenBLAS kernels and compares every output (docs: Testing).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["dot", "rowdot", "LinearFit", "linear_fit", "solve", "lstsq", "largest_eigenvalue"]


def dot(a, b) -> float:
    """``sum(a * b)``, correctly rounded (``math.fsum`` of the element-wise products).

    Parameters
    ----------
    a, b : array_like
        Vectors of one length.

    Returns
    -------
    float

    Examples
    --------
    >>> dot([1e16, 1.0, -1e16], [1.0, 1.0, 1.0])  # a naive sum gives 0.0
    1.0
    """
    return math.fsum(np.multiply(np.asarray(a, float), np.asarray(b, float)).tolist())


def rowdot(m, x) -> np.ndarray:
    """The dot product of each row of ``m`` with ``x`` (or with the same row of ``x``).

    Element-wise products summed along each row by numpy's reduction (no BLAS): the
    same bits on every machine.

    Parameters
    ----------
    m : array_like, shape (N, n)
    x : array_like, shape (n,) or (N, n)

    Returns
    -------
    numpy.ndarray, shape (N,)

    Examples
    --------
    >>> rowdot([[1.0, 2.0], [3.0, 4.0]], [1.0, -1.0])
    array([-1., -1.])
    """
    return np.sum(np.multiply(np.asarray(m, float), np.asarray(x, float)), axis=-1)


class LinearFit(NamedTuple):
    """Least-squares line ``y = intercept + slope x`` (the fields of
    :func:`scipy.stats.linregress`)."""

    slope: float
    intercept: float
    rvalue: float
    stderr: float
    intercept_stderr: float


def linear_fit(x, y) -> LinearFit:
    """Least-squares line through ``(x, y)`` from correctly rounded sums.

    The formulas of :func:`scipy.stats.linregress` (centred sums, standard errors of
    slope and intercept), each sum taken by ``math.fsum``.

    Parameters
    ----------
    x, y : array_like
        Finite samples of one length, at least 2 (3 for the standard errors), ``x``
        not all equal.

    Returns
    -------
    LinearFit

    Raises
    ------
    ValueError
        When the lengths differ, fewer than 2 points are given or ``x`` is constant.

    Examples
    --------
    >>> fit = linear_fit([1, 2, 3, 4], [19.55, 20.15, 20.75, 21.35])
    >>> round(fit.intercept, 9), round(fit.slope, 9), round(fit.rvalue, 9)
    (18.95, 0.6, 1.0)
    """
    x = np.asarray(x, float).ravel()
    y = np.asarray(y, float).ravel()
    n = len(x)
    if len(y) != n or n < 2:
        raise ValueError(f"x and y must have one length >= 2, got {len(x)} and {len(y)}")
    xm, ym = math.fsum(x.tolist()) / n, math.fsum(y.tolist()) / n
    dx, dy = x - xm, y - ym
    sxx, syy, sxy = dot(dx, dx), dot(dy, dy), dot(dx, dy)
    if sxx == 0.0:
        raise ValueError("x must not be constant (the slope is undefined)")
    slope = sxy / sxx
    r = 0.0 if syy == 0.0 else max(-1.0, min(1.0, sxy / math.sqrt(sxx * syy)))
    if n > 2:
        stderr = math.sqrt(max(0.0, (1.0 - r * r) * syy / sxx / (n - 2)))
        intercept_stderr = stderr * math.sqrt(sxx / n + xm * xm)
    else:
        stderr = intercept_stderr = 0.0
    return LinearFit(slope, ym - slope * xm, r, stderr, intercept_stderr)


def solve(a, b) -> np.ndarray:
    """``x`` with ``a x = b``, by Gaussian elimination with partial pivoting in Python floats.

    Parameters
    ----------
    a : array_like, shape (n, n)
        A non-singular matrix (small: n of a few).
    b : array_like, shape (n,)

    Returns
    -------
    numpy.ndarray, shape (n,)

    Raises
    ------
    ValueError
        When the shapes do not fit or ``a`` is singular.

    Examples
    --------
    >>> solve([[2.0, 1.0], [1.0, 3.0]], [3.0, 5.0])
    array([0.8, 1.4])
    """
    m = [[float(v) for v in row] for row in np.asarray(a, float)]
    rhs = [float(v) for v in np.asarray(b, float).ravel()]
    n = len(rhs)
    if len(m) != n or any(len(row) != n for row in m):
        raise ValueError(f"a must be square with as many rows as b has entries ({n})")
    for col in range(n):
        piv = max(range(col, n), key=lambda i: abs(m[i][col]))
        if m[piv][col] == 0.0:
            raise ValueError("a is singular")
        m[col], m[piv] = m[piv], m[col]
        rhs[col], rhs[piv] = rhs[piv], rhs[col]
        for i in range(col + 1, n):
            f = m[i][col] / m[col][col]
            for j in range(col, n):
                m[i][j] -= f * m[col][j]
            rhs[i] -= f * rhs[col]
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        x[i] = (rhs[i] - math.fsum(m[i][j] * x[j] for j in range(i + 1, n))) / m[i][i]
    return np.array(x)


def lstsq(basis, y) -> np.ndarray:
    """Least-squares coefficients of a few well-conditioned columns (normal equations).

    Parameters
    ----------
    basis : array_like, shape (N, n)
        The columns (n small, far from collinear: the normal equations square the
        condition number).
    y : array_like, shape (N,)

    Returns
    -------
    numpy.ndarray, shape (n,)

    Examples
    --------
    >>> t = np.arange(5.0)
    >>> lstsq(np.column_stack([np.ones(5), t]), 2.0 + 0.5 * t).round(12)
    array([2. , 0.5])
    """
    basis = np.asarray(basis, float)
    cols = basis.T
    gram = [[dot(ci, cj) for cj in cols] for ci in cols]
    return solve(gram, [dot(ci, y) for ci in cols])


def largest_eigenvalue(p):
    """The largest eigenvalue of a symmetric 2x2 matrix, or of each one of a stack (closed form).

    Parameters
    ----------
    p : array_like, shape (..., 2, 2)
        Symmetric; NaN entries give NaN.

    Returns
    -------
    float or numpy.ndarray
        One value per matrix (a float for one matrix).

    Raises
    ------
    ValueError
        When the last two axes are not 2 x 2.

    Examples
    --------
    >>> largest_eigenvalue([[2.0, 1.0], [1.0, 2.0]])
    3.0
    """
    p = np.asarray(p, float)
    if p.shape[-2:] != (2, 2):
        raise ValueError(f"p must be 2 x 2 (or a stack of them), got shape {p.shape}")
    tr = p[..., 0, 0] + p[..., 1, 1]
    det = p[..., 0, 0] * p[..., 1, 1] - p[..., 0, 1] * p[..., 1, 0]
    lam = tr / 2 + np.sqrt(np.maximum(tr * tr / 4 - det, 0.0))
    return float(lam) if lam.ndim == 0 else lam
