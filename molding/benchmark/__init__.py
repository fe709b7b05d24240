"""The controller benchmark (in progress): the fixed split of the presses into tuning and
evaluation ones (:mod:`~molding.benchmark.partition`), and a controller of the contract run on the
evaluation presses beside the paper's STR, with paired differences
(:mod:`~molding.benchmark.runs`; ``python -m molding benchmark --controller
package.module:Factory``). It composes the testbed (:mod:`molding.testbed`) and the studies.
"""

from __future__ import annotations

from molding.benchmark import partition, runs
from molding.benchmark.partition import *  # noqa: F403
from molding.benchmark.runs import *  # noqa: F403

__all__ = [*partition.__all__, *runs.__all__]
