"""One place for the package's folders (showyourwork style).

Sources are read from the data the package carries, :data:`DATA` (the paper's tables, the
calibrated reference press, the saved presses of the ensemble): the top-level ``data/`` of
the source checkout, which the package links as ``molding/data`` and the wheel copies, read
with ``importlib.resources``. Generated files go below :func:`output_root`: the checkout's
``results/`` and ``figures/`` when molding runs from a source checkout (as ``make reproduce``
does), the current directory's for an installed package, or the folder a caller names
(:func:`set_output`, or the environment variables ``MOLDING_OUTPUT``, ``MOLDING_RESULTS``,
``MOLDING_FIGURES``). Calibrated presses and saved ensembles are written below
:func:`user_data` (the checkout's ``data/``, else ``./data``), never into an installed package.
"""

from __future__ import annotations

import json
import math
import os
from importlib import resources
from pathlib import Path

import numpy as np

_PACKAGE = Path(__file__).resolve().parents[1]


def _checkout():
    root = _PACKAGE.parent
    text = root / "pyproject.toml"
    try:
        is_ours = 'name = "molding"' in text.read_text(encoding="utf-8")
    except OSError:
        return None
    return root if is_ours and (root / "data").is_dir() else None


#: The source checkout holding this package (the folder of its ``pyproject.toml``), or None
#: for an installed package.
ROOT = _checkout()
#: The data the package reads: ``data/`` of the checkout, inside the package when installed.
DATA = Path(os.fspath(resources.files("molding").joinpath("data"))).resolve()
#: The paper's printed tables (CSV with units).
PAPER = DATA / "paper"
_OUT = {
    "results": os.environ.get("MOLDING_RESULTS"),
    "figures": os.environ.get("MOLDING_FIGURES"),
}


def checkout() -> Path:
    """The source checkout (:data:`ROOT`); raises for an installed package.

    Raises
    ------
    RuntimeError
        When molding is installed (a developer tool such as the README check needs the
        checkout).
    """
    if ROOT is None:
        raise RuntimeError(
            f"this needs a source checkout of molding; the package at {_PACKAGE} is installed"
        )
    return ROOT


def output_root() -> Path:
    """Where generated files go by default: ``MOLDING_OUTPUT``, else the checkout, else the
    current directory (read at each call)."""
    env = os.environ.get("MOLDING_OUTPUT")
    if env:
        return Path(env)
    return ROOT if ROOT is not None else Path.cwd()


def shown(path) -> str | None:
    """``path`` as a report records it: relative to the checkout when inside it (so a committed
    result names no machine's folders), else as given."""
    if path is None:
        return None
    full = Path(path).resolve()
    if ROOT is not None and full.is_relative_to(ROOT):
        return str(full.relative_to(ROOT))
    return str(path)


def user_data(name: str = "") -> Path:
    """Where calibrated presses and saved ensembles are written: ``data/`` below
    :func:`output_root` (the checkout's ``data/`` itself in a checkout)."""
    return output_root() / "data" / name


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
    """Redirect ``results/`` and ``figures/`` below ``output_dir`` (None: back to the default
    below :func:`output_root`).

    Quick test runs of the notebooks use this so they never overwrite the
    committed outputs.
    """
    for kind in _OUT:
        default = os.environ.get(f"MOLDING_{kind.upper()}")
        _OUT[kind] = default if output_dir is None else Path(output_dir) / kind


def _folder(kind):
    path = Path(_OUT[kind]) if _OUT[kind] else output_root() / kind
    path.mkdir(parents=True, exist_ok=True)
    return path


def results(name: str = "") -> Path:
    """Path inside ``results/`` (created on demand)."""
    return _folder("results") / name


def figures(name: str = "") -> Path:
    """Path inside ``figures/`` (created on demand)."""
    return _folder("figures") / name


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
