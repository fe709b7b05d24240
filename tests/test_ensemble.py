"""The ensemble of presses: per-press claim evaluation, admissibility, and the Dask runs
(bit-identical for 1 and 2 workers, resumable, a killed worker survived), on the tiny budget
of ``python -m molding.ensemble --quick``."""

import hashlib
import json
import math
import os
import shutil
import signal
import threading
import time

import pytest

from molding.calibration import search as calibration
from molding.ensemble import robustness as ensemble
from molding.ensemble import saved as saved_study
from molding.press.machine import MachineParams, load_machine_params
from molding.reporting import claims
from molding.studies import summaries
from molding.utils import paths

Q = ensemble.QUICK
RUN = {k: Q[k] for k in ("k", "maxiter", "popsize", "span", "variants", "around", "variant_search")}


def test_press_results_equal_the_notebook_summaries():
    # the package path of the ensemble and the notebook path of results/ give the same summaries
    res = summaries.press_results()
    for name, summary in res.items():
        saved = json.loads(paths.results(f"{name}.json").read_text(encoding="utf-8"))
        assert summary == saved, name
    assert [r["verdict"] for r in claims.evaluate_claims(res)] == [
        r["verdict"] for r in claims.evaluate_claims()
    ]


def test_admissibility_rules():
    ref = calibration.shortfalls(load_machine_params().provenance["residuals"])
    zero = dict.fromkeys(ref, 0.0)
    assert ensemble.admissibility(zero, ref) == (ensemble.STRICT, [])
    assert ensemble.admissibility(ref, ref) == (ensemble.AS_REFERENCE, [])
    worse = {**ref, "1_eq34_r2": ref["1_eq34_r2"] + 0.01, "5_tau_p_in_range": math.inf}
    rule, why = ensemble.admissibility(worse, ref)
    assert rule is None and [w.split(":")[0] for w in why] == ["1_eq34_r2", "5_tau_p_in_range"]
    with pytest.raises(ValueError, match="shortfalls must name"):
        ensemble.admissibility({"1_eq34_r2": 0.0}, ref)
    # shortfalls are 0 exactly where the requirement is met
    met = calibration.requirements_met(load_machine_params().provenance["residuals"])
    assert {k: v == 0 for k, v in ref.items()} == met


def test_excess_is_zero_on_the_admissible_set():
    ref = calibration.shortfalls(load_machine_params().provenance["residuals"])
    assert not calibration.excess(ref, ref).any()
    worse = {**ref, "6_slope_80pct_in_range": 0.25}
    e = calibration.excess(worse, ref)
    assert e.tolist().count(0.0) == len(ref) - 1 and e.max() == pytest.approx(0.5)
    assert calibration.excess({**ref, "1_eq34_r2": math.inf}, ref).max() == 100.0


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"k": 0}, "k must be an integer >= 1"),
        ({"maxiter": 1.5}, "maxiter must be an integer"),
        ({"popsize": True}, "popsize must be an integer"),
        ({"span": 0.0}, r"span must be in \(0, 3\]"),
        ({"span": float("nan")}, "span must be"),
    ],
)
def test_task_specs_reject_bad_input(kw, match):
    with pytest.raises(ValueError, match=match):
        ensemble.task_specs(**kw)


def test_task_specs_are_seeded_per_task():
    specs = ensemble.task_specs(3, variants=())
    assert [s["seed"] for s in specs] == [1, 2, 3]
    assert ensemble.task_specs(2, variants=()) == specs[:2]  # growing K keeps the ids and seeds
    full = ensemble.task_specs(3)
    assert full[:3] == specs  # the variants come after the parameter ensemble
    variants = [s for s in full if s["id"] in ensemble.VARIANTS]
    assert [s["structure"] for s in variants] == list(ensemble.VARIANTS)
    assert all(s["centre"] == "reference" and s["span"] is None for s in variants)
    around = [s for s in full if s.get("centre") not in (None, "reference")]
    assert [s["id"] for s in around[:3]] == ["cross_wlf-s01", "cross_wlf-s02", "cross_wlf-s03"]
    assert all(s["structure"] == s["centre"] and s["span"] == ensemble.SPAN for s in around)
    assert ensemble.structure_of("flow_length") == {"fill": "flow_length"}
    with pytest.raises(ValueError, match="variant must be one of"):
        ensemble.task_specs(1, variants=("carreau",))


