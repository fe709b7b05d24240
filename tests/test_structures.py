"""The press's structural variants (viscosity law, cavity fill, servo-valve): each law on its
own, each variant's cycle physically sound, and the reference structure read and written as
before the variants existed."""

import json
import math

import numpy as np
import pytest

from molding.press import kernel as K
from molding.press.machine import (
    STRUCTURES,
    InjectionMoldingMachine,
    MachineParams,
    load_machine_params,
    params_vector,
    run_cycle,
)

VARIANTS = [{name: choice} for name, choices in STRUCTURES.items() for choice in choices[1:]]


@pytest.fixture(scope="module")
def params():
    return load_machine_params()


@pytest.mark.parametrize("n", [0.2, 0.3, 0.6])
@pytest.mark.parametrize("dp", [1e-6, 0.05, 1.0, 7.0, 300.0, -2.0])
def test_cross_law_inverts_its_pressure_drop(dp, n):
    r0, pstar = 2.0, 1.5
    q, dq = K.cross(dp, r0, pstar, n)
    x = r0 * abs(q) / pstar
    assert r0 * q / (1.0 + x ** (1.0 - n)) == pytest.approx(dp, rel=1e-12)
    h = 1e-6 * max(abs(dp), 1e-3)
    numeric = (K.cross(dp + h, r0, pstar, n)[0] - K.cross(dp - h, r0, pstar, n)[0]) / (2 * h)
    assert dq == pytest.approx(numeric, rel=1e-5)


def test_cross_and_ellis_share_their_asymptotes_not_their_transition():
    r0, pstar, n = 1.0, 1.0, 0.3
    m = 1.0 / n - 1.0
    for dp in (1e-4, 1e4):  # Newtonian and power-law ends
        assert K.cross(dp, r0, pstar, n)[0] == pytest.approx(K.ellis(dp, r0, pstar, m)[0], rel=0.05)
    assert K.cross(0.0, r0, pstar, n) == (0.0, 1.0 / r0)
    # at the transition the two laws differ by tens of per cent
    assert K.cross(1.0, r0, pstar, n)[0] / K.ellis(1.0, r0, pstar, m)[0] > 1.3


def test_second_order_spool_is_rate_limited_and_settles(params):
    prm = params_vector(params.replace(valve="second_order"))
    rate = params.replace(valve="second_order").valve_rate_limit
    x, v = K.spool(prm, 0.0, 0.0, 100.0, 0.005)
    assert 0.0 < x <= rate * 0.005 + 1e-12 and v == pytest.approx(rate)
    x, v = K.spool(prm, 0.0, 0.0, 60.0, 1.0)
    assert x == pytest.approx(0.6, abs=1e-9) and abs(v) < 1e-6
    # underdamped: overshoot past the command, never past the stroke
    light = params_vector(params.replace(valve="second_order", valve_damping=0.5,
                                         valve_rate_limit=200.0))  # fmt: skip
    peak = max(K.spool(light, 0.0, 0.0, 95.0, t)[0] for t in np.linspace(0.005, 0.05, 40))
    assert 0.95 < peak <= 1.0


def test_first_order_spool_is_the_exact_lag(params):
    s = np.zeros(K.N_STATE)
    s[K.XV] = 0.2
    x, v = K.spool_after(s, params_vector(params), 70.0, 0.013)
    assert x == 0.7 + (0.2 - 0.7) * math.exp(-0.013 / params.valve_time_constant) and v == 0.0


def test_flow_length_skin_is_younger_than_the_lumped_skin(params):
    p = params.replace(fill="flow_length")
    prm = params_vector(p)
    c = np.array([1.0, 1.0, 0.0])
    s = np.zeros(K.N_STATE)
    vr, vcav = p.runner_volume, p.cavity_volume
    s[K.VF] = vr + 0.75 * vcav
    # the front passed each segment end at an even pace over 0.8 s
    ends = np.arange(1, K.N_SEGMENTS + 1) / K.N_SEGMENTS
    s[K.ARRIVE : K.ARRIVE + K.N_SEGMENTS] = np.where(ends <= 0.75, 0.8 * ends / 0.75, 0.0)
    filled = 0.75 * vcav
    lumped = filled / K.skin_gap(prm, c, 0.8) ** 3
    one_d = K.flow_length_integral(s, c, prm, s[K.VF], 0.8)
    assert filled < one_d < lumped
    # no skin (a cold start): the integral is the filled volume
    assert K.flow_length_integral(s, c, prm, s[K.VF], 0.0) == pytest.approx(filled, rel=1e-12)


