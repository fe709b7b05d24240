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
from molding.utils.jit import njit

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
    "fault_rows",
]

#: Kind codes of the built-in faults (:attr:`Fault.KIND`), as the compiled closed-loop
#: cycle reads a fault list (:func:`fault_rows`).
DROPOUT, SPIKES, STUCK_SENSOR, DRIFT, STUCK_VALVE, SLOW_VALVE, PLANT, HOLD_SETPOINT = range(1, 9)
#: Slots of a fault's state (:func:`sensor_fault`, :func:`valve_fault`,
#: :func:`setpoint_fault`): a held value and whether it is held, the last valve opening and
#: whether there is one.
HELD, HAS_HELD, LAST, HAS_LAST, N_FAULT_STATE = range(5)


@njit
def _active(spec, t):
    return spec[0] <= t < spec[1]


@njit
def sensor_fault(kind, spec, st, t, y, hit, sign):
    """The cavity pressure reading ``y`` (MPa) at ``t`` (s) through one fault: ``spec`` is
    ``(start, stop, a, b)`` (:attr:`Fault.spec`), ``st`` its state (:data:`N_FAULT_STATE`),
    ``hit`` and ``sign`` the two uniform draws every spike fault takes per reading."""
    if kind == DROPOUT:
        if _active(spec, t):
            y = math.nan
    elif kind == SPIKES:
        if _active(spec, t) and hit < spec[3] and math.isfinite(y):
            y = y + (spec[2] if sign < 0.5 else -spec[2])
    elif kind == STUCK_SENSOR:
        if _active(spec, t):
            if st[HAS_HELD] == 0.0:
                st[HELD], st[HAS_HELD] = y, 1.0
            y = st[HELD]
    elif kind == DRIFT:
        if _active(spec, t):
            y = y + spec[2] + spec[3] * (t - spec[0])
    return y


@njit
def valve_fault(kind, spec, st, t, u):
    """The valve command ``u`` (%) at ``t`` (s) through one fault (see :func:`sensor_fault`)."""
    if kind == STUCK_VALVE:
        if not _active(spec, t):
            st[LAST] = u
        else:
            if st[HAS_HELD] == 0.0:
                st[HELD], st[HAS_HELD] = st[LAST], 1.0
            u = st[HELD]
    elif kind == SLOW_VALVE:
        if _active(spec, t) and st[HAS_LAST] != 0.0:
            step = spec[2] * spec[3]
            u = min(max(u, st[LAST] - step), st[LAST] + step)
        st[LAST], st[HAS_LAST] = u, 1.0
    return u


@njit
def setpoint_fault(kind, spec, st, t, r):
    """The set-point ``r`` (MPa) at ``t`` (s) through one fault (see :func:`sensor_fault`)."""
    if kind == HOLD_SETPOINT and _active(spec, t):
        if st[HAS_HELD] == 0.0:
            st[HELD], st[HAS_HELD] = r, 1.0
        r = st[HELD]
    return r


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
        self.state = np.zeros(N_FAULT_STATE)

    #: The kind code of a built-in fault (0: a fault of its own, run by its methods).
    KIND = 0

    def parameters(self):
        """The kind's two parameters ``(a, b)`` of :attr:`spec`.

        Returns
        -------
        tuple of float
            ``(a, b)``, their meaning set by the fault's kind (``(0, 0)`` when it has none).
        """
        return 0.0, 0.0

    @property
    def spec(self):
        """``(start, stop, a, b)``: the span (s) and :meth:`parameters`, as the fault kernels
        (:func:`sensor_fault`, :func:`valve_fault`, :func:`setpoint_fault`) take it."""
        return np.array([self.start, self.stop, *self.parameters()])

    def active(self, t):
        """Whether the fault acts at time ``t``.

        Parameters
        ----------
        t : float
            Time (s from injection start).

        Returns
        -------
        bool
            True on ``start <= t < stop``.
        """
        return self.start <= t < self.stop

    def reset(self, rng):
        """Start a new cycle; clears :attr:`state`.

        Parameters
        ----------
        rng : numpy.random.Generator
            The cycle's seeded generator (random faults draw from it).
        """
        self.state[:] = 0.0

    def valve(self, t, u):
        """The opening the valve applies when ``u`` is commanded.

        Parameters
        ----------
        t : float
            Time (s).
        u : float
            Commanded opening (%).

        Returns
        -------
        float
            Applied opening (%); ``u`` itself unless a valve fault acts.
        """
        return u

    def sensor(self, t, y):
        """The reading the transducer gives for the measured pressure ``y``.

        Parameters
        ----------
        t : float
            Time (s).
        y : float
            Measured cavity pressure (MPa), noise and quantisation included.

        Returns
        -------
        float
            The reading (MPa), NaN for a dead channel; ``y`` itself unless a sensor fault acts.
        """
        return y

    def plant(self, t, machine):
        """Change the press at time ``t`` (called before each interval; no change by default).

        Parameters
        ----------
        t : float
            Time (s).
        machine : InjectionMoldingMachine
            The press, whose ``params`` a plant fault replaces and restores.
        """

    def setpoint(self, t, r):
        """The set-point the controller receives for the scheduled ``r``.

        Parameters
        ----------
        t : float
            Time (s).
        r : float
            Scheduled set-point (MPa).

        Returns
        -------
        float
            Set-point passed on (MPa); ``r`` itself unless a set-point fault acts.
        """
        return r

    def __repr__(self):
        args = ", ".join(
            f"{k}={val!r}"
            for k, val in vars(self).items()
            if not k.startswith("_") and k != "state"
        )
        return f"{type(self).__name__}({args})"


