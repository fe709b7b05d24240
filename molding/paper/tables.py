"""The paper's printed tables and constants, transcribed as printed.

Files live in ``data/paper/`` as CSV with a unit column or unit-suffixed
headers. Every loader takes an optional ``path`` (default the file in
``data/paper/``) and validates the schema: a missing file, a missing or
misnamed column, a short line, a non-numeric or non-finite number or an
empty unit raises ``ValueError`` naming the file and the column. Misprints are kept here; corrections live in the code and in
``results/errata.md``.

Examples
--------
>>> t4 = table4()
>>> float(t4["vn_MPa2"][0])
0.147
>>> constant("t1")
0.7
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from molding.utils.paths import PAPER, read_cached

__all__ = [
    "table1",
    "table2",
    "table2_staircase",
    "table3",
    "table3_experiments",
    "table4",
    "constants",
    "constant",
    "figure_captions",
]


def _csv_rows(path):
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            return tuple(csv.DictReader(fh))
    except (UnicodeDecodeError, csv.Error) as exc:
        raise ValueError(f"{path.name}: not a readable CSV file ({exc})") from exc


def _read(name, required, path=None):
    """Rows of ``data/paper/<name>`` (or ``path``), checking the file and its columns."""
    path = PAPER / name if path is None else Path(path)
    if not path.is_file():
        raise ValueError(f"{name}: no such file {path}")
    rows = [dict(row) for row in read_cached(path, _csv_rows)]  # copies: callers may edit
    if not rows:
        raise ValueError(f"{path.name}: no data rows; expected columns {list(required)}")
    header = [c for c in rows[0] if c is not None]
    missing = [c for c in required if c not in header]
    if missing:
        raise ValueError(f"{path.name}: missing column(s) {missing}; found {header}")
    for i, row in enumerate(rows, start=2):
        if None in row or any(row[c] is None for c in required):
            raise ValueError(f"{path.name}: line {i} does not have {len(header)} fields")
    return rows


def _columns(name, spec, path=None):
    """Read a table whose columns are converted by ``spec`` (name -> type)."""
    rows = _read(name, list(spec), path)
    out = {}
    for col, typ in spec.items():
        try:
            out[col] = np.array([typ(r[col]) for r in rows])
        except ValueError as exc:
            raise ValueError(f"{name}: column {col!r} is not {typ.__name__}: {exc}") from exc
        if typ is float and not np.all(np.isfinite(out[col])):
            raise ValueError(f"{name}: column {col!r} must hold finite numbers")
    return out


def _with_units(name, rows, key):
    """Every row of a unit-column table must state its unit ('1' if dimensionless)."""
    for r in rows:
        if not r["unit"].strip():
            raise ValueError(
                f"{name}: column 'unit' is empty for {key} {r[key]!r}; "
                "every value needs a unit ('1' for dimensionless)"
            )
    return rows


def _settings(name, path=None):
    """Quantity/value/unit tables -> {quantity: (value, unit)} (value float when numeric)."""
    rows = _with_units(name, _read(name, ["quantity", "value", "unit"], path), "quantity")

    def conv(s):
        try:
            return float(s)
        except ValueError:
            return s

    return {r["quantity"]: (conv(r["value"]), r["unit"]) for r in rows}


#: The Parameters and Raises sections every table loader shares (:func:`_loader`).
_LOADER_SECTIONS = {
    "parameters": """Parameters
    ----------
    path : str or pathlib.Path, optional
        A CSV file of the same columns (default the file in ``data/paper/``).""",
    "raises": """Raises
    ------
    ValueError
        If the file is missing, a column is missing or misnamed, or a value is not a finite
        number or lacks its unit (the message names the file and the column).""",
}


def _loader(fn):
    """Fill a table loader's ``{parameters}`` and ``{raises}`` with :data:`_LOADER_SECTIONS`."""
    for key, text in _LOADER_SECTIONS.items():
        fn.__doc__ = fn.__doc__.replace("{" + key + "}", text)
    return fn


@_loader
def table1(path=None):
    """Table 1, the dynamic open-loop conditions.

    {parameters}

    Returns
    -------
    dict
        ``{quantity: (value, unit)}``, as printed.

    {raises}
    """
    return _settings("table1_dynamic_open_loop.csv", path)


