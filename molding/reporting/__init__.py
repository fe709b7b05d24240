"""What the reader sees: the claims and their verdicts (:mod:`~molding.reporting.claims`),
figures and result files (:mod:`~molding.reporting.plotting`), the widget explorer
(:mod:`~molding.reporting.explore`), the paper's figures beside ours
(:mod:`~molding.reporting.gallery`), a recorded cycle of your press answered and
written (:mod:`~molding.reporting.own_press`, ``python -m molding identify``), the README's generated blocks
(:mod:`~molding.reporting.readme`) and the headless notebook runs of ``make reproduce``
(:mod:`~molding.reporting.run_notebooks`).
"""

from __future__ import annotations

from molding.reporting import claims, explore, gallery, own_press, plotting
from molding.reporting.claims import *  # noqa: F403
from molding.reporting.explore import *  # noqa: F403
from molding.reporting.gallery import *  # noqa: F403
from molding.reporting.own_press import *  # noqa: F403
from molding.reporting.plotting import *  # noqa: F403

__all__ = [
    *claims.__all__,
    *explore.__all__,
    *plotting.__all__,
    *own_press.__all__,
    *gallery.__all__,
]
