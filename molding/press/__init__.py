"""The virtual injection molding machine: its parameters and one-at-a-time stepping
(:mod:`~molding.press.machine`), its compiled physics and integrators
(:mod:`~molding.press.kernel`) the faults it can suffer (:mod:`~molding.press.faults`) and the fault scenarios of
the fault and supervision tables (:mod:`~molding.press.scenarios`).
It imports no algorithm: the press is not the controller's model.
"""

from __future__ import annotations

from molding.press import faults, machine, scenarios
from molding.press.faults import *  # noqa: F403
from molding.press.machine import *  # noqa: F403
from molding.press.scenarios import *  # noqa: F403

__all__ = [*machine.__all__, *faults.__all__, *scenarios.__all__]
