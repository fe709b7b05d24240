"""The controller benchmark's tables and reading, generated from its numbers.

:func:`benchmark_reading` turns a benchmark (:func:`molding.benchmark.study.run_benchmark`, or
the saved one of :func:`molding.ensemble.leaderboard.benchmark_study`) into statements, each
with the numbers it rests on, so that ``tests/test_benchmark.py`` can hold every statement of
the committed reading to the committed benchmark. :func:`write_benchmark` writes
``results/benchmark.md`` (the tables and the reading: the docs page shows it),
``results/benchmark.json`` (the statements and the leaderboard's numbers) and
``results/benchmark_leaderboard.md`` (the README's short table). Pressures in MPa, opening in %.
"""

from __future__ import annotations

import math

from molding.benchmark.entries import ENTRIES, REFERENCE_ENTRY
from molding.benchmark.runs import BENCHMARK_METRICS, BENCHMARK_TASKS, PEAK_SD, SE_BOUND
from molding.reporting import plotting

__all__ = ["cell", "benchmark_reading", "benchmark_markdown", "leaderboard_markdown",
           "write_benchmark", "benchmark_points"]  # fmt: skip

_METRICS = (*BENCHMARK_METRICS, PEAK_SD)
_SHORT = {"rms_error": "RMS error", "abs_peak_error": "abs peak error", "peak_sd": "peak SD",
          "abs_switch_over_error": "abs switch-over error", "saturated": "saturated share",
          "u_tv": "valve total variation"}  # fmt: skip


def cell(result, entry, task, scenario):
    """One cell of a benchmark: ``{"entry", "task", "scenario", "summary", "vs_reference"}``.

    Parameters
    ----------
    result : dict
        The benchmark.
    entry, task, scenario : str
        The cell.

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        If the benchmark has no such cell.
    """
    for c in result["cells"]:
        if (c["entry"], c["task"], c["scenario"]) == (entry, task, scenario):
            return c
    raise ValueError(f"no cell ({entry!r}, {task!r}, {scenario!r}) in the benchmark")


def _mean(result, entry, task, scenario, metric):
    return cell(result, entry, task, scenario)["summary"][metric]["mean"]


def _entries(result):
    present = {c["entry"] for c in result["cells"]}
    return [name for name, _ in ENTRIES if name in present]


def _least(means):
    """The key of the least finite value (NaN last)."""
    return min(means, key=lambda e: (not math.isfinite(means[e]), means[e]))


def _best(result, task, scenario, metric):
    return _least({e: _mean(result, e, task, scenario, metric) for e in _entries(result)})


def _faults(result):
    """The fault scenarios of the benchmark (fault-free alone when it has none)."""
    return [s for s in result["scenarios"] if s != "none"] or ["none"]


def _fault_means(result, task, metric="rms_error"):
    faults = _faults(result)
    return {e: sum(_mean(result, e, task, sc, metric) for sc in faults) / len(faults)
            for e in _entries(result)}  # fmt: skip


def _paired(result, entry, against, task, scenario):
    """An entry's paired differences against the reference (``against`` None) or against the
    other entry of one of the benchmark's comparisons."""
    if against is None:
        return cell(result, entry, task, scenario)["vs_reference"]
    for c in result["comparisons"]:
        if (c["entry"], c["other"], c["task"], c["scenario"]) == (entry, against, task, scenario):
            return c["difference"]
    raise ValueError(f"no comparison of {entry!r} against {against!r} in the benchmark")


def _verdicts(result, entry, task, metric, against=None, scenarios=None):
    """``{"better": [...], "worse": [...]}`` scenarios (default all) of an entry against the
    reference (or one of the comparisons' ``against``)."""
    out = {"better": [], "worse": []}
    for sc in result["scenarios"] if scenarios is None else scenarios:
        d = _paired(result, entry, against, task, sc)[metric]
        if d["verdict"] in out:
            out[d["verdict"]].append(sc)
    return out


def _fmt(x, digits=3):
    return f"{x:.{digits}f}"