@pytest.fixture(scope="module")
def cluster():
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as lc, Client(lc) as client:  # fmt: skip
        yield client


def _files(root):
    return {p.relative_to(root).as_posix(): p.read_bytes()
            for p in sorted(root.rglob("*.json"))}  # fmt: skip


@pytest.fixture(scope="module")
def two_workers(tmp_path_factory, cluster):
    root = tmp_path_factory.mktemp("ens2")
    lines = []
    status = ensemble.run(**RUN, presses=root / "presses", results=root / "results",
                          budget=Q["budget"], client=cluster, log=lines.append)  # fmt: skip
    return root, status, lines


def test_ensemble_saves_presses_with_provenance(two_workers):
    root, status, lines = two_workers
    assert set(status) == {"reference", "s01", "s02", "second_order", "second_order-s01"}
    assert any(line.startswith("Dask dashboard: http") for line in lines)
    assert any("2/" in line and "[" in line for line in lines)  # the progress bar
    for member in ("s01", "s02"):
        pv = json.loads((root / "presses" / f"{member}.json").read_text())["provenance"]
        assert pv["ensemble"]["id"] == member and pv["ensemble"]["seed"] == int(member[1:])
        assert pv["command"] == "python -m molding.ensemble"
        assert set(pv["shortfalls"]) == set(calibration.SHORTFALL_SCALES)
        assert (pv["admissible"] is None) == bool(pv["not_admissible_because"])
        assert status[member] == pv["admissible"]
    # the variant: the reference's parameters on its structure searched; one press around it
    variant = MachineParams.from_json(root / "presses" / "second_order.json")
    assert variant.structure_name == "second_order"
    around = json.loads((root / "presses" / "second_order-s01.json").read_text())["provenance"]
    digest = hashlib.sha256((root / "presses" / "second_order.json").read_bytes()).hexdigest()
    assert around["ensemble"]["centre"] == "second_order" and around["centre_sha256"] == digest
    ev = json.loads((root / "results" / "reference.json").read_text())
    assert ev["budget"] == Q["budget"] and len(ensemble.member_claims(ev)) == 11
    assert set(ensemble.claim_numbers(ev)) == set(ensemble.CLAIM_QUANTITIES)


def test_ensemble_is_bit_identical_on_one_worker(tmp_path, two_workers, capsys):
    # the command line, on a LocalCluster of its own with one worker
    root2, _, _ = two_workers
    args = ["--quick", "--workers", "1", "--presses", str(tmp_path / "presses"),
            "--results", str(tmp_path / "results")]  # fmt: skip
    assert ensemble.main(args) == 0
    out = capsys.readouterr().out
    assert "Dask dashboard: http" in out and "presses admissible (reference included)" in out
    assert _files(tmp_path) == _files(root2)


def _stamps(folder):
    return {p.name: p.stat().st_mtime_ns for p in sorted(folder.glob("*.json"))}


def test_ensemble_resumes_and_skips_what_is_done(tmp_path, two_workers, cluster):
    root2, _, _ = two_workers
    shutil.copytree(root2, tmp_path, dirs_exist_ok=True)
    lines = []
    committed = _stamps(saved_study.FOLDER)
    ensemble.run(**RUN, presses=tmp_path / "presses", results=tmp_path / "results",
                 budget=Q["budget"], client=cluster, log=lines.append)  # fmt: skip
    assert not [line for line in lines if line.startswith("[")]  # nothing recomputed
    # a resumed run of other folders saves no study into the repository's results (a saved
    # press read on the way once passed for the saved=True flag)
    assert _stamps(saved_study.FOLDER) == committed
    assert not any("supervision across presses" in line for line in lines)
    # a run killed after one press was saved: only the missing press is computed again
    (tmp_path / "presses" / "s02.json").unlink()
    (tmp_path / "results" / "reference.json").unlink()
    lines = []
    ensemble.run(**RUN, presses=tmp_path / "presses", results=tmp_path / "results",
                 budget=Q["budget"], client=cluster, log=lines.append)  # fmt: skip
    bars = [line for line in lines if line.startswith("[")]
    assert any("s02" in b for b in bars) and any("reference" in b for b in bars)
    assert not any("s01" in b for b in bars)
    assert _files(tmp_path) == _files(root2)


