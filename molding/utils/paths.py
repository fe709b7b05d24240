"""One place for the repository's folders (showyourwork style).

``data/`` holds sources (paper tables, calibrated machine parameters);
``results/`` and ``figures/`` hold generated files only.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

#: Repository root (the folder holding ``pyproject.toml``).
ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "data"
PAPER = DATA / "paper"
_OUT = {
    "results": Path(os.environ.get("MOLDING_RESULTS", ROOT / "results")),
    "figures": Path(os.environ.get("MOLDING_FIGURES", ROOT / "figures")),
}


#: Environment variable that marks a headless run: set by ``python -m molding.reporting.run_notebooks``
#: (papermill, ``make reproduce``) and by ``make nbval``; kernels inherit it.
HEADLESS_ENV = "MOLDING_HEADLESS"


def headless() -> bool:
    """True in a headless notebook run (:data:`HEADLESS_ENV` set and not ``0``).

    Notebooks default to what a person running them in JupyterLab wants (live
    widgets, progress bars) and turn both off when this is true, so a
    committed notebook needs no injected parameters cell.
    """
    return os.environ.get(HEADLESS_ENV, "") not in ("", "0")


def set_output(output_dir=None):
    """Redirect ``results/`` and ``figures/`` below ``output_dir`` (None: the repository's).

    Quick test runs of the notebooks use this so they never overwrite the
    committed outputs.
    """
    if output_dir is None:
        _OUT["results"], _OUT["figures"] = ROOT / "results", ROOT / "figures"
    else:
        base = Path(output_dir)
        _OUT["results"], _OUT["figures"] = base / "results", base / "figures"


def results(name: str = "") -> Path:
    """Path inside ``results/`` (created on demand)."""
    _OUT["results"].mkdir(parents=True, exist_ok=True)
    return _OUT["results"] / name


def figures(name: str = "") -> Path:
    """Path inside ``figures/`` (created on demand)."""
    _OUT["figures"].mkdir(parents=True, exist_ok=True)
    return _OUT["figures"] / name


_READ_CACHE: dict = {}


def read_cached(path, parse):
    """``parse(path)``, reparsed only when the file changes (its modification time or size).

    The loop of a Monte Carlo study asks for the calibrated parameters and the
    paper's tables once per cycle; a file is read once per change instead.
    ``parse`` must return a value its callers do not modify (or a fresh copy
    is the caller's job). A missing or unreadable file raises as ``parse``
    does, and nothing is cached.
    """
    path = Path(path)
    try:
        st = path.stat()
    except OSError:
        return parse(path)
    key = (os.fspath(path), parse)
    stamp = (st.st_mtime_ns, st.st_size)
    hit = _READ_CACHE.get(key)
    if hit is None or hit[0] != stamp:
        hit = _READ_CACHE[key] = (stamp, parse(path))
    return hit[1]


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file and a rename.

    A failure leaves neither a half-written ``path`` nor the temporary file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _clean(x, digits):
    if isinstance(x, dict):
        return {str(k): _clean(v, digits) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v, digits) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist(), digits)
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        return None if not math.isfinite(x) else float(f"{x:.{digits}g}")
    return x


def json_text(obj, digits=6) -> str:
    """``obj`` as sorted, indented JSON: numpy values as Python ones, floats to ``digits``
    significant digits, non-finite floats as ``null``."""
    return json.dumps(_clean(obj, digits), indent=1, sort_keys=True) + "\n"
