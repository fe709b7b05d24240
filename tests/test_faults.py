"""Fault wrappers do what they say, and the closed loop survives every fault."""

import math

import numpy as np
import pytest

from molding.press import faults as F
from molding.press.machine import InjectionMoldingMachine, run_cycle
from molding.studies import reliability as rl


def faulty(*faults, seed=0, cycle=0):
    press = F.FaultyMachine(InjectionMoldingMachine(seed=seed), faults)
    press.reset(cycle)
    return press


def readings(press, u=30.0, n=100):
    """(t at the reading, reading, applied u) for n intervals at a constant command."""
    out = []
    for _ in range(n):
        y = press.step(u)
        out.append((press.state.t, y, press.u_applied))
    return np.array(out)


def test_no_fault_is_the_healthy_press():
    a = readings(faulty())
    m = InjectionMoldingMachine(seed=0)
    m.reset(0)
    b = np.array([m.step(30.0) for _ in range(100)])
    np.testing.assert_array_equal(a[:, 1], b)


def test_dropout_gives_nan_only_in_its_span():
    t, y, _ = readings(faulty(F.SensorDropout(0.5, 0.9))).T
    inside = (t > 0.5 + 1e-9) & (t < 0.9 - 1e-9)
    assert np.all(np.isnan(y[inside]))
    assert np.all(np.isfinite(y[(t < 0.5 - 1e-9) | (t > 0.9 + 1e-9)]))


def test_stuck_sensor_and_drift():
    t, y, _ = readings(faulty(F.StuckSensor(0.8, 1.2))).T
    span = (t > 0.8 + 1e-9) & (t < 1.2 - 1e-9)
    assert np.ptp(y[span]) == 0.0 and np.ptp(y[t > 1.3]) > 0.5
    healthy = readings(faulty())[:, 1]
    t, y, _ = readings(faulty(F.SensorDrift(1.0, 2.0, 1.0, 1.5))).T
    span = (t > 1.0 + 1e-9) & (t < 1.5 - 1e-9)
    np.testing.assert_allclose(y[span] - healthy[span], 1.0 + 2.0 * (t[span] - 1.0), atol=1e-6)
    np.testing.assert_array_equal(y[t > 1.6], healthy[t > 1.6])


def test_spikes_are_seeded_and_at_the_given_rate():
    runs = [readings(faulty(F.Spikes(5.0, 0.2), seed=3), n=500)[:, 1] for _ in range(2)]
    np.testing.assert_array_equal(runs[0], runs[1])
    diff = runs[0] - readings(faulty(seed=3), n=500)[:, 1]
    hits = np.abs(np.abs(diff) - 5.0) < 1e-9
    assert np.all(hits | (diff == 0.0))
    assert 0.14 < hits.mean() < 0.26
    other = readings(faulty(F.Spikes(5.0, 0.2), seed=3, cycle=1), n=500)[:, 1]
    assert not np.array_equal(other, runs[0])


def test_stuck_and_slow_valve():
    press = faulty(F.StuckValve(0.2, 0.4))
    rec = run_cycle(press, lambda k, t, y: 10.0 + k, duration=0.6)
    applied = []
    press.reset(0)
    for k in range(30):
        press.step(10.0 + k)
        applied.append(press.u_applied)
    applied = np.array(applied)
    assert np.ptp(applied[10:20]) == 0.0 and applied[10] == applied[9]
    assert applied[25] == 35.0 and len(rec) == 30
    press = faulty(F.RateLimitedValve(50.0, dt=0.02))
    for u in (0.0, 90.0, 90.0, 0.0):
        press.step(u)
        assert press.u_applied in (0.0, 1.0, 2.0, 1.0)


def test_plant_change_switches_parameters_and_reset_restores_them():
    press = faulty(F.PlantChange(3.0, "gate", start=0.1))
    base = press.params.delivery_resistance
    readings(press, n=10)
    assert press.params.delivery_resistance == pytest.approx(3 * base)
    assert press.params.cavity_front_resistance == press._params.cavity_front_resistance
    press.reset(1)
    assert press.params.delivery_resistance == base
    press = faulty(F.PlantChange(2.0, "viscosity", start=0.1, stop=0.2))
    readings(press, n=15)
    assert press.params.delivery_resistance == base  # restored at stop


def test_constant_setpoint_freezes_r():
    f = F.ConstantSetpoint(1.0, 2.0)
    f.reset(None)
    r = [f.setpoint(t, 3.0 * t) for t in np.arange(0.0, 3.0, 0.02)]
    t = np.arange(0.0, 3.0, 0.02)
    assert np.ptp(np.array(r)[(t >= 1.0) & (t < 2.0)]) == 0.0
    assert r[-1] == pytest.approx(3.0 * t[-1])


