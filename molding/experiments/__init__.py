"""The paper's experiments on the press, and the closed loop with its engines: open-loop
experiments and their analysis, one closed-loop cycle (compiled, :mod:`~molding.experiments.compiled`),
many cycles at once (:mod:`~molding.experiments.batch`), and a recorded cycle of a real
press analysed as the paper analyses its own (:mod:`~molding.experiments.records`), read as the
press's export comes (:mod:`~molding.experiments.exports`). This layer composes the
algorithms with the press.
"""

from __future__ import annotations

from molding.experiments import (
    batch,
    closedloop,
    exports,
    identification,
    openloop,
    records,
    result,
    settings,
)  # fmt: skip
from molding.experiments.batch import *  # noqa: F403
from molding.experiments.closedloop import *  # noqa: F403
from molding.experiments.exports import *  # noqa: F403
from molding.experiments.identification import *  # noqa: F403
from molding.experiments.openloop import *  # noqa: F403
from molding.experiments.records import *  # noqa: F403
from molding.experiments.result import *  # noqa: F403
from molding.experiments.settings import *  # noqa: F403

__all__ = [
    *settings.__all__,
    *openloop.__all__,
    *identification.__all__,
    *result.__all__,
    *closedloop.__all__,
    *batch.__all__,
    *records.__all__,
    *exports.__all__,
]
