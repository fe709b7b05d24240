"""identify_arx against two other RLS implementations and the exact solution of eq (18)."""

import sys
from pathlib import Path

import numpy as np
import pytest

from molding import experiments as ex
from molding.algorithms.estimation import identify_arx

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import peers  # noqa: E402


@pytest.fixture(scope="module")
def data():
    return peers.rls_data()


def test_sysidentpy_agrees_on_a_well_conditioned_record(data):
    """1e5 samples of a second-order plant: theta0 = 0, P0 = I/delta with delta = 1e-4."""
    y, u = data
    ours = identify_arx(y, u, 2, 2, forgetting=0.99, p0=1e4, trace_max=np.inf).theta
    theirs = peers.sysidentpy_arx(y, u, 2, 2, 0.99, 1e4)
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-10)
    np.testing.assert_allclose(ours, [-1.5, 0.6, 0.05, 0.02], atol=0.05)


def test_padasip_agrees_on_a_well_conditioned_record(data):
    y, u = data
    ours = identify_arx(y, u, 2, 2, forgetting=0.99, p0=1e4).theta
    np.testing.assert_allclose(ours, peers.padasip_arx(y, u, 2, 2, 0.99, 1e4), rtol=0, atol=1e-8)


@pytest.fixture(scope="module")
def table1_filling():
    rec = ex.dynamic_open_loop(seed=0, cycle=0)
    sel = rec.mask("filling")
    return rec.p[sel], rec.u[sel]


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("lam", [0.75, 0.90, 0.95, 0.99])
def test_exact_weighted_least_squares_on_the_table1_record(table1_filling, order, lam):
    """On the short Table 1 filling record (about 25 samples, P0 = 1e4 I), identify_arx
    (trace ceiling off) returns the exact minimiser of eq (18) with its P0 prior,
    computed in 60-digit arithmetic."""
    y, u = table1_filling
    exact = peers.exact_arx(y, u, order, order, lam, 1e4)
    ours = identify_arx(y, u, order, order, forgetting=lam, p0=1e4, trace_max=np.inf).theta
    assert np.max(np.abs(ours - exact)) <= 1e-8 * max(1.0, np.max(np.abs(exact)))