@pytest.mark.parametrize(
    "factory, match",
    [
        (lambda: F.SensorDropout(1.0, 0.5), "stop must be > start"),
        (lambda: F.SensorDropout(-1.0), r"start must be in \[0.0, inf\)"),
        (lambda: F.Spikes(0.0, 0.1), "size must be > 0"),
        (lambda: F.Spikes(1.0, 1.5), r"rate must be in \(0.0, 1.0\]"),
        (lambda: F.RateLimitedValve(-5.0), "rate must be > 0"),
        (lambda: F.PlantChange(2.0, "colour"), "kind must be one of"),
        (lambda: rl.make_faults("earthquake"), "scenario must be one of"),
    ],
)
def test_bad_fault_arguments(factory, match):
    with pytest.raises(ValueError, match=match):
        factory()


def test_fault_table_zero_counts_on_a_reduced_set():
    """Every scenario, both controller forms: no exception, u never outside
    [u_min, u_max], theta and P always finite (3 cycles each here; the
    notebook runs >= 50)."""
    rows, per_cycle = rl.fault_table(3, workers=2)
    assert len(rows) == 2 * len(rl.SCENARIOS) and len(per_cycle) == 3 * len(rows)
    for row in rows:
        assert row["exceptions"] == 0, row
        assert row["u_out_of_bounds"] == 0, row
        assert row["nonfinite"] == 0, row
        assert math.isfinite(row["p_norm_peak"]) and row["p_norm_peak"] <= 200.0 * (1 + 1e-9)
    ref = {r["form"]: r for r in rows if r["scenario"] == "none"}
    assert all(r["theta_excursion_max"] == 0.0 for r in ref.values())
    stuck = next(r for r in rows if r["scenario"] == "stuck_sensor" and r["form"] == "plain")
    assert stuck["rms_error_MPa"] > 2 * stuck["rms_reference_MPa"]  # a frozen sensor hurts


def test_fault_table_does_not_depend_on_workers():
    a, _ = rl.fault_table(1, scenarios=["none", "spikes"], workers=1)
    b, _ = rl.fault_table(1, scenarios=["none", "spikes"], workers=2)
    assert a == b


def test_every_fault_span_sits_inside_the_closed_loop_fill_of_cp2():
    """Faults start after the STR takes over and (if they end) end before switch-over."""
    from molding.experiments import closed_loop_cycle, table3_settings

    windows = [
        closed_loop_cycle(**table3_settings("CP-2"), observer_pole=pole, seed=0, cycle=c).metrics
        for pole in rl.FORMS.values()
        for c in range(3)
    ]
    takeover = max(m["takeover_s"] for m in windows)
    switchover = min(m["switchover_s"] for m in windows)
    for name in rl.SCENARIOS:
        if name == "none":
            assert all(math.isnan(x) for x in rl.scenario_span(name))
            continue
        start, stop = rl.scenario_span(name)
        assert takeover <= start < switchover, name
        assert math.isinf(stop) or stop <= switchover, name


def test_drawn_fault_spans_sit_inside_the_closed_loop_fill_of_every_task():
    """A drawn scenario starts after take-over and ends before switch-over on CP-2, CP-3 and
    CP-4 (the reference press, both controller forms, three cycles), for every draw."""
    from molding.experiments import closed_loop_cycle, table3_settings
    from molding.press.scenarios import DRAWN, draw_faults, fault_span

    windows = [
        closed_loop_cycle(**table3_settings(e), observer_pole=pole, seed=0, cycle=c).metrics
        for e in ("CP-2", "CP-3", "CP-4")
        for pole in rl.FORMS.values()
        for c in range(3)
    ]
    takeover = max(m["takeover_s"] for m in windows)
    switchover = min(m["switchover_s"] for m in windows)
    rng = np.random.default_rng(0)
    for name, (onsets, _sizes, _) in DRAWN.items():
        if name == "none":
            assert draw_faults(name, rng) == []
            continue
        assert takeover <= onsets[0] and onsets[1] < switchover, name
        for _ in range(50):
            start, stop = fault_span(draw_faults(name, rng))
            assert onsets[0] <= start <= onsets[1], name
            assert math.isinf(stop) or stop <= switchover, name
    a = draw_faults("spikes", np.random.default_rng([1, 2, 3]))[0].spec
    b = draw_faults("spikes", np.random.default_rng([1, 2, 3]))[0].spec
    assert np.array_equal(a, b)
