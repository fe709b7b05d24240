"""A controller of the contract on the benchmark's evaluation presses, beside the paper's STR.

:func:`evaluate_controller` runs a controller (a factory of contract controllers,
:mod:`molding.testbed.contract`) on a task of Table 3 (:data:`BENCHMARK_TASKS`) and a fault scenario on
the first cycles of every evaluation press (:mod:`molding.benchmark.partition`), the faults' onsets
and sizes drawn per cycle (:func:`molding.press.scenarios.draw_faults`), and returns the metrics
per press and cycle on the true cavity pressure. :func:`paired_differences` takes the paired differences
against another controller on the same presses and cycles, counted when beyond
:data:`SE_BOUND` standard errors; :func:`benchmark_summary` the mean, the worst press and the CVaR at
90 % over press x cycle. ``python -m molding benchmark --controller package.module:Factory``
prints a user's controller beside the paper's plain STR. Pressures in MPa, opening in %.
"""

from __future__ import annotations

import argparse
import importlib
import math

import numpy as np

from molding.benchmark.partition import benchmark_cycles, split
from molding.testbed import cvar, make_task, paper_controllers, run_controller

__all__ = [
    "BENCHMARK_TASKS",
    "BENCHMARK_METRICS",
    "METRIC_NAMES",
    "PEAK_SD",
    "SE_BOUND",
    "evaluate_controller",
    "paired_differences",
    "benchmark_summary",
    "peak_sd",
    "load_factory",
]

#: The benchmark's tasks: (slope, u_min, u_max) of Table 3 (CP-1 and CP-2 differ only in the
#: STR's forgetting factor, so they are one task, named CP-2 here).
BENCHMARK_TASKS = {name: make_task(name) for name in ("CP-2", "CP-3", "CP-4")}
#: The per-cycle metrics (all errors: lower is better): ``(name, unit, meaning)``.
BENCHMARK_METRICS = (
    ("rms_error", "MPa", "RMS of true pressure minus set-point over the closed-loop fill"),
    ("abs_peak_error", "MPa", "|highest true pressure - p_pp| (eq 34)"),
    ("abs_switch_over_error", "MPa", "|true pressure - set-point| at switch-over"),
    ("saturated", "1", "share of the closed-loop fill with the valve at a bound"),
    ("u_tv", "%", "total variation of the valve command in closed loop"),
)
#: Their names, in order.
METRIC_NAMES = tuple(name for name, _, _ in BENCHMARK_METRICS)
#: The per-press statistic beside them: the cycle-to-cycle SD of the peak pressure.
PEAK_SD = ("peak_sd", "MPa", "SD over a press's cycles of the peak pressure (of p_peak - p_pp)")
#: A paired difference counts when beyond this many standard errors.
SE_BOUND = 2.0


def evaluate_controller(factory, task="CP-2", scenario="none", presses=None, n_cycles=5, seed=0,
             drawn=True):  # fmt: skip
    """Per-cycle metrics of a controller on evaluation presses.

    Parameters
    ----------
    factory : callable
        Returns a new contract controller; called once per press (an adaptive controller
        starts afresh on each, and learns from cycle to cycle within it).
    task : str or Task, default "CP-2"
        A key of :data:`BENCHMARK_TASKS` or a task.
    scenario : str, default "none"
        Fault scenario (:data:`molding.press.scenarios.SCENARIOS`).
    presses : list of str, optional
        Default the evaluation presses of the split.
    n_cycles : int, default 5
        The first cycles of each press.
    seed : int, default 0
        Press seed.
    drawn : bool, default True
        Draw each cycle's fault onset and size.

    Returns
    -------
    dict
        ``presses``, ``cycles``, ``task`` and, per name of :data:`BENCHMARK_METRICS` and for
        the signed ``peak_error``, an array ``(presses, cycles)``.
    """
    task = BENCHMARK_TASKS.get(task, task) if isinstance(task, str) else task
    presses = split()["evaluation"] if presses is None else list(presses)
    cycles = benchmark_cycles("evaluation", n_cycles)
    rows = {name: [] for name in (*METRIC_NAMES, "peak_error")}
    for press in presses:
        roll = run_controller(factory(), presses=press, seeds=seed, cycles=cycles,
                              scenarios=scenario, task=make_task(task), drawn=drawn)  # fmt: skip
        m = roll.metrics
        for name, value in (
            ("rms_error", m["rms_error"]), ("abs_peak_error", np.abs(m["peak_error"])),
            ("peak_error", m["peak_error"]),
            ("abs_switch_over_error", np.abs(m["switch_over_error"])),
            ("saturated", m["saturated"]), ("u_tv", m["u_tv"]),
        ):  # fmt: skip
            rows[name].append(value)
    out = {"presses": presses, "cycles": cycles, "task": make_task(task).name}
    return {**out, **{name: np.array(v, float) for name, v in rows.items()}}


def benchmark_summary(result):
    """Mean, worst press and CVaR over press x cycle of every metric.

    Parameters
    ----------
    result : dict
        From :func:`evaluate_controller`.

    Returns
    -------
    dict
        ``{metric: {"mean", "worst_press", "worst_press_mean", "cvar90", "per_press"}}`` over
        the finite values (a metric no cycle has, e.g. the switch-over error of cycles that
        never switch over: NaN, worst press None), plus ``peak_sd`` (:func:`peak_sd`):
        ``{"mean", "per_press"}``.
    """
    out = {}
    for name in METRIC_NAMES:
        x = np.asarray(result[name], float)
        seen = np.isfinite(x)
        n = seen.sum(axis=1)
        per_press = np.where(n > 0, np.where(seen, x, 0.0).sum(axis=1) / np.maximum(n, 1), np.nan)
        has = np.isfinite(per_press)
        worst = int(np.argmax(np.where(has, per_press, -np.inf))) if has.any() else None
        out[name] = {"mean": float(x[seen].mean()) if seen.any() else math.nan,
                     "worst_press": None if worst is None else result["presses"][worst],
                     "worst_press_mean": math.nan if worst is None else float(per_press[worst]),
                     "cvar90": cvar(x, 0.9), "per_press": [float(m) for m in per_press]}  # fmt: skip
    sd = peak_sd(result)
    mean = float(sd[np.isfinite(sd)].mean()) if np.isfinite(sd).any() else math.nan
    out["peak_sd"] = {"mean": mean, "per_press": [float(x) for x in sd]}
    return out


