"""The supervisor's detectors do what they promise, its responses act, and it recovers."""

import math

import numpy as np
import pytest

from molding.algorithms import supervision as S
from molding.algorithms.controllers import SelfTuningRegulator
from molding.studies import reliability as rl

DT = 0.02


def make(thresholds=None, p0=1e-6, **options):
    """A supervised STR whose estimate barely moves on the synthetic records (p0 tiny),
    so that its command follows the reading smoothly."""
    if thresholds is None:
        thresholds = S.Thresholds(relation=0.6, stuck=2.5, excitation=3.0, above_nozzle=0.0)
    ctl = SelfTuningRegulator(0.95, 0.7, 0.5, 90.0, theta0=[-0.9, 0.05], p0=p0)
    return S.Supervisor(ctl, thresholds, settle=0, **options)


def feed(sup, samples, start=0):
    """Run ``(r, y, p_n)`` samples through the supervisor while filling, closed loop;
    return the openings."""
    out = []
    for k, (r, y, p_n) in enumerate(samples, start):
        sup.observe(k * DT, p_n, filling=True)
        out.append(sup.step(r, y))
    return out


def ramp(n, y0=4.0, slope=0.06, drop=8.0, noise=0.0, seed=0):
    """A healthy filling ramp: set-point = reading, nozzle = reading + drop."""
    rng = np.random.default_rng(seed)
    y = y0 + slope * np.arange(n) + noise * rng.standard_normal(n)
    return [(yk + 0.05, yk, yk + drop) for yk in y]


def test_thresholds_and_supervisor_reject_bad_parameters():
    with pytest.raises(ValueError, match="relation"):
        S.Thresholds(relation=-1.0)
    with pytest.raises(ValueError, match="valve"):
        S.Thresholds(valve=math.nan)
    ctl = SelfTuningRegulator(0.95, 0.7, 0.5, 90.0, theta0=[-0.9, 0.05])
    for name, value in [
        ("window", 1),
        ("chi2_window", 0),
        ("clear_samples", 0),
        ("max_virtual", 0),
        ("nozzle_move", 0.0),
        ("nozzle_steady", -1.0),
        ("valve_steady", 0.0),
        ("valve_jump", 0.0),
    ]:
        with pytest.raises(ValueError, match=name):
            S.Supervisor(ctl, **{name: value})
    with pytest.raises(TypeError, match="thresholds"):
        S.Supervisor(ctl, {"relation": 1.0})
    with pytest.raises(TypeError, match="controller"):
        S.Supervisor(object())


def test_threshold_rule_is_margin_times_the_largest_supervised_peak():
    h1 = {name: [0.0, 0.2, 9.0] for name in S.DETECTORS}
    h1["supervised"] = [True, True, False]  # the 9.0 is outside supervision: ignored
    h2 = {name: [0.4, math.nan, 0.1] for name in S.DETECTORS}  # NaN: no evidence
    h2["supervised"] = [True, True, True]
    thr = S.thresholds_from_statistics([h1, h2])
    assert thr.relation == pytest.approx(S.MARGIN * 0.4)
    assert thr.dropout == 0.5  # fixed: a missing reading is never plausible
    with pytest.raises(ValueError, match="margin"):
        S.thresholds_from_statistics([h1], margin=0.9)
    with pytest.raises(ValueError, match="history"):
        S.thresholds_from_statistics([])


def test_a_healthy_ramp_raises_nothing_and_changes_nothing():
    samples = ramp(60, noise=0.02)
    sup = make()
    u_sup = feed(sup, samples)
    bare = SelfTuningRegulator(0.95, 0.7, 0.5, 90.0, theta0=[-0.9, 0.05], p0=1e-6)
    u_bare = [bare.step(r, y) for r, y, _ in samples]
    assert sup.alarms == [] and sup.mode == "normal"
    assert u_sup == u_bare  # bit-identical: supervision is invisible without an alarm