def benchmark_reading(result):
    """The benchmark's reading as statements, each with the numbers it rests on.

    Per task: the entry of least mean on each metric fault-free (with its paired difference
    against the paper's plain STR at lambda 0.75) and across the fault scenarios; where the
    adaptation pays (the plain STR against notebook 09's fixed PI, the adaptive MPC against
    the fixed one: the scenarios where it is better or worse beyond the bound); what learning
    across cycles buys (the ILC against its feedback alone); and across tasks and scenarios,
    whether notebook 09's peak-pressure finding (the fixed PI's peak closer to ``p_pp`` and
    steadier than the STR's) survives the evaluation presses and the faults.

    Parameters
    ----------
    result : dict
        The benchmark.

    Returns
    -------
    list of dict
        ``{"id", "text", ...}``: the statement and its numbers.
    """
    out = []
    n_p, n_c = len(result["evaluation"]["presses"]), result["evaluation"]["cycles"]
    ref = REFERENCE_ENTRY
    for task in result["tasks"]:
        for metric, unit, _ in (BENCHMARK_METRICS[0], BENCHMARK_METRICS[1], PEAK_SD):
            best = _best(result, task, "none", metric)
            d = cell(result, best, task, "none")["vs_reference"][metric]
            out.append({
                "id": f"{task}:best:{metric}", "task": task, "metric": metric, "entry": best,
                "mean": _mean(result, best, task, "none", metric),
                "reference_mean": _mean(result, ref, task, "none", metric), "difference": d,
                "text": f"{task} fault-free: the least {_SHORT[metric]} is {best}'s "
                f"({_fmt(_mean(result, best, task, 'none', metric))} {unit}; the paper's plain "
                f"STR {_fmt(_mean(result, ref, task, 'none', metric))} {unit}, paired difference "
                f"{d['difference']:+.3f} +- {d['se']:.3f} over {d['pairs']} pairs: {d['verdict']}).",
            })  # fmt: skip
        means = _fault_means(result, task)
        best = _least(means)
        wins = _verdicts(result, best, task, "rms_error", scenarios=_faults(result))
        out.append({
            "id": f"{task}:faults:rms_error", "task": task, "entry": best, "mean": means[best],
            "reference_mean": means[ref], "better": wins["better"], "worse": wins["worse"],
            "text": f"{task} under the {len(_faults(result))} fault scenarios: the least mean RMS "
            f"error is {best}'s ({_fmt(means[best])} MPa against the plain STR's "
            f"{_fmt(means[ref])}); better than the STR beyond {SE_BOUND:g} s.e. in "
            f"{len(wins['better'])} of them, worse in "
            f"{len(wins['worse'])}.",
        })  # fmt: skip
        pi = _verdicts(result, "PI (fixed gains)", task, "rms_error")
        pi_peak = _verdicts(result, "PI (fixed gains)", task, "abs_peak_error")
        out.append({
            "id": f"{task}:adaptation:str", "task": task,
            "str_better_rms": pi["worse"], "str_worse_rms": pi["better"],
            "str_better_peak": pi_peak["worse"], "str_worse_peak": pi_peak["better"],
            "text": f"{task}, the STR's adaptation (plain STR against notebook 09's fixed PI, "
            f"both designed on the reference press): it pays on the RMS error in "
            f"{len(pi['worse'])} of the {len(result['scenarios'])} scenarios (fault-free included) "
            f"and costs in "
            f"{len(pi['better'])}; on the abs peak error it pays in {len(pi_peak['worse'])} and "
            f"costs in {len(pi_peak['better'])}.",
        })  # fmt: skip
        mpc = _verdicts(result, "MPC (adaptive model)", task, "rms_error", "MPC (fixed model)")
        out.append({
            "id": f"{task}:adaptation:mpc", "task": task, "pays": mpc["better"],
            "costs": mpc["worse"],
            "text": f"{task}, the MPC's adaptation (the STR's estimate against the fixed "
            f"model): it pays on the RMS error in {len(mpc['better'])} of "
            f"{len(result['scenarios'])} scenarios and costs in {len(mpc['worse'])}.",
        })  # fmt: skip
        curve = result["ilc_curve"].get(task)
        if curve:
            ilc = _verdicts(result, "ILC + fixed PI", task, "rms_error", "PI (fixed gains)")
            first, last = curve["ILC + fixed PI"], curve["PI (fixed gains)"]
            k = min(10, len(first))
            out.append({
                "id": f"{task}:learning:ilc", "task": task, "pays": ilc["better"],
                "costs": ilc["worse"], "first": sum(first[:k]) / k, "last": sum(first[-k:]) / k,
                "feedback_last": sum(last[-k:]) / k,
                "text": f"{task}, learning across cycles (the ILC against its fixed PI alone): "
                f"fault-free, its mean RMS error over the first {k} cycles of a press is "
                f"{_fmt(sum(first[:k]) / k)} MPa and over the last {k} "
                f"{_fmt(sum(first[-k:]) / k)} (the PI alone {_fmt(sum(last[-k:]) / k)}); better "
                f"than the PI alone in {len(ilc['better'])} of {len(result['scenarios'])} "
                f"scenarios, worse in {len(ilc['worse'])}.",
            })  # fmt: skip
    cells = [(t, sc) for t in result["tasks"] for sc in result["scenarios"]]
    tally = {}
    for metric in ("abs_peak_error", "peak_sd", "rms_error"):
        for other in (ref, "STR observer, lambda 0.75"):
            hits = 0
            for t, sc in cells:
                against = None if other == ref else other
                hits += (
                    _paired(result, "PI (fixed gains)", against, t, sc)[metric]["verdict"]
                    == "better"
                )
            tally[metric, other] = hits
    out.append({
        "id": "notebook09:peak", "cells": len(cells),
        "pi_better": {f"{m} vs {o}": n for (m, o), n in tally.items()},
        "text": f"Notebook 09's peak-pressure finding on {n_p} evaluation presses x {n_c} cycles: "
        f"the fixed PI's abs peak error is smaller than the plain STR's beyond {SE_BOUND:g} s.e. "
        f"in {tally['abs_peak_error', ref]} of the {len(cells)} task x scenario cells (than the "
        f"observer form's in {tally['abs_peak_error', 'STR observer, lambda 0.75']}), its peak "
        f"SD in {tally['peak_sd', ref]} ({tally['peak_sd', 'STR observer, lambda 0.75']}); its "
        f"RMS error is smaller in {tally['rms_error', ref]} "
        f"({tally['rms_error', 'STR observer, lambda 0.75']}).",
    })  # fmt: skip
    return out


