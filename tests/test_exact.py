"""molding.utils.exact: the BLAS-free small linear algebra, against numpy and scipy, and its
bits under another OpenBLAS kernel."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys

import numpy as np
import pytest
from scipy import stats

from molding.utils import exact


def _data(seed=3, n=40):
    rng = np.random.default_rng(seed)
    x = rng.uniform(1.0, 6.0, n)
    return x, 18.9 + 0.61 * x + 0.3 * rng.standard_normal(n)


def test_linear_fit_is_linregress():
    x, y = _data()
    ours, ref = exact.linear_fit(x, y), stats.linregress(x, y)
    for field, value in (("slope", ref.slope), ("intercept", ref.intercept),
                         ("rvalue", ref.rvalue), ("stderr", ref.stderr),
                         ("intercept_stderr", ref.intercept_stderr)):  # fmt: skip
        assert getattr(ours, field) == pytest.approx(value, rel=1e-12)


def test_linear_fit_refuses_what_has_no_line():
    with pytest.raises(ValueError, match="x must not be constant"):
        exact.linear_fit([2.0, 2.0, 2.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="one length >= 2"):
        exact.linear_fit([1.0, 2.0], [1.0])


def test_dot_is_correctly_rounded_and_rowdot_is_einsum():
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal(1000), rng.standard_normal(1000)
    assert exact.dot(a, b) == pytest.approx(float(a @ b), rel=1e-12)
    assert exact.dot([1e16, 1.0, -1e16], [1.0, 1.0, 1.0]) == 1.0
    m, t = rng.standard_normal((50, 3)), rng.standard_normal((50, 3))
    np.testing.assert_allclose(exact.rowdot(m, t), np.einsum("ij,ij->i", m, t), rtol=1e-13)
    np.testing.assert_allclose(exact.rowdot(m, t[0]), m @ t[0], rtol=1e-13)


def test_solve_and_lstsq_are_numpys():
    rng = np.random.default_rng(1)
    a, b = rng.standard_normal((4, 4)) + 4 * np.eye(4), rng.standard_normal(4)
    np.testing.assert_allclose(exact.solve(a, b), np.linalg.solve(a, b), rtol=1e-12)
    basis, y = rng.standard_normal((30, 2)), rng.standard_normal(30)
    np.testing.assert_allclose(
        exact.lstsq(basis, y), np.linalg.lstsq(basis, y, rcond=None)[0], rtol=1e-10
    )
    with pytest.raises(ValueError, match="singular"):
        exact.solve([[1.0, 2.0], [2.0, 4.0]], [1.0, 1.0])
    with pytest.raises(ValueError, match="square"):
        exact.solve([[1.0, 2.0]], [1.0])


def test_largest_eigenvalue_is_eigvalsh():
    rng = np.random.default_rng(2)
    q = rng.standard_normal((20, 2, 2))
    p = q @ np.swapaxes(q, 1, 2)
    np.testing.assert_allclose(
        exact.largest_eigenvalue(p), np.linalg.eigvalsh(p)[:, -1], rtol=1e-12
    )
    assert np.isnan(exact.largest_eigenvalue([[np.nan, 0.0], [0.0, 1.0]]))
    with pytest.raises(ValueError, match="2 x 2"):
        exact.largest_eigenvalue(np.eye(3))


_BITS = (
    "import json, numpy as np; from molding.utils import exact; "
    "rng = np.random.default_rng(3); x = rng.uniform(1, 6, 40); "
    "y = 18.9 + 0.61 * x + 0.3 * rng.standard_normal(40); m = rng.standard_normal((40, 4)); "
    "out = [*exact.linear_fit(x, y), exact.dot(x, y), *exact.rowdot(m, m[0]), "
    "*exact.solve(m[:4] + 4 * np.eye(4), y[:4]), *exact.lstsq(m[:, :2], y), "
    "float(np.polyfit(x, y, 1)[0]), float(np.sum(m @ m[0]))]; "
    "print(json.dumps([v.hex() for v in map(float, out)]))"
)


@pytest.mark.skipif(platform.machine().lower() not in ("x86_64", "amd64"),
                    reason="OPENBLAS_CORETYPE=Prescott is an x86-64 kernel")  # fmt: skip
def test_same_bits_under_the_oldest_openblas_kernel():
    def bits(kernel):
        env = {k: v for k, v in os.environ.items() if not k.startswith("OPENBLAS_")}
        env.update(kernel)
        out = subprocess.run([sys.executable, "-c", _BITS], env=env, capture_output=True,
                             text=True, check=True)  # fmt: skip
        return json.loads(out.stdout)

    default, oldest = bits({}), bits({"OPENBLAS_CORETYPE": "Prescott", "OPENBLAS_NUM_THREADS": "1"})
    n = len(default) - 2  # the last two go through BLAS: shown, not asserted
    assert default[:n] == oldest[:n]
