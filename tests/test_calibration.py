"""The calibration targets, recomputed from data/machine_params.json."""

import numpy as np
import pytest

from molding import calibration as cal
from molding.experiments import fit_peak_slope, static_open_loop
from molding.machine import load_machine_params
from molding.paths import DATA


@pytest.fixture(scope="module")
def static():
    assert (DATA / "machine_params.json").exists()
    return static_open_loop(cycles_per_opening=5, dt=0.04, seed=0, params=load_machine_params())


@pytest.fixture(scope="module")
def fit(static):
    return fit_peak_slope(static.slope, static.peak)


def test_eq34_coefficient(fit):
    assert abs(fit.coefficient - 0.6) <= 0.06


def test_eq34_intercept(fit):
    assert abs(fit.intercept - 18.95) <= 0.6


def test_eq34_r2(fit):
    assert fit.r2 >= 0.85


def test_slopes_reach_down_to_cp3(static):
    assert np.nanmin(static.slope) <= 1.74


def test_slopes_reach_up_to_cp4(static):
    assert np.nanmax(static.slope) >= 5.19
    assert np.nanmean(static.slope[static.opening == 80]) > 5.19


def test_every_cycle_fills_well_inside_injection_time(static):
    assert np.all(np.isfinite(static.fill_time))
    assert static.fill_time.max() <= 8.0


def test_saved_residuals_match_recomputation(static, fit):
    params = load_machine_params()
    saved = params.provenance["residuals"]
    assert saved["eq34_coefficient"] == pytest.approx(fit.coefficient, rel=1e-9)
    assert saved["eq34_intercept"] == pytest.approx(fit.intercept, rel=1e-9)
    assert saved["eq34_r2"] == pytest.approx(fit.r2, rel=1e-9)
    assert saved["slope_min_MPa_per_s"] == pytest.approx(np.nanmin(static.slope), rel=1e-9)
    assert saved["vn_first_order_075_MPa2"] == pytest.approx(cal.dynamic_vn(params), rel=1e-9)
    assert params.provenance["requirements_met"] == cal.requirements_met(saved)


def test_noise_is_realistic_when_physics_exceeds_vn_target():
    params = load_machine_params()
    saved = params.provenance["residuals"]
    if saved["vn_relative_error"] > 0.30:
        assert params.pressure_noise == cal.REALISTIC_NOISE
    else:
        assert abs(saved["vn_relative_error"]) <= 0.30


def test_no_calibrated_parameter_at_its_bound():
    params = load_machine_params()
    for name, (lo, hi) in cal.CALIBRATED.items():
        x = getattr(params, name)
        assert lo + 0.02 * (hi - lo) < x < hi - 0.02 * (hi - lo), name
    assert params.provenance["parameters_at_bounds"] == []