def test_arrivals_are_recorded_by_interpolation(params):
    prm = params_vector(params.replace(fill="flow_length"))
    vr, dv = params.runner_volume, params.cavity_volume / K.N_SEGMENTS
    s = np.zeros(K.N_STATE)
    s[K.VF], s[K.TCAV] = vr + 2.5 * dv, 1.0
    K.record_arrivals(s, prm, vr + 0.5 * dv, 0.0)
    np.testing.assert_allclose(s[K.ARRIVE : K.ARRIVE + 3], [0.25, 0.75, 0.0], rtol=1e-12)


@pytest.mark.parametrize("integrator", ["trbdf2", "euler"])
@pytest.mark.parametrize("structure", VARIANTS, ids=lambda d: next(iter(d.values())))
def test_every_variant_conserves_mass_and_fills(params, structure, integrator):
    p = params.replace(**structure, integrator=integrator)
    for u in (10.0, 80.0):
        m = InjectionMoldingMachine(p, dt=0.02, seed=1)
        m.reset(0)
        m0 = m.melt_mass
        rec = run_cycle(m, u)
        assert abs(m.melt_mass - m0) / m0 < 1e-9
        assert rec.fill[-1] == 1.0 and np.all(np.diff(rec.fill) >= 0)
        assert np.all(np.isfinite(rec.p_true)) and rec.p_true.min() >= 0.0
        assert rec.p_h.max() <= p.supply_pressure + 1e-12
        assert {"filling", "packing", "holding"} <= set(rec.phase)


@pytest.mark.parametrize("structure", VARIANTS, ids=lambda d: next(iter(d.values())))
def test_every_variant_changes_the_press(params, structure):
    """Each variant moves what the press does somewhere (a variant the kernel ignored would
    give the reference's cycle bit for bit)."""

    def run(p, u):
        m = InjectionMoldingMachine(p, dt=0.02, seed=1)
        m.reset(0)
        return run_cycle(m, u).p_true

    policy = np.r_[np.full(40, 10.0), np.full(40, 80.0), np.full(570, 30.0)]
    assert not np.array_equal(run(params, policy), run(params.replace(**structure), policy))


def test_reference_structure_is_written_as_before(params):
    data = json.loads(params.to_json())["parameters"]
    assert not set(data) & {"viscosity", "fill", "valve", "cross_wlf_a1", "valve_frequency"}
    assert params.structure_name == "reference"
    variant = params.replace(viscosity="cross_wlf", valve="second_order")
    data = json.loads(variant.to_json())["parameters"]
    assert data["viscosity"]["value"] == "cross_wlf" and "valve_rate_limit" in data
    assert "fill" not in data
    assert MachineParams.from_json(variant.to_json()) == variant
    assert variant.structure_name == "cross_wlf+second_order"


@pytest.mark.parametrize(
    "change, match",
    [({"viscosity": "carreau"}, "viscosity"), ({"fill": 1}, "fill"),
     ({"valve": "third_order"}, "valve"), ({"valve_damping": -0.1}, "valve_damping"),
     ({"valve_frequency": 0.0}, "valve_frequency")],
)  # fmt: skip
def test_bad_structure_raises_value_error(params, change, match):
    with pytest.raises(ValueError, match=match):
        params.replace(**change)


#: Rows of the committed integrator-accuracy table that miss their tolerance, with the
#: largest error they may reach (a ratchet: a change that makes them worse fails) and why.
ACCURACY_MISSES = {
    ("second_order", "dynamic (Table 1)", "dynamic_p_true"): (
        0.25,
        "the switch-over sample of the square-wave experiment: TR-BDF2 at its default "
        "tolerance ends filling a fraction of a millisecond late (the filled volume is not "
        "error-controlled) where the pressure rises by several MPa per sample; at a 64x "
        "smaller tolerance it agrees with the Euler reference within 0.01 MPa",
    ),
}


def test_committed_accuracy_covers_every_structure():
    import csv

    from molding.utils import paths

    with open(paths.results("integrator_accuracy.csv"), encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    by = {}
    for r in rows:
        by.setdefault(r["structure"], []).append((r["experiment"], r["quantity"]))
    names = {"reference", *(c for _, choices in STRUCTURES.items() for c in choices[1:])}
    assert set(by) == names
    assert all(v == by["reference"] for v in by.values())  # the same rows on every structure
    for r in rows:
        key = (r["structure"], r["experiment"], r["quantity"])
        if key in ACCURACY_MISSES:
            assert float(r["new_default"]) <= ACCURACY_MISSES[key][0], key
            assert float(r["new_fine"]) <= float(r["tolerance"]), key
        else:
            assert r["new_within"] == "True", key
