"""What the press integrator's speed costs in accuracy (an experiment-layer check).

The press (:mod:`molding.press.machine`) is integrated by error-controlled TR-BDF2
steps (``integrator="trbdf2"``, the default). This module replays the paper's
experiments with four integrations of the *same* physics and compares each
with a fine reference:

* ``reference``: the first-order linearly implicit Euler at 0.0625 ms
  (independent of the new scheme);
* ``old_default``: the same Euler at 0.25 ms (the press before TR-BDF2);
* ``new_default``: TR-BDF2 with the parameters as given;
* ``new_fine``: TR-BDF2 with a 4x smaller largest step and a 64x smaller
  tolerance (the local error of a second-order step scales as h^3, so this
  is the 4x finer step of a fixed-step comparison).

Quantities and tolerances (:data:`TOLERANCES`), noise-free press unless said:

* static experiment (Table 2, each opening 10-80 %, dt 0.04 s) and dynamic
  experiment (Table 1, cycle 0, dt 0.02 s): peak within 0.05 MPa, fill time
  (the first packing sample) within one sample, filling slope within 1 % and
  tau_p (eq 33) within 5 %. Slope and tau_p are computed on the *reference's*
  windows (its phase labels): a switch-over that falls within a fraction of
  a millisecond of a sample boundary moves both windows by a whole sample,
  which changes the number (by up to 90 % for tau_p at 40 ms sampling) but
  says nothing about the integration;
  In the dynamic experiment also the filling-record length within one sample
  and the true cavity pressure within 0.05 MPa wherever both runs are in the
  same phase before freeze-off;
* CP-1..CP-4 (Table 3 with the observer, transducer noise and quantisation
  on, as in the notebooks): the trajectory (true pressure, valve opening)
  over the first 0.3 s of closed-loop action within 0.05 MPa and 1 %; and,
  over ``n_cycles`` cycles, the means of the realised slope, the RMS
  tracking error and the peak within two standard errors of the reference's.
  The adaptive loop amplifies a one-ADC-step (0.01 MPa) difference in one
  reading to valve swings across the whole range within a second or two (the
  Euler at 0.25 ms and at 0.0625 ms part that way), so pointwise agreement
  over a whole cycle is not a property any integrator can have; the cycle
  statistics are what the claims use.

Pressures in MPa, time in s, opening in %.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from molding import experiments as ex
from molding.algorithms.controllers import pole_from_time_constant
from molding.experiments.batch import run_closed_loop_batch
from molding.press.machine import STRUCTURES, load_machine_params
from molding.utils.paths import atomic_write_text

__all__ = [
    "integrator_configs",
    "integrator_accuracy",
    "structures_accuracy",
    "accuracy_markdown",
    "write_accuracy",
    "TOLERANCES",
    "CONFIGS",
]

#: Integrations compared, in table order (the first is the reference).
CONFIGS = ("reference", "old_default", "new_default", "new_fine")

#: quantity -> (tolerance, unit, how the error is taken).
TOLERANCES = {
    "static_peak": (0.05, "MPa", "abs"),
    "static_fill_time": (1.0, "samples", "abs"),
    "static_slope": (0.01, "1", "rel"),
    "static_tau_p": (0.05, "1", "rel"),
    "dynamic_peak": (0.05, "MPa", "abs"),
    "dynamic_fill_time": (1.0, "samples", "abs"),
    "dynamic_filling_samples": (1.0, "samples", "abs"),
    "dynamic_slope": (0.01, "1", "rel"),
    "dynamic_tau_p": (0.05, "1", "rel"),
    "dynamic_p_true": (0.05, "MPa", "abs"),
    "cp_p_true_first_0.3s": (0.05, "MPa", "abs"),
    "cp_u_first_0.3s": (1.0, "%", "abs"),
    "cp_mean_realized_slope": (2.0, "s.e.", "se"),
    "cp_mean_rms_error": (2.0, "s.e.", "se"),
    "cp_mean_peak": (2.0, "s.e.", "se"),
}

#: The observer pole of the CP runs: tau_o = 0.04 s at dt = 0.02 s (Table 3).
OBSERVER_POLE = pole_from_time_constant(0.04, 0.02)


def integrator_configs(params=None):
    """The four integrations of :data:`CONFIGS` of a press.

    Parameters
    ----------
    params : MachineParams, optional
        The press (default the calibrated reference press).

    Returns
    -------
    dict
        ``{name: MachineParams}``: the Euler reference, the old default, the new default and
        the new default 4x finer.
    """
    params = load_machine_params() if params is None else params
    return {
        "reference": params.replace(integrator="euler", substep=6.25e-5),
        "old_default": params.replace(integrator="euler", substep=2.5e-4),
        "new_default": params.replace(integrator="trbdf2"),
        "new_fine": params.replace(
            integrator="trbdf2", substep=params.substep / 4, tolerance=params.tolerance / 64
        ),
    }


def _quiet(params):
    return params.replace(pressure_noise=0.0, nozzle_noise=0.0, quantisation=0.0)


def _on_windows(record, reference):
    """``record`` with the reference's phase labels and sample times, so that the
    metrics use the same windows (the state time accumulates the steps, so it
    differs in the last bits between integrations)."""
    return replace(record, phase=reference.phase, t=reference.t)


def _record_metrics(record, reference, prefix):
    """Peak, fill time (samples), slope and tau_p of ``record`` on the reference's windows."""
    slope, peak, tau, _ = ex.static_metrics(_on_windows(record, reference))
    i_pack = ex.phase_start(record, "packing")
    return {
        f"{prefix}_peak": peak,
        f"{prefix}_fill_time": np.nan if i_pack is None else i_pack + 1,
        f"{prefix}_slope": slope,
        f"{prefix}_tau_p": tau,
    }


