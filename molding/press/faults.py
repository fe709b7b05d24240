"""Fault injection around the virtual press, its sensor and its valve.

Each fault acts over a time span ``[start, stop)`` (s from injection start;
``stop=inf`` for a permanent fault) on one or more of four channels: the valve
command (``valve``), the measured cavity pressure (``sensor``), the press
itself (``plant``) or the set-point (``setpoint``). Faults compose:
:class:`FaultyMachine` wraps an :class:`~molding.press.machine.InjectionMoldingMachine`
with any list of faults and behaves like the press for
:func:`molding.press.machine.run_cycle` and :func:`molding.experiments.closed_loop_cycle`.
Random faults (spikes) draw from ``numpy.random.default_rng([seed, cycle, 2])``,
so that a fault run is a function of ``(seed, cycle)`` only.

Like the press, this module imports no algorithm of the package.

Examples
--------
>>> from molding.press.machine import InjectionMoldingMachine
>>> press = FaultyMachine(InjectionMoldingMachine(seed=0), [SensorDropout(0.09, 0.19)])
>>> press.reset(0)
>>> ys = [press.step(30.0) for _ in range(12)]  # readings at 0.02, 0.04, ..., 0.24 s
>>> int(np.isnan(ys).sum())  # 0.10 to 0.18 s
5
"""

from __future__ import annotations

import math

import numpy as np

from molding.utils import validation as v

__all__ = [
    "Fault",
    "SensorDropout",
    "Spikes",
    "StuckSensor",
    "SensorDrift",
    "StuckValve",
    "RateLimitedValve",
    "PlantChange",
    "ConstantSetpoint",
    "FaultyMachine",
]


class Fault:
    """Base class: a fault active on ``start <= t < stop`` (s).

    Subclasses override one or more channel methods; each gets the time
    ``t`` (s) and returns the (possibly) corrupted value. ``reset`` is called
    at the start of every cycle with the cycle's generator.

    Parameters
    ----------
    start : float
        Onset (s from injection start), >= 0.
    stop : float, optional
        End (s), > start; ``inf`` (default) for a permanent fault.
    """

    def __init__(self, start, stop=math.inf):
        self.start = v.in_range("start", start, 0.0, math.inf, high_open=True)
        if not (isinstance(stop, (int, float)) and stop == math.inf):
            stop = v.finite_scalar("stop", stop)
        if stop <= self.start:
            raise ValueError(f"stop must be > start = {self.start} s, got {stop}")
        self.stop = float(stop)

    def active(self, t):
        """True while the fault acts at time ``t`` (s)."""
        return self.start <= t < self.stop

    def reset(self, rng):
        """Start a new cycle (``rng``: the cycle's seeded generator)."""

    def valve(self, t, u):
        return u

    def sensor(self, t, y):
        return y

    def plant(self, t, machine):
        """Change the press at time ``t`` (called before each interval)."""

    def setpoint(self, t, r):
        return r

    def __repr__(self):
        args = ", ".join(f"{k}={val!r}" for k, val in vars(self).items() if not k.startswith("_"))
        return f"{type(self).__name__}({args})"


class SensorDropout(Fault):
    """The cavity pressure transducer returns NaN (a dead channel)."""

    def sensor(self, t, y):
        return math.nan if self.active(t) else y


class Spikes(Fault):
    """Outliers: with probability ``rate`` per sample, add ``±size`` MPa.

    Parameters
    ----------
    size : float
        Spike height (MPa), > 0; the sign is drawn at random.
    rate : float
        Probability per sample in (0, 1].
    start, stop : float, optional
        Span (s); default the whole cycle.
    """

    def __init__(self, size, rate, start=0.0, stop=math.inf):
        super().__init__(start, stop)
        self.size = v.positive("size", size)
        self.rate = v.in_range("rate", rate, 0.0, 1.0, low_open=True)
        self._rng = np.random.default_rng(0)

    def reset(self, rng):
        self._rng = rng

    def sensor(self, t, y):
        hit, sign = self._rng.random(), self._rng.random()  # two draws every sample
        if self.active(t) and hit < self.rate and math.isfinite(y):
            return y + (self.size if sign < 0.5 else -self.size)
        return y


class _Hold(Fault):
    """A fault that, while active, returns the value it first held at ``start``."""

    def reset(self, rng):
        self._held = None

    def _hold(self, t, first, current):
        """``first`` (held from the first active call on) while active, else ``current``."""
        if not self.active(t):
            return current
        if self._held is None:
            self._held = first
        return self._held


class StuckSensor(_Hold):
    """The transducer freezes at its reading at ``start``."""

    def sensor(self, t, y):
        return self._hold(t, y, y)


class SensorDrift(Fault):
    """An offset ``offset`` (MPa) plus a drift ``rate`` (MPa/s) from ``start``."""

    def __init__(self, offset=0.0, rate=0.0, start=0.0, stop=math.inf):
        super().__init__(start, stop)
        self.offset = v.finite_scalar("offset", offset)
        self.rate = v.finite_scalar("rate", rate)

    def sensor(self, t, y):
        if self.active(t):
            return y + self.offset + self.rate * (t - self.start)
        return y


class StuckValve(_Hold):
    """The servo-valve ignores its command and stays at the last opening before ``start``."""

    def reset(self, rng):
        super().reset(rng)
        self._last = 0.0

    def valve(self, t, u):
        if not self.active(t):
            self._last = u
        return self._hold(t, self._last, u)


