"""``python -m molding identify RECORD.csv``: a recorded cycle of your press, answered as the
paper answers for its own (:func:`molding.experiments.records.identify_record`), printed and
written as JSON, CSV and one figure.

Usage::

    python -m molding identify RECORD.csv [--output DIR] [--columns t=time_s,p=cavity_MPa]
        [--t1 0.7] [--forgetting 0.75] [--slope 3.1] [--u-min 0.5] [--u-max 90]

writes, in ``DIR`` (default ``RECORD-identify`` beside the current directory's files):
``identify.json`` (everything below), ``table4.csv`` (V_N and FPE of both model orders at
each forgetting factor, every reading of y_e), ``closed_loop.csv`` (the simulated loops) and
``identify.svg``. Bad input raises ``ValueError`` naming the file, row and column, and
nothing is written.
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

from molding.experiments import records
from molding.experiments.identification import IDENT_KEYS
from molding.experiments.settings import LOOP
from molding.utils import paths

__all__ = ["identify_file", "report_text", "write_report", "parse_columns"]

#: The files :func:`write_report` writes.
FILES = ("identify.json", "table4.csv", "closed_loop.csv", "identify.svg")


def parse_columns(text):
    """The ``--columns`` option as a mapping.

    Parameters
    ----------
    text : str
        ``NAME=HEADER`` pairs separated by commas (names of
        :data:`~molding.experiments.records.RECORD_COLUMNS`); empty for none.

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        For an item that is not ``NAME=HEADER``.

    Examples
    --------
    >>> parse_columns("t=time_s, p=cavity_MPa")
    {'t': 'time_s', 'p': 'cavity_MPa'}
    """
    out = {}
    for item in filter(None, (s.strip() for s in (text or "").split(","))):
        name, sep, header = item.partition("=")
        if not sep or not header.strip():
            raise ValueError(f"columns: {item!r} is not NAME=HEADER (e.g. t=time_s)")
        out[name.strip()] = header.strip()
    return out


def identify_file(path, output=None, columns=None, **options):
    """Read a record, answer it as the paper answers for its press and optionally write the report.

    Parameters
    ----------
    path : path
        The CSV record (:func:`~molding.experiments.records.read_record`).
    output : path, optional
        A folder to write the report into (:func:`write_report`); None writes nothing.
    columns : dict, optional
        Headers that differ from :data:`~molding.experiments.records.RECORD_COLUMNS`.
    **options
        Passed to :func:`~molding.experiments.records.identify_record` (``t1``,
        ``forgetting``, ``slope``, ``u_min``, ``u_max``, ``tau_o``, ``lambdas``).

    Returns
    -------
    record : CycleRecord
    report : dict
        As :func:`~molding.experiments.records.identify_record` returns it.

    Raises
    ------
    ValueError
        For a bad record (naming the file, row and column) or bad options; nothing is written.
    """
    record = records.read_record(path, columns)
    report = records.identify_record(record, **options)
    if output is not None:
        write_report(record, report, output)
    return record, report


def _svg(record, report):
    from molding.reporting import plotting  # sets the deterministic SVG salt

    fig = plotting.plot_identified(record, report)
    buf = io.StringIO()
    fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None})
    plotting.plt.close(fig)
    return buf.getvalue()


def write_report(record, report, output):
    """Write the report's files into a folder, every file rendered before the first is written.

    Parameters
    ----------
    record : CycleRecord
        The record the report answers (for the figure).
    report : dict
        From :func:`~molding.experiments.records.identify_record`.
    output : path
        The folder (created): :data:`FILES`, that is ``identify.json`` (the report without the
        traces), ``table4.csv`` (MPa^2), ``closed_loop.csv`` (s, MPa, %) and ``identify.svg``
        (:func:`~molding.reporting.plotting.plot_identified`).

    Returns
    -------
    list of pathlib.Path
    """
    from molding.reporting.plotting import csv_text

    rows = report["table4"]
    table = {"model_order": [r["model_order"] for r in rows],
             "forgetting": [float(r["forgetting"]) for r in rows],
             **{f"{k}_MPa2": [float(r[k]) for r in rows] for k in IDENT_KEYS},
             "n_params": [r["n_params"] for r in rows],
             "n_samples": [r["n_samples"] for r in rows]}  # fmt: skip
    tr = report["traces"]
    loop = {"t_s": tr["plain"]["t"], "r_MPa": tr["plain"]["r"]}
    for name in ("plain", "observer"):
        loop[f"y_{name}_MPa"] = tr[name]["y"]
        loop[f"u_{name}_percent"] = tr[name]["u"]
    texts = {
        "identify.json": paths.json_text({k: x for k, x in report.items() if k != "traces"}),
        "table4.csv": csv_text(table),
        "closed_loop.csv": csv_text(loop),
        "identify.svg": _svg(record, report),
    }
    output = Path(output)
    return [paths.atomic_write_text(output / name, texts[name]) for name in FILES]


def _g(x, fmt=".4g"):
    return "-" if x is None or x != x else format(x, fmt)


def report_text(report):
    """The report as ``python -m molding identify`` prints it.

    Parameters
    ----------
    report : dict
        From :func:`~molding.experiments.records.identify_record`.

    Returns
    -------
    str
    """
    w, pk, d, cl = report["window"], report["packing"], report["design"], report["closed_loop"]
    out = [
        f"record: {report['record']}",
        f"filling window: samples {w['first_sample']}-{w['last_sample']} ({w['n_samples']} "
        f"samples, {w['t_start_s']:.3f}-{w['t_end_s']:.3f} s, t_f = {w['filling_time_s']:.3f} "
        f"s, dt = {w['dt_s']:g} s; phase from the {w['phase_source']})",
        "",
        "Table 4 (eq 35; MPa^2): V_N and FPE, a-priori prediction and simulation of the "
        "final model, each also after the burn-in",
        f"{'order':>5} {'lambda':>6} " + " ".join(f"{k:>19}" for k in IDENT_KEYS),
    ]
    for r in report["table4"]:
        out.append(f"{r['model_order']:>5} {r['forgetting']:>6.2f} "
                   + " ".join(f"{_g(r[k]):>19}" for k in IDENT_KEYS))  # fmt: skip
    out.append("")
    if pk["tau_p_s"] is None:
        out.append(f"packing (eq 33): no fit ({pk['reason']})")
    else:
        out.append(
            f"packing (eq 33): p_ef = {pk['p_ef_MPa']:.2f} MPa, p_pp = {pk['p_pp_MPa']:.2f} MPa, "
            f"tau_p = {pk['tau_p_s']:.4f} s (95 % interval {_g(pk['tau_p_95_s'][0])}-"
            f"{_g(pk['tau_p_95_s'][1])} s) -> pole t1 = exp(-dt/tau_p) = {pk['t1']:.3f}, range "
            f"{_g(pk['t1_range'][0], '.3f')}-{_g(pk['t1_range'][1], '.3f')} (eq 25, beta = tau_p)"
        )
    out += [
        f"peaks (5-sample mean): cavity {_g(report['peak']['cavity_MPa'])} MPa, nozzle "
        f"{_g(report['peak']['nozzle_MPa'])} MPa",
        f"STR design (eq 26) on the first-order fit at lambda = {d['forgetting']:g}: a1 = "
        f"{d['a1']:.4f}, b1 = {d['b1_MPa_per_percent']:.5f} MPa/%, t1 = {d['t1']:g}: g0 = "
        f"{d['g0_percent_per_MPa']:.3f} %/MPa, h = {d['h_percent_per_MPa']:.3f} %/MPa; observer "
        f"(tau_o = {d['tau_o_s']:g} s, alpha_o = {d['alpha_o']:.4f}): F = "
        f"{[round(x, 4) for x in d['observer_F']]}, G = {[round(x, 4) for x in d['observer_G']]}"
        f", H = {[round(x, 4) for x in d['observer_H']]}",
        f"closed loop on the model, slope {cl['slope_MPa_per_s']:g} MPa/s, valve "
        f"{cl['u_min_percent']:g}-{cl['u_max_percent']:g} %: plain RMS error "
        f"{cl['plain']['rms_error_MPa']:.3f} MPa (saturated {cl['plain']['saturated']:.0%}), "
        f"observer {cl['observer']['rms_error_MPa']:.3f} MPa (saturated "
        f"{cl['observer']['saturated']:.0%})",
    ]
    return "\n".join(out) + "\n"


def main(argv=None):
    defaults = records.CP2
    ap = argparse.ArgumentParser(
        prog="python -m molding identify",
        description="Answer a recorded open-loop cycle of your press as the paper answers for "
        "its own: filling window, Table 4, tau_p and the pole, the STR design, the closed loop "
        "on the identified model.",
    )
    ap.add_argument("record", help="CSV: t_s, u_percent, p_MPa (p_n_MPa and phase optional)")
    ap.add_argument("--output", help="folder for the report (default RECORD-identify here)")
    ap.add_argument(
        "--columns",
        default="",
        help="headers that differ, NAME=HEADER,... (names t, u, p, p_n, phase)",
    )
    ap.add_argument("--t1", type=float, default=LOOP.t1, help="closed-loop pole")
    ap.add_argument("--forgetting", type=float, default=defaults["forgetting"])
    ap.add_argument("--slope", type=float, default=defaults["slope"], help="MPa/s")
    ap.add_argument("--u-min", type=float, default=defaults["u_min"], help="%%")
    ap.add_argument("--u-max", type=float, default=defaults["u_max"], help="%%")
    ap.add_argument("--tau-o", type=float, default=records.TAU_O, help="observer, s")
    a = ap.parse_args(argv)
    output = a.output or f"{Path(a.record).stem}-identify"
    try:
        _, report = identify_file(
            a.record, output=output, columns=parse_columns(a.columns), t1=a.t1,
            forgetting=a.forgetting, slope=a.slope, u_min=a.u_min, u_max=a.u_max, tau_o=a.tau_o,
        )  # fmt: skip
    except ValueError as exc:
        print(f"python -m molding identify: {exc}", file=sys.stderr)
        return 2
    sys.stdout.write(report_text(report))
    print(f"written: {', '.join(str(Path(output) / f) for f in FILES)}")
    return 0
