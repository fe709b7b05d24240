"""``python -m molding identify RECORD.csv``: a recorded cycle of your press, answered as the
paper answers for its own (:func:`molding.experiments.records.identify_record`), printed and
written as JSON, CSV and one figure.

Usage::

    python -m molding identify RECORD.csv [--output DIR] [--columns t=time_s,p=cavity_MPa]
        [--units p=bar,t=ms] [--u-range 0,10] [--dt 0.02]
        [--t1 0.7] [--forgetting 0.75] [--slope 3.1] [--u-min 0.5] [--u-max 90]

The record is read as a press or a data logger exports it (:mod:`molding.experiments.exports`:
byte-order mark, comment lines, semicolons and decimal commas; units from the headers or
``--units``; a command signal with ``--u-range``; timestamps placed on their grid; a faster
record resampled to ``--dt``). ``--t1`` and ``--forgetting`` are per design sample; without
them the paper's values (per 20 ms) are translated to ``--dt``
(:func:`molding.experiments.records.per_sample`).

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

__all__ = ["identify_file", "report_text", "write_report", "parse_columns", "parse_pairs",
           "parse_range", "export_markdown"]  # fmt: skip

#: The files :func:`write_report` writes.
FILES = ("identify.json", "table4.csv", "closed_loop.csv", "identify.svg")


def parse_pairs(text, option="columns"):
    """An option of ``NAME=VALUE`` pairs (``--columns``, ``--units``) as a mapping.

    Parameters
    ----------
    text : str
        ``NAME=VALUE`` pairs separated by commas; empty for none.
    option : str, default "columns"
        The option's name, for errors.

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        For an item that is not ``NAME=VALUE``.

    Examples
    --------
    >>> parse_pairs("p=bar, t=ms", "units")
    {'p': 'bar', 't': 'ms'}
    """
    out = {}
    for item in filter(None, (s.strip() for s in (text or "").split(","))):
        name, sep, value = item.partition("=")
        if not sep or not value.strip():
            example = "t=time_s" if option == "columns" else "p=bar"
            raise ValueError(
                f"{option}: {item!r} is not NAME={'HEADER' if option == 'columns' else 'UNIT'} (e.g. {example})"
            )
        out[name.strip()] = value.strip()
    return out


def parse_range(text):
    """``--u-range LOW,HIGH`` as a pair of floats (None for an empty text).

    Parameters
    ----------
    text : str or None

    Returns
    -------
    tuple of float or None

    Raises
    ------
    ValueError
        For anything but two numbers.

    Examples
    --------
    >>> parse_range("0,10")
    (0.0, 10.0)
    """
    if not text:
        return None
    parts = [s.strip() for s in text.split(",")]
    try:
        low, high = (float(s) for s in parts)
    except ValueError:
        raise ValueError(f"u_range: {text!r} is not LOW,HIGH (e.g. 0,10 for 0-10 V)") from None
    return low, high


def parse_columns(text):
    """The ``--columns`` option as a mapping: :func:`parse_pairs` of ``NAME=HEADER`` pairs.

    Parameters
    ----------
    text : str
        ``NAME=HEADER`` pairs separated by commas (names of
        :data:`~molding.experiments.records.RECORD_COLUMNS`); empty for none.

    Returns
    -------
    dict

    Examples
    --------
    >>> parse_columns("t=time_s, p=cavity_MPa")
    {'t': 'time_s', 'p': 'cavity_MPa'}
    """
    return parse_pairs(text, "columns")


def identify_file(path, output=None, columns=None, units=None, u_range=None,
                  dt=records.DESIGN_DT, **options):  # fmt: skip
    """Read a record, answer it as the paper answers for its press and optionally write the report.

    Parameters
    ----------
    path : path
        The CSV record (:func:`~molding.experiments.records.read_record`).
    output : path, optional
        A folder to write the report into (:func:`write_report`); None writes nothing.
    columns : dict, optional
        Headers that differ from :data:`~molding.experiments.records.RECORD_COLUMNS`.
    units, u_range, dt : optional
        The units of columns whose headers do not carry them, a command signal's range, the
        design's sampling interval (s) (:func:`~molding.experiments.records.read_record`).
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
    record = records.read_record(path, columns, units, u_range, dt)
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


def _read_lines(read):
    """What was read and what it became, as lines of the printed report."""
    if not read:
        return []
    f, s = read["format"], read["sampling"]
    out = [f"read: {f['delimiter']}-delimited, decimal mark {f['decimal_mark']!r}"
           + (", byte-order mark" if f["byte_order_mark"] else "")
           + (f", {f['comment_lines']} comment line(s)" if f["comment_lines"] else "")]  # fmt: skip
    for name, c in read["columns"].items():
        how = (f"{c['unit']} {c['range'][0]:g}-{c['range'][1]:g} -> 0-100 %" if "range" in c
               else f"{c['unit']} x {c['factor']:g} -> {c['to']}")  # fmt: skip
        out.append(f"  {name}: column {c['header']!r}, {how}")
    out.append(f"  sampled every {s['record_dt_s']:g} s (largest deviation from the grid "
               f"{s['grid_deviation_max_s']:.3g} s, tolerance {s['grid_tolerance_s']:.3g} s)")  # fmt: skip
    if s["resampled"]:
        r = s["resampled"]
        out.append(f"  resampled to the design's {r['to_dt_s']:g} s (x {r['up']}/{r['down']}): "
                   f"{r['method']}")  # fmt: skip
    return out


