"""Results that ``make ensemble`` saves and ``make reproduce`` reads: current, or the test fails.

``results/ensemble/supervision.json`` (:mod:`molding.ensemble.supervision`, notebook 13),
``results/ensemble/tuning_maps.json`` (:mod:`molding.ensemble.maps`, notebook 06) and
``results/ensemble/benchmark.json`` (:mod:`molding.ensemble.leaderboard`, notebook 16) record the
sha256 of every input (:mod:`molding.ensemble.saved`); the notebooks read them instead of
rerunning them. When a press, a paper table or a module a study imports changes, the saved
study is stale and this test names what changed (rerun ``make ensemble``).
"""

from __future__ import annotations

import copy

import pytest

from molding.ensemble import maps
from molding.ensemble import saved as saved_study
from molding.ensemble import supervision as study
from molding.studies import reliability


@pytest.fixture(scope="module")
def saved():
    out = study.load()
    assert out is not None, f"no saved supervision study at {study.SAVED}: run make ensemble"
    return out


def test_saved_supervision_study_inputs_are_todays(saved):
    why = study.stale(saved)
    assert why == "", f"results/ensemble/supervision.json is stale ({why}): run make ensemble"


def test_saved_study_covers_every_press_and_seed(saved):
    presses = reliability.held_out_presses() + reliability.beside_presses()
    assert [p[0] for p in presses] == list(dict.fromkeys(r["press"] for r in saved["rows"]))
    assert set(saved["inputs"]["presses"]) == {p[0] for p in presses}
    assert set(saved["false_alarms"]) == {0, *reliability.HELD_OUT_SEEDS}
    assert {r["press"] for r in saved["step"]} == {p[0] for p in reliability.held_out_presses()}
    assert set(saved["thresholds"]) == set(reliability.FORMS)


def test_saved_tuning_maps_inputs_are_todays():
    why = saved_study.stale(saved_study.load(maps.SAVED), maps.BUDGET, maps._presses(), maps.MODULE)
    assert why == "", f"results/ensemble/tuning_maps.json is stale ({why}): run make ensemble"


def test_tuning_maps_are_read_only_at_their_grids(monkeypatch):
    monkeypatch.setattr(maps, "compute", lambda *a, **k: "computed")
    said = []
    b = maps.BUDGET
    lt, lo = maps.tuning_maps(b["lambdas"], b["t1s"], b["tau_os"], b["n_per_cell"], log=said.append)
    assert "read from" in said[-1]
    assert lt["mean"]["rms_error"].shape == (len(b["t1s"]), len(b["lambdas"]))
    assert lo["axes"] == ("forgetting", "tau_o")
    assert maps.tuning_maps([0.75], [0.7], [0.04], 3, log=said.append) == "computed"
    assert "saved for budget" in said[-1]


def test_sources_are_the_modules_the_study_imports():
    files = saved_study.sources(study.MODULE)
    for module in ("studies/reliability.py", "algorithms/supervision.py", "press/machine.py",
                   "press/faults.py", "experiments/compiled.py", "algorithms/kernels.py"):  # fmt: skip
        assert f"molding/{module}" in files
    assert not any("/ensemble/" in f or "/reporting/" in f for f in files)


@pytest.mark.parametrize(
    "change, reason",
    [
        (lambda s: s["inputs"]["sources"].update({"molding/press/machine.py": "0" * 64}),
         "sources changed since it was saved: molding/press/machine.py"),
        (lambda s: s["inputs"]["presses"].update({"s01": "0" * 64}),
         "presses changed since it was saved: s01"),
        (lambda s: s["inputs"]["tables"].pop(next(iter(s["inputs"]["tables"]))),
         "tables changed since it was saved"),
        (lambda s: s["budget"].update(n_cycles=3), "saved for budget"),
    ],
)  # fmt: skip
def test_stale_names_what_changed(saved, change, reason):
    edited = copy.deepcopy(saved)
    change(edited)
    assert reason in study.stale(edited)


def test_code_sha_follows_the_code_not_its_documentation(tmp_path):
    path = tmp_path / "m.py"
    path.write_text('"""A module."""\n\ndef f(x):\n    """Twice x."""\n    return 2 * x\n')
    before = saved_study.code_sha(path)
    path.write_text('"""A module, documented."""\n\n\ndef f(x):  # a comment\n    """Two x."""\n'
                    "    return 2 * x\n")  # fmt: skip
    assert saved_study.code_sha(path) == before
    path.write_text('"""A module."""\n\ndef f(x):\n    """Twice x."""\n    return 3 * x\n')
    assert saved_study.code_sha(path) != before


def test_stale_without_a_saved_study():
    assert study.stale(None).startswith("no saved study")


def test_check_refuses_rows_that_differ_from_this_run(saved):
    rows = [r for r in saved["rows"] if r["press"] == "reference"]
    mine = [{k: v for k, v in r.items() if k not in ("press", "admissible")} for r in rows]
    study.check(saved, "reference", mine)  # NaN entries compare equal
    mine[0] = dict(mine[0], rms_ratio_supervised=mine[0]["rms_ratio_supervised"] + 1e-12)
    with pytest.raises(ValueError, match="press 'reference' differ"):
        study.check(saved, "reference", mine)


def test_study_reads_the_saved_one_only_at_its_budget(saved, monkeypatch):
    monkeypatch.setattr(study, "compute", lambda *a, **k: "computed")
    said = []
    full = study.study(**study.BUDGET, log=said.append)
    assert full["rows"] == saved["rows"] and "read from" in said[-1]
    assert study.study(20, 3, 20, log=said.append) == "computed"
    assert "saved for budget" in said[-1]


def test_saved_benchmark_inputs_are_todays():
    from molding.benchmark import BENCHMARK_BUDGET
    from molding.ensemble import leaderboard

    why = saved_study.stale(saved_study.load(leaderboard.SAVED), BENCHMARK_BUDGET,
                            leaderboard.benchmark_presses(), leaderboard.MODULE)  # fmt: skip
    assert why == "", f"results/ensemble/benchmark.json is stale ({why}): run make ensemble"


def test_the_benchmark_is_read_only_at_its_budget_and_for_every_cell(monkeypatch):
    from molding.benchmark import study as bench_study
    from molding.ensemble import leaderboard

    monkeypatch.setattr(bench_study, "run_benchmark", lambda *a, **k: "computed")
    said = []
    assert leaderboard.benchmark_study(log=said.append)["tasks"] == ["CP-2", "CP-3", "CP-4"]
    assert "read from" in said[-1]
    assert leaderboard.benchmark_study(log=said.append, tasks=["CP-2"]) == "computed"
    assert "a subset" in said[-1]
    assert leaderboard.benchmark_study({"n_cycles": 3}, log=said.append) == "computed"
    assert "saved for budget" in said[-1]
