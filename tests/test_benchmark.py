"""The controller benchmark so far: the split (fixed, by its rule), the guard of tuning runs,
the paired comparison and the user-controller command."""

from __future__ import annotations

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
