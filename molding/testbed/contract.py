"""The controller contract: what any controller on the virtual press sees and returns.

A controller is any object with two methods::

    reset(info)        # at the start of a cycle: what the task says (a dict, below)
    step(obs) -> u     # every sample: the observation, then the valve opening (%)

In the **single** form ``obs`` is one observation, a float array of :data:`N_OBS` fields
(:data:`OBS_FIELDS`), and ``u`` a number. A controller that declares ``batch = True`` is in
the **batch** form: it runs N cycles at once, ``obs`` has shape ``(N, N_OBS)`` and ``u``
shape ``(N,)``, and ``info``'s per-cycle entries are arrays (or lists of names) of length N.

**When the output counts.** The controller is called on every sample from injection start.
Before take-over (the observation's ``closed_loop`` flag is 0, the screw has not yet filled
``start_fill`` of the cavity) the valve is held at ``u_start`` whatever the controller
returns, as :func:`molding.experiments.closed_loop_cycle` holds it; from take-over on its
output is the valve command. Every route of the testbed (the batch stepper, the Gymnasium
environments, the python-control system) keeps it so.

**Bounds and errors.** An output outside the task's ``[u_min, u_max]`` (Table 3) is clipped
as the valve would clip it, and the clipped samples are counted in the result. An output of
the wrong shape, NaN or infinite is a broken contract: a ``ValueError`` names the
controller, the sample and the value.

**Missing readings.** A transducer that has not read yet (the nozzle before its first
sample) or that drops out returns no number; the observation then holds the last valid
reading (0 before the first) and the reading's validity flag is 0, so that an observation
is always finite and inside :func:`observation_bounds`.

The paper's controllers meet the contract through :class:`ControllerAdapter` (the STR in
both forms, the RST and PI controllers, a supervised STR). Pressures in MPa, time in s,
valve opening in %.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, fields
from typing import Protocol, runtime_checkable

import numpy as np

from molding.algorithms.setpoint import peak_for_slope
from molding.experiments.settings import CLOSED_LOOP_DURATION, LOOP, table3_settings
from molding.press.machine import (
    PHASES,
    MachineParams,
    load_machine_params,
    saved_presses,
)
from molding.utils import validation as v
from molding.utils.jit import njit

__all__ = [
    "OBS_FIELDS",
    "N_OBS",
    "Task",
    "make_task",
    "Controller",
    "ControllerAdapter",
    "observation_bounds",
    "press_identity",
    "resolve_press",
    "check_output",
    "PRESSURE_RANGE",
    "fields_markdown",
]

#: The observation's fields in order: ``(name, unit, meaning)``.
OBS_FIELDS = (
    ("t", "s", "time of the sample from injection start"),
    ("p", "MPa", "cavity pressure reading (the last valid one when p_valid is 0)"),
    ("p_valid", "1", "1 if the cavity transducer read a number at this sample, else 0"),
    ("p_n", "MPa", "nozzle pressure reading of the last interval (last valid; 0 before the first)"),
    ("p_n_valid", "1", "1 if that nozzle reading is a number, else 0 (0 at injection start)"),
    ("r", "MPa", "set-point: the reading itself before take-over, eq (32)-(33) after"),
    ("phase", "1", "the press's phase code: 0 runner, 1 filling, 2 packing, 3 holding"),
    ("closed_loop", "1", "1 from take-over on (the output drives the valve), else 0"),
    ("u_last", "%", "the last commanded valve opening (u_start before the first sample)"),
)
#: Number of observation fields.
N_OBS = len(OBS_FIELDS)
#: The pressure transducers' range (MPa): a reading is clipped into
#: ``[-PRESSURE_RANGE, PRESSURE_RANGE]`` in the observation (no press of the package comes
#: near it; a drift or spike fault may push a reading below 0).
PRESSURE_RANGE = 1000.0
T, P, P_VALID, P_N, P_N_VALID, R, PHASE, CLOSED, U_LAST = range(N_OBS)
FILLING, PACKING = PHASES.index("filling"), PHASES.index("packing")


def fields_markdown():
    """The observation's fields as a Markdown table.

    Returns
    -------
    str
        Index, name, unit and meaning of every field of :data:`OBS_FIELDS`.
    """
    rows = [
        f"| {i} | `{name}` | {unit} | {doc} |" for i, (name, unit, doc) in enumerate(OBS_FIELDS)
    ]
    return "\n".join(["| index | field | unit | meaning |", "|---|---|---|---|", *rows]) + "\n"


@dataclass(frozen=True)
class Task:
    """A closed-loop task: Table 3's set-point and valve bounds with the loop's settings.

    Parameters
    ----------
    name : str
        A label (Table 3's experiment, or one of the user's).
    slope : float
        Set-point ramp (MPa/s), eq (32).
    u_min, u_max : float
        Valve bounds (%), ``0 <= u_min < u_max <= 100``.
    u_start : float
        Opening (%) held until take-over.
    start_fill : float
        Cavity fill fraction at take-over.
    tau_p : float
        Time constant of the packing set-point, eq (33) (s).
    duration : float
        Seconds simulated from injection start.
    dt : float
        Sampling interval (s).
    """

    name: str = "CP-2"
    slope: float = 3.1
    u_min: float = 0.5
    u_max: float = 90.0
    u_start: float = LOOP.u_start
    start_fill: float = LOOP.start_fill
    tau_p: float = LOOP.tau_p
    duration: float = CLOSED_LOOP_DURATION
    dt: float = 0.02

    def __post_init__(self):
        v.positive("slope", self.slope)
        v.valve_bounds(self.u_min, self.u_max)
        v.in_range("u_start", self.u_start, 0.0, 100.0)
        v.in_range("start_fill", self.start_fill, 0.0, 1.0, high_open=True)
        v.positive("tau_p", self.tau_p)
        v.positive("duration", self.duration)
        v.positive("dt", self.dt)

    @property
    def p_pp(self):
        """The packing set-point's target (MPa), eq (34) at :attr:`slope`."""
        return float(peak_for_slope(self.slope))

    @property
    def n_samples(self):
        """Samples of one cycle."""
        return int(round(self.duration / self.dt))

    def info(self):
        """The task's part of the contract's ``info`` (a new dict).

        Returns
        -------
        dict
            ``task`` (name), ``dt`` (s), ``n_samples``, ``u_min``, ``u_max``, ``u_start``
            (%), ``slope`` (MPa/s), ``p_pp`` (MPa), ``tau_p`` (s), ``start_fill``.
        """
        return {
            "task": self.name, "dt": self.dt, "n_samples": self.n_samples, "u_min": self.u_min,
            "u_max": self.u_max, "u_start": self.u_start, "slope": self.slope,
            "p_pp": self.p_pp, "tau_p": self.tau_p, "start_fill": self.start_fill,
        }  # fmt: skip


