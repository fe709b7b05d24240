"""The paper's printed tables and constants, transcribed as printed
(:mod:`~molding.paper.tables`; files in ``data/paper/``).
"""

from __future__ import annotations

from molding.paper import tables
from molding.paper.tables import *  # noqa: F403

__all__ = [*tables.__all__]