def _task_line(task):
    t = BENCHMARK_TASKS[task]
    return f"{t.slope:g} MPa/s, {t.u_min:g}-{t.u_max:g} %"


def benchmark_markdown(result, reading=None):
    """The benchmark's tables (per task: fault-free, with the RMS error's worst press and CVaR at
    90 % over press x cycle, and across the faults) and its reading.

    Parameters
    ----------
    result : dict
        The benchmark.
    reading : list of dict, optional
        :func:`benchmark_reading`'s (computed when not given).

    Returns
    -------
    str
        Markdown.
    """
    reading = benchmark_reading(result) if reading is None else reading
    n_p, n_c = len(result["evaluation"]["presses"]), result["evaluation"]["cycles"]
    lines = [
        f"Evaluation presses: {', '.join(result['evaluation']['presses'])}; {n_c} consecutive "
        f"cycles each per cell ({n_p * n_c} press x cycle pairs); faults drawn per cycle. "
        f"Verdicts against the paper's plain STR at lambda 0.75 (better / worse: paired "
        f"difference beyond {SE_BOUND:g} s.e.; cycles of one press are not independent for "
        "a controller that learns across them, so the s.e. is a lower bound).",
        "",
    ]
    head = " | ".join(f"{_SHORT[m]} ({u})" for m, u, _ in _METRICS)
    for task in result["tasks"]:
        lines += [f"### {task} ({_task_line(task)}), fault-free", "",
                  f"| entry | tuning budget | {head} | RMS: worst press, CVaR90 (MPa) | "
                  "vs STR: RMS, peak |",
                  "|---|---|" + "---|" * len(_METRICS) + "---|---|"]  # fmt: skip
        for e in _entries(result):
            c = cell(result, e, task, "none")
            vals = " | ".join(_fmt(c["summary"][m]["mean"]) for m, _, _ in _METRICS)
            rms, vs = c["summary"]["rms_error"], c["vs_reference"]
            tail = f"{rms['worst_press']} ({_fmt(rms['worst_press_mean'])}), {_fmt(rms['cvar90'])}"
            lines.append(f"| {e} | {result['budgets'][task][e]} | {vals} | {tail} | "
                         f"{vs['rms_error']['verdict']}, {vs['abs_peak_error']['verdict']} |")  # fmt: skip
        lines += ["", f"### {task} under the faults", "",
                  "| entry | mean RMS error (MPa) | worst scenario (RMS) | RMS better / worse "
                  "than STR | abs peak error (MPa) | peak better / worse than STR |",
                  "|---|---|---|---|---|---|"]  # fmt: skip
        for e in _entries(result):
            rms = {sc: _mean(result, e, task, sc, "rms_error") for sc in _faults(result)}
            peak = [_mean(result, e, task, sc, "abs_peak_error") for sc in _faults(result)]
            worst = max(rms, key=rms.get)
            v1 = _verdicts(result, e, task, "rms_error", scenarios=_faults(result))
            v2 = _verdicts(result, e, task, "abs_peak_error", scenarios=_faults(result))
            lines.append(
                f"| {e} | {_fmt(sum(rms.values()) / len(rms))} | {worst} ({_fmt(rms[worst])}) | "
                f"{len(v1['better'])} / {len(v1['worse'])} | {_fmt(sum(peak) / len(peak))} | "
                f"{len(v2['better'])} / {len(v2['worse'])} |"
            )
        lines.append("")
    lines += ["### Reading", ""] + [f"- {s['text']}" for s in reading]
    return "\n".join(lines) + "\n"


