"""The calibration targets, recomputed from data/machine_params.json on seeds 0-2."""

import copy

import numpy as np
import pytest

from molding.calibration import search as cal
from molding.press.machine import MachineParams, load_machine_params, typical_range


@pytest.fixture(scope="module")
def params():
    return load_machine_params()


@pytest.fixture(scope="module")
def report(params):
    return cal.evaluate(params)


def test_saved_residuals_match_recomputation(params, report):
    # every saved target to 1e-9: the press and the analysis (the compiled eq 33 fit and
    # slopes, tests/test_kernels.py) give the same numbers on every CPU
    saved = params.provenance["residuals"]
    assert set(saved["per_seed"]) == {"0", "1", "2"}
    pairs = list(zip(cal._leaves(saved), cal._leaves(report), strict=True))
    for (key, a), (key_b, b) in pairs:
        assert key == key_b
        np.testing.assert_allclose(b, a, rtol=1e-9, equal_nan=True, err_msg=key)
    assert {key for (key, _), _ in pairs} >= {"tau_p_s", "coefficient", "r2", "filling_samples"}
    assert params.provenance["requirements_met"] == cal.requirements_met(report)


def test_every_required_target_is_reported(params):
    met = params.provenance["requirements_met"]
    assert {k.split("_")[0] for k in met} == set("1234567")
    assert all(isinstance(v, bool) for v in met.values())


def test_parameters_at_bounds_are_reported(params):
    """A calibrated parameter pressed against its typical range is listed (README, notebook 03)."""
    assert params.provenance["parameters_at_bounds"] == cal.parameters_at_bounds(params)
    for name in cal.CALIBRATED:
        lo, hi = np.log10(typical_range(name))
        x = np.log10(getattr(params, name))
        near = min(x - lo, hi - x) <= 0.02 * (hi - lo)
        assert near == (name in params.provenance["parameters_at_bounds"]), name


def test_no_parameter_outside_its_typical_range(params, report):
    assert cal.implausible_parameters(params) == report["implausible_parameters"] == []


def test_requirements_detect_a_press_out_of_regime(params):
    """The checks can fail: with the widest valve, line and pump the press is far too fast."""
    fast = params.replace(
        valve_flow_coefficient=typical_range("valve_flow_coefficient")[1],
        line_conductance=typical_range("line_conductance")[1],
        pump_flow=typical_range("pump_flow")[1],
    )
    met = cal.requirements_met(cal.evaluate(fast, seeds=(0,)))
    assert not met["4_filling_record_100_samples"] or not met["6_slope_80pct_in_range"]


def test_implausible_parameter_is_named(params):
    lo, _ = typical_range("oil_volume")
    assert cal.implausible_parameters(params.replace(oil_volume=lo / 2)) == ["oil_volume"]


def test_refining_span_needs_a_start():
    with pytest.raises(ValueError, match="span"):
        cal.calibrate(span=0.2, log=None)


def test_targets_table_marks_what_is_not_met(params, report):
    table = cal.targets_markdown(report, params.provenance["parameters_at_bounds"])
    rows = [line for line in table.splitlines() if line[2:3].isdigit()]
    met = cal.requirements_met(report)
    flagged = sum(line.endswith("| **no** |") for line in rows)
    assert flagged == sum(not ok for ok in met.values())
    assert rows[-1].startswith("| 7 parameters at an end")
    assert (", ".join(params.provenance["parameters_at_bounds"]) or "none") in rows[-1]


def test_search_on_two_processes_finds_the_same_press():
    """The pool hands out one press at a time; the deferred search does not depend on it."""
    one, two = (cal.calibrate(maxiter=1, popsize=1, workers=n, log=None) for n in (1, 2))
    for p in (one, two):
        del p.provenance["seconds"]
    assert one.to_json() == two.to_json()
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        cal.calibrate(maxiter=1, popsize=1, workers=0, log=None)


def test_reevaluation_keeps_the_parameters_and_recomputes_the_report(params, report):
    old = copy.deepcopy(report)
    old["pooled"]["coefficient"] *= 1.5  # a report made on another integration
    stale = params.replace(provenance={**params.provenance, "residuals": old})
    again = cal.reevaluate(stale, note="test")
    assert again.provenance["residuals"] == report
    assert again.provenance["requirements_met"] == cal.requirements_met(report)
    done = again.provenance["reevaluated"]
    assert done["note"] == "test" and done["at"] == "coefficient"
    assert done["largest_relative_change"] == pytest.approx(1 / 3)
    for name in cal.CALIBRATED:
        assert getattr(again, name) == getattr(params, name)
    same = cal.reevaluate(params)
    assert same.provenance["reevaluated"]["largest_relative_change"] == 0.0
    with pytest.raises(ValueError, match="calibrated press"):
        cal.reevaluate(MachineParams())