def _static(cfg, openings):
    res = {n: ex.static_open_loop(openings, 1, dt=0.04, params=_quiet(p)) for n, p in cfg.items()}
    ref = res["reference"].records
    return [
        (
            f"static {u:g} %",
            {n: _record_metrics(r.records[i], ref[i], "static") for n, r in res.items()},
        )
        for i, u in enumerate(openings)
    ]


def _dynamic(cfg):
    recs = {n: ex.dynamic_open_loop(params=_quiet(p)) for n, p in cfg.items()}
    ref = recs["reference"]
    rows = {}
    for name, r in recs.items():
        same = (r.phase == ref.phase) & (ref.phase != "holding")
        rows[name] = {
            **_record_metrics(r, ref, "dynamic"),
            "dynamic_filling_samples": float(r.mask("filling").sum()),
            "dynamic_p_true": np.where(same, r.p_true, np.nan),
        }
    return [("dynamic (Table 1)", rows)]


def _cp(cfg, n_cycles, seed, theta0):
    out = []
    for cp in ("CP-1", "CP-2", "CP-3", "CP-4"):
        s = ex.table3_settings(cp)
        rows = {}
        for name, p in cfg.items():
            b = run_closed_loop_batch(
                n_cycles, s["forgetting"], 0.7, s["u_min"], s["u_max"], s["slope"],
                observer_pole=OBSERVER_POLE, seed=seed, duration=6.0, theta0=theta0,
                params=p, progress=False,
            )  # fmt: skip
            k0 = int(np.argmax(b.active[0]))
            win = slice(k0, k0 + int(round(0.3 / b.dt)))
            rows[name] = {
                "cp_p_true_first_0.3s": b.p_true[0, win],
                "cp_u_first_0.3s": b.u[0, win],
                **{f"cp_mean_{k}": b.metrics[k] for k in ("realized_slope", "rms_error", "peak")},
            }
        out.append((cp, rows))
    return out


def _error(kind, value, ref):
    value, ref = np.asarray(value, float), np.asarray(ref, float)
    if kind == "se":
        ok_v, ok_r = value[np.isfinite(value)], ref[np.isfinite(ref)]
        se = np.sqrt(ok_v.var(ddof=1) / len(ok_v) + ok_r.var(ddof=1) / len(ok_r))
        return float(abs(ok_v.mean() - ok_r.mean()) / se) if se > 0 else 0.0
    diff = np.abs(value - ref)
    if kind == "rel":
        diff = diff / np.abs(ref)
    return float(np.nanmax(diff)) if np.any(np.isfinite(diff)) else float("nan")


