"""molding: replication of "Modelling and self-tuning pressure control in an injection
molding cavity" on a virtual injection molding machine.

The package is layered; a layer imports only the layers below it (``make lint`` checks this
with import-linter, contract in ``pyproject.toml``):

========================  ==================================================================
``molding.ensemble``      verdicts across an ensemble of presses, on Dask; the saved studies
``molding.reporting``     claims and verdicts, figures and result files, the explorer, README
``molding.benchmark``     which controller holds a cavity pressure: a benchmark on evaluation presses
``molding.calibration``   the press calibrated on the paper's static facts
``molding.studies``       tuning maps, Monte Carlo, faults and supervision, accuracy
``molding.testbed``       any controller on the press: the contract, Gymnasium, python-control
``molding.experiments``   the paper's experiments; the closed loop and its compiled engines
``molding.algorithms``    models, RLS, STR, set-point, RST, filters, supervisor (no press)
``molding.press``         the virtual machine and its faults (no algorithm)
``molding.paper``         the paper's printed tables
``molding.utils``         paths, numba compilation, input validation
========================  ==================================================================

Every public name of the subpackages is importable from ``molding`` itself
(``from molding import RecursiveLeastSquares``), loaded on first use (PEP 562), so that
``import molding`` stays light. Three names that two subpackages share are exported under
distinct names: ``reevaluate_calibration`` (:func:`molding.calibration.reevaluate`),
``reevaluate_ensemble`` (:func:`molding.ensemble.reevaluate`) and ``run_ensemble``
(:func:`molding.ensemble.run`).
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: The subpackages, lowest layer first.
SUBPACKAGES = (
    "utils", "paper", "algorithms", "press", "experiments", "testbed", "studies", "calibration",
    "benchmark", "reporting", "ensemble",
)  # fmt: skip

#: Top-level names that differ from their subpackage's: name -> (subpackage, name there).
RENAMED = {
    "reevaluate_calibration": ("calibration", "reevaluate"),
    "reevaluate_ensemble": ("ensemble", "reevaluate"),
    "run_ensemble": ("ensemble", "run"),
}


def _exports():
    """``{name: subpackage}`` of every public name: each subpackage's ``__all__`` (this imports
    them all; :data:`RENAMED` names a name that two subpackages share)."""
    out = {}
    for pkg in SUBPACKAGES:
        sub = importlib.import_module(f"{__name__}.{pkg}")
        for name in getattr(sub, "__all__", ()):
            top = next((k for k, v in RENAMED.items() if v == (pkg, name)), name)
            if top in out:
                raise ImportError(f"molding.{pkg} and molding.{out[top]} both export {top!r}")
            out[top] = pkg
    return out


def __getattr__(name):
    if name in SUBPACKAGES:
        return importlib.import_module(f"{__name__}.{name}")
    if name == "__all__":
        value = [*SUBPACKAGES, *_exports()]
    elif name.startswith("_"):
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    elif name in RENAMED:
        pkg, there = RENAMED[name]
        value = getattr(importlib.import_module(f"{__name__}.{pkg}"), there)
    else:  # the lowest subpackage that exports it
        for pkg in SUBPACKAGES:
            sub = importlib.import_module(f"{__name__}.{pkg}")
            if name in getattr(sub, "__all__", ()) and (pkg, name) not in RENAMED.values():
                value = getattr(sub, name)
                break
        else:
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__():
    return sorted({*globals(), *__getattr__("__all__")})
