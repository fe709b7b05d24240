"""A press's or a data logger's export of one cycle, read as it comes.

:func:`molding.experiments.records.read_record` reads a record through this module:

* **Format** (:func:`read_table`): UTF-8 with or without a byte-order mark (a spreadsheet's
  "CSV UTF-8"); lines starting with ``#`` are comments, above the header or between rows;
  the delimiter is whichever of comma, semicolon and tab splits the header into the most
  fields (a header holds no numbers, so no decimal comma can mislead it); with a semicolon or
  tab delimiter, a decimal comma is read as a decimal point (a European locale). Errors name
  the file's own line numbers (comments included) and the column's header.
* **Units** (:func:`locate`, :func:`convert`): from the header's suffix after its last
  underscore (``t_ms``, ``p_bar``, ``cavity_kPa``) or from an option (``units={"p": "bar"}``,
  ``--units p=bar``): time in s or ms, pressures in MPa, bar, kPa or psi, the valve opening in
  % (``percent``), as a fraction of one (``fraction``), or as a command signal (any other
  unit, e.g. ``u_V``) with the values it takes at 0 % and at 100 % given as ``u_range`` (``--u-range 0,10``). Everything is converted on reading
  to s, % and MPa, and the conversions are reported; an unknown unit is refused by name.
* **Sampling** (:func:`on_grid`, :func:`to_interval`): the interval is the record's mean
  step rounded to three significant digits (loggers sample at round rates), the grid centred on
  the timestamps; every timestamp
  within :data:`GRID_TOLERANCE` of an interval of its place on that grid is placed on it (the
  largest deviation is reported); a step longer than :data:`GAP` intervals is a gap and is
  refused. A record sampled faster than the design's interval (default the paper's 20 ms) is
  brought to it: the pressures through :func:`scipy.signal.resample_poly` (polyphase, a
  zero-phase Kaiser-window anti-alias filter, the ends extended along a line), the valve
  command and the phase by their value at each design instant (a command is held between
  samples; filtering it would invent openings it never had). A record sampled slower than the
  design's interval is refused: it cannot give the faster model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np

__all__ = ["TIME_UNITS", "PRESSURE_UNITS", "OPENING_UNITS", "GRID_TOLERANCE", "GAP",
           "write_export"]  # fmt: skip

#: Seconds per unit of a time column.
TIME_UNITS = {"s": 1.0, "ms": 1e-3}
#: MPa per unit of a pressure column (1 psi = 6894.757293168 Pa).
PRESSURE_UNITS = {"MPa": 1.0, "bar": 0.1, "kPa": 1e-3, "psi": 6.894757293168e-3}
#: Percent per unit of a valve-opening column; any other unit is a command signal with a range.
OPENING_UNITS = {"percent": 1.0, "fraction": 100.0}
_QUANTITY = {"t": TIME_UNITS, "u": OPENING_UNITS, "p": PRESSURE_UNITS, "p_n": PRESSURE_UNITS}
_TO = {"t": "s", "u": "percent", "p": "MPa", "p_n": "MPa"}
#: How far a timestamp may lie from its place on the uniform grid, in sampling intervals.
GRID_TOLERANCE = 0.25
#: A step longer than this many sampling intervals (the median step) is a gap.
GAP = 1.75
_DELIMITERS = (",", ";", "\t")


@dataclass
class Table:
    """The cells of an export, before any unit.

    Attributes
    ----------
    path : pathlib.Path
    header : list of str
    rows : list of tuple
        ``(line number in the file, cells)`` of every sample row.
    delimiter, decimal : str
        The field delimiter and the decimal mark read.
    bom : bool
        Whether the file began with a byte-order mark.
    comments : int
        Comment lines skipped.
    """

    path: Path
    header: list
    rows: list = field(repr=False)
    delimiter: str = ","
    decimal: str = "."
    bom: bool = False
    comments: int = 0

    def number(self, cell, line, column):
        """``cell`` as a finite float, or ``ValueError`` naming the file, line and column."""
        text = cell.strip()
        if self.decimal == ",":
            text = text.replace(",", ".")
        try:
            x = float(text)
        except ValueError:
            raise ValueError(f"{self.path}, row {line}, column {column!r}: {cell.strip()!r} "
                             "is not a number") from None  # fmt: skip
        if not math.isfinite(x):
            raise ValueError(f"{self.path}, row {line}, column {column!r}: {text} is not finite")
        return x

    def described(self):
        """What was read, for the report."""
        names = {",": "comma", ";": "semicolon", "\t": "tab"}
        return {"delimiter": names[self.delimiter], "decimal_mark": self.decimal,
                "byte_order_mark": self.bom, "comment_lines": self.comments}  # fmt: skip


def read_table(path):
    """The header and the sample rows of an export (:class:`Table`).

    Parameters
    ----------
    path : path
        The CSV file.

    Returns
    -------
    Table

    Raises
    ------
    ValueError
        When the file does not exist, or holds no header row.
    """
    import csv

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    raw = path.read_bytes()
    bom = raw.startswith(b"\xef\xbb\xbf")
    lines = raw.decode("utf-8-sig").splitlines()
    body = [
        (i, s) for i, s in enumerate(lines, start=1) if s.strip() and not s.lstrip().startswith("#")
    ]
    comments = sum(1 for s in lines if s.lstrip().startswith("#"))
    if not body:
        raise ValueError(f"{path}: empty file (a header row and samples expected)")
    head = body[0][1]
    delimiter = max(_DELIMITERS, key=lambda d: (len(head.split(d)), d == ","))
    rows = [(i, cells) for (i, _), cells in
            zip(body, csv.reader([s for _, s in body], delimiter=delimiter), strict=True)]  # fmt: skip
    header = [h.strip() for h in rows[0][1]]
    cells = (c.strip() for _, r in rows[1:] for c in r)
    comma = delimiter != "," and any("," in c and "." not in c for c in cells)
    return Table(path, header, rows[1:], delimiter, "," if comma else ".", bom, comments)


def locate(table, name, default, mapped=None, unit=None):
    """The column of quantity ``name`` and its unit.

    Parameters
    ----------
    table : Table
    name : str
        ``"t"``, ``"u"``, ``"p"`` or ``"p_n"``.
    default : str
        Its header in the package's own layout (``t_s``, ...).
    mapped : str, optional
        Its header when it is another (``--columns``).
    unit : str, optional
        Its unit when the header does not carry it, or carries another (``--units``).

    Returns
    -------
    tuple or None
        ``(column index, header, unit)``; None when the header is absent.

    Raises
    ------
    ValueError
        When the header carries no unit and none is given, or when several headers fit.
    """
    header = table.header
    if mapped is not None and unit is None and "_" not in mapped:
        raise ValueError(
            f"{table.path}: column {mapped!r} ({name}) has no unit in its header: it must end "
            f"with _<unit> (e.g. {default!r}), or its unit be given as an option"
        )
    if mapped is not None:
        found = [mapped] if mapped in header else []
    else:  # "<name>_<unit>", the unit without an underscore (p_n_MPa is not a p column)
        found = [h for h in header if h == name or (h.startswith(name + "_") and h[len(name) + 1 :]
                 and "_" not in h[len(name) + 1 :])]  # fmt: skip
    if len(found) > 1:
        raise ValueError(f"{table.path}: columns {found} all fit {name!r}: name one with --columns")
    if not found:
        return None
    h = found[0]
    suffix = h.rsplit("_", 1)[1] if "_" in h else None
    if unit is None and (suffix is None or (mapped is None and h == name)):
        raise ValueError(
            f"{table.path}: missing column {default!r} ({name}) (found {h!r}: units absent or "
            f"different?); give its unit in the header ({name}_<unit>) or as an option"
        )
    return header.index(h), h, unit or suffix


def convert(name, unit, values, u_range=None, where=""):
    """``values`` of quantity ``name`` in ``unit`` converted to s, % or MPa.

    Parameters
    ----------
    name : str
        ``"t"``, ``"u"``, ``"p"`` or ``"p_n"``.
    unit : str
        Its unit (:data:`TIME_UNITS`, :data:`PRESSURE_UNITS`, :data:`OPENING_UNITS`, or for
        ``u`` any unit of a command signal with ``u_range``).
    values : numpy.ndarray
    u_range : tuple of float, optional
        The command signal's values at 0 % and at 100 % opening.
    where : str
        The file and column, for errors.

    Returns
    -------
    converted : numpy.ndarray
    described : dict
        ``{"unit", "to", "factor"}`` or, for a signal, ``{"unit", "to", "range"}``.

    Raises
    ------
    ValueError
        For an unknown unit (naming it and the accepted ones).
    """
    known = _QUANTITY[name]
    if name == "u" and u_range is not None:
        low, high = (float(x) for x in u_range)
        if not (math.isfinite(low) and math.isfinite(high)) or low == high:
            raise ValueError(f"u_range must be two different finite values, got {u_range}")
        return (100.0 * (values - low) / (high - low),
                {"unit": unit, "to": "percent", "range": [low, high]})  # fmt: skip
    if unit not in known:
        extra = (
            ", or any unit of a command signal with u_range (--u-range LOW,HIGH)"
            if name == "u"
            else ""
        )
        raise ValueError(f"{where}: unknown unit {unit!r} of {name}; accepted "
                         f"{', '.join(known)}{extra}")  # fmt: skip
    return values * known[unit], {"unit": unit, "to": _TO[name], "factor": known[unit]}


def on_grid(t, lines, where):
    """Timestamps (s) placed on a uniform grid.

    Parameters
    ----------
    t : numpy.ndarray
        The timestamps (s), in file order.
    lines : sequence of int
        Their line numbers, for errors.
    where : str
        The file and column, for errors.

    Returns
    -------
    t : numpy.ndarray
        The grid ``t0 + k dt``: ``t0`` the first timestamp, or for jittered timestamps the
        offset that centres their deviations.
    dt : float
        The sampling interval (s): the mean step rounded to three significant digits.
    deviation : float
        The largest distance of a timestamp from its place on the grid (s).

    Raises
    ------
    ValueError
        When time does not increase, jumps a gap (a step longer than :data:`GAP` median
        steps), or strays more than :data:`GRID_TOLERANCE` intervals from the grid.
    """
    steps = np.diff(t)
    bad = np.flatnonzero(steps <= 0)
    if len(bad):
        k = bad[0]
        raise ValueError(f"{where[0]}, row {lines[k + 1]}, column {where[1]!r}: time not "
                         f"increasing ({t[k + 1]:g} s after {t[k]:g} s)")  # fmt: skip
    median = float(np.median(steps))
    gap = np.flatnonzero(steps > GAP * median)
    if len(gap):
        k = gap[0]
        raise ValueError(f"{where[0]}, row {lines[k + 1]}, column {where[1]!r}: a gap of "
                         f"{steps[k]:g} s where the record samples every {median:g} s")  # fmt: skip
    mean = (t[-1] - t[0]) / (len(t) - 1)
    dt = float(f"{mean:.3g}")
    k = np.arange(len(t))
    dev = t - (t[0] + dt * k)
    # a jittered first timestamp does not set the grid: its offset is the mean deviation's
    # (an exact record keeps its first timestamp, bit for bit)
    start = t[0] if np.max(np.abs(dev)) <= 1e-6 * dt else t[0] + float(np.mean(dev))
    grid = start + dt * k
    dev = np.abs(t - grid)
    off = np.flatnonzero(dev > GRID_TOLERANCE * dt)
    if len(off):
        k = off[0]
        raise ValueError(
            f"{where[0]}, row {lines[k]}, column {where[1]!r}: not uniformly sampled (the sample "
            f"at {t[k]:g} s lies {dev[k]:g} s from its place on the {dt:g} s grid; at most "
            f"{GRID_TOLERANCE:g} of an interval is accepted)"
        )
    return grid, dt, float(dev.max())


def to_interval(dt_record, dt, smooth, held):
    """Bring a record sampled every ``dt_record`` s to the design's interval ``dt``.

    Parameters
    ----------
    dt_record, dt : float
        The record's and the design's sampling intervals (s); ``dt_record <= dt``.
    smooth : dict
        Measured signals (pressures): anti-alias filtered and resampled.
    held : dict
        Held signals (the valve command, the phase): their value at each design instant.

    Returns
    -------
    smooth, held : dict
        The signals at the design's interval, each of one length.
    described : dict
        ``{"from_dt_s", "to_dt_s", "up", "down", "method"}``.

    Raises
    ------
    ValueError
        When ``dt_record / dt`` is not a ratio of small integers.
    """
    from scipy import signal

    ratio = Fraction(dt_record / dt).limit_denominator(10_000)
    if abs(float(ratio) - dt_record / dt) > 1e-9 * dt_record / dt:
        raise ValueError(f"the record's interval {dt_record:g} s is not a simple fraction of the "
                         f"design's {dt:g} s")  # fmt: skip
    up, down = ratio.numerator, ratio.denominator
    n = len(next(iter(held.values())))
    m = -(-n * up // down)  # ceil: the design instants inside the record
    picks = np.minimum(np.rint(np.arange(m) * (down / up)).astype(int), n - 1)
    out_smooth = {
        k: signal.resample_poly(x, up, down, padtype="line")[:m] for k, x in smooth.items()
    }
    out_held = {k: np.asarray(x)[picks] for k, x in held.items()}
    return out_smooth, out_held, {"from_dt_s": dt_record, "to_dt_s": dt, "up": up, "down": down,
                                  "method": "scipy.signal.resample_poly (Kaiser window, "
                                  "padtype='line') for the pressures; the valve command and the "
                                  "phase at each design instant"}  # fmt: skip


def write_export(record, path, delimiter=",", decimal=".", units=None, u_range=None, bom=False,
                 comments=(), every=None, jitter=0.0, rng=None):  # fmt: skip
    """Write a record the way a press's or a data logger's export may come (the inverse of
    :func:`molding.experiments.records.read_record`).

    Parameters
    ----------
    record : CycleRecord
        The cycle (its ``t``, ``u``, ``p``, ``p_n`` where finite, and ``phase``).
    path : path
        The CSV file (written atomically).
    delimiter, decimal : str
        Field delimiter (``,``, ``;`` or tab) and decimal mark (``.`` or ``,``; a comma only
        with another delimiter).
    units : dict, optional
        Units of the columns, e.g. ``{"t": "ms", "p": "bar", "p_n": "bar"}`` (default s, %,
        MPa); the opening's unit with ``u_range`` names a command signal (e.g. ``"V"``).
    u_range : tuple of float, optional
        The command signal's values at 0 % and 100 %.
    bom : bool, default False
        Begin with a UTF-8 byte-order mark.
    comments : sequence of str
        Lines written above the header, each after a ``#`` and a space.
    every : float, optional
        Sampling interval (s) of the export, a whole fraction of the record's: the pressures
        interpolated band-limited (:func:`scipy.signal.resample_poly`), the command and the
        phase held; default the record's own.
    jitter : float, default 0.0
        Largest timestamp error (s), drawn uniformly from ``rng``.
    rng : numpy.random.Generator, optional
        Needed for ``jitter``.

    Returns
    -------
    pathlib.Path
    """
    from scipy import signal

    from molding.utils import paths

    units = {**_TO, **(units or {})}
    if decimal == "," and delimiter == ",":
        raise ValueError("decimal: a decimal comma needs another delimiter (; or tab)")
    cols = {"t": record.t, "u": record.u, "p": record.p}
    if np.isfinite(record.p_n).all():
        cols["p_n"] = record.p_n
    phase = np.asarray(record.phase)
    if every is not None:
        k = int(round(record.dt / every))
        if k < 1 or abs(k * every - record.dt) > 1e-9 * record.dt:
            raise ValueError(f"every must be the record's interval {record.dt:g} s over a whole "
                             f"number, got {every}")  # fmt: skip
        n = len(record.t) * k - (k - 1)
        held = np.minimum(np.arange(n) // k, len(record.t) - 1)
        cols = {"t": record.t[0] + every * np.arange(n), "u": record.u[held],
                **{q: signal.resample_poly(cols[q], k, 1, padtype="line")[:n]
                   for q in ("p", "p_n") if q in cols}}  # fmt: skip
        phase = phase[held]
    if jitter:
        cols["t"] = cols["t"] + rng.uniform(-jitter, jitter, len(cols["t"]))
    out = {}
    for q, x in cols.items():
        unit = units[q]
        if q == "u" and u_range is not None:
            low, high = u_range
            out[f"u_{unit}"] = low + (high - low) * x / 100.0
        else:
            out[f"{q}_{unit}"] = x / _QUANTITY[q][unit]
    out["phase"] = phase

    def cell(x):
        return x if isinstance(x, str) else f"{x:.9g}".replace(".", decimal)

    lines = [f"# {c}" for c in comments] + [delimiter.join(out)]
    lines += [delimiter.join(cell(col[i]) for col in out.values()) for i in range(len(phase))]
    text = "\n".join(lines) + "\n"
    return paths.atomic_write_text(path, ("\ufeff" if bom else "") + text)
