"""An ensemble of admissible presses and the claims' verdicts across them, on Dask
(:mod:`~molding.ensemble.robustness`); ``python -m molding.ensemble``. It also computes and saves,
with the sha256 of their inputs, the runs the notebooks read instead of repeating
(:mod:`~molding.ensemble.saved`: notebook 13's supervision study across presses,
:mod:`~molding.ensemble.supervision`; notebook 06's tuning maps, :mod:`~molding.ensemble.maps`).

Its settings (``K``, ``MAXITER``, ``POPSIZE``, ``SPAN``, ``QUICK``, ``PRESSES``, ``EVALUATIONS``,
``REFERENCE_ID``, ``CLAIM_QUANTITIES``, ``VARIANTS``, ``VARIANT_SEARCH``, ``AROUND``) are
importable here too.
"""

from __future__ import annotations

from molding.ensemble import robustness
from molding.ensemble.robustness import *  # noqa: F403

#: The ensemble's settings: importable from here, not exported by ``molding``.
SETTINGS = ("K", "MAXITER", "POPSIZE", "SPAN", "QUICK", "PRESSES", "EVALUATIONS", "REFERENCE_ID",
            "CLAIM_QUANTITIES", "VARIANTS", "VARIANT_SEARCH", "AROUND")  # fmt: skip
__all__ = [name for name in robustness.__all__ if name not in SETTINGS]
