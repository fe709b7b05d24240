import json
import math
import re

import numpy as np
import pytest

from molding import experiments as ex
from molding.press.machine import (
    CycleRecord,
    InjectionMoldingMachine,
    MachineParams,
    load_machine_params,
    run_cycle,
)


@pytest.fixture(scope="module")
def params():
    return load_machine_params()


@pytest.fixture(scope="module")
def cycle40(params):
    m = InjectionMoldingMachine(params, dt=0.02, seed=3)
    m.reset(2)
    m0 = m.melt_mass
    rec = run_cycle(m, 40.0)
    return m, rec, m0


def test_mass_conserved(cycle40):
    m, rec, m0 = cycle40
    assert abs(m.melt_mass - m0) / m0 < 1e-9
    assert set(rec.phase) >= {"filling", "packing", "holding"}


def test_pressures_non_negative_and_bounded(cycle40, params):
    _, rec, _ = cycle40
    bound = params.supply_pressure * params.area_ratio
    for name in ("p", "p_true", "p_n", "p_h"):
        arr = getattr(rec, name)
        assert np.all(np.isfinite(arr)) and arr.min() >= 0.0, name
    assert rec.p_h.max() <= params.supply_pressure + 1e-12
    assert rec.p_true.max() <= bound + 1e-9
    assert rec.p_n.max() <= bound + 6 * params.nozzle_noise


def test_fill_is_monotone_and_completes(cycle40):
    _, rec, _ = cycle40
    assert np.all(np.diff(rec.fill) >= 0)
    assert rec.fill[-1] == 1.0


