import numpy as np
import pytest

from molding.algorithms import setpoint
from molding.paper import tables as paper


def test_filling_and_packing_setpoints():
    t = np.array([0.0, 1.0, 2.0])
    np.testing.assert_allclose(setpoint.filling_setpoint(t, 1.0, 3.1), [1.0, 4.1, 7.2])
    p = setpoint.packing_setpoint(np.array([0.0, 0.16, 10.0]), 5.0, 20.0, 0.16)
    np.testing.assert_allclose(p, [5.0, 5.0 + 15.0 * (1 - np.exp(-1)), 20.0])


def test_eq34_round_trip_and_table3_slopes():
    slopes = paper.table3_experiments()["slope_MPa_per_s"]
    peaks = setpoint.peak_for_slope(slopes)
    np.testing.assert_allclose(setpoint.slope_for_peak(peaks), slopes)
    assert setpoint.peak_for_slope(3.1) == pytest.approx(20.81)


def test_one_sample_paths_equal_the_array_paths():
    """The control loop's scalar shortcuts give the array results bit for bit."""
    from molding.algorithms.controllers import saturate

    t = np.array([0.0, 0.7, 1.5, 1.5000001, 3.0])
    ramp = setpoint.cavity_setpoint(t, 0.5, 3.1, 1.5, 21.0, 0.16)
    one = [setpoint.cavity_setpoint(float(x), 0.5, 3.1, 1.5, 21.0, 0.16) for x in t]
    assert all(type(x) is float for x in one)
    np.testing.assert_array_equal(one, ramp)
    v = np.array([-3.0, 0.5, 42.0, 90.0, 120.0])
    np.testing.assert_array_equal(
        [saturate(float(x), 0.5, 90.0) for x in v], saturate(v, 0.5, 90.0)
    )
    for bad in (np.nan, np.inf):
        with pytest.raises(ValueError, match="v must be finite"):
            saturate(bad, 0.5, 90.0)
        with pytest.raises(ValueError, match="t must be finite"):
            setpoint.cavity_setpoint(bad, 0.5, 3.1, 1.5, 21.0, 0.16)


def test_setpoints_equal_the_compiled_loops_bit_for_bit():
    """Scalar and array set-points are the compiled loops' (the C library's exp, not numpy's,
    which rounds differently on AVX-512 CPUs), so the objects and the kernels agree there."""
    from molding.algorithms import kernels as SK

    rng = np.random.default_rng(3)
    t = rng.uniform(0.0, 4.0, 2000)
    tau_p = rng.uniform(0.02, 0.3, 2000)
    ours = [
        setpoint.cavity_setpoint(float(a), 0.5, 3.1, 1.5, 21.0, float(b))
        for a, b in zip(t, tau_p, strict=True)
    ]
    kernel = [SK.setpoint(a, 0.5, 3.1, 1.5, 21.0, b) for a, b in zip(t, tau_p, strict=True)]
    assert ours == kernel
    np.testing.assert_array_equal(
        setpoint.cavity_setpoint(t, 0.5, 3.1, 1.5, 21.0, 0.16),
        [SK.setpoint(a, 0.5, 3.1, 1.5, 21.0, 0.16) for a in t],
    )


def test_cavity_setpoint_is_continuous_at_switch_over():
    t_f = 1.5
    eps = 1e-9
    before, after = setpoint.cavity_setpoint([t_f - eps, t_f + eps], 0.5, 3.1, t_f, 21.0, 0.16)
    assert after == pytest.approx(before, abs=1e-6)
    assert setpoint.cavity_setpoint(100.0, 0.5, 3.1, t_f, 21.0, 0.16) == pytest.approx(21.0)


def test_paper_tables_as_printed():
    t4 = paper.table4()
    assert len(t4["vn_MPa2"]) == 8
    assert t4["fpe_MPa2"][6] == 2.4002  # printed, inconsistent with eq 35 (see errata)
    assert paper.constant("eq34_intercept") == 18.95
    assert paper.constant("eq34_coefficient") == 0.6
    assert paper.constant("t1") == 0.7
    assert paper.table1()["sampling_interval"] == (0.02, "s")
    assert list(paper.table2_staircase()["u_percent"]) == [10, 20, 40, 60]
    cp = paper.table3_experiments()
    assert list(cp["experiment"]) == ["CP-1", "CP-2", "CP-3", "CP-4"]
    assert paper.table3()["observer_time_constant"] == (0.04, "s")


@pytest.mark.parametrize(
    "call",
    [
        lambda: setpoint.packing_setpoint(0.1, 1.0, 2.0, 0.0),
        lambda: setpoint.filling_setpoint(np.nan, 1.0, 2.0),
        lambda: setpoint.filling_setpoint(0.0, 1.0, np.inf),
        lambda: setpoint.slope_for_peak(20.0, coefficient=0.0),
        lambda: setpoint.slope_for_peak(np.nan),
        lambda: setpoint.cavity_setpoint(0.0, 0.0, 1.0, -1.0, 20.0, 0.1),
        lambda: paper.constant("no-such-constant"),
    ],
)
def test_bad_input_raises_value_error(call):
    with pytest.raises(ValueError):
        call()