def _per_sample_lines(ps):
    """The paper's per-20-ms values translated to the design's interval, when they were."""
    if not ps["translated"] or ps["dt_s"] == ps["paper"]["dt_s"]:
        return []
    lam = ", ".join(f"{x:.4g}" for x in ps["lambdas"])
    return [f"per design sample of {ps['dt_s']:g} s (the paper's values are per "
            f"{ps['paper']['dt_s']:g} s, raised to dt/{ps['paper']['dt_s']:g}): "
            f"{', '.join(ps['translated'])} translated; lambdas {lam}"]  # fmt: skip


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
    out = [f"record: {report['record']}", *_read_lines(report.get("read"))]
    out += [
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
        *_per_sample_lines(d["per_sample"]),
        f"STR design (eq 26) on the first-order fit at lambda = {d['forgetting']:.4g}: a1 = "
        f"{d['a1']:.4f}, b1 = {d['b1_MPa_per_percent']:.5f} MPa/%, t1 = {d['t1']:.4g}: g0 = "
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


def export_markdown(path, command, report, reference, head=4):
    """Markdown of one export read end to end: its first lines, the command, what was read and
    the answers beside those of the record it was written from.

    Parameters
    ----------
    path : path
        The export (CSV).
    command : str
        The ``python -m molding identify`` command that reads it.
    report, reference : dict
        :func:`~molding.experiments.records.identify_record` of the export and of the record.
    head : int, default 4
        Lines of the file shown.

    Returns
    -------
    str
    """
    raw = Path(path).read_bytes()
    first = raw.decode("utf-8-sig").splitlines()[:head]
    bom = " (after a UTF-8 byte-order mark)" if raw.startswith(b"\xef\xbb\xbf") else ""
    rows = []
    for label, get, unit in (
        ("a1", lambda r: r["design"]["a1"], ""),
        ("b1", lambda r: r["design"]["b1_MPa_per_percent"], " MPa/%"),
        ("tau_p", lambda r: r["packing"]["tau_p_s"], " s"),
        ("filling window", lambda r: (r["window"]["first_sample"], r["window"]["last_sample"]), ""),
    ):
        a, b = get(report), get(reference)
        if isinstance(a, tuple):
            rows.append(f"| {label} | samples {a[0]}-{a[1]} | samples {b[0]}-{b[1]} | |")
        else:
            rows.append(f"| {label} | {a:.5g}{unit} | {b:.5g}{unit} | {100 * (a / b - 1):+.2f} % |")
    read = "\n".join(_read_lines(report["read"]))
    return (
        f"The file's first {head} lines{bom}:\n\n```text\n" + "\n".join(first) + "\n```\n\n"
        f"```text\n{command}\n```\n\nreads it as\n\n```text\n{read}\n```\n\n"
        "| answer | this export | the record it was written from | difference |\n"
        "|---|---|---|---|\n" + "\n".join(rows) + "\n"
    )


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
    ap.add_argument("--units", default="",
                    help="units of columns whose headers do not carry them, NAME=UNIT,... "
                         "(t: s, ms; p, p_n: MPa, bar, kPa, psi; u: percent, fraction)")  # fmt: skip
    ap.add_argument("--u-range", default="",
                    help="the valve command signal's values at 0 %% and 100 %%, LOW,HIGH "
                         "(e.g. 0,10 for 0-10 V)")  # fmt: skip
    ap.add_argument("--dt", type=float, default=records.DESIGN_DT,
                    help="the design's sampling interval, s (default the paper's 0.02)")  # fmt: skip
    ap.add_argument("--t1", type=float, default=None,
                    help=f"closed-loop pole per design sample (default {LOOP.t1}, per 0.02 s)")  # fmt: skip
    ap.add_argument("--forgetting", type=float, default=None,
                    help=f"per design sample (default {defaults['forgetting']}, per 0.02 s)")  # fmt: skip
    ap.add_argument("--slope", type=float, default=defaults["slope"], help="MPa/s")
    ap.add_argument("--u-min", type=float, default=defaults["u_min"], help="%%")
    ap.add_argument("--u-max", type=float, default=defaults["u_max"], help="%%")
    ap.add_argument("--tau-o", type=float, default=records.TAU_O, help="observer, s")
    a = ap.parse_args(argv)
    output = a.output or f"{Path(a.record).stem}-identify"
    try:
        _, report = identify_file(
            a.record, output=output, columns=parse_columns(a.columns),
            units=parse_pairs(a.units, "units"), u_range=parse_range(a.u_range), dt=a.dt,
            t1=a.t1, forgetting=a.forgetting, slope=a.slope, u_min=a.u_min, u_max=a.u_max,
            tau_o=a.tau_o,
        )  # fmt: skip
    except ValueError as exc:
        print(f"python -m molding identify: {exc}", file=sys.stderr)
        return 2
    sys.stdout.write(report_text(report))
    print(f"written: {', '.join(str(Path(output) / f) for f in FILES)}")
    return 0
