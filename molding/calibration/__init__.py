"""Calibration of the virtual press on the paper's static facts only
(:mod:`~molding.calibration.search`); ``python -m molding.calibration``.
"""

from __future__ import annotations

from molding.calibration import search
from molding.calibration.search import *  # noqa: F403

__all__ = [name for name in search.__all__ if name != "main"]
