"""molding: replication of "Modelling and self-tuning pressure control in an
injection molding cavity" on a virtual injection molding machine.

Modules: :mod:`molding.models` (eqs 7-14), :mod:`molding.estimation`
(eqs 15-19, 35), :mod:`molding.controllers` (eqs 20-31),
:mod:`molding.setpoint` (eqs 32-34), :mod:`molding.paper` (printed tables).
"""

__version__ = "0.1.0"