def test_relation_flags_an_offset_at_its_onset_and_leaves_the_loop_alone():
    """A departure from the relation is recorded, not acted on: a drifting reading and a
    changed melt path look alike."""
    samples = ramp(40)
    samples[25:] = [(r, y + 1.0, p_n) for r, y, p_n in samples[25:]]  # +1 MPa offset
    sup = make()
    u_sup = feed(sup, samples)
    first = sup.alarms[0]
    assert first["detector"] == "relation" and first["cause"] == "relation"
    assert first["k"] == 26  # the sample of the onset (k counts from 1)
    assert sup.mode == "normal" and sup.history["y_used"][-1] == samples[-1][1]
    bare = SelfTuningRegulator(0.95, 0.7, 0.5, 90.0, theta0=[-0.9, 0.05], p0=1e-6)
    assert u_sup == [bare.step(r, y) for r, y, _ in samples]  # bit-identical


def test_relation_is_not_evaluated_while_the_nozzle_swings():
    samples = ramp(30)
    samples[20:24] = [
        (r, y, p_n + (3.0 if k % 2 else -3.0)) for k, (r, y, p_n) in enumerate(samples[20:24])
    ]
    sup = make()
    feed(sup, samples)
    rel = np.array(sup.history["relation"])
    assert np.isnan(rel[20:24]).all()
    assert not [a for a in sup.alarms if a["detector"] == "relation"]


def test_stuck_reading_needs_the_nozzle_to_move():
    moving = ramp(30, slope=0.07)
    moving[15:] = [(r, moving[14][1], p_n) for r, _, p_n in moving[15:]]  # frozen reading
    sup = make()
    feed(sup, moving)
    stuck = [a for a in sup.alarms if a["detector"] == "stuck"]
    # the reading of sample 15 and five repeats: the nozzle has moved 5 x 0.07 >= 0.3 MPa
    assert stuck and stuck[0]["k"] == 15 + 5
    still = [(4.05, 4.0, 12.0)] * 30  # reading and nozzle both still: no evidence
    sup = make()
    feed(sup, still)
    assert not [a for a in sup.alarms if a["detector"] == "stuck"]


def test_a_stuck_reading_rolls_estimation_back_over_its_run_and_freezes_it():
    moving = ramp(30, slope=0.07)
    moving[15:] = [(r, moving[14][1], p_n) for r, _, p_n in moving[15:]]  # frozen reading
    sup = make(p0=1.0)  # an estimate that moves
    thetas = []
    for k, (r, y, p_n) in enumerate(moving):
        sup.observe(k * DT, p_n, filling=True)
        sup.step(r, y)
        thetas.append(sup.theta)
    stuck = next(a for a in sup.alarms if a["detector"] == "stuck")
    onset, run = stuck["k"], stuck["evidence"]  # k counts from 1; the run of repeats
    assert sup.history["mode"][onset - 1] == "virtual sensor"
    # the estimate of the onset is the one from before the run of repeats was learnt ...
    np.testing.assert_array_equal(thetas[onset - 1], thetas[onset - 1 - int(run)])
    np.testing.assert_array_equal(thetas[-1], thetas[onset - 1])  # ... and it stays frozen


def test_no_virtual_reading_for_a_wrong_signed_model():
    """With b1 at or below its floor the STR cannot close the loop on a virtual reading: the
    missing reading is passed on, and the STR holds its output."""
    samples = ramp(30)
    samples[20] = (samples[20][0], math.nan, samples[20][2])
    ctl = SelfTuningRegulator(0.95, 0.7, 0.5, 90.0, theta0=[-0.9, -0.05], p0=1e-6)
    sup = S.Supervisor(ctl, S.Thresholds(relation=0.6), settle=0)
    u = feed(sup, samples)
    assert sup.alarms[0]["detector"] == "dropout" and sup.alarms[0]["cause"] == "sensor"
    assert math.isnan(sup.history["y_used"][20]) and u[20] == u[19]


def test_dropout_and_above_nozzle_are_sensor_alarms():
    samples = ramp(30)
    samples[20] = (samples[20][0], math.nan, samples[20][2])
    samples[25] = (samples[25][0], samples[25][2] + 1.0, samples[25][2])  # above the nozzle
    sup = make()
    feed(sup, samples)
    kinds = {a["detector"]: a["cause"] for a in sup.alarms}
    assert kinds["dropout"] == "sensor" and kinds["above_nozzle"] == "sensor"
    assert math.isfinite(sup.history["y_used"][20])  # the STR got the virtual reading


