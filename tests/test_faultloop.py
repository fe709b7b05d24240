"""The compiled faulty/supervised cycle (molding.experiments.compiled) against the objects it replays."""

import math

import numpy as np
import pytest

from molding import experiments as E
from molding.algorithms.filters import butterworth, first_order_filter
from molding.algorithms.rst import RSTController, pi_design
from molding.algorithms.supervision import DETECTORS, MONITOR, Thresholds
from molding.experiments import compiled as FL
from molding.press.faults import (
    ConstantSetpoint,
    FaultyMachine,
    PlantChange,
    RateLimitedValve,
    SensorDrift,
    Spikes,
    StuckValve,
)
from molding.press.machine import InjectionMoldingMachine, load_machine_params
from molding.studies import reliability as R
from molding.studies import sweeps as studies

PARAMS = load_machine_params()
SETTINGS = E.table3_settings("CP-2")
#: Thresholds low enough that every response (virtual sensor, rollback, the records) occurs.
ALARMING = Thresholds(
    above_nozzle=0.3, stuck=2.0, relation=0.5, innovation=0.05, valve=20.0, excitation=8.0
)
FIELDS = ("t", "y", "u", "r", "v", "theta", "P", "active", "phase")


@pytest.fixture(scope="module")
def theta0():
    return E.default_theta0(0)


def _objects(faults, pole, cycle, theta0, thresholds):
    press = FaultyMachine(InjectionMoldingMachine(PARAMS, seed=0), faults)
    ctl = None if thresholds is None else R.supervisor("CP-2", pole, theta0, thresholds, 0)
    res = E.closed_loop_cycle(
        **SETTINGS, observer_pole=pole, seed=0, cycle=cycle, theta0=theta0, params=PARAMS,
        machine=press, duration=E.CLOSED_LOOP_DURATION, controller=ctl,
    )  # fmt: skip
    return res, ctl


def _compiled(faults, pole, cycle, theta0, thresholds, metrics=False):
    ctl = None if thresholds is None else R.supervisor("CP-2", pole, theta0, thresholds, 0)
    out = FL.run(
        faults, SETTINGS, pole, 0, cycle, theta0, PARAMS, E.CLOSED_LOOP_DURATION, ctl,
        metrics=metrics,
    )  # fmt: skip
    assert out is not None
    return out, ctl


def _same_result(a, b):
    """``b`` (compiled) equals ``a`` (the objects) bit for bit: arrays, record, metrics."""
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)
    for name, _ in a.record.COLUMNS:
        np.testing.assert_array_equal(getattr(b.record, name), getattr(a.record, name), name)
    assert b.n_skipped == a.n_skipped
    assert b.settings == a.settings
    assert b.metrics.keys() == a.metrics.keys()
    for key, val in a.metrics.items():
        assert val == b.metrics[key] or (np.isnan(val) and np.isnan(b.metrics[key])), key


def _assert_same(faults, pole, cycle, theta0, thresholds):
    a, sa = _objects(faults, pole, cycle, theta0, thresholds)
    b, sb = _compiled(list(faults), pole, cycle, theta0, thresholds, metrics=True)
    _same_result(a, b)
    if sa is None:
        return 0
    assert sb.mode == sa.mode
    assert set(sb.history) == set(sa.history)
    for key, col in sa.history.items():
        np.testing.assert_array_equal(sb.history[key], np.asarray(col), err_msg=key)
    assert len(sb.alarms) == len(sa.alarms)
    for x, y in zip(sa.alarms, sb.alarms, strict=True):
        assert list(x) == list(y)
        for key, val in x.items():
            assert val == y[key] or (math.isnan(val) and math.isnan(y[key])), key
    return len(sa.alarms)


@pytest.mark.parametrize("form", list(R.FORMS))
@pytest.mark.parametrize(
    "thresholds", [None, MONITOR, ALARMING], ids=["open", "monitor", "alarming"]
)
def test_every_scenario_is_bit_identical_to_the_objects(theta0, form, thresholds):
    pole = R.FORMS[form]
    n_alarms = sum(_assert_same(R.make_faults(s), pole, 0, theta0, thresholds) for s in R.SCENARIOS)
    if thresholds is ALARMING:  # the comparison covers the responses, not just quiet runs
        assert n_alarms > 10


def test_alarm_responses_are_exercised(theta0):
    _, sup = _compiled(R.make_faults("dropout"), None, 0, theta0, ALARMING)
    causes = {a["cause"] for a in sup.alarms}
    assert {"sensor", "relation"} <= causes
    assert "virtual sensor" in set(sup.history["mode"])
    _, sup = _compiled(R.make_faults("stuck_sensor"), None, 0, theta0, ALARMING)
    assert "stuck" in {a["detector"] for a in sup.alarms}  # rolled back over the stuck run
    _, sup = _compiled(R.make_faults("stuck_valve"), None, 0, theta0, ALARMING)
    assert "valve" in {a["cause"] for a in sup.alarms} and "virtual sensor" not in set(
        sup.history["mode"]
    )


