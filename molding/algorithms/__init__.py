"""The algorithms of the paper and beyond, free of any press: ARX models (eqs 7-14),
recursive least squares (eqs 15-19, 35), pole placement and the self-tuning regulator
(eqs 20-31), the set-point (eqs 32-34), RST controllers, digital filters and the
supervisor, with their compiled kernels (:mod:`~molding.algorithms.kernels`). They import
neither the press nor the experiments.
"""

from __future__ import annotations

from molding.algorithms import controllers, estimation, filters, models, rst, setpoint, supervision
from molding.algorithms.controllers import *  # noqa: F403
from molding.algorithms.estimation import *  # noqa: F403
from molding.algorithms.filters import *  # noqa: F403
from molding.algorithms.models import *  # noqa: F403
from molding.algorithms.rst import *  # noqa: F403
from molding.algorithms.setpoint import *  # noqa: F403
from molding.algorithms.supervision import *  # noqa: F403

__all__ = [
    *models.__all__,
    *estimation.__all__,
    *controllers.__all__,
    *setpoint.__all__,
    *rst.__all__,
    *filters.__all__,
    *supervision.__all__,
]