def test_a_valve_alarm_is_recorded_and_estimation_goes_on():
    samples = ramp(40)
    sup = make(S.MONITOR, p0=1.0)  # an estimate that moves
    thetas = []
    for k, (r, y, p_n) in enumerate(samples[:30]):
        sup.observe(k * DT, p_n, True)
        sup.step(r, y)
        thetas.append(sup.theta)
    sup.thresholds = S.Thresholds(valve=30.0)
    r, y, p_n = samples[29]
    for k in range(30, 36):  # the set-point swings, the command with it; the nozzle stays put
        sup.observe(k * DT, p_n, True)
        sup.step(r + (20.0 if k % 2 else -20.0), y + 0.01 * k)
        thetas.append(sup.theta)
    valve = [a for a in sup.alarms if a["detector"] == "valve"]
    assert valve and valve[0]["cause"] == "valve" and sup.mode == "normal"
    assert not np.array_equal(thetas[-1], thetas[valve[0]["k"] - 1])  # still adapting


def test_alarm_clears_after_clear_samples_and_the_str_resumes():
    samples = ramp(60)
    samples[25:35] = [(r, y + 20.0, p_n) for r, y, p_n in samples[25:35]]  # above the nozzle
    sup = make()
    feed(sup, samples)
    above = next(a for a in sup.alarms if a["detector"] == "above_nozzle")
    assert above["t"] == pytest.approx(25 * DT) and above["cause"] == "sensor"
    assert sup.history["mode"][30] == "virtual sensor"
    assert above["cleared"] == pytest.approx((35 + sup.clear_samples - 1) * DT)
    assert sup.mode == "normal" and sup.history["mode"][-1] == "normal"
    assert sup.history["y_used"][-1] == samples[-1][1]  # the real reading again


def test_a_lasting_sensor_alarm_gives_the_reading_back():
    samples = ramp(100)
    samples[20:] = [(r, math.nan, p_n) for r, _, p_n in samples[20:]]  # a dead channel
    sup = make(max_virtual=30)
    feed(sup, samples)
    drop = next(a for a in sup.alarms if a["detector"] == "dropout")
    assert drop["cause"] == "stale relation"
    assert sup.history["mode"][20 + 29] == "virtual sensor"
    assert sup.history["mode"][-1] == "normal" and math.isnan(sup.history["y_used"][-1])


def test_a_frozen_setpoint_is_an_alarm_that_does_not_freeze_estimation():
    samples = [(5.0, y, p_n) for _, y, p_n in ramp(30)]
    sup = make()
    feed(sup, samples)
    ex = next(a for a in sup.alarms if a["detector"] == "excitation")
    assert ex["cause"] == "set-point" and sup.mode == "normal"


def test_innovation_flags_a_spike():
    samples = ramp(40)
    samples[30] = (samples[30][0], samples[30][1] + 5.0, samples[30][2])
    sup = make(S.Thresholds(innovation=0.5))
    feed(sup, samples)
    inn = [a for a in sup.alarms if a["detector"] == "innovation"]
    assert inn and inn[0]["k"] == 31 and inn[0]["cause"] == "plant"


def test_nothing_is_supervised_outside_the_closed_loop_fill():
    sup = make()
    for k in range(20):
        sup.observe(k * DT, 12.0, filling=False)  # packing
        sup.step(4.0, math.nan if k == 10 else 4.0)
    for k in range(20):
        sup.observe(k * DT, 12.0, filling=True)
        sup.step(4.0, 4.0, u_manual=10.0)  # open loop before take-over
    assert sup.alarms == [] and not any(sup.history["supervised"])


