"""What the reader sees: the claims and their verdicts (:mod:`~molding.reporting.claims`),
figures and result files (:mod:`~molding.reporting.plotting`), the widget explorer
(:mod:`~molding.reporting.explore`), the README's generated blocks
(:mod:`~molding.reporting.readme`) and the headless notebook runs of ``make reproduce``
(:mod:`~molding.reporting.run_notebooks`).
"""

from __future__ import annotations

from molding.reporting import claims, explore
from molding.reporting.claims import *  # noqa: F403
from molding.reporting.explore import *  # noqa: F403

__all__ = [*claims.__all__, *explore.__all__]