def integrator_accuracy(params=None, seed=0, n_cycles=20, openings=ex.TEXT_OPENINGS):
    """Errors of the integrations of :data:`CONFIGS` against the reference.

    Parameters
    ----------
    params : MachineParams, optional
        The press (default the calibrated one); only its integration changes.
    seed : int
        Press seed of the CP cycles.
    n_cycles : int
        CP cycles per experiment and integration for the mean comparisons.
    openings : sequence of float
        Static openings (%).

    Returns
    -------
    list of dict
        One row per experiment and quantity: ``structure`` (the press's
        :attr:`~molding.press.MachineParams.structure_name`), ``experiment``, ``quantity``,
        ``unit``, ``tolerance``, ``reference`` (its value, NaN for
        trajectories), then the error of ``old_default``, ``new_default`` and
        ``new_fine`` against it (absolute, relative or in standard errors, see
        :data:`TOLERANCES`), ``new_default_vs_fine`` (the new default against
        the new scheme at the finer step) and ``new_within`` (the three errors
        of the new scheme within the tolerance).
    """
    cfg = integrator_configs(params)
    theta0 = ex.default_theta0(seed, cfg["reference"])
    groups = _static(cfg, openings) + _dynamic(cfg) + _cp(cfg, n_cycles, seed, theta0)
    table = []
    for experiment, rows in groups:
        ref = rows["reference"]
        for quantity, value in ref.items():
            tol, unit, kind = TOLERANCES[quantity]
            row = {
                "structure": cfg["new_default"].structure_name,
                "experiment": experiment,
                "quantity": quantity,
                "unit": unit if kind != "rel" else "relative",
                "tolerance": tol,
                "reference": float(np.mean(value))
                if np.ndim(value) == 0 or kind == "se"
                else np.nan,
            }
            for name in CONFIGS[1:]:
                row[name] = _error(kind, rows[name][quantity], value)
            fine = rows["new_fine"][quantity]
            row["new_default_vs_fine"] = _error(kind, rows["new_default"][quantity], fine)
            row["new_within"] = bool(
                max(row["new_default"], row["new_fine"], row["new_default_vs_fine"]) <= tol
            )
            table.append(row)
    return table


def structures_accuracy(params=None, seed=0, n_cycles=20, openings=ex.TEXT_OPENINGS):
    """:func:`integrator_accuracy` on the press's own structure and on every structural
    variant (:data:`molding.press.STRUCTURES`) with the same parameters.

    Parameters
    ----------
    params : MachineParams, optional
        The press (default the calibrated one).
    seed, n_cycles, openings
        As :func:`integrator_accuracy`.

    Returns
    -------
    list of dict
        The rows of :func:`integrator_accuracy` per structure, the press's own first.
    """
    params = load_machine_params() if params is None else params
    presses = [params] + [params.replace(**{name: choice})
                          for name, choices in STRUCTURES.items() for choice in choices[1:]]  # fmt: skip
    return [row for p in presses for row in integrator_accuracy(p, seed, n_cycles, openings)]


#: Columns of ``results/integrator_accuracy.csv``.
COLUMNS = (
    "structure", "experiment", "quantity", "unit", "tolerance", "reference",
    "old_default", "new_default", "new_fine", "new_default_vs_fine", "new_within",
)  # fmt: skip


def accuracy_markdown(table):
    """The accuracy table as Markdown (errors to 2 significant digits).

    Parameters
    ----------
    table : list of dict
        Rows of :func:`integrator_accuracy`.

    Returns
    -------
    str
        The Markdown table.
    """
    head = (
        "| structure | experiment | quantity | unit | tolerance | old default (Euler 0.25 ms) "
        "| new default (TR-BDF2) | new, 4x finer | new vs 4x finer | within |"
    )
    lines = [head, "|---|---|---|---|---|---|---|---|---|---|"]
    for r in table:
        cells = [r["structure"], r["experiment"], r["quantity"], r["unit"],
                 f"{r['tolerance']:g}"]  # fmt: skip
        cells += [f"{r[k]:.2g}" for k in ("old_default", "new_default", "new_fine")]
        cells += [f"{r['new_default_vs_fine']:.2g}", "yes" if r["new_within"] else "**no**"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_accuracy(table, csv_path, md_path):
    """Write the accuracy table as CSV (units in the ``unit`` column) and Markdown, atomically.

    Parameters
    ----------
    table : list of dict
        Rows of :func:`integrator_accuracy`.
    csv_path, md_path : str or pathlib.Path
        The two files.
    """
    lines = [",".join(COLUMNS)]
    for r in table:
        lines.append(
            ",".join(str(r[k]) if isinstance(r[k], str | bool) else f"{r[k]:.6g}" for k in COLUMNS)
        )
    atomic_write_text(csv_path, "\n".join(lines) + "\n")
    atomic_write_text(md_path, accuracy_markdown(table))