def test_ensemble_survives_a_killed_worker(tmp_path, two_workers, cluster):
    root2, _, _ = two_workers
    pids = cluster.run(os.getpid)
    killed = []

    def kill_when_busy():
        for _ in range(600):
            busy = [w for w, tasks in cluster.processing().items() if tasks]
            if busy:
                time.sleep(1.0)  # mid-task
                os.kill(pids[busy[0]], signal.SIGKILL)
                killed.append(busy[0])
                return
            time.sleep(0.05)

    t = threading.Thread(target=kill_when_busy)
    t.start()
    ensemble.run(**RUN, presses=tmp_path / "presses", results=tmp_path / "results",
                 budget=Q["budget"], client=cluster, log=lambda _: None)  # fmt: skip
    t.join()
    assert killed
    assert _files(tmp_path) == _files(root2)


def test_robustness_summary_and_column():
    table = {"claim": ["C1", "C1", "C4", "C4"], "press": ["reference", "a"] * 2,
             "value": [1.2, 0.9, 0.86, 0.87],
             "verdict": ["reproduced", "not reproduced", "partially", "partially"]}  # fmt: skip
    s = ensemble.robustness_summary(table)
    assert s["C1"]["robust"] is False and s["C1"]["not reproduced"] == 1
    assert s["C4"]["robust"] is True and (s["C4"]["value_min"], s["C4"]["value_max"]) == (
        0.86,
        0.87,
    )
    rows = [{"id": "C1", "verdict": "reproduced"}, {"id": "C4", "verdict": "partially"},
            {"id": "C5", "verdict": "reproduced"}]  # fmt: skip
    assert ensemble.robust_column(rows, s) == [
        "no (1 reproduced, 0 partially, 1 not, of 2)",
        "yes (2 presses)",
        "not assessed",
    ]


def test_saved_presses_stay_in_their_search_box():
    spread = ensemble.parameter_spread()
    assert set(spread) == set(calibration.CALIBRATED)
    assert all(-ensemble.SPAN <= lo <= hi <= ensemble.SPAN for lo, hi in spread.values())


def test_reevaluating_a_saved_press_keeps_its_parameters_and_verdict():
    ref_text = load_machine_params().to_json()
    text = (ensemble.PRESSES / "s01.json").read_text(encoding="utf-8")
    out = MachineParams.from_json(ensemble.reevaluate_press(text, ref_text))
    saved = MachineParams.from_json(text)
    for name in calibration.CALIBRATED:
        assert getattr(out, name) == getattr(saved, name)
    pv = out.provenance
    assert pv["reference_sha256"] == saved.provenance["reference_sha256"]
    assert pv["admissible"] == saved.provenance["admissible"]
    assert pv["shortfalls"] == saved.provenance["shortfalls"]
    assert pv["reevaluated"]["largest_relative_change"] == 0.0  # the saved press is current


def test_reevaluation_keeps_the_around_presses_on_their_centre(tmp_path):
    for member in ("flow_length", "flow_length-s01"):
        shutil.copy(ensemble.PRESSES / f"{member}.json", tmp_path)
    saved = json.loads((tmp_path / "flow_length-s01.json").read_text(encoding="utf-8"))
    ensemble.reevaluate(tmp_path, log=lambda _: None, note="test")
    centre = (tmp_path / "flow_length.json").read_text(encoding="utf-8")
    around = json.loads((tmp_path / "flow_length-s01.json").read_text(encoding="utf-8"))
    # the centre's report was recomputed, so run() would search the press around it again
    # unless its centre hash names the re-evaluated centre
    assert around["provenance"]["centre_sha256"] == hashlib.sha256(centre.encode()).hexdigest()
    assert around["provenance"]["reevaluated"]["note"] == "test"
    assert around["provenance"]["reevaluated"]["earlier"] == saved["provenance"]["reevaluated"]
    assert around["provenance"]["admissible"] == saved["provenance"]["admissible"]