def test_several_faults_in_order_on_each_channel(theta0):
    faults = [
        Spikes(2.0, 0.3, 0.8, 2.0),
        SensorDrift(0.5, 1.0, 1.0, 1.6),
        Spikes(1.0, 0.5, 1.2, 3.0),
        StuckValve(1.1, 1.3),
        RateLimitedValve(30.0, 0.02, 1.2),
        PlantChange(1.5, "viscosity", 1.0, 2.0),
        ConstantSetpoint(1.5, 1.8),
    ]
    for cycle in (0, 3):
        _assert_same(faults, R.FORMS["observer"], cycle, theta0, ALARMING)
        _assert_same(faults, None, cycle, theta0, None)


def test_fault_cycle_engines_agree(theta0):
    ref = R.fault_cycle("none", None, 0, 2, theta0)
    for scenario in ("drift", "gate_jump"):
        a = R.fault_cycle(scenario, None, 0, 2, theta0, reference=ref, thresholds=ALARMING)
        b = R.fault_cycle(
            scenario, None, 0, 2, theta0, reference=ref, thresholds=ALARMING, engine="python"
        )
        assert a.keys() == b.keys()
        for key in a:
            if isinstance(a[key], np.ndarray):
                np.testing.assert_array_equal(a[key], b[key], err_msg=key)
            elif isinstance(a[key], float) and math.isnan(a[key]):
                assert math.isnan(b[key]), key
            else:
                assert a[key] == b[key], key


@pytest.mark.parametrize("observer", [True, False], ids=["observer", "naive"])
def test_fixed_rst_controller_is_bit_identical(theta0, observer):
    d = pi_design(theta0[0], theta0[1], 0.02, 0.7)
    ao = [1.0, -R.FORMS["observer"]] if observer else None
    lo, hi = SETTINGS["u_min"], SETTINGS["u_max"]
    for faults in ([], R.make_faults("dropout"), R.make_faults("stuck_valve")):
        for cycle in (0, 5):
            ctl = RSTController(d["f"], d["g"], d["h"], lo, hi, observer=ao)
            a = E.closed_loop_cycle(
                **SETTINGS, seed=0, cycle=cycle, params=PARAMS, controller=ctl, theta0=[0.0, 1.0],
                machine=FaultyMachine(InjectionMoldingMachine(PARAMS, seed=0), faults),
            )  # fmt: skip
            ctl = RSTController(d["f"], d["g"], d["h"], lo, hi, observer=ao)
            b = FL.run(
                faults, SETTINGS, None, 0, cycle, None, PARAMS, E.CLOSED_LOOP_DURATION,
                controller=ctl, metrics=True,
            )  # fmt: skip
            _same_result(a, b)


@pytest.mark.parametrize("mode", ["loop", "estimator"])
@pytest.mark.parametrize("order", [1, 2])
def test_measurement_filter_is_bit_identical(theta0, mode, order):
    flt = first_order_filter(0.04, 0.02) if order == 1 else butterworth(2, 5.0, 0.02)
    opts = {"measurement_filter": flt, "filter_mode": mode}
    for faults in ([], R.make_faults("dropout")):
        for pole in R.FORMS.values():
            a = E.closed_loop_cycle(
                **SETTINGS, observer_pole=pole, seed=0, cycle=1, theta0=theta0, params=PARAMS,
                str_options=opts,
                machine=FaultyMachine(InjectionMoldingMachine(PARAMS, seed=0), faults),
            )  # fmt: skip
            b = FL.run(faults, SETTINGS, pole, 0, 1, theta0, PARAMS, E.CLOSED_LOOP_DURATION,
                       str_options=opts, metrics=True)  # fmt: skip
            _same_result(a, b)
    # any other option of the STR runs compiled too (the kernel runs the STR it builds)
    opts = {"b1_min": 1.0}
    a = E.closed_loop_cycle(**SETTINGS, seed=0, cycle=0, theta0=theta0, params=PARAMS,
                            str_options=opts, machine=InjectionMoldingMachine(PARAMS, seed=0))  # fmt: skip
    _same_result(a, FL.run([], SETTINGS, None, 0, 0, theta0, PARAMS, E.CLOSED_LOOP_DURATION,
                           str_options=opts, metrics=True))  # fmt: skip


