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

__all__ = ["SCENARIOS", "DRAWN", "make_faults", "draw_faults", "scenario_span", "fault_span"]

#: Each scenario's faults from its onset ``t0`` (s) and its size ``x`` (the spike height in MPa,
#: the drift's scale on 1 MPa + 2 MPa/s, the valve's slew limit in %/s, the resistance factor).
_BUILD = {
    "none": lambda dt, t0, x: [],
    "dropout": lambda dt, t0, x: [SensorDropout(t0, t0 + 0.4)],
    "spikes": lambda dt, t0, x: [Spikes(x, 0.05, t0, t0 + 1.0)],
    "stuck_sensor": lambda dt, t0, x: [StuckSensor(t0, t0 + 0.4)],
    "drift": lambda dt, t0, x: [SensorDrift(x * 1.0, x * 2.0, t0, t0 + 0.5)],
    "stuck_valve": lambda dt, t0, x: [StuckValve(t0, t0 + 0.4)],
    "slow_valve": lambda dt, t0, x: [RateLimitedValve(x, dt, t0)],
    "viscosity_jump": lambda dt, t0, x: [PlantChange(x, "viscosity", t0)],
    "gate_jump": lambda dt, t0, x: [PlantChange(x, "gate", t0)],
    "lost_excitation": lambda dt, t0, x: [ConstantSetpoint(t0, t0 + 1.0)],
}
#: The fixed scenarios' onset (s) and size.
_FIXED = {
    "none": (0.0, 0.0), "dropout": (1.0, 0.0), "spikes": (1.0, 5.0), "stuck_sensor": (1.0, 0.0),
    "drift": (1.0, 1.0), "stuck_valve": (1.0, 0.0), "slow_valve": (1.0, 20.0),
    "viscosity_jump": (1.2, 2.0), "gate_jump": (1.2, 3.0), "lost_excitation": (1.0, 0.0),
}  # fmt: skip


def _fixed(name):
    return lambda dt: _BUILD[name](dt, *_FIXED[name])


#: Fault scenarios (name -> (description, factory of fresh fault objects)).
#: Spans in s from injection start, inside the closed-loop fill of CP-2
#: (after take-over, before switch-over: :func:`scenario_span`, checked by
#: notebook 11 and ``tests/test_faults.py``).
SCENARIOS = {
    "none": ("fault-free reference", _fixed("none")),
    "dropout": ("sensor returns NaN 1.0-1.4 s", _fixed("dropout")),
    "spikes": ("outliers of 5 MPa, 5 % of samples, 1.0-2.0 s", _fixed("spikes")),
    "stuck_sensor": ("sensor frozen 1.0-1.4 s", _fixed("stuck_sensor")),
    "drift": ("sensor offset 1 MPa + 2 MPa/s drift, 1.0-1.5 s", _fixed("drift")),
    "stuck_valve": ("valve frozen 1.0-1.4 s", _fixed("stuck_valve")),
    "slow_valve": ("valve slew limited to 20 %/s from 1.0 s", _fixed("slow_valve")),
    "viscosity_jump": ("all melt resistances x2 from 1.2 s", _fixed("viscosity_jump")),
    "gate_jump": ("delivery/gate resistance x3 from 1.2 s", _fixed("gate_jump")),
    "lost_excitation": ("set-point frozen 1.0-2.0 s", _fixed("lost_excitation")),
}

#: The drawn scenarios (:func:`draw_faults`): name -> (onset range in s, size range or None,
#: description). Every drawn span lies inside the closed-loop fill of CP-2, CP-3 and CP-4 on
#: the reference press (after a take-over at most 0.86 s, before CP-4's switch-over at 2.06 s
#: or later: ``tests/test_faults.py``), so that no controller can learn a fault's time by heart.
DRAWN = {
    "none": ((0.0, 0.0), None, "fault-free"),
    "dropout": ((0.9, 1.6), None, "sensor returns NaN for 0.4 s from 0.9-1.6 s"),
    "spikes": ((0.9, 1.0), (2.5, 7.5), "outliers of 2.5-7.5 MPa, 5 % of samples, for 1 s from 0.9-1 s"),
    "stuck_sensor": ((0.9, 1.6), None, "sensor frozen for 0.4 s from 0.9-1.6 s"),
    "drift": ((0.9, 1.5), (0.5, 1.5), "sensor offset and drift 0.5-1.5 x (1 MPa + 2 MPa/s) for 0.5 s from 0.9-1.5 s"),
    "stuck_valve": ((0.9, 1.6), None, "valve frozen for 0.4 s from 0.9-1.6 s"),
    "slow_valve": ((0.9, 1.6), (10.0, 30.0), "valve slew limited to 10-30 %/s from 0.9-1.6 s"),
    "viscosity_jump": ((0.9, 1.6), (1.5, 2.5), "all melt resistances x1.5-2.5 from 0.9-1.6 s"),
    "gate_jump": ((0.9, 1.6), (2.0, 4.0), "delivery/gate resistance x2-4 from 0.9-1.6 s"),
    "lost_excitation": ((0.9, 1.0), None, "set-point frozen for 1 s from 0.9-1 s"),
}  # fmt: skip


def draw_faults(scenario, rng, dt=0.02):
    """Fresh faults of a scenario with its onset (and size) drawn from :data:`DRAWN`'s ranges.

    Parameters
    ----------
    scenario : str
        A key of :data:`SCENARIOS`.
    rng : numpy.random.Generator
        The draws: the onset, then the size (uniform in their ranges; a scenario without a size
        draws the onset only).
    dt : float, default 0.02
        Sampling interval (s), for the faults that need it.

    Returns
    -------
    list of Fault

    Raises
    ------
    ValueError
        If ``scenario`` is not a key of :data:`SCENARIOS`.
    """
    if scenario not in DRAWN:
        raise ValueError(f"scenario must be one of {sorted(SCENARIOS)}, got {scenario!r}")
    onsets, sizes, _ = DRAWN[scenario]
    t0 = float(rng.uniform(*onsets)) if onsets[1] > onsets[0] else onsets[0]
    x = float(rng.uniform(*sizes)) if sizes is not None else 0.0
    return _BUILD[scenario](dt, t0, x)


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