def test_deterministic_per_seed_and_cycle(params):
    def run(seed, cycle, warmup=None):
        m = InjectionMoldingMachine(params, dt=0.02, seed=seed)
        if warmup is not None:
            m.reset(warmup)
            run_cycle(m, 30.0, duration=1.0)
        m.reset(cycle)
        return run_cycle(m, 30.0, duration=3.0)

    a, b = run(1, 4), run(1, 4, warmup=7)
    for name in ("p", "p_true", "p_n", "p_h", "fill"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    c = run(1, 5)
    assert not np.array_equal(a.p_true, c.p_true)
    m = InjectionMoldingMachine(params, seed=1)
    assert m.cycle_variation(4) != m.cycle_variation(5)
    assert m.cycle_variation(4) == InjectionMoldingMachine(params, seed=1).cycle_variation(4)
    assert m.cycle_variation(4) != InjectionMoldingMachine(params, seed=2).cycle_variation(4)


def test_zero_order_hold_and_valve_lag(params):
    m = InjectionMoldingMachine(params, dt=0.02, seed=0)
    m.reset(0)
    m.step(50.0)
    expected = 50.0 * (1 - math.exp(-0.02 / params.valve_time_constant))
    assert m.state.valve == pytest.approx(expected, rel=1e-12)
    rec = run_cycle(m, np.r_[np.full(5, 20.0), np.full(5, 60.0)], duration=0.2)
    np.testing.assert_array_equal(rec.u, np.r_[np.full(5, 20.0), np.full(5, 60.0)])


def test_state_is_read_once_per_interval_and_never_stale(params):
    m = InjectionMoldingMachine(params, dt=0.02, seed=0)
    m.reset(0)
    assert m.state is m.state  # built once until the press moves
    m.step(50.0)
    after_step = m.state
    assert after_step.t == pytest.approx(0.02) and after_step.valve > 0
    run_cycle(m, 50.0, duration=0.2)  # the compiled path moves the press too
    assert m.state.t == pytest.approx(0.22)
    before = m.state.p_n
    m.params = params.replace(area_ratio=2 * params.area_ratio)  # a fault may swap them
    assert m.state.p_n == pytest.approx(2 * before)
    assert m.state.p_n == pytest.approx(m.params.area_ratio * m.state.p_h)
    m.reset(1)
    assert m.state.t == 0.0 and m.state.cycle == 1


def test_policies_number_array_callable_agree(params):
    def run(policy):
        m = InjectionMoldingMachine(params, dt=0.04, seed=0)
        m.reset(0)
        return run_cycle(m, policy, duration=2.0)

    a = run(25.0)
    b = run(np.full(50, 25.0))
    c = run(lambda k, t, y: 25.0)
    np.testing.assert_array_equal(a.p, b.p)
    np.testing.assert_array_equal(a.p, c.p)
    np.testing.assert_allclose(a.t, 0.04 * np.arange(1, 51))


@pytest.fixture(scope="module")
def accuracy(params):
    from molding.studies.accuracy import integrator_accuracy

    return integrator_accuracy(params, n_cycles=20)


def test_integrator_accuracy_at_the_default_step(accuracy):
    """TR-BDF2 at its default step and tolerance, and at a 4x finer step (64x smaller
    tolerance), agree with the first-order Euler at 0.0625 ms and with each other:
    every static opening, the dynamic experiment and CP-1..CP-4 (tolerances and their
    reasons in molding.studies.accuracy)."""
    bad = [
        (r["experiment"], r["quantity"], r["new_default"], r["new_fine"], r["new_default_vs_fine"])
        for r in accuracy
        if not r["new_within"]
    ]
    assert not bad
    experiments = {r["experiment"] for r in accuracy}
    assert {"static 10 %", "static 80 %", "dynamic (Table 1)", "CP-1", "CP-4"} <= experiments
    assert len(accuracy) == 5 * 4 + 6 + 4 * 5


def test_old_scheme_is_converging_towards_the_reference(accuracy):
    """The comparison can fail: the first-order scheme at 0.25 ms is measurably off the
    0.0625 ms reference (its error is what the finer reference removes)."""
    peaks = [r["old_default"] for r in accuracy if r["quantity"] == "static_peak"]
    assert max(peaks) > 1e-4


def test_compiled_open_loop_equals_the_callable_path(params):
    """run_cycle with a fixed opening or profile runs in one compiled call; it gives the
    record (and the noise draws) of the one-at-a-time path."""
    for integrator in ("trbdf2", "euler"):
        m = InjectionMoldingMachine(params.replace(integrator=integrator), dt=0.02, seed=3)
        wave = ex.square_wave(200, 0.02)
        for policy in (40.0, wave):
            m.reset(2)
            a = run_cycle(m, policy, duration=4.0)
            after_a = m._noise.normal()
            m.reset(2)
            b = run_cycle(m, lambda k, t, y, p=policy: np.broadcast_to(p, (200,))[k], duration=4.0)
            after_b = m._noise.normal()
            for name in ("t", "u", "p", "p_true", "p_n", "p_h", "fill", "phase"):
                np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
            assert after_a == after_b


def test_euler_reference_option_conserves_mass(params):
    m = InjectionMoldingMachine(params.replace(integrator="euler", substep=2.5e-4), seed=1)
    m.reset(0)
    m0 = m.melt_mass
    rec = run_cycle(m, 60.0, duration=7.0)
    assert abs(m.melt_mass - m0) / m0 < 1e-9
    assert "holding" in set(rec.phase)


def test_numba_cache_is_keyed_by_every_kernel_module():
    """numba's cache checks only a function's own file: the digest that names the cache
    folder must cover every module with compiled functions."""
    from pathlib import Path

    from molding.utils import jit as _jit

    pkg = Path(_jit.__file__).parents[1]
    with_kernels = {
        p.relative_to(pkg).as_posix()
        for p in pkg.rglob("*.py")
        if re.search(r"^\s*@(numba\.)?njit", p.read_text(), re.MULTILINE)
    }
    assert with_kernels == set(_jit.KERNEL_SOURCES)  # and no module without kernels


def test_json_round_trip_and_units(tmp_path, params):
    path = tmp_path / "p.json"
    params.to_json(path)
    back = MachineParams.from_json(path)
    assert back == params
    data = json.loads(path.read_text())
    data["parameters"]["oil_volume"]["unit"] = "m^3"
    with pytest.raises(ValueError, match="oil_volume"):
        MachineParams.from_json(json.dumps(data))
    data["parameters"]["oil_volume"]["unit"] = "cm^3"
    data["parameters"]["bogus"] = {"value": 1, "unit": "s"}
    with pytest.raises(ValueError, match="bogus"):
        MachineParams.from_json(json.dumps(data))
    with pytest.raises(ValueError, match="JSON"):
        MachineParams.from_json("{not json")


def test_record_to_csv(tmp_path, cycle40):
    _, rec, _ = cycle40
    path = tmp_path / "r.csv"
    rec.to_csv(path)
    lines = path.read_text().splitlines()
    assert lines[0] == "t_s,u_percent,p_MPa,p_true_MPa,p_n_MPa,p_h_MPa,fill_fraction,phase"
    assert len(lines) == len(rec) + 1
    assert isinstance(rec, CycleRecord)


@pytest.mark.parametrize(
    "call",
    [
        lambda: MachineParams(oil_volume=-1.0),
        lambda: MachineParams(cavity_length=0.0),
        lambda: MachineParams(supply_pressure=float("nan")),
        lambda: MachineParams(power_law_index=1.5),
        lambda: InjectionMoldingMachine(MachineParams(), dt=0.0),
        lambda: InjectionMoldingMachine(MachineParams(), dt=-0.02),
        lambda: InjectionMoldingMachine(MachineParams()).step(101.0),
        lambda: InjectionMoldingMachine(MachineParams()).step(-1.0),
        lambda: InjectionMoldingMachine(MachineParams()).step(float("nan")),
        lambda: run_cycle(InjectionMoldingMachine(MachineParams()), 120.0),
        lambda: run_cycle(InjectionMoldingMachine(MachineParams()), np.ones(3)),
        lambda: run_cycle(InjectionMoldingMachine(MachineParams()), 10.0, duration=0.0),
        lambda: ex.static_open_loop([0.0]),
        lambda: ex.table3_settings("CP-9"),
    ],
)
def test_bad_input_raises_value_error(call):
    with pytest.raises(ValueError):
        call()


def test_compiled_press_matches_the_pure_python_path(tmp_path):
    """The press kernel compiled by numba and run as plain Python (MOLDING_NUMBA=0)
    give the same cycle (the pure-NumPy path)."""
    import os
    import subprocess
    import sys

    code = (
        "import sys, numpy as np; from molding import experiments as ex; from molding.utils import jit as _jit;"
        "r = ex.closed_loop_cycle(**ex.table3_settings('CP-4'), theta0=[-0.9, 0.05], duration=3.0);"
        "d = ex.dynamic_open_loop(cycle=2, duration=2.0);"
        "np.savez(sys.argv[1], y=r.y, u=r.u, th=r.theta, p=d.p_true, numba=_jit.HAVE_NUMBA)"
    )
    out = {}
    for flag in ("0", "1"):
        path = tmp_path / f"run{flag}.npz"
        env = dict(os.environ, MOLDING_NUMBA=flag)
        subprocess.run([sys.executable, "-c", code, str(path)], check=True, env=env)
        out[flag] = np.load(path)
    assert not out["0"]["numba"] and out["1"]["numba"]
    for key in ("y", "u", "th", "p"):
        np.testing.assert_allclose(out["1"][key], out["0"][key], rtol=0, atol=1e-9)


def test_rates_carried_in_the_state_are_the_rates_at_the_state(params):
    """First same as last: the rates a step leaves in the state (F_OK set) are those of
    `rates` at the new state, to the Newton tolerance; and a step from them agrees with
    a step from freshly evaluated rates within the error tolerance."""
    from molding.press import kernel as K

    m = InjectionMoldingMachine(params, dt=0.02, seed=0)
    m.reset(0)
    carried = 0
    tol = params.tolerance
    for k in range(300):
        m.step(40.0 if k < 150 else 70.0)
        s, c, prm = m._s, m._c, m._prm
        if s[K.PHASE] == K.HOLDING or s[K.F_OK] != 1.0:
            continue
        carried += 1
        f = K.rates(s, c, prm, s[K.XV], s[K.PH], s[K.MC], s[K.VF], s[K.SG], s[K.TCAV],
                    s[K.VF] < K.full_volume(prm))  # fmt: skip
        # the stage equation's rates differ from an evaluation by the Newton residual
        # (an update below NEWTON_TOL * tolerance, over the stage's d h)
        scale = K.NEWTON_TOL * tol / (K.D_TR * 0.02)
        assert abs(s[K.F_PH] - f[0]) < 10 * scale, k
        fresh = s.copy()
        fresh[K.F_OK] = 0.0
        a, b = s.copy(), fresh
        K.step(a, c, prm, 55.0, 0.02, m.n_sub)
        K.step(b, c, prm, 55.0, 0.02, m.n_sub)
        assert abs(a[K.PH] - b[K.PH]) < tol and abs(a[K.P] - b[K.P]) < tol, k
    assert carried > 100


def test_borrowed_views_and_pointers_write_through():
    """The reference-count-free views of the compiled kernels read and write the array."""
    from molding.utils.jit import HAVE_NUMBA, borrowed, njit, pointer

    @njit
    def touch(a):
        v, p = borrowed(a), pointer(a)
        v[0] += 1.0
        p[1] = p[0] + v[2]
        return v.shape[0]

    a = np.array([1.0, 0.0, 5.0])
    assert touch(a) == 3 and a.tolist() == [2.0, 7.0, 5.0]
    assert HAVE_NUMBA == hasattr(touch, "signatures")
