"""The paper's printed tables and constants, transcribed as printed.

Files live in ``data/paper/`` as CSV with a unit column or unit-suffixed
headers. Misprints are kept here; corrections live in the code and in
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

import numpy as np

from .paths import PAPER

__all__ = [
    "table1",
    "table2",
    "table2_staircase",
    "table3",
    "table3_experiments",
    "table4",
    "constants",
    "constant",
]


def _read(name, required):
    path = PAPER / name
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    header = list(rows[0]) if rows else []
    missing = [c for c in required if c not in header]
    if missing:
        raise ValueError(f"{path.name}: missing column(s) {missing}; found {header}")
    return rows


def _columns(name, spec):
    """Read a table whose columns are converted by ``spec`` (name -> type)."""
    rows = _read(name, list(spec))
    out = {}
    for col, typ in spec.items():
        try:
            out[col] = np.array([typ(r[col]) for r in rows])
        except ValueError as exc:
            raise ValueError(f"{name}: column {col!r} is not {typ.__name__}: {exc}") from exc
    return out


def _settings(name):
    """Quantity/value/unit tables -> {quantity: (value, unit)} (value float when numeric)."""
    rows = _read(name, ["quantity", "value", "unit"])

    def conv(s):
        try:
            return float(s)
        except ValueError:
            return s

    return {r["quantity"]: (conv(r["value"]), r["unit"]) for r in rows}


def table1():
    """Table 1 (dynamic open-loop conditions): ``{quantity: (value, unit)}``."""
    return _settings("table1_dynamic_open_loop.csv")


def table2():
    """Table 2 (static open-loop conditions): ``{quantity: (value, unit)}``."""
    return _settings("table2_static_open_loop.csv")


def table2_staircase():
    """Table 2 staircase: columns ``u_percent``, ``first_cycle``, ``last_cycle``."""
    return _columns(
        "table2_staircase.csv", {"u_percent": float, "first_cycle": int, "last_cycle": int}
    )


def table3():
    """Table 3 common conditions: ``{quantity: (value, unit)}``."""
    return _settings("table3_control.csv")


def table3_experiments():
    """Table 3 per experiment: ``experiment``, ``forgetting``, ``u_min_percent``,
    ``u_max_percent``, ``slope_MPa_per_s``."""
    return _columns(
        "table3_experiments.csv",
        {
            "experiment": str,
            "forgetting": float,
            "u_min_percent": float,
            "u_max_percent": float,
            "slope_MPa_per_s": float,
        },
    )


def table4():
    """Table 4: ``model_order``, ``equation``, ``forgetting``, ``vn_MPa2``, ``fpe_MPa2``."""
    return _columns(
        "table4_prediction_errors.csv",
        {
            "model_order": int,
            "equation": int,
            "forgetting": float,
            "vn_MPa2": float,
            "fpe_MPa2": float,
        },
    )


def constants():
    """Printed constants: ``{name: (value, unit, source)}``."""
    rows = _read("constants.csv", ["name", "value", "unit", "source"])
    return {r["name"]: (float(r["value"]), r["unit"], r["source"]) for r in rows}


def constant(name):
    """One printed constant's value (see :func:`constants` for units and sources)."""
    table = constants()
    if name not in table:
        raise ValueError(f"name must be one of {sorted(table)}, got {name!r}")
    return table[name][0]