def test_supervised_closed_loop_on_the_press():
    """With thresholds learnt on fault-free cycles, a frozen sensor is caught within a
    few samples and costs far less than unsupervised (4 cycles here; the notebook
    runs >= 50)."""
    thr = rl.train_thresholds(50, workers=2)
    assert set(thr) == set(rl.FORMS)
    rows_u, _ = rl.fault_table(4, scenarios=["none", "stuck_sensor"], workers=2)
    rows_s, per_cycle = rl.fault_table(
        4, scenarios=["none", "stuck_sensor"], workers=2, thresholds=thr
    )
    table = {(r["scenario"], r["form"]): r for r in rl.supervision_table(rows_u, rows_s)}
    for form in rl.FORMS:
        stuck = table[("stuck_sensor", form)]
        assert stuck["missed"] == 0 and stuck["delay_median_samples"] <= 5
        assert stuck["rms_ratio_supervised"] < 0.5 * stuck["rms_ratio_unsupervised"]
        assert stuck["exceptions"] == stuck["u_out_of_bounds"] == stuck["nonfinite"] == 0
    records = rl.alarm_records(per_cycle)
    assert records and {"scenario", "form", "cycle", "t", "detector", "cause"} <= set(records[0])


def test_monitor_mode_is_invisible_on_the_press():
    from molding.experiments import closed_loop_cycle, table3_settings

    plain = closed_loop_cycle(**table3_settings("CP-2"), seed=0, cycle=3)
    ctl = rl.supervisor("CP-2", thresholds=S.MONITOR)
    sup = closed_loop_cycle(**table3_settings("CP-2"), seed=0, cycle=3, controller=ctl)
    np.testing.assert_array_equal(plain.u, sup.u)
    assert ctl.alarms == [] and any(ctl.history["supervised"])


def test_false_alarm_study_counts_and_compares():
    thr = rl.train_thresholds(10, workers=2)
    rows = rl.false_alarm_study(4, thr, workers=2)
    assert [r["form"] for r in rows] == list(rl.FORMS)
    for r in rows:
        assert r["cycles"] == 4 and 0 <= r["cycles_with_alarm"] <= 4
        if r["cycles_with_alarm"] == 0:  # no alarm: the supervised run is the plain one
            assert abs(r["rms_difference_MPa"]) < 1e-9


def test_supervised_table_does_not_depend_on_workers_and_renders():
    thr = {form: S.Thresholds(relation=0.8, stuck=2.5) for form in rl.FORMS}
    a, pa = rl.fault_table(1, scenarios=["none", "drift"], workers=1, thresholds=thr)
    b, pb = rl.fault_table(1, scenarios=["none", "drift"], workers=2, thresholds=thr)
    assert a == b and rl.alarm_records(pa) == rl.alarm_records(pb)
    u, _ = rl.fault_table(1, scenarios=["none", "drift"], workers=1)
    table = rl.supervision_table(u, a)
    md = rl.supervision_markdown(table, [], held_out=table, held_out_seed=1)
    assert md.count("| drift |") == 2 and "seed 1" in md
    drift = next(r for r in table if r["scenario"] == "drift" and r["form"] == "plain")
    assert f"{drift['rms_ratio_supervised']:.2f}" in md


def _row(scenario, form, unsup, sup, within, detected=5, missed=0):
    return {"scenario": scenario, "form": form, "rms_ratio_unsupervised": unsup,
            "rms_ratio_supervised": sup, "within_bound": within, "detected": detected,
            "missed": missed}  # fmt: skip


def test_supervision_reading_reports_every_row_it_counts():
    table = [_row("none", f, 1.0, 1.0, True) for f in rl.FORMS]
    for s in (*rl.SENSOR_SCENARIOS, "lost_excitation", "slow_valve"):
        for f in rl.FORMS:
            table.append(_row(s, f, 2.0, 4.0 if (s, f) == ("drift", "plain") else 1.5,
                              (s, f) != ("drift", "plain"), missed=9 if s == "slow_valve" else 0))  # fmt: skip
    text = rl.supervision_reading(table)
    assert "11 of the 12 faulty rows stay within 3×" in text
    assert "beyond it: drift (plain, 4.00×)" in text
    assert "costs more than it saves in: drift (plain, 2.00× → 4.00×)" in text
    assert "Mostly undetected: slow valve. They leave the reading consistent" in text
    assert "ramp resumes with a step of 3.1 MPa" in text  # CP-2's 3.1 MPa/s over 1 s
    budget = [{"form": f, "as_designed_ratio": 2.5, "share_after_step": 0.95} for f in rl.FORMS]
    text = rl.supervision_reading(table, step_budget=budget)
    assert "that step alone makes 2.50× / 2.50× the fault-free error, and 95 % / 95 %" in text