def test_controller_campaign_runs_compiled(monkeypatch):
    calls = []
    real = FL.run

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    d = pi_design(-0.9, 0.05, 0.02, 0.7)

    def make():
        return RSTController(d["f"], d["g"], d["h"], 0.5, 90.0, observer=[1.0, -0.6])

    monkeypatch.setattr(FL, "run", counted)
    fast = studies.controller_campaign(3, make, progress=False)
    assert len(calls) == 3
    monkeypatch.setattr(FL, "run", lambda *args, **kwargs: None)  # the objects' path
    slow = studies.controller_campaign(3, make, progress=False)
    assert fast.keys() == slow.keys()
    for key in fast:
        np.testing.assert_array_equal(fast[key], slow[key], err_msg=key)


@pytest.mark.parametrize("safeguard", [k for k, o in R.SAFEGUARDS.items() if o])
def test_estimator_safeguards_are_bit_identical(theta0, safeguard):
    opts = R.SAFEGUARDS[safeguard]
    for faults, pole, thresholds in (
        (R.make_faults("spikes"), None, None),
        (R.make_faults("drift"), R.FORMS["observer"], ALARMING),
        ([], None, None),
    ):
        press = FaultyMachine(InjectionMoldingMachine(PARAMS, seed=0), faults)
        ctl = (
            None if thresholds is None else R.supervisor("CP-2", pole, theta0, thresholds, 0, opts)
        )
        a = E.closed_loop_cycle(
            **SETTINGS, observer_pole=pole, seed=0, cycle=2, theta0=theta0, params=PARAMS,
            machine=press, rls_options=opts, controller=ctl,
        )  # fmt: skip
        ctl = (
            None if thresholds is None else R.supervisor("CP-2", pole, theta0, thresholds, 0, opts)
        )
        b = FL.run(faults, SETTINGS, pole, 0, 2, theta0, PARAMS, E.CLOSED_LOOP_DURATION, ctl,
                   rls_options=opts, metrics=True)  # fmt: skip
        _same_result(a, b)


def test_unknown_faults_run_on_the_objects(theta0, monkeypatch):
    class Odd(Spikes):
        pass

    assert FL.run([Odd(1.0, 0.1)], SETTINGS, None, 0, 0, theta0, PARAMS, 1.0) is None
    assert FL.run([PlantChange(2.0), PlantChange(3.0, "gate")], SETTINGS, None, 0, 0, theta0,
                  PARAMS, 1.0) is None  # fmt: skip

    def refuse(*args, **kwargs):
        raise AssertionError("engine='python' must step the objects")

    monkeypatch.setattr(FL, "run", refuse)
    opts = R.SAFEGUARDS["eigenvalue ceiling/floor"]
    row = R.fault_cycle("spikes", None, 0, 0, theta0, rls_options=opts, engine="python")
    assert row["exception"] == "" and np.isfinite(row["rms_error"])


def test_a_supervisor_runs_its_own_str(theta0):
    """With a supervisor the kernel runs the supervisor's STR, as ``closed_loop_cycle`` with
    it as the controller does (whatever the other arguments say)."""
    for pole, other, th0 in ((None, 0.5, theta0), (0.5, None, theta0), (None, None, [-0.9, 0.1])):
        sup = R.supervisor("CP-2", other, th0, ALARMING, 0)
        a = E.closed_loop_cycle(**SETTINGS, observer_pole=pole, seed=0, cycle=0, theta0=theta0,
                                params=PARAMS, machine=InjectionMoldingMachine(PARAMS, seed=0),
                                controller=sup)  # fmt: skip
        alarms = list(sup.alarms)
        b = FL.run([], SETTINGS, pole, 0, 0, theta0, PARAMS, E.CLOSED_LOOP_DURATION, sup,
                   metrics=True)  # fmt: skip
        _same_result(a, b)
        assert [x["detector"] for x in sup.alarms] == [x["detector"] for x in alarms]
        assert (a.engine, b.engine) == ("objects", "compiled")


def test_engine_is_checked(theta0):
    with pytest.raises(ValueError, match="engine"):
        R.fault_cycle("none", None, 0, 0, theta0, engine="fortran")


def test_compiled_kernel_matches_its_python_source(theta0):
    if not hasattr(FL.fault_cycle, "py_func"):
        pytest.skip("numba is not in use")
    a, _ = _compiled(R.make_faults("stuck_sensor"), None, 0, theta0, ALARMING)
    orig = FL.fault_cycle
    FL.fault_cycle = orig.py_func
    try:
        b, _ = _compiled(R.make_faults("stuck_sensor"), None, 0, theta0, ALARMING)
    finally:
        FL.fault_cycle = orig
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)


def test_history_columns_are_the_detectors(theta0):
    _, sup = _compiled([], None, 0, theta0, MONITOR)
    assert list(sup.history)[4:] == list(DETECTORS)
    assert len(sup.history["t"]) == round(E.CLOSED_LOOP_DURATION / 0.02)
