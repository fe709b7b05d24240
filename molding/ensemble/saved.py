"""Studies that ``make ensemble`` computes and ``make reproduce`` reads, saved with their inputs.

Some of the notebooks' runs change only with the presses, the paper's tables or the code that
computes them: the supervision study across presses of notebook 13
(:mod:`molding.ensemble.supervision`) and the tuning maps of notebook 06
(:mod:`molding.ensemble.maps`). ``make ensemble`` computes them and saves each as a JSON file
below ``results/ensemble/`` with its budget and the sha256 of every input (:func:`inputs`):
each press it runs (:meth:`~molding.press.MachineParams.to_json`, as the claim evaluations
record ``press_sha256``), every table of ``data/paper/``, and the code of every molding module
that the study's own module imports (:func:`sources`, found in a fresh interpreter;
:func:`code_sha`: the syntax tree without docstrings, so that documentation does not count). A notebook reads
the saved study when its budget and inputs are today's (:func:`stale` says why not) and
computes it otherwise; ``tests/test_saved_results.py`` fails when a saved input differs from
today's, so that a stale table cannot pass as current.

Floats are saved as Python writes them (every bit kept; NaN and infinity as JSON's extensions
``NaN`` and ``Infinity``, which Python reads back), so a table written from a saved study is
the one written from a computed study.
"""

from __future__ import annotations

import ast
import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from molding.utils import paths

__all__ = ["FOLDER", "sources", "code_sha", "inputs", "plain", "save", "load", "stale",
           "relative", "client_map"]  # fmt: skip

#: Where the saved studies go (beside the claim evaluations of ``make ensemble``).
FOLDER = paths.output_root() / "results" / "ensemble"
_IMPORTS = (
    "import importlib, sys; importlib.import_module(sys.argv[1]); "
    "print('\\n'.join(sorted(m.__file__ for n, m in list(sys.modules.items()) "
    "if n.split('.')[0] == 'molding' and getattr(m, '__file__', None))))"
)


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def code_sha(path) -> str:
    """The sha256 of a Python file's code: its syntax tree without docstrings, so that an edit
    of its documentation, comments or layout leaves a saved study current.

    Parameters
    ----------
    path : path
        A Python source file.

    Returns
    -------
    str
    """
    tree = ast.parse(Path(path).read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
                and body and isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str)):  # fmt: skip
            node.body = body[1:] or [ast.Pass()]
    return _sha(ast.dump(tree).encode("utf-8"))


def _bases():
    return [b for b in (paths.ROOT, paths.DATA.parent) if b is not None]


def relative(path) -> str:
    """``path`` relative to the checkout (or to the installed package's folder)."""
    path = Path(path).resolve()
    for base in _bases():
        if path.is_relative_to(base):
            return path.relative_to(base).as_posix()
    return path.as_posix()


def _resolve(rel):
    for base in _bases():
        if (base / rel).is_file():
            return base / rel
    raise FileNotFoundError(rel)


def sources(module):
    """Every molding module that ``module`` imports (itself included), in a fresh interpreter.

    Parameters
    ----------
    module : str
        A dotted module name, e.g. ``"molding.studies.reliability"``.

    Returns
    -------
    list of str
        Paths relative to the checkout (or the installed package's folder), sorted; the
        modules the caller happens to have loaded do not count.
    """
    out = subprocess.run([sys.executable, "-c", _IMPORTS, module], capture_output=True,
                         text=True, check=True)  # fmt: skip
    return sorted(relative(f) for f in out.stdout.split())


def inputs(presses, files):
    """The sha256 of everything a study reads.

    Parameters
    ----------
    presses : list of tuple
        ``(name, params, ...)``: the presses it runs.
    files : list of str
        Its source files (:func:`sources`).

    Returns
    -------
    dict
        ``{"presses": {name: sha256}, "tables": {path: sha256}, "sources": {path: sha256}}``.
    """
    return {
        "presses": {p[0]: _sha(p[1].to_json().encode()) for p in presses},
        "tables": {relative(f): _sha(f.read_bytes()) for f in sorted(paths.PAPER.glob("*.csv"))},
        "sources": {rel: code_sha(_resolve(rel)) for rel in files},
    }


def plain(x):
    """``x`` with numpy values as Python ones (floats keep every bit, arrays become lists)."""
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return plain(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):
        return float(x)
    return x


def save(path, budget, presses, module, result):
    """Write ``result`` with its ``budget`` and :func:`inputs` to ``path`` (atomically).

    Parameters
    ----------
    path : pathlib.Path
        The JSON file.
    budget : dict
        What the study was computed for (cycle counts, seed, grids).
    presses : list of tuple
        ``(name, params, ...)``: the presses it ran.
    module : str
        The module whose imports are its sources.
    result : dict
        Its results (numpy values allowed).

    Returns
    -------
    pathlib.Path
    """
    record = {"budget": plain(budget), "inputs": inputs(presses, sources(module)), **result}
    return paths.atomic_write_text(path, json.dumps(plain(record), indent=1) + "\n")


def load(path):
    """The JSON of a saved study, or None when there is none (or it is not JSON)."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def stale(saved, budget, presses, module, imports=True):
    """Why ``saved`` is not today's study, or ``""`` when it is.

    Parameters
    ----------
    saved : dict or None
        :func:`load`'s result.
    budget : dict
        The budget asked for.
    presses : list of tuple
        ``(name, params, ...)`` the study runs today.
    module : str
        The module whose imports are its sources.
    imports : bool, default True
        Also check that ``module`` imports the modules it imported when saved (a fresh
        interpreter: a second or so; the notebooks leave it to ``tests/test_saved_results.py``).

    Returns
    -------
    str
        The first reason found: no saved study, another budget, or the inputs that changed
        (by name).
    """
    if not isinstance(saved, dict) or "inputs" not in saved:
        return "no saved study"
    if saved.get("budget") != plain(budget):
        return f"saved for budget {saved.get('budget')}, asked for {plain(budget)}"
    try:
        now = inputs(presses, list(saved["inputs"]["sources"]))
    except FileNotFoundError as gone:
        return f"a source file is gone: {gone}"
    for kind in ("presses", "tables", "sources"):
        old, new = saved["inputs"][kind], now[kind]
        changed = sorted(k for k in old.keys() | new.keys() if old.get(k) != new.get(k))
        if changed:
            return f"{kind} changed since it was saved: {', '.join(changed)}"
    if imports and sorted(saved["inputs"]["sources"]) != sources(module):
        return f"{module} imports other modules than when it was saved"
    return ""


def client_map(client, key=str):
    """``map_(fn, argument tuples)`` on a Dask ``client``: one task per tuple, results in order.

    Parameters
    ----------
    client : distributed.Client
        ``make ensemble``'s client.
    key : callable, default str
        Names a task from the function's name (unique keys for the dashboard).

    Returns
    -------
    callable
    """

    def map_(fn, args):
        return client.gather([client.submit(fn, *a, key=key(fn.__name__.strip("_")))
                              for a in args])  # fmt: skip

    return map_
