import control
import numpy as np
import pytest

from molding.algorithms import models


@pytest.mark.parametrize("gain,tau,dt", [(0.3, 0.1, 0.02), (2.0, 0.05, 0.04), (-1.0, 1.5, 0.02)])
def test_first_order_zoh_matches_control_sample_system(gain, tau, dt):
    a1, b1 = models.first_order_zoh(gain, tau, dt)
    sysd = control.sample_system(control.tf([gain], [tau, 1.0]), dt, method="zoh")
    a, b = models.tf_to_arx(sysd)
    np.testing.assert_allclose([a1, b1], [a[1], b[0]], rtol=1e-12)


def test_printed_eq11_differs_by_one_over_tau():
    a1, b1 = models.first_order_zoh(0.3, 0.1, 0.02)
    _, b1p = models.first_order_zoh_as_printed(0.3, 0.1, 0.02)
    assert b1 / (1 + a1) == pytest.approx(0.3)  # unit DC gain ratio
    assert b1p / (1 + a1) == pytest.approx(3.0)  # printed: K / tau


def test_cavity_pressure_tf_and_second_order_arx():
    sys = models.cavity_pressure_tf(0.3, 0.1, 0.05, tau_a=0.02)
    assert float(sys.dcgain()) == pytest.approx(0.3)
    np.testing.assert_allclose(sorted(np.real(sys.poles())), [-20.0, -10.0])
    a, b = models.tf_to_arx(models.discretize(sys, 0.02))
    assert a.shape == (3,) and b.shape == (2,)
    np.testing.assert_allclose(sorted(np.roots(a)), sorted(np.exp([-0.2, -0.4])), rtol=1e-10)
    assert b.sum() / a.sum() == pytest.approx(0.3)  # DC gain kept by ZOH


def test_simulate_arx_step_response_matches_control():
    sysd = models.discretize(models.cavity_pressure_tf(0.3, 0.1, 0.05), 0.02)
    a, b = models.tf_to_arx(sysd)
    u = np.full(60, 10.0)
    y = models.simulate_arx(a, b, u)
    _, y_ref = control.forced_response(sysd, U=u)
    np.testing.assert_allclose(y, y_ref, atol=1e-10)


def test_simulate_arx_initial_condition_and_noise():
    y = models.simulate_arx([1, -0.5], [1.0], np.zeros(3), y0=2.0)
    np.testing.assert_allclose(y, [1.0, 0.5, 0.25])
    e = np.array([0.1, 0.0, 0.0])
    y = models.simulate_arx([1, -0.5], [1.0], np.zeros(3), noise=e)
    np.testing.assert_allclose(y, [0.1, 0.05, 0.025])


@pytest.mark.parametrize(
    "call",
    [
        lambda: models.first_order_zoh(1.0, 0.0, 0.02),
        lambda: models.first_order_zoh(1.0, 0.1, -0.02),
        lambda: models.first_order_zoh(np.nan, 0.1, 0.02),
        lambda: models.cavity_pressure_tf(1.0, -0.1, 0.05),
        lambda: models.cavity_pressure_tf(1.0, 0.1, 0.05, tau_a=-1.0),
        lambda: models.discretize(models.cavity_pressure_tf(1.0, 0.1, 0.05), 0.0),
        lambda: models.tf_to_arx(models.cavity_pressure_tf(1.0, 0.1, 0.05)),
        lambda: models.simulate_arx([2.0, 0.5], [1.0], [1.0]),
        lambda: models.simulate_arx([1.0, 0.5], [1.0], [1.0, np.inf]),
        lambda: models.simulate_arx([1.0, 0.5], [1.0], [1.0, 2.0], noise=[0.0]),
    ],
)
def test_bad_input_raises_value_error(call):
    with pytest.raises(ValueError):
        call()


def test_discretize_accepts_an_unspecified_timebase():
    """python-control's transfer functions with dt=None are continuous for sample_system."""
    sys_none = control.TransferFunction([0.3], [0.1, 1.0], None)
    sys_zero = control.TransferFunction([0.3], [0.1, 1.0], 0)
    a, b = (models.discretize(s, 0.02) for s in (sys_none, sys_zero))
    assert a.dt == b.dt == 0.02
    np.testing.assert_array_equal(a.num[0][0], b.num[0][0])
    np.testing.assert_array_equal(a.den[0][0], b.den[0][0])
    with pytest.raises(ValueError, match="continuous-time"):
        models.discretize(control.TransferFunction([0.3], [1.0, -0.9], 0.02), 0.02)
