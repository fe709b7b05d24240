"""Reference estimators that :func:`molding.algorithms.estimation.identify_arx` is measured against.

Used by ``make bench`` and by ``tests/test_peers.py``; the package never
imports them (padasip, sysidentpy and mpmath are bench/test extras).

* :func:`padasip_arx`: padasip's ``FilterRLS``;
* :func:`sysidentpy_arx`: sysidentpy's ``RecursiveLeastSquares`` (theta0 = 0,
  P0 = I/delta; its loop starts at the third row, so two unused rows are put
  in front);
* :func:`exact_arx`: the exact minimiser of eq (18) with the prior of P0,
  ``(lambda^N P0^-1 + sum lambda^(N-i) phi phi^T)^-1 sum lambda^(N-i) phi y``,
  in mpmath at 60 significant digits: what any RLS started at theta0 = 0,
  P0 = p0 I should return.
"""

from __future__ import annotations

import numpy as np

from molding.algorithms.estimation import _regressor_matrix
from molding.algorithms.models import simulate_arx


def rls_data(n=100_000, seed=0):
    """A second-order ARX plant driven by a random opening (%), with noise (MPa)."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(0.0, 70.0, n)
    y = simulate_arx([1.0, -1.5, 0.6], [0.05, 0.02], u)
    return y + 0.05 * rng.standard_normal(n), u


def padasip_arx(y, u, na, nb, lam, p0):
    import padasip as pa

    phi, target = _regressor_matrix(y, u, na, nb)
    f = pa.filters.FilterRLS(na + nb, mu=lam, eps=1.0 / p0, w="zeros")
    f.run(target, phi)
    return f.w


def sysidentpy_arx(y, u, na, nb, lam, p0):
    from sysidentpy.parameter_estimation import RecursiveLeastSquares

    phi, target = _regressor_matrix(y, u, na, nb)
    psi = np.vstack([np.zeros((2, phi.shape[1])), phi])
    yy = np.concatenate([[0.0, 0.0], target]).reshape(-1, 1)
    return RecursiveLeastSquares(delta=1.0 / p0, lam=lam).optimize(psi, yy).ravel()


def exact_arx(y, u, na, nb, lam, p0, digits=60):
    import mpmath

    phi, target = _regressor_matrix(y, u, na, nb)
    n, big_n = phi.shape[1], len(target)
    with mpmath.workdps(digits):
        lam = mpmath.mpf(lam)
        a = mpmath.eye(n) * (lam**big_n / mpmath.mpf(p0))
        b = mpmath.zeros(n, 1)
        for i in range(big_n):
            w = lam ** (big_n - 1 - i)
            row = [mpmath.mpf(float(x)) for x in phi[i]]
            for r in range(n):
                b[r] += w * row[r] * mpmath.mpf(float(target[i]))
                for c in range(n):
                    a[r, c] += w * row[r] * row[c]
        theta = mpmath.lu_solve(a, b)
        return np.array([float(theta[r]) for r in range(n)])