class RateLimitedValve(Fault):
    """The valve opening changes by at most ``rate`` %/s (a slow or sticky spool).

    Parameters
    ----------
    rate : float
        Slew limit (%/s), > 0.
    dt : float
        Sampling interval (s), > 0.
    """

    def __init__(self, rate, dt=0.02, start=0.0, stop=math.inf):
        super().__init__(start, stop)
        self.rate = v.positive("rate", rate)
        self.dt = v.positive("dt", dt)

    def reset(self, rng):
        self._last = None

    def valve(self, t, u):
        if self.active(t) and self._last is not None:
            step = self.rate * self.dt
            u = min(max(u, self._last - step), self._last + step)
        self._last = u
        return u


#: Zero-shear resistances scaled by a viscosity change.
VISCOUS = ("delivery_resistance", "runner_front_resistance", "cavity_front_resistance")


class PlantChange(Fault):
    """A sudden change of the press from ``start`` on (e.g. mid-fill).

    Parameters
    ----------
    factor : float
        Multiplier (> 0) of the changed resistances.
    kind : {"viscosity", "gate"}
        ``"viscosity"`` scales every zero-shear resistance (a melt
        temperature or material change); ``"gate"`` scales the delivery
        (nozzle-runner-gate) resistance only (a partly blocked gate).
    start, stop : float
        Span (s); the original parameters are restored at ``stop``.
    """

    KINDS = {"viscosity": VISCOUS, "gate": ("delivery_resistance",)}

    def __init__(self, factor, kind="viscosity", start=0.0, stop=math.inf):
        super().__init__(start, stop)
        self.factor = v.positive("factor", factor)
        if kind not in self.KINDS:
            raise ValueError(f"kind must be one of {sorted(self.KINDS)}, got {kind!r}")
        self.kind = kind

    def reset(self, rng):
        self._base = None

    def plant(self, t, machine):
        on = self.active(t)
        if on and self._base is None:
            self._base = machine.params
            changes = {n: getattr(self._base, n) * self.factor for n in self.KINDS[self.kind]}
            machine.params = self._base.replace(**changes)
        elif not on and self._base is not None:
            machine.params, self._base = self._base, None


class ConstantSetpoint(_Hold):
    """Lost excitation: the set-point freezes at its value at ``start``."""

    def setpoint(self, t, r):
        return self._hold(t, r, r)


class FaultyMachine:
    """A press with faults on its valve, sensor, plant and set-point.

    Parameters
    ----------
    machine : InjectionMoldingMachine
        The healthy press (its parameters are restored at every reset).
    faults : sequence of Fault
        Applied in order on each channel.
    seed : int, optional
        Seed of the random faults (default: the press seed).

    Attributes
    ----------
    u_applied : float
        The opening the valve actually received in the last interval (%).
    """

    def __init__(self, machine, faults, seed=None):
        self.machine = machine
        self.faults = list(faults)
        for f in self.faults:
            if not isinstance(f, Fault):
                raise TypeError(f"faults must be Fault instances, got {type(f).__name__}")
        self.fault_seed = machine.seed if seed is None else v.nonneg_int("seed", seed)
        self._params = machine.params
        self.u_applied = 0.0
        self.reset(machine.cycle)

    def __getattr__(self, name):  # seed, cycle, params, phase, ...
        if name == "machine":
            raise AttributeError(name)
        return getattr(self.machine, name)

    # what the control loop reads every sample, without the __getattr__ detour
    @property
    def state(self):
        """The press's true state (faults act on its valve, sensor and set-point only)."""
        return self.machine.state

    @property
    def dt(self):
        """Sampling interval (s)."""
        return self.machine.dt

    @property
    def last_nozzle(self):
        """The last nozzle reading of the press (MPa)."""
        return self.machine.last_nozzle

    def measure_nozzle(self):
        """A nozzle reading of the press (MPa)."""
        return self.machine.measure_nozzle()

    def reset(self, cycle=0):
        """Reset the press (healthy parameters) and every fault for ``cycle``."""
        self.machine.params = self._params
        self.machine.reset(cycle)
        rng = np.random.default_rng([self.fault_seed, self.machine.cycle, 2])
        for f in self.faults:
            f.reset(rng)

    def _sensor(self, t, y):
        for f in self.faults:
            y = f.sensor(t, y)
        return y

    def step(self, u):
        """One interval with the faulty valve; return the faulty measurement (MPa)."""
        u = v.in_range("u", u, 0.0, 100.0)
        t = self._now()
        for f in self.faults:
            f.plant(t, self.machine)
            u = f.valve(t, u)
        self.u_applied = u
        y = self.machine.step(u)
        return self._sensor(t + self.machine.dt, y)

    def measure(self):
        """A new (faulty) reading of the cavity pressure (MPa)."""
        return self._sensor(self._now(), self.machine.measure())

    def _now(self):
        """The press time (s) rounded to 1 ns: the integrator accumulates its steps, so
        the time after k intervals differs from k dt in the last bits, and a fault span
        starting on a sample would otherwise begin a sample early or late."""
        return round(self.machine.state.t, 9)

    def setpoint(self, t, r):
        """Pass the set-point ``r`` (MPa) at time ``t`` through the set-point faults."""
        for f in self.faults:
            r = f.setpoint(t, r)
        return r