def peak_sd(result):
    """The cycle-to-cycle SD of the peak pressure on each press (MPa; NaN with fewer than two
    cycles of a peak).

    Parameters
    ----------
    result : dict
        From :func:`evaluate_controller`.

    Returns
    -------
    numpy.ndarray
        One per press.
    """
    x = np.asarray(result["peak_error"], float)
    out = np.full(x.shape[0], np.nan)
    for i, row in enumerate(x):
        row = row[np.isfinite(row)]
        if row.size > 1:
            out[i] = float(np.std(row, ddof=1))
    return out


def paired_differences(mine, reference):
    """Paired differences of two controllers' metrics over shared presses and cycles.

    Parameters
    ----------
    mine, reference : dict
        From :func:`evaluate_controller` on the same presses, cycles, task and scenario.

    Returns
    -------
    dict
        ``{metric: {"difference", "se", "pairs", "verdict"}}``: the mean of ``mine -
        reference`` over the pairs where both are finite (press x cycle; for ``peak_sd`` the
        presses), its standard error, and ``"better"`` or ``"worse"`` when beyond
        :data:`SE_BOUND` standard errors (lower is better), else ``"no difference"``.

    Raises
    ------
    ValueError
        If the two ran on other presses or cycles.
    """
    if mine["presses"] != reference["presses"] or not np.array_equal(
        mine["cycles"], reference["cycles"]
    ):
        raise ValueError("the two results must share their presses and cycles")
    out = {}
    pairs = {name: mine[name] - reference[name] for name in METRIC_NAMES}
    pairs["peak_sd"] = peak_sd(mine) - peak_sd(reference)
    for name, diff in pairs.items():
        d = np.asarray(diff, float).reshape(-1)
        d = d[np.isfinite(d)]
        mean = float(d.mean()) if d.size else math.nan
        se = float(d.std(ddof=1) / math.sqrt(d.size)) if d.size > 1 else math.nan
        verdict = "no difference"
        if d.size > 1 and abs(mean) > SE_BOUND * se:
            verdict = "better" if mean < 0 else "worse"
        out[name] = {"difference": mean, "se": se, "pairs": int(d.size), "verdict": verdict}
    return out


def load_factory(spec):
    """A controller factory named ``package.module:Factory``.

    Parameters
    ----------
    spec : str
        The module (importable) and the name in it of a callable that returns a contract
        controller (a class is one).

    Returns
    -------
    callable

    Raises
    ------
    ValueError
        If ``spec`` is not of that form or names nothing callable.
    """
    module, sep, name = str(spec).partition(":")
    if not sep or not module or not name:
        raise ValueError(f"controller must be 'package.module:Factory', got {spec!r}")
    try:
        obj = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"controller {spec!r} cannot be loaded: {exc}") from exc
    if not callable(obj):
        raise ValueError(f"controller {spec!r} is not callable")
    return obj


def _table(name, mine, ref, diff):
    lines = [f"| metric | {name} | paper's STR (plain) | difference (+- s.e.) | verdict |",
             "|---|---|---|---|---|"]  # fmt: skip
    for metric, unit, _ in (*BENCHMARK_METRICS, PEAK_SD):
        d = diff[metric]
        lines.append(
            f"| {metric} ({unit}) | {mine[metric]['mean']:.4g} | {ref[metric]['mean']:.4g} | "
            f"{d['difference']:+.3g} +- {d['se']:.2g} | {d['verdict']} |"
        )
    return "\n".join(lines)


def main(argv=None):
    """``python -m molding benchmark``: a user's controller beside the paper's plain STR."""
    ap = argparse.ArgumentParser(
        prog="python -m molding benchmark",
        description="Run a controller of the contract on the benchmark's evaluation presses "
        "and print its metrics beside the paper's plain STR, with paired differences.",
    )
    ap.add_argument("--controller", required=True, help="package.module:Factory")
    ap.add_argument("--task", default="CP-2", choices=sorted(BENCHMARK_TASKS))
    ap.add_argument("--scenario", default="none", help="a fault scenario (default none)")
    ap.add_argument("--cycles", type=int, default=3, help="cycles per press (default 3)")
    ap.add_argument(
        "--presses", default=None, help="comma-separated names (default the evaluation presses)"
    )
    a = ap.parse_args(argv)
    factory = load_factory(a.controller)
    presses = None if a.presses is None else [p for p in a.presses.split(",") if p]
    kw = {"task": a.task, "scenario": a.scenario, "presses": presses, "n_cycles": a.cycles}
    mine = evaluate_controller(factory, **kw)
    ref = evaluate_controller(paper_controllers(a.task)["STR plain"], **kw)
    name = getattr(factory, "__name__", a.controller)
    print(f"{a.task}, scenario {a.scenario}: {len(mine['presses'])} presses x {a.cycles} cycles "
          f"({', '.join(mine['presses'])})")  # fmt: skip
    print(
        _table(name, benchmark_summary(mine), benchmark_summary(ref), paired_differences(mine, ref))
    )
    return 0
