"""The fault scenarios of the fault and supervision tables: named lists of faults
(:mod:`molding.press.faults`) that act inside the closed-loop fill of CP-2. Time in s from
injection start.

They sit with the press, below every layer that runs them: the studies' fault and
supervision tables (:mod:`molding.studies.reliability`) and the testbed
(:mod:`molding.testbed`) read the same definitions.
"""

from __future__ import annotations

import math

from molding.press.faults import (
    ConstantSetpoint,
    PlantChange,
    RateLimitedValve,
    SensorDrift,
    SensorDropout,
    Spikes,
    StuckSensor,
    StuckValve,
)

__all__ = ["SCENARIOS", "make_faults", "scenario_span", "fault_span"]

#: Fault scenarios (name -> (description, factory of fresh fault objects)).
#: Spans in s from injection start, inside the closed-loop fill of CP-2
#: (after take-over, before switch-over: :func:`scenario_span`, checked by
#: notebook 11 and ``tests/test_faults.py``).
SCENARIOS = {
    "none": ("fault-free reference", lambda dt: []),
    "dropout": ("sensor returns NaN 1.0-1.4 s", lambda dt: [SensorDropout(1.0, 1.4)]),
    "spikes": (
        "outliers of 5 MPa, 5 % of samples, 1.0-2.0 s",
        lambda dt: [Spikes(5.0, 0.05, 1.0, 2.0)],
    ),
    "stuck_sensor": ("sensor frozen 1.0-1.4 s", lambda dt: [StuckSensor(1.0, 1.4)]),
    "drift": (
        "sensor offset 1 MPa + 2 MPa/s drift, 1.0-1.5 s",
        lambda dt: [SensorDrift(1.0, 2.0, 1.0, 1.5)],
    ),
    "stuck_valve": ("valve frozen 1.0-1.4 s", lambda dt: [StuckValve(1.0, 1.4)]),
    "slow_valve": (
        "valve slew limited to 20 %/s from 1.0 s",
        lambda dt: [RateLimitedValve(20.0, dt, 1.0)],
    ),
    "viscosity_jump": (
        "all melt resistances x2 from 1.2 s",
        lambda dt: [PlantChange(2.0, "viscosity", 1.2)],
    ),
    "gate_jump": (
        "delivery/gate resistance x3 from 1.2 s",
        lambda dt: [PlantChange(3.0, "gate", 1.2)],
    ),
    "lost_excitation": (
        "set-point frozen 1.0-2.0 s",
        lambda dt: [ConstantSetpoint(1.0, 2.0)],
    ),
}


def make_faults(scenario, dt=0.02):
    """Fresh fault objects of a scenario of :data:`SCENARIOS`.

    Parameters
    ----------
    scenario : str
        A key of :data:`SCENARIOS` (``"none"`` for the fault-free run).
    dt : float, default 0.02
        Sampling interval (s), for the faults that need it.

    Returns
    -------
    list of Fault
        The scenario's faults, new objects each call.

    Raises
    ------
    ValueError
        If ``scenario`` is not a key of :data:`SCENARIOS`.
    """
    if scenario not in SCENARIOS:
        raise ValueError(f"scenario must be one of {sorted(SCENARIOS)}, got {scenario!r}")
    return SCENARIOS[scenario][1](dt)


def scenario_span(scenario, dt=0.02):
    """When a scenario's faults act.

    Parameters
    ----------
    scenario : str
        A key of :data:`SCENARIOS`.
    dt : float, default 0.02
        Sampling interval (s).

    Returns
    -------
    tuple of float
        ``(start, stop)`` in s from injection start (``stop`` is inf for a permanent fault, both
        NaN for the fault-free scenario).
    """
    return fault_span(make_faults(scenario, dt))


def fault_span(faults):
    """When a list of faults acts.

    Parameters
    ----------
    faults : list of Fault
        The faults.

    Returns
    -------
    tuple of float
        ``(start, stop)``: the first start and the last stop (s from injection start; both
        NaN for an empty list).
    """
    if not faults:
        return math.nan, math.nan
    return min(f.start for f in faults), max(f.stop for f in faults)
