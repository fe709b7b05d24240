"""One place for the repository's folders (showyourwork style).

``data/`` holds sources (paper tables, calibrated machine parameters);
``results/`` and ``figures/`` hold generated files only.
"""

from __future__ import annotations

import os
from pathlib import Path

#: Repository root (the folder holding ``pyproject.toml``).
ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data"
PAPER = DATA / "paper"
RESULTS = Path(os.environ.get("MOLDING_RESULTS", ROOT / "results"))
FIGURES = Path(os.environ.get("MOLDING_FIGURES", ROOT / "figures"))


def results(name: str = "") -> Path:
    """Path inside ``results/`` (created on demand)."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    return RESULTS / name


def figures(name: str = "") -> Path:
    """Path inside ``figures/`` (created on demand)."""
    FIGURES.mkdir(parents=True, exist_ok=True)
    return FIGURES / name
