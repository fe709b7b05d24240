"""molding: replication of "Modelling and self-tuning pressure control in an
injection molding cavity" on a virtual injection molding machine.

Algorithms: :mod:`molding.models` (eqs 7-14), :mod:`molding.estimation`
(eqs 15-19, 35, with estimator safeguards), :mod:`molding.controllers`
(eqs 20-31), :mod:`molding.setpoint` (eqs 32-34), :mod:`molding.rst`
(integral action, anti-windup, PI, loop analysis), :mod:`molding.filters`.
The press: :mod:`molding.machine`, :mod:`molding.faults`. Experiments:
:mod:`molding.experiments`, :mod:`molding.batch` (many cycles at once),
:mod:`molding.reliability`, :mod:`molding.studies`, :mod:`molding.calibration`.
Also :mod:`molding.paper` (printed tables), :mod:`molding.claims`,
:mod:`molding.plotting`, :mod:`molding.explore`.
"""

__version__ = "0.1.0"