class _SensorFault(Fault):
    """A built-in fault of the sensor channel (:func:`sensor_fault`)."""

    def sensor(self, t, y):
        return sensor_fault(self.KIND, self.spec, self.state, t, y, 0.0, 0.0)


class SensorDropout(_SensorFault):
    """The cavity pressure transducer returns NaN (a dead channel).

    Parameters
    ----------
    start : float
        Onset (s from injection start), >= 0.
    stop : float, optional
        End (s), > start; ``inf`` (default) for a permanent fault.
    """

    KIND = DROPOUT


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

    KIND = SPIKES

    def parameters(self):
        return self.size, self.rate

    def reset(self, rng):
        super().reset(rng)
        self._rng = rng

    def sensor(self, t, y):
        hit, sign = self._rng.random(), self._rng.random()  # two draws every sample
        return sensor_fault(self.KIND, self.spec, self.state, t, y, hit, sign)


class StuckSensor(_SensorFault):
    """The transducer freezes at its reading at ``start``.

    Parameters
    ----------
    start : float
        Onset (s from injection start), >= 0.
    stop : float, optional
        End (s), > start; ``inf`` (default) for a permanent fault.
    """

    KIND = STUCK_SENSOR


class SensorDrift(_SensorFault):
    """An offset ``offset`` (MPa) plus a drift ``rate`` (MPa/s) from ``start``.

    Parameters
    ----------
    offset : float, default 0
        Step of the reading at ``start`` (MPa).
    rate : float, default 0
        Drift of the reading after ``start`` (MPa/s).
    start : float, default 0
        Onset (s from injection start), >= 0.
    stop : float, optional
        End (s), > start; ``inf`` (default) for a permanent fault.
    """

    def __init__(self, offset=0.0, rate=0.0, start=0.0, stop=math.inf):
        super().__init__(start, stop)
        self.offset = v.finite_scalar("offset", offset)
        self.rate = v.finite_scalar("rate", rate)

    KIND = DRIFT

    def parameters(self):
        return self.offset, self.rate


class _ValveFault(Fault):
    """A built-in fault of the valve channel (:func:`valve_fault`)."""

    def valve(self, t, u):
        return valve_fault(self.KIND, self.spec, self.state, t, u)


class StuckValve(_ValveFault):
    """The servo-valve ignores its command and stays at the last opening before ``start``
    (0 % if the command never came before it).

        Parameters
        ----------
        start : float
            Onset (s from injection start), >= 0.
        stop : float, optional
            End (s), > start; ``inf`` (default) for a permanent fault.
    """

    KIND = STUCK_VALVE