def leaderboard_markdown(result):
    """The README's short table: per task, the winners and the paper's STR's rank.

    Parameters
    ----------
    result : dict
        The benchmark.

    Returns
    -------
    str
        Markdown.
    """
    lines = ["| task | least RMS error, fault-free (MPa) | least abs peak error, fault-free "
             "(MPa) | least mean RMS error under the faults (MPa) | paper's STR: rank by RMS, "
             "fault-free |", "|---|---|---|---|---|"]  # fmt: skip
    for task in result["tasks"]:
        cols = []
        for metric in ("rms_error", "abs_peak_error"):
            e = _best(result, task, "none", metric)
            cols.append(f"{e} ({_fmt(_mean(result, e, task, 'none', metric))})")
        means = _fault_means(result, task)
        e = _least(means)
        cols.append(f"{e} ({_fmt(means[e])})")
        order = sorted(_entries(result), key=lambda x: _mean(result, x, task, "none", "rms_error"))
        cols.append(f"{order.index(REFERENCE_ENTRY) + 1} of {len(order)}")
        lines.append(f"| {task} ({_task_line(task)}) | " + " | ".join(cols) + " |")
    return "\n".join(lines) + "\n"


def write_benchmark(result):
    """Write ``benchmark.md``, ``benchmark.json`` and ``benchmark_leaderboard.md`` below
    ``results/`` (:func:`molding.utils.paths.results`).

    Parameters
    ----------
    result : dict
        The benchmark.

    Returns
    -------
    list of pathlib.Path
    """
    reading = benchmark_reading(result)
    record = {"evaluation": result["evaluation"], "tasks": result["tasks"],
              "scenarios": result["scenarios"], "budgets": result["budgets"],
              "designs": result["designs"], "policy_weights": result["policy"]["weights"],
              "tuning_touched": result["tuning_touched"], "reading": reading}  # fmt: skip
    return [
        plotting.write_text("benchmark.md", benchmark_markdown(result, reading)),
        plotting.write_json("benchmark.json", record),
        plotting.write_text("benchmark_leaderboard.md", leaderboard_markdown(result)),
    ]


def benchmark_points(result):
    """Per task and entry: mean RMS and abs peak error fault-free and over the faults (MPa),
    as :func:`molding.reporting.plotting.plot_benchmark` takes them.

    Parameters
    ----------
    result : dict
        The benchmark.

    Returns
    -------
    dict
    """
    out = {}
    for task in result["tasks"]:
        rms, peak = _fault_means(result, task), _fault_means(result, task, "abs_peak_error")
        out[task] = {e: (_mean(result, e, task, "none", "rms_error"),
                         _mean(result, e, task, "none", "abs_peak_error"), rms[e], peak[e])
                     for e in _entries(result)}  # fmt: skip
    return out
