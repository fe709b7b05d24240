"""The calibration targets of the machine issue, recomputed from data/machine_params.json."""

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


def test_eq34_reproduced_by_calibrated_press(static):
    fit = fit_peak_slope(static.slope, static.peak)
    assert abs(fit.coefficient - 0.6) <= 0.06
    assert abs(fit.intercept - 18.95) <= 0.6
    assert fit.r2 >= 0.85


def test_slopes_cover_cp_setpoints(static):
    assert np.nanmin(static.slope) <= 1.74
    assert np.nanmax(static.slope) >= 5.19


def test_every_cycle_fills_well_inside_injection_time(static):
    assert np.all(np.isfinite(static.fill_time))
    assert static.fill_time.max() <= 8.0


def test_saved_residuals_match_recomputation(static):
    params = load_machine_params()
    saved = params.provenance["residuals"]
    fit = fit_peak_slope(static.slope, static.peak)
    assert saved["eq34_coefficient"] == pytest.approx(fit.coefficient, rel=1e-9)
    assert saved["eq34_intercept"] == pytest.approx(fit.intercept, rel=1e-9)
    assert saved["vn_first_order_075_MPa2"] == pytest.approx(cal.dynamic_vn(params), rel=1e-9)
    assert abs(saved["vn_relative_error"]) <= 0.30
