"""The virtual injection molding machine: its parameters and one-at-a-time stepping
(:mod:`~molding.press.machine`), its compiled physics and integrators
(:mod:`~molding.press.kernel`) and the faults it can suffer (:mod:`~molding.press.faults`).
It imports no algorithm: the press is not the controller's model.
"""

from __future__ import annotations

from molding.press import faults, machine
from molding.press.faults import *  # noqa: F403
from molding.press.machine import *  # noqa: F403

__all__ = [*machine.__all__, *faults.__all__]
