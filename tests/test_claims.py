import copy
import json

import numpy as np
import pytest

from molding.reporting import claims
from molding.utils import paths


def _results():
    order = {
        "first_below_second_all_lambda": True,
        "first_grows_with_lambda": True,
        "second_falls_with_lambda": True,
    }
    arm = {"realized_slope": [3.1, 0.05, 20], "saturated": [0.1, 0.01, 20]}
    return {
        "identification": {
            "apriori": dict(order),
            "apriori_fpe": dict(order),
            "simulation": dict(order, first_grows_with_lambda=False),
            "apriori_burn": dict(order, first_below_second_all_lambda=False),
            "simulation_burn": dict(order),
            "burn_in_samples": 10,
            "vn_first_order_075": 0.15,
            "vn_first_order_075_burn": 0.12,
            "vn_ratio_second_to_first_075": 16.0,
            "paper_vn_ratio_second_to_first_075": 16.7,
            "n_cycles": 10,
        },
        "static": {
            "eq34": {"coefficient": 0.6, "intercept": 18.9, "r2": 0.9},
            "fraction_tau_in_paper_range": 1.0,
            "t1_07_inside_our_range": True,
            "tau_p_min": 0.05,
            "tau_p_max": 0.15,
            "t1_range": [0.67, 0.88],
        },
        "cp_runs": {
            k: {"saturated": 0.1, "rms_error": 0.2, "realized_slope": s, "settings": {"slope": s}}
            for k, s in [("CP-1", 3.1), ("CP-2", 3.1), ("CP-3", 1.74), ("CP-4", 5.19)]
        },
        "closed_loop": {
            "comparisons": {"A": {"lambda=0.95": arm}},
            "paired": {
                "A_lag_095_minus_075": [0.05, 0.01, 20],
                "A_rms_095_minus_075": [0.1, 0.02, 20],
                "D_rms_095_minus_075": [0.1, 0.02, 20],
                "D_tv_095_minus_075": [-5.0, 1.0, 20],
                "B_tv_90_minus_80": [3.0, 1.0, 20],
                "B_sat_90_minus_80": [0.0, 0.0, 20],
                "C_sat_plain_minus_observer": [0.1, 0.02, 20],
                "C_rms_plain_minus_observer": [0.0, 0.1, 20],
            },
        },
    }


def verdicts(res):
    return {r["id"]: r["verdict"] for r in claims.evaluate_claims(res)}


def test_all_reproduced_when_results_agree():
    v = verdicts(_results())
    assert v.pop("C3") == "partially"  # simulation reading fails in the fixture
    assert set(v.values()) == {"reproduced"}


@pytest.mark.parametrize(
    "path,value,cid,expected",
    [
        (
            ("closed_loop", "paired", "C_sat_plain_minus_observer"),
            [0.001, 0.1, 20],
            "C9",
            "not reproduced",
        ),
        (("closed_loop", "paired", "B_tv_90_minus_80"), [-3.0, 1.0, 20], "C8", "partially"),
        (
            ("static", "eq34"),
            {"coefficient": 0.9, "intercept": 17.0, "r2": 0.5},
            "C4",
            "not reproduced",
        ),
        (("closed_loop", "paired", "D_tv_095_minus_075"), [5.0, 1.0, 20], "C7", "partially"),
    ],
)
def test_verdicts_follow_the_numbers(path, value, cid, expected):
    res = copy.deepcopy(_results())
    node = res
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    assert verdicts(res)[cid] == expected


def test_markdown_outputs():
    md = claims.claims_markdown(claims.evaluate_claims(_results()))
    assert md.count("\n") == 12 and "| C10 |" in md
    err = claims.errata_markdown()
    assert "eq 30" in err and "eq 11" in err and err.count("\n|") >= len(claims.ERRATA)


def test_claims_changes_and_story_follow_the_rows():
    rows = claims.evaluate_claims(_results())
    before = [dict(r, verdict="not reproduced") if r["id"] == "C2" else r for r in rows]
    table = claims.claims_changes(before, rows)
    changed = [line for line in table.splitlines() if "**yes**" in line]
    assert len(changed) == 1 and changed[0].startswith("| C2 | not reproduced | reproduced |")
    story = claims.story_markdown(rows)
    for r in rows:
        assert f"*{r['id']}*" in story
    assert "ordering holds: False" in next(r["ours"] for r in rows if r["id"] == "C1")


def test_eq35_verdicts_read_each_reading_on_its_own():
    def reading(first, second):
        return {"first_below_second_all_lambda": bool(np.all(np.less(first, second))),
                "first_grows_with_lambda": bool(np.all(np.diff(first) > 0)),
                "second_falls_with_lambda": bool(np.all(np.diff(second) < 0)),
                "vn_MPa2": [*first, *second]}  # fmt: skip

    ident = {"lambdas": [0.75, 0.99],
             "apriori": reading([1, 0.5], [2, 3]), "aposteriori": reading([1, 2], [0.5, 0.4]),
             "final_estimate": reading([1, 2], [3, 4]), "simulation": reading([1, 2], [0.5, 1])}  # fmt: skip
    for r in list(ident):
        if r != "lambdas":
            ident[f"{r}_fpe"] = ident[r]
    ident["simulation"]["vn_MPa2"][2] = None  # a missing row (unstable final models) fails
    ident["simulation"]["first_below_second_all_lambda"] = False
    got = {(r["claim"], r["reading"]): r["holds"] for r in claims.eq35_verdicts(ident)}
    assert got[("C1", "apriori")] and not got[("C3", "apriori")]
    assert got[("C3", "aposteriori")] and not got[("C1", "aposteriori")]
    assert got[("C1", "final_estimate")] and got[("C3", "final_estimate")]
    assert not got[("C1", "simulation")] and got[("C3", "simulation")]
    md = claims.eq35_markdown(ident, [{"id": "C1", "verdict": claims.PARTIAL}])
    assert "| C1 | partially | holds | fails | holds | fails* |" in md
    # results saved before the readings existed score only what they hold
    old = {k: ident[k] for k in ("apriori", "apriori_fpe", "simulation", "lambdas")}
    assert {r["reading"] for r in claims.eq35_verdicts(old)} == {"apriori", "simulation"}


def test_committed_eq35_readings_agree_with_identification():
    ident = json.loads(paths.results("identification.json").read_text())
    rows = claims.eq35_verdicts(ident)
    assert {r["reading"] for r in rows} == set(claims.READING_NAMES)
    for r in rows:
        fpe = r["claim"] == "C2"
        score = np.array(ident[f"{r['reading']}_fpe" if fpe else r["reading"]]
                         ["fpe_MPa2" if fpe else "vn_MPa2"], float)  # fmt: skip
        first, second = score[:4], score[4:]
        if r["claim"] == "C3":
            assert r["holds"] == bool(np.all(np.diff(first) > 0))
        else:  # NaN (no stable final model) compares as failed
            assert r["holds"] == bool(np.all(first < second))
