"""The supervision's bounds on the committed results (``results/supervision_presses*.csv``,
written by notebook 13), so that a change of physics or numerics that breaks one fails
``make test`` instead of passing unnoticed.

The bounds: the true-pressure RMS error supervised at most ``RMS_BOUND`` times the fault-free
run's; never worse than unsupervised (:func:`molding.studies.reliability.paired_comparison`);
false alarms within ``FALSE_ALARM_BUDGET`` of fault-free cycles. Every row meets them, except
the rows of :data:`SHORT`, where the supervisor as it stands does not: there the test holds the
number of presses that meet each bound to its committed floor, so that it cannot fall unnoticed.
A row that comes to meet its bound on every press leaves :data:`SHORT`.
"""

from __future__ import annotations

import csv
import math

import pytest

from molding.studies import reliability as R
from molding.utils import paths

#: (scenario, form) -> (presses within RMS_BOUND, presses never worse), as committed, for the
#: rows that miss a bound on some press (of 13: the reference on three seeds, the nine
#: admissible presses of its structure and the second-order valve's first admissible press).
#: Why: drift, the supervisor cannot tell a drifting reading from a changed melt path by the
#: two pressures, so it records the drift and leaves the loop alone (the error is the
#: unsupervised one); lost excitation, the set-point itself is frozen and resumes with a step
#: whose designed response alone takes most of the bound
#: (:func:`test_lost_excitation_set_point_step_takes_most_of_the_bound`); spikes (observer),
#: unsupervised already beyond the bound on some presses, and left to the adaptation (a
#: stand-in for them made too many observer cycles worse: ``docs/reliability.md``); dropout
#: (observer), the virtual reading is worse than holding the output in a few cycles of some
#: presses while far better on average (the observer loop's covariance windup).
SHORT = {
    ("dropout", "observer"): (13, 12),
    ("spikes", "observer"): (11, 13),
    ("drift", "plain"): (0, 13),
    ("drift", "observer"): (0, 13),
    ("lost_excitation", "plain"): (4, 13),
    ("lost_excitation", "observer"): (8, 13),
}
#: (press, form) whose false-alarm rate exceeds the budget, as committed.
FALSE_ALARMS_OVER = set()


