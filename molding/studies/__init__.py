"""Studies built on the experiments: notebooks 02-04's measurements for any press
(:mod:`~molding.studies.summaries`), tuning maps, Monte Carlo and filter studies
(:mod:`~molding.studies.sweeps`), faults, safeguards and supervision
(:mod:`~molding.studies.reliability`) and the integrator's accuracy
(:mod:`~molding.studies.accuracy`).
"""

from __future__ import annotations

from molding.studies import accuracy, reliability, summaries, sweeps
from molding.studies.accuracy import *  # noqa: F403
from molding.studies.reliability import *  # noqa: F403
from molding.studies.summaries import *  # noqa: F403
from molding.studies.sweeps import *  # noqa: F403

__all__ = [*summaries.__all__, *sweeps.__all__, *reliability.__all__, *accuracy.__all__]
