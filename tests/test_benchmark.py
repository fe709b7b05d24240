"""The controller benchmark: the split (fixed, by its rule), the guard of tuning runs, the
paired comparison, the user-controller command, and the committed benchmark with its reading."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from molding.benchmark import (
    TUNING_FIRST_CYCLE,
    benchmark_cycles,
    benchmark_summary,
    evaluate_controller,
    guard,
    load_factory,
    paired_differences,
    split,
    split_rule,
)
from molding.press.machine import admissible_presses
from molding.testbed import paper_controllers
from molding.testbed.reference import ExamplePI
from molding.utils import paths


def test_the_split_file_is_the_rule_on_the_saved_ensemble():
    import csv

    with open(paths.DATA / "benchmark" / "split.csv", newline="", encoding="utf-8") as fh:
        rows = [(r["press"], r["role"], r["structure"]) for r in csv.DictReader(fh)]
    assert rows == split_rule()
    s = split()
    assert "reference" in s["tuning"] and not set(s["tuning"]) & set(s["evaluation"])
    assert set(s["tuning"]) | set(s["evaluation"]) == {
        "reference",
        *(n for n, _ in admissible_presses()),
    }
    assert len(s["evaluation"]) >= len(s["tuning"]) - 1
    assert any(n.startswith("second_order") for n in s["tuning"])
    assert any(n.startswith("second_order") for n in s["evaluation"])


def test_a_tuning_run_cannot_touch_an_evaluation_press_or_cycle():
    tuning = split()["tuning"]
    guard(tuning, benchmark_cycles("tuning", 3))
    assert benchmark_cycles("tuning", 2).tolist() == [TUNING_FIRST_CYCLE, TUNING_FIRST_CYCLE + 1]
    with pytest.raises(ValueError, match="may not use evaluation presses, got \\['s01'\\]"):
        guard(["reference", "s01"], benchmark_cycles("tuning", 3))
    with pytest.raises(ValueError, match="cycles from 10000 on, got cycle 0"):
        guard(tuning, benchmark_cycles("evaluation", 3))


def test_paired_comparison_against_the_str_on_shared_cycles():
    presses, kw = ["s01", "s03"], {"n_cycles": 2, "scenario": "dropout"}
    mine = evaluate_controller(ExamplePI, presses=presses, **kw)
    ref = evaluate_controller(paper_controllers()["STR plain"], presses=presses, **kw)
    assert mine["rms_error"].shape == (2, 2) and np.isfinite(mine["rms_error"]).all()
    diff = paired_differences(mine, ref)
    d = (mine["rms_error"] - ref["rms_error"]).reshape(-1)
    assert diff["rms_error"]["difference"] == pytest.approx(d.mean())
    assert diff["rms_error"]["se"] == pytest.approx(d.std(ddof=1) / 2.0)
    assert diff["rms_error"]["verdict"] in ("better", "worse", "no difference")
    s = benchmark_summary(mine)
    assert (
        s["rms_error"]["worst_press"] in presses
        and s["rms_error"]["cvar90"] >= s["rms_error"]["mean"]
    )
    self_diff = paired_differences(mine, mine)["rms_error"]
    assert self_diff["difference"] == 0.0 and self_diff["verdict"] == "no difference"
    with pytest.raises(ValueError, match="share their presses"):
        paired_differences(mine, evaluate_controller(ExamplePI, presses=["s01"], **kw))


def test_a_controller_written_outside_the_package_gets_its_row(tmp_path):
    (tmp_path / "my_controller.py").write_text(
        textwrap.dedent('''
        class Hold:
            """Holds 20 % after take-over."""

            def reset(self, info):
                pass

            def step(self, obs):
                return 20.0
    ''')
    )
    out = subprocess.run(
        [sys.executable, "-m", "molding", "benchmark", "--controller", "my_controller:Hold",
         "--presses", "s01,s03", "--cycles", "2"],
        capture_output=True, text=True, cwd=tmp_path, env={**__import__("os").environ, "PYTHONPATH": str(tmp_path)},
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "| rms_error (MPa) |" in out.stdout and "paper's STR (plain)" in out.stdout
    assert "2 presses x 2 cycles (s01, s03)" in out.stdout
    with pytest.raises(ValueError, match="package.module:Factory"):
        load_factory("my_controller.Hold")
    with pytest.raises(ValueError, match="cannot be loaded"):
        load_factory("no_such_module_here:Hold")


# The committed benchmark (results/ensemble/benchmark.json, make ensemble) and its reading
# (results/benchmark.*, notebook 16): the reading is the one its numbers give, and each
# statement holds on them.
RESULTS = paths.checkout() / "results"


@pytest.fixture(scope="module")
def committed():
    from molding.ensemble import leaderboard

    done = leaderboard.saved.load(leaderboard.SAVED)
    assert done is not None, "no saved benchmark: run make ensemble"
    return done


def test_the_committed_benchmark_is_the_full_one(committed):
    from molding.benchmark import BENCHMARK_BUDGET, ENTRIES
    from molding.ensemble.saved import plain
    from molding.press.scenarios import SCENARIOS

    assert committed["budget"] == plain(BENCHMARK_BUDGET)
    assert committed["tasks"] == ["CP-2", "CP-3", "CP-4"]
    assert committed["scenarios"] == list(SCENARIOS)
    assert len(committed["cells"]) == len(ENTRIES) * 3 * len(SCENARIOS)
    assert committed["evaluation"] == {"presses": split()["evaluation"], "cycles": 50}
    n = len(split()["evaluation"]) * 50
    for c in committed["cells"]:
        assert c["vs_reference"]["rms_error"]["pairs"] == n, (c["entry"], c["task"], c["scenario"])


def test_no_tuning_run_touched_an_evaluation_press_or_cycle(committed):
    touched = committed["tuning_touched"]
    assert touched["runs"] > 0
    assert set(touched["presses"]) <= set(split()["tuning"])
    assert not set(touched["presses"]) & set(split()["evaluation"])
    assert touched["first_cycle"] >= TUNING_FIRST_CYCLE


def test_the_learning_curves_are_complete(committed):
    from molding.benchmark import BENCHMARK_BUDGET

    for task in committed["tasks"]:
        curve = committed["ilc_curve"][task]["ILC + fixed PI"]
        assert len(curve) == 50 and all(np.isfinite(curve))  # at least 50 consecutive cycles
    policy = committed["policy"]["curve"]
    assert len(policy) == BENCHMARK_BUDGET["policy_search"]["generations"]
    assert policy[-1]["mean_rms_MPa"] < policy[0]["mean_rms_MPa"]  # the search learnt


def test_every_committed_verdict_follows_its_difference(committed):
    for c in committed["cells"]:
        for metric, d in c["vs_reference"].items():
            if not np.isfinite(d["se"]):
                continue
            beyond = abs(d["difference"]) > 2.0 * d["se"]
            want = ("better" if d["difference"] < 0 else "worse") if beyond else "no difference"
            assert d["verdict"] == want, (c["entry"], c["task"], c["scenario"], metric)


def test_the_committed_reading_is_the_one_its_numbers_give(committed):
    from molding.reporting import leaderboard as reading

    result = {k: v for k, v in committed.items() if k not in ("budget", "inputs")}
    assert (RESULTS / "benchmark.md").read_text(encoding="utf-8") == (
        reading.benchmark_markdown(result)
    )
    assert (RESULTS / "benchmark_leaderboard.md").read_text(encoding="utf-8") == (
        reading.leaderboard_markdown(result)
    )


def test_each_statement_of_the_reading_holds_on_the_numbers(committed):
    from molding.benchmark.entries import ENTRIES, REFERENCE_ENTRY
    from molding.reporting import leaderboard as reading

    result = {k: v for k, v in committed.items() if k not in ("budget", "inputs")}
    statements = reading.benchmark_reading(result)
    names = [e for e, _ in ENTRIES]
    for s in statements:
        if ":best:" in s["id"]:  # the winner's mean is the least of every entry's
            means = [reading.cell(result, e, s["task"], "none")["summary"][s["metric"]]["mean"]
                     for e in names]  # fmt: skip
            assert s["mean"] == min(means) and s["entry"] in names
            ref = reading.cell(result, REFERENCE_ENTRY, s["task"], "none")["summary"]
            assert s["reference_mean"] == ref[s["metric"]]["mean"]
        elif s["id"].endswith(":adaptation:str"):  # the PI's verdicts, seen from the STR
            for sc in result["scenarios"]:
                d = reading.cell(result, "PI (fixed gains)", s["task"], sc)["vs_reference"]
                assert (sc in s["str_better_rms"]) == (d["rms_error"]["verdict"] == "worse")
                assert (sc in s["str_worse_peak"]) == (d["abs_peak_error"]["verdict"] == "better")
        elif s["id"] == "notebook09:peak":
            assert s["cells"] == len(result["tasks"]) * len(result["scenarios"])
            hits = sum(
                reading.cell(result, "PI (fixed gains)", t, sc)["vs_reference"]["peak_sd"]["verdict"]
                == "better" for t in result["tasks"] for sc in result["scenarios"]
            )  # fmt: skip
            assert s["pi_better"][f"peak_sd vs {REFERENCE_ENTRY}"] == hits
    saved_reading = json.loads((RESULTS / "benchmark.json").read_text(encoding="utf-8"))["reading"]
    assert [s["text"] for s in saved_reading] == [s["text"] for s in statements]
