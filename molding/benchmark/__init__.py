"""The controller benchmark: which controller should hold a cavity pressure?

The fixed split of the presses into tuning and evaluation ones
(:mod:`~molding.benchmark.partition`); the controllers beyond the paper's
(:mod:`~molding.benchmark.controllers`: constant opening, PI with anti-windup, MPC, ILC, a
linear policy) and their designs on the tuning presses (:mod:`~molding.benchmark.tuning`,
:mod:`~molding.benchmark.entries`); a controller of the contract on the evaluation presses
beside the paper's STR, with paired differences (:mod:`~molding.benchmark.runs`; ``python -m
molding benchmark --controller package.module:Factory``); and the whole table
(:mod:`~molding.benchmark.study`). It composes the testbed (:mod:`molding.testbed`) and the
studies.
"""

from __future__ import annotations

from molding.benchmark import controllers, entries, partition, runs, study, tuning
from molding.benchmark.controllers import *  # noqa: F403
from molding.benchmark.entries import *  # noqa: F403
from molding.benchmark.partition import *  # noqa: F403
from molding.benchmark.runs import *  # noqa: F403
from molding.benchmark.study import *  # noqa: F403
from molding.benchmark.tuning import *  # noqa: F403

__all__ = [*partition.__all__, *runs.__all__, *controllers.__all__, *tuning.__all__,
           *entries.__all__, *study.__all__]  # fmt: skip