class RateLimitedValve(_ValveFault):
    """The valve opening changes by at most ``rate`` %/s (a slow or sticky spool).

    Parameters
    ----------
    rate : float
        Slew limit (%/s), > 0.
    dt : float, default 0.02
        Sampling interval (s), > 0.
    start : float, default 0
        Onset (s from injection start), >= 0.
    stop : float, optional
        End (s), > start; ``inf`` (default) for a permanent fault.
    """

    def __init__(self, rate, dt=0.02, start=0.0, stop=math.inf):
        super().__init__(start, stop)
        self.rate = v.positive("rate", rate)
        self.dt = v.positive("dt", dt)

    KIND = SLOW_VALVE

    def parameters(self):
        return self.rate, self.dt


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
    KIND = PLANT

    def __init__(self, factor, kind="viscosity", start=0.0, stop=math.inf):
        super().__init__(start, stop)
        self.factor = v.positive("factor", factor)
        if kind not in self.KINDS:
            raise ValueError(f"kind must be one of {sorted(self.KINDS)}, got {kind!r}")
        self.kind = kind

    def parameters(self):
        return self.factor, 0.0

    def reset(self, rng):
        super().reset(rng)
        self._base = None

    def changed(self, params):
        """The press parameters with this fault's resistances scaled by ``factor``.

        Parameters
        ----------
        params : MachineParams
            The healthy parameters.

        Returns
        -------
        MachineParams
            A copy with the resistances of ``kind`` multiplied by ``factor``.
        """
        return params.replace(
            **{n: getattr(params, n) * self.factor for n in self.KINDS[self.kind]}
        )

    def plant(self, t, machine):
        on = self.active(t)
        if on and self._base is None:
            self._base = machine.params
            machine.params = self.changed(self._base)
        elif not on and self._base is not None:
            machine.params, self._base = self._base, None


class ConstantSetpoint(Fault):
    """Lost excitation: the set-point freezes at its value at ``start``.

    Parameters
    ----------
    start : float
        Onset (s from injection start), >= 0.
    stop : float, optional
        End (s), > start; ``inf`` (default) for a permanent fault.
    """

    KIND = HOLD_SETPOINT

    def setpoint(self, t, r):
        return setpoint_fault(self.KIND, self.spec, self.state, t, r)


#: The built-in faults: those the compiled closed-loop cycle runs (:func:`fault_rows`).
BUILT_IN = (SensorDropout, Spikes, StuckSensor, SensorDrift, StuckValve, RateLimitedValve,
            PlantChange, ConstantSetpoint)  # fmt: skip


def fault_rows(faults):
    """The fault list as the fault kernels take it.

    Parameters
    ----------
    faults : sequence of Fault
        The faults of a cycle.

    Returns
    -------
    tuple of numpy.ndarray or None
        ``(kinds, specs)``: the kind codes (int) and one :attr:`Fault.spec` row each (an
        ``(n, 4)`` array), or None when the list holds a fault that is not built in
        (:data:`BUILT_IN`) or more than one :class:`PlantChange` (the compiled cycle runs one
        plant change).
    """
    if any(type(f) not in BUILT_IN for f in faults):
        return None
    if sum(type(f) is PlantChange for f in faults) > 1:
        return None
    kinds = np.array([f.KIND for f in faults], dtype=np.int64)
    return kinds, np.array([f.spec for f in faults], float).reshape(-1, 4)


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
        """A nozzle reading of the press (faults do not touch the nozzle transducer).

        Returns
        -------
        float
            Nozzle pressure reading (MPa).
        """
        return self.machine.measure_nozzle()

    def reset(self, cycle=0):
        """Reset the press (healthy parameters) and every fault for ``cycle``.

        Parameters
        ----------
        cycle : int, default 0
            Cycle number; each fault draws from the generator seeded by the fault seed and it.
        """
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
        """One sampling interval with the faulty valve and plant.

        Parameters
        ----------
        u : float
            Commanded valve opening (%).

        Returns
        -------
        float
            The (faulty) cavity pressure reading at the end of the interval (MPa).
        """
        u = v.in_range("u", u, 0.0, 100.0)
        t = self._now()
        for f in self.faults:
            f.plant(t, self.machine)
            u = f.valve(t, u)
        self.u_applied = u
        y = self.machine.step(u)
        return self._sensor(t + self.machine.dt, y)

    def measure(self):
        """A new reading of the cavity pressure through the sensor faults.

        Returns
        -------
        float
            The (faulty) reading (MPa).
        """
        return self._sensor(self._now(), self.machine.measure())

    def _now(self):
        """The press time (s) rounded to 1 ns: the integrator accumulates its steps, so
        the time after k intervals differs from k dt in the last bits, and a fault span
        starting on a sample would otherwise begin a sample early or late."""
        return round(self.machine.state.t, 9)

    def setpoint(self, t, r):
        """Pass the set-point ``r`` at time ``t`` through the set-point faults.

        Parameters
        ----------
        t : float
            Time (s).
        r : float
            Scheduled set-point (MPa).

        Returns
        -------
        float
            The set-point the controller receives (MPa).
        """
        for f in self.faults:
            r = f.setpoint(t, r)
        return r