def test_robustness_across_structures():
    table = {"claim": ["C1"] * 4, "press": ["reference", "a", "cross_wlf", "cross_wlf-s01"],
             "structure": ["reference", "reference", "cross_wlf", "cross_wlf"],
             "value": [1.2, 1.3, 0.9, 1.1],
             "verdict": ["reproduced", "reproduced", "not reproduced", "reproduced"]}  # fmt: skip
    s = ensemble.robustness_summary(table)["C1"]
    assert s["robust_reference_structure"] is True and s["robust"] is False
    assert s["structures"] == {"reference": {"presses": 2, "agree": 2},
                               "cross_wlf": {"presses": 2, "agree": 1}}  # fmt: skip
    text = ensemble.robustness_reading({"C1": s}, {"x": (0.0, 0.01)}, 0.1)
    assert "C1 (differs on cross_wlf)" in text and "with an admissible press (cross_wlf)" in text
    saved = {"x": {"structure": "flow_length"}, "y": {"structure": "cross_wlf"}}
    text = ensemble.robustness_reading({"C1": s}, {"x": (0.0, 0.01)}, 0.1, saved)
    assert "none of flow_length has one" in text


def test_near_edge_and_the_robustness_reading():
    spread = {"a": (-0.09, 0.01), "b": (-0.02, 0.03), "c": (0.0, 0.085)}
    assert ensemble.near_edge(spread, 0.1) == ["a", "c"]
    one = {"reference": {"presses": 4, "agree": 4}}
    summary = {
        "C1": {"robust": True, "presses": 4, "value_min": 1.0, "value_max": 2.0,
               "robust_reference_structure": True, "structures": one},
        "C2": {"robust": False, "presses": 4, "value_min": -0.5, "value_max": 0.25,
               "robust_reference_structure": False, "structures": one},
    }  # fmt: skip
    text = ensemble.robustness_reading(summary, spread, 0.1)
    assert "on 4 presses" in text and "every press of every structure): C1." in text
    assert "One press structure only" in text
    assert "Not robust: C2 (-0.5 .. 0.25)" in text and "2 of the 3 calibrated" in text


def test_press_table_gives_each_press_its_structure_and_facts():
    def ev(sat, n):
        return {"results": {"cp_runs": {"CP-4": {"saturated": sat}},
                            "identification": {"n_samples_filling_cycle0": n}}}  # fmt: skip

    presses = {"s01": {"structure": "reference", "admissible": ensemble.AS_REFERENCE},
               "cross_wlf": {"structure": "cross_wlf", "admissible": None,
                             "filling_samples": 69}}  # fmt: skip
    t = ensemble.press_table(presses, {"reference": ev(0.0, 78), "s01": ev(0.125, 80)})
    assert t["press"] == ["reference", "s01", "cross_wlf"]
    assert t["structure"] == ["reference", "reference", "cross_wlf"]
    assert t["cp4_saturated_fraction"][:2] == [0.0, 0.125] and math.isnan(
        t["cp4_saturated_fraction"][2]
    )
    assert t["table1_filling_samples"] == [78, 80, 69]  # the last from its calibration report


def test_the_benchmarks_cache_resumes_finished_tasks(cluster, tmp_path, monkeypatch):
    import itertools
    import operator

    from molding.ensemble import leaderboard

    monkeypatch.setattr(leaderboard, "CACHE", tmp_path / "cache")
    n = itertools.count()

    def key(label):  # unique task keys, as make ensemble's
        return f"cache-test-{label}-{next(n)}"

    first = leaderboard._cached_map(cluster, key, {"inputs": 1})(operator.add, [(1, 0), (2, 3)])
    assert first == [1, 5] and len(list((tmp_path / "cache").glob("*.json"))) == 2
    # a finished task is read back, not run again (truediv would raise on (1, 0))
    again = leaderboard._cached_map(cluster, key, {"inputs": 1})(operator.truediv, [(1, 0), (2, 3)])
    assert again == first
    with pytest.raises(ZeroDivisionError):  # other inputs: computed afresh
        leaderboard._cached_map(cluster, key, {"inputs": 2})(operator.truediv, [(1, 0)])