def make_task(task="CP-2", **changes):
    """A :class:`Task`: a Table 3 experiment's, or a given one, with changes.

    Parameters
    ----------
    task : str or Task, default "CP-2"
        ``"CP-1"`` .. ``"CP-4"`` (slope and bounds from ``data/paper/table3_experiments.csv``;
        CP-1 and CP-2 differ only in the STR's forgetting factor, not in the task) or a task.
    **changes
        Fields to replace (e.g. ``duration``).

    Returns
    -------
    Task

    Raises
    ------
    ValueError
        If ``task`` is neither a Table 3 experiment nor a :class:`Task`, or a change is out
        of range.
    """
    if isinstance(task, Task):
        base = task
    elif isinstance(task, str):
        t3 = table3_settings(task)
        base = Task(task, t3["slope"], t3["u_min"], t3["u_max"])
    else:
        raise ValueError(f"task must be a Table 3 experiment name or a Task, got {task!r}")
    unknown = set(changes) - {f.name for f in fields(Task)}
    if unknown:
        raise ValueError(f"task changes must be fields of Task, got {sorted(unknown)}")
    return Task(**{**{f.name: getattr(base, f.name) for f in fields(Task)}, **changes})


def press_identity(params):
    """The content hash of a press: sha256 of its parameter values (JSON, sorted; the
    provenance left out), so that two files of the same press share it.

    Parameters
    ----------
    params : MachineParams
        The press.

    Returns
    -------
    str
        64 hex digits.
    """
    values = json.loads(params.to_json())["parameters"]
    text = json.dumps({k: d["value"] for k, d in values.items()}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def resolve_press(press=None):
    """A press as the testbed takes it: ``(name, params)``.

    Parameters
    ----------
    press : None, str, MachineParams or tuple
        None or ``"reference"``: the calibrated reference press; a saved press's name
        (``data/presses``, e.g. ``"s01"``); a :class:`~molding.press.machine.MachineParams`
        (named ``"custom"``); or a ``(name, params)`` pair as
        :func:`~molding.press.machine.admissible_presses` lists them.

    Returns
    -------
    tuple
        ``(name, params)``.

    Raises
    ------
    ValueError
        If ``press`` names no saved press or is of another type.
    """
    if press is None or press == "reference":
        return "reference", load_machine_params()
    if isinstance(press, MachineParams):
        return "custom", press
    if isinstance(press, tuple) and len(press) == 2 and isinstance(press[1], MachineParams):
        return str(press[0]), press[1]
    if isinstance(press, str):
        saved = dict(saved_presses())
        if press not in saved:
            raise ValueError(f"press must be 'reference' or one of {sorted(saved)}, got {press!r}")
        return press, saved[press]
    raise ValueError(f"press must be None, a name, MachineParams or (name, params), got {press!r}")


def observation_bounds(task):
    """Lower and upper bounds of every observation field for a task.

    Parameters
    ----------
    task : Task
        The task (its duration bounds the time).

    Returns
    -------
    tuple of numpy.ndarray
        ``(low, high)``, each of :data:`N_OBS` floats.
    """
    low = np.array([0.0, -PRESSURE_RANGE, 0, -PRESSURE_RANGE, 0, -PRESSURE_RANGE, 0, 0, 0.0])
    high = np.array([task.n_samples * task.dt, PRESSURE_RANGE, 1, PRESSURE_RANGE, 1,
                     PRESSURE_RANGE, len(PHASES) - 1, 1, 100.0])  # fmt: skip
    return low, high


@njit
def observe(i, k, dt, y, noz, r, manual, phase, LAST, ULAST, OBS):
    """Write row ``i`` of ``OBS``: the observation of sample ``k`` in the contract's encoding
    (the kernel of every route). ``y`` and ``noz`` are the raw cavity and nozzle readings (NaN
    when missing), ``r`` the set-point, ``manual`` whether take-over is still to come, ``phase``
    the press's phase code; ``LAST`` holds each row's last valid cavity reading, nozzle reading
    and set-point, ``ULAST`` its last valve command."""
    o = OBS[i]
    o[T] = k * dt
    lim = PRESSURE_RANGE
    for j, val, slot in ((0, y, P), (1, noz, P_N)):
        ok = math.isfinite(val)
        if ok:
            LAST[i, j] = val
        o[slot] = min(max(LAST[i, j], -lim), lim)
        o[slot + 1] = 1.0 if ok else 0.0
    if math.isfinite(r):
        LAST[i, 2] = r
    o[R] = min(max(LAST[i, 2], -lim), lim)
    o[PHASE] = phase
    o[CLOSED] = 0.0 if manual else 1.0
    o[U_LAST] = ULAST[i]


def _name(controller):
    return getattr(controller, "name", None) or type(controller).__name__


def check_output(controller, u, n, k):
    """A controller's output as the contract takes it.

    Parameters
    ----------
    controller : object
        The controller (named in the error).
    u : float or array_like
        Its output: a number (single form, ``n`` None) or ``n`` numbers.
    n : int or None
        Cycles of the batch form (None: the single form).
    k : int
        The sample (in the error).

    Returns
    -------
    float or numpy.ndarray
        The output as a float, or a float array of shape ``(n,)``.

    Raises
    ------
    ValueError
        If ``u`` has the wrong shape or holds NaN or an infinite value.
    """
    arr = np.asarray(u, dtype=float)
    want = () if n is None else (n,)
    if arr.shape != want and not (n is None and arr.shape == (1,)):
        raise ValueError(
            f"controller {_name(controller)!r} returned shape {arr.shape} at sample {k}, "
            f"expected {want or 'a number'}"
        )
    if not np.isfinite(arr).all():
        bad = arr.reshape(-1)[~np.isfinite(arr.reshape(-1))][0]
        raise ValueError(
            f"controller {_name(controller)!r} returned {bad} at sample {k}: "
            "the valve opening must be finite (%)"
        )
    return float(arr.reshape(-1)[0]) if n is None else arr


@runtime_checkable
class Controller(Protocol):
    """The contract (single form); see the module's description.

    A class meets it by having these two methods; a true ``batch`` attribute declares the
    batch form (``obs`` of shape ``(N, N_OBS)``, ``u`` of shape ``(N,)``). ``isinstance(obj,
    Controller)`` checks the two methods.
    """

    def __init__(self):  # a protocol: a controller's own class defines its constructor
        pass

    def reset(self, info):
        """Start a cycle.

        Parameters
        ----------
        info : dict
            The task (:meth:`Task.info`), the press's ``press`` (name) and ``press_sha256``
            (:func:`press_identity`), not its parameters, and the ``cycle`` index.
        """

    def step(self, obs):
        """One sample.

        Parameters
        ----------
        obs : numpy.ndarray
            The observation (:data:`OBS_FIELDS`).

        Returns
        -------
        float
            The valve opening (%).
        """


class ControllerAdapter:
    """One of the package's controllers (``step(r, y, u_manual)``) on the contract.

    The self-tuning regulator (:class:`~molding.algorithms.controllers.SelfTuningRegulator`,
    plain or observer form), an :class:`~molding.algorithms.rst.RSTController` (the fixed
    PI among them) and a :class:`~molding.algorithms.supervision.Supervisor` run through it
    exactly as :func:`~molding.experiments.closed_loop_cycle` runs them: reset at the start
    of a cycle; before take-over stepped with the reading as set-point and ``u_manual =
    u_start`` (the estimator learns, the transfer is bumpless); after take-over with the
    set-point; a missing cavity reading handed over as NaN (held last output); a supervisor
    first told the time, the last nozzle reading (NaN when missing) and whether the press is
    filling. On the same press, cycle and task the outputs equal ``closed_loop_cycle``'s to
    the bit (``tests/test_testbed.py``).

    Parameters
    ----------
    controller : object
        The controller, with ``reset()`` and ``step(r, y, u_manual=None)``.
    name : str, optional
        Its name in results and errors (default the class name).

    Attributes
    ----------
    controller : object
        The wrapped controller (its estimate, ``theta``, stays readable).
    """

    def __init__(self, controller, name=None):
        if not callable(getattr(controller, "step", None)):
            raise ValueError("controller must have a step(r, y, u_manual=None) method")
        self.controller = controller
        self.name = name or type(controller).__name__
        self._u_start = LOOP.u_start

    def reset(self, info):
        """Start a cycle: reset the controller, keep ``info["u_start"]``.

        Parameters
        ----------
        info : dict
            The contract's cycle information.
        """
        self._u_start = float(info["u_start"])
        if hasattr(self.controller, "reset"):
            self.controller.reset()

    def step(self, obs):
        """One sample of the wrapped controller.

        Parameters
        ----------
        obs : numpy.ndarray
            The observation.

        Returns
        -------
        float
            The valve opening (%).
        """
        ctl = self.controller
        y = obs[P] if obs[P_VALID] else math.nan
        if hasattr(ctl, "observe"):
            ctl.observe(obs[T], obs[P_N] if obs[P_N_VALID] else math.nan, obs[PHASE] == FILLING)
        if not obs[CLOSED]:
            return ctl.step(y, y, u_manual=self._u_start)
        return ctl.step(obs[R], y)