@_loader
def table2(path=None):
    """Table 2, the static open-loop conditions.

    {parameters}

    Returns
    -------
    dict
        ``{quantity: (value, unit)}``, as printed.

    {raises}
    """
    return _settings("table2_static_open_loop.csv", path)


@_loader
def table2_staircase(path=None):
    """Table 2's staircase of valve openings.

    {parameters}

    Returns
    -------
    dict
        Columns ``u_percent``, ``first_cycle``, ``last_cycle`` (arrays).

    {raises}
    """
    return _columns(
        "table2_staircase.csv",
        {"u_percent": float, "first_cycle": int, "last_cycle": int},
        path,
    )


@_loader
def table3(path=None):
    """Table 3, the conditions common to CP-1..CP-4.

    {parameters}

    Returns
    -------
    dict
        ``{quantity: (value, unit)}``, as printed.

    {raises}
    """
    return _settings("table3_control.csv", path)


@_loader
def table3_experiments(path=None):
    """Table 3 per experiment.

    {parameters}

    Returns
    -------
    dict
        Columns ``experiment``, ``forgetting``, ``u_min_percent``, ``u_max_percent``,
        ``slope_MPa_per_s`` (arrays).

    {raises}
    """
    return _columns(
        "table3_experiments.csv",
        {
            "experiment": str,
            "forgetting": float,
            "u_min_percent": float,
            "u_max_percent": float,
            "slope_MPa_per_s": float,
        },
        path,
    )


@_loader
def table4(path=None):
    """Table 4, the prediction errors of the two model orders.

    {parameters}

    Returns
    -------
    dict
        Columns ``model_order``, ``equation``, ``forgetting``, ``vn_MPa2``, ``fpe_MPa2``
        (arrays), misprints included.

    {raises}
    """
    return _columns(
        "table4_prediction_errors.csv",
        {
            "model_order": int,
            "equation": int,
            "forgetting": float,
            "vn_MPa2": float,
            "fpe_MPa2": float,
        },
        path,
    )


@_loader
def constants(path=None):
    """The constants the paper prints in its text.

    {parameters}

    Returns
    -------
    dict
        ``{name: (value, unit, source)}``.

    {raises}
    """
    rows = _with_units(
        "constants.csv", _read("constants.csv", ["name", "value", "unit", "source"], path), "name"
    )
    out = {}
    for r in rows:
        try:
            out[r["name"]] = (float(r["value"]), r["unit"], r["source"])
        except ValueError as exc:
            raise ValueError(f"constants.csv: column 'value' of {r['name']!r}: {exc}") from exc
    return out


def constant(name):
    """One printed constant's value (see :func:`constants` for units and sources).

    Parameters
    ----------
    name : str
        A name of ``data/paper/constants.csv``, for instance ``"t1"``.

    Returns
    -------
    float
        The value, in the unit of the file.

    Raises
    ------
    ValueError
        If ``name`` is not a printed constant.
    """
    table = constants()
    if name not in table:
        raise ValueError(f"name must be one of {sorted(table)}, got {name!r}")
    return table[name][0]


def figure_captions(path=None):
    """The paper's figures 3-8 that the replication redraws, with their captions as printed.

    Parameters
    ----------
    path : str or pathlib.Path, optional
        A CSV file with the columns of ``data/paper/figures.csv`` (default that file).

    Returns
    -------
    list of dict
        One row per figure, in the paper's order: ``figure`` (int), ``file`` (the stem of our
        figure in ``figures/``), ``experiment`` (``"Table 1"``, ``"Table 2"`` or
        ``"CP-1"`` .. ``"CP-4"``) and ``caption`` (the paper's, misprints included).

    Raises
    ------
    ValueError
        If the file is missing or lacks a column, or a figure number is not an integer.
    """
    rows = _read("figures.csv", ["figure", "file", "experiment", "caption"], path)
    try:
        return [{**row, "figure": int(row["figure"])} for row in rows]
    except ValueError as exc:
        raise ValueError(f"figures.csv: column 'figure' is not int: {exc}") from exc