def test_setpoint_step_budget_is_the_designed_response_to_the_step():
    from molding.experiments import T1

    (row, _) = rl.setpoint_step_budget([("reference", None, 0)], 1)
    assert row["press"] == "reference" and row["form"] == "plain" and row["cycles"] == 1
    assert row["step_MPa"] == pytest.approx(3.1)  # CP-2's 3.1 MPa/s over the 1 s freeze
    ff = rl.fault_cycle("none", None, 0, 0)
    run = rl.fault_cycle("lost_excitation", None, 0, 0)
    t_step = rl.scenario_span("lost_excitation")[1]
    after = int(np.count_nonzero(run["fill"] & (run["t"] >= t_step - 1e-9)))
    tail = sum((3.1 * T1**k) ** 2 for k in range(after))  # the error s t1^k, sample by sample
    designed = np.sqrt(ff["rms_error"] ** 2 + tail / np.count_nonzero(run["fill"]))
    assert row["as_designed_ratio"] == pytest.approx(designed / ff["rms_error"], rel=1e-9)
    assert row["rms_ratio_unsupervised"] == pytest.approx(run["rms_error"] / ff["rms_error"])
    assert 0.5 < row["share_after_step"] <= 1.0
    md = rl.setpoint_step_markdown([row])
    assert "| plain | 3.1 |" in md and "| – |" in md
    with pytest.raises(ValueError, match="n_cycles"):
        rl.setpoint_step_budget([("reference", None, 0)], 0)


def test_drift_onsets_split_cycles_by_an_early_relation_alarm():
    start, _ = rl.scenario_span("drift")
    alarm = {"detector": "relation", "t": start + 0.02}
    per_cycle = [
        {"scenario": "drift", "form": "plain", "cycle": c, "rms_error": 2.0 * (c + 1),
         "rms_reference": 1.0, "alarms": [alarm] if c < 2 else [{**alarm, "t": start + 0.1}]}
        for c in range(3)
    ]  # fmt: skip
    onsets = rl.drift_onsets(per_cycle)
    assert onsets["plain"] == ([2.0, 4.0], [6.0]) and onsets["observer"] == ([], [])
    text = rl.drift_reading({"plain": onsets["plain"]})
    assert "plain: 2 of 3 cycles flag the drift" in text and "(6.00×)" in text
    assert "leaves the loop to the reading" in text


def test_false_alarm_verdict_holds_the_budget():
    rows = [{"form": "plain", "cycles": 1000, "alarm_rate": 0.012, "rms_difference_MPa": 0.001,
             "rms_sd_MPa": 0.01},
            {"form": "observer", "cycles": 1000, "alarm_rate": 0.004, "rms_difference_MPa": 0.0,
             "rms_sd_MPa": 0.01}]  # fmt: skip
    ok_rate, ok_cost, text = rl.false_alarm_verdict(rows)
    assert not ok_rate and ok_cost and "**over the budget of 1 % per cycle**" in text
    ok_rate, _, text = rl.false_alarm_verdict(rows, budget=0.02)
    assert ok_rate and "within the budget of 2 % per cycle" in text
    assert rl.FALSE_ALARM_BUDGET == 0.01


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "python"])
def test_window_median_is_numpys(compiled):
    """The supervisor's in-place median sorts as numpy.sort does (NaN last), on every length."""
    median = S._median if compiled else S._median.py_func
    rng = np.random.default_rng(3)
    for n in range(1, 40):
        for _ in range(5):
            buf = rng.normal(size=n) * 10.0 ** rng.integers(-3, 4)
            buf[rng.random(n) < 0.1] = np.nan
            buf[rng.random(n) < 0.1] = 0.0
            w = np.sort(buf)
            want = w[n // 2] if n % 2 else (w[n // 2 - 1] + w[n // 2]) / 2
            got = median(np.r_[buf, 99.0], n, np.full(n + 1, -7.0))
            assert got == want or (math.isnan(got) and math.isnan(want)), (n, buf)