def _rows(name):
    with (paths.ROOT / "results" / name).open(encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


#: The rows of the admissible presses (the bounds apply to them); the variants' own
#: calibrations that are not admissible are shown beside (:func:`R.beside_presses`).
EVERY_ROW = _rows("supervision_presses.csv")
ROWS = [r for r in EVERY_ROW if r["admissible"] == "True"]
FALSE_ALARMS = _rows("supervision_presses_false_alarms.csv")
#: Lost excitation's set-point step, followed as designed (:func:`R.setpoint_step_budget`).
STEP = _rows("supervision_setpoint_step.csv")


def _within(r):
    return float(r["rms_ratio_supervised"]) <= R.RMS_BOUND


def _never_worse(r):
    """The rule recomputed from the row's numbers (not read from its boolean column)."""
    mean, se = float(r["rms_difference_MPa"]), float(r["rms_difference_se_MPa"])
    return mean <= R.WORSE_SE * se and float(r["worse_cycles"]) <= R.WORSE_CYCLES


def test_every_press_scenario_and_form_is_there():
    presses = [name for name, _, _ in R.held_out_presses()]
    beside = [name for name, _, _ in R.beside_presses()]
    assert presses[:3] == ["reference", "reference seed 1", "reference seed 2"]
    assert not set(presses) & set(beside)
    for rows, names in ((ROWS, presses), ([r for r in EVERY_ROW if r not in ROWS], beside)):
        keys = {(r["press"], r["scenario"], r["form"]) for r in rows}
        want = {(p, s, f) for p in names for s in R.SCENARIOS for f in R.FORMS}
        assert keys == want and len(rows) == len(want)
    assert all(_never_worse(r) == (r["never_worse"] == "True") for r in EVERY_ROW)


def test_supervision_is_safe_on_every_press():
    for r in EVERY_ROW:
        assert int(r["exceptions"]) == int(r["u_out_of_bounds"]) == int(r["nonfinite"]) == 0, r


@pytest.mark.parametrize("scenario", [s for s in R.SCENARIOS if s != "none"])
@pytest.mark.parametrize("form", list(R.FORMS))
def test_bounds_across_presses(scenario, form):
    rows = [r for r in ROWS if r["scenario"] == scenario and r["form"] == form]
    within = sum(_within(r) for r in rows)
    never = sum(_never_worse(r) for r in rows)
    floor = SHORT.get((scenario, form), (len(rows), len(rows)))
    assert within >= floor[0] and never >= floor[1], (
        f"{scenario}, {form}: {within} presses within {R.RMS_BOUND}x and {never} never worse "
        f"of {len(rows)}; committed floor {floor}"
    )
    if (scenario, form) in SHORT:
        assert (within, never) != (len(rows), len(rows)), "meets every bound: leave SHORT"


def test_false_alarms_within_budget_with_their_upper_bound():
    assert {r["press"] for r in FALSE_ALARMS} == {
        "reference",
        *(f"reference seed {s}" for s in R.HELD_OUT_SEEDS),
    }
    for r in FALSE_ALARMS:
        k, n = int(r["cycles_with_alarm"]), int(r["cycles"])
        assert n >= 1000
        assert math.isclose(float(r["alarm_rate_upper95"]), R.upper_confidence(k, n), rel_tol=1e-5)
        over = k / n > R.FALSE_ALARM_BUDGET
        assert over == ((r["press"], r["form"]) in FALSE_ALARMS_OVER), r


def test_upper_confidence_is_the_exact_binomial_bound():
    from scipy import stats

    for k, n in [(0, 1000), (12, 1000), (3, 50)]:
        up = R.upper_confidence(k, n)
        assert math.isclose(stats.binom.cdf(k, n, up), 0.05, rel_tol=1e-9)
    assert R.upper_confidence(5, 5) == 1.0
    with pytest.raises(ValueError, match="k must be in"):
        R.upper_confidence(6, 5)


def test_paired_comparison_flags_a_worse_supervisor():
    un = [
        {"scenario": "x", "form": "plain", "cycle": c, "rms_error": 1.0 + 0.01 * c}
        for c in range(20)
    ]
    same = [dict(r) for r in un]
    worse = [dict(r, rms_error=r["rms_error"] * (1.2 if r["cycle"] < 2 else 1.0)) for r in un]
    assert R.paired_comparison(un, same)[("x", "plain")]["never_worse"]
    out = R.paired_comparison(un, worse)[("x", "plain")]
    assert out["worse_cycles"] == pytest.approx(0.1) and not out["never_worse"]


def test_held_out_presses_take_each_variants_own_calibration_first(tmp_path):
    from molding.press.machine import load_machine_params

    ref = load_machine_params()

    def save(name, centre, admissible="as good as the reference", **structure):
        p = ref.replace(**structure)
        p.provenance = {"admissible": admissible, "ensemble": {"centre": centre}}
        p.to_json(tmp_path / f"{name}.json")

    save("s01", None)
    save("s02", None, admissible=None)
    save("cross_wlf-s01", "cross_wlf", viscosity="cross_wlf")
    save("cross_wlf", "reference", viscosity="cross_wlf")
    save("second_order-s01", "second_order", valve="second_order")
    save("second_order-s02", "second_order", valve="second_order")
    save("flow_length", "reference", admissible=None, fill="flow_length")
    save("second_order", "reference", admissible=None, valve="second_order")
    names = [n for n, _, _ in R.held_out_presses(tmp_path)]
    assert names[3:] == ["s01", "cross_wlf", "second_order-s01"]
    assert [n for n, _, _ in R.beside_presses(tmp_path)] == ["flow_length", "second_order"]


def test_lost_excitation_set_point_step_takes_most_of_the_bound():
    """Why lost excitation is in :data:`SHORT` (``docs/reliability.md``): on every press the
    set-point's step alone, followed as designed, makes at least half the bound, and the
    scenario's squared error comes mostly (>= 90 %) from the step on."""
    presses = [name for name, _, _ in R.held_out_presses()]
    assert [(r["press"], r["form"]) for r in STEP] == [(p, f) for p in presses for f in R.FORMS]
    table = {(r["press"], r["form"]): r for r in ROWS if r["scenario"] == "lost_excitation"}
    for r in STEP:
        assert float(r["as_designed_ratio"]) >= R.RMS_BOUND / 2, r
        assert float(r["share_after_step"]) >= 0.9, r
        # the same cycles as the supervision table's lost-excitation row
        own = float(table[(r["press"], r["form"])]["rms_ratio_unsupervised"])
        assert math.isclose(float(r["rms_ratio_unsupervised"]), own, rel_tol=2e-3), r
