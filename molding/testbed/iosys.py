"""The press and the paper's STR as python-control systems.

:func:`press_iosystem` is the press with its task as a discrete-time
:class:`control.NonlinearIOSystem`: one update is one sampling interval of the compiled
stepper (:class:`~molding.testbed.stepper.PressBatch`, the same sample as every route of the
testbed), the input is the valve command (%), treated as the contract treats a controller's
output (held at ``u_start`` before take-over, clipped to the bounds after), and the outputs
are the contract's observation fields (:data:`~molding.testbed.contract.OBS_FIELDS`: the
cavity and nozzle readings in MPa, the set-point, the closed-loop flag, ...). The set-point
is an output because it depends on the run itself (eq 32 starts from the pressure measured
at take-over). The states are the press's state, its fault and schedule states, the sample
counter and the sample's readings, so an output read twice is the same reading: the
transducer noise of a sample is drawn once, whatever python-control evaluates.

:func:`str_iosystem` is the paper's self-tuning regulator as one (its estimate and
covariance among the states), and :func:`press_feedback` closes a loop of the press with a
discrete-time controller on the error ``r - p``. Pressures in MPa, time in s, opening in %.
"""

from __future__ import annotations

import math

import numpy as np

from molding.algorithms import kernels as SK
from molding.algorithms.controllers import SelfTuningRegulator
from molding.experiments.closedloop import str_controller
from molding.experiments.settings import table3_settings
from molding.testbed import contract as C
from molding.testbed.contract import OBS_FIELDS
from molding.testbed.stepper import PressBatch

__all__ = ["press_iosystem", "str_iosystem", "press_feedback"]

#: The press system's output names (the observation's fields).
OUTPUTS = tuple(name for name, _, _ in OBS_FIELDS)


def _control():
    import control  # noqa: PLC0415 - python-control loads in about a second

    return control


class _Packed:
    """A one-cycle :class:`PressBatch`'s changing arrays as one state vector (and back)."""

    def __init__(self, batch):
        self.batch = batch
        p = batch.press
        # the arrays a step changes: press state, fault states, spike cursor, schedule; the
        # live values (set-point, manual flag, last valid readings, last command, clipped
        # count, true pressure) and the observation; the sample counter last
        self.arrays = [p[0], p[8], p[10], p[11], *batch._live, batch.obs]
        self.sizes = [a[0].size for a in self.arrays]
        self.size = sum(self.sizes) + 1

    def pack(self):
        parts = [np.asarray(a[0], float).reshape(-1) for a in self.arrays]
        return np.concatenate([*parts, [float(self.batch.k)]])

    def unpack(self, x):
        at = 0
        for a, size in zip(self.arrays, self.sizes, strict=True):
            a[0] = np.asarray(x[at : at + size]).reshape(a[0].shape) if size > 1 else x[at]
            at += size
        self.batch.k = int(x[at])

    def labels(self):
        names = ["press", "faults", "cursor", "schedule", "r", "manual", "last", "u_last",
                 "clipped", "p_true", "obs"]  # fmt: skip
        out = []
        for name, size in zip(names, self.sizes, strict=True):
            out += [name] if size == 1 else [f"{name}[{j}]" for j in range(size)]
        return [*out, "k"]


def press_iosystem(params=None, task="CP-2", seed=0, cycle=0, scenario="none", name="press"):
    """The press with its task as a discrete-time python-control system.

    Parameters
    ----------
    params : press, optional
        As :func:`~molding.testbed.contract.resolve_press` takes it (default the calibrated
        reference press).
    task : str or Task, default "CP-2"
        The task (:func:`~molding.testbed.contract.make_task`).
    seed, cycle : int, default 0
        Press seed and cycle index.
    scenario : str, default "none"
        Fault scenario (:data:`~molding.press.scenarios.SCENARIOS`).
    name : str, default "press"
        The system's name.

    Returns
    -------
    control.NonlinearIOSystem
        ``dt`` the task's sampling interval; input ``u`` (%); outputs the observation's
        fields (:data:`~molding.testbed.contract.OBS_FIELDS`: ``t``, ``p``, ``p_valid``,
        ``p_n``, ``p_n_valid``, ``r``, ``phase``, ``closed_loop``, ``u_last``); its initial
        state as the attribute ``x0`` (for ``input_output_response(..., X0=sys.x0)``).
        Simulate ``task.n_samples`` points, ``t = k dt``; a further update raises.
    """
    batch = PressBatch(params, seed, cycle, scenario, task)
    packed = _Packed(batch)
    n = batch.task.n_samples

    def update(t, x, u, params):
        packed.unpack(x)
        if batch.k >= n:
            raise ValueError(
                f"the press system runs its task's {n} samples (t = 0 .. {(n - 1) * batch.task.dt:g} s); "
                f"simulate {n} points"
            )
        batch.step(np.asarray(u, float).reshape(1))
        return packed.pack()

    def output(t, x, u, params):
        at = len(x) - 1 - C.N_OBS
        return np.asarray(x[at : at + C.N_OBS], float)

    sys = _control().NonlinearIOSystem(
        update, output, inputs=["u"], outputs=list(OUTPUTS), states=packed.labels(),
        dt=batch.task.dt, name=name,
    )  # fmt: skip
    sys.x0 = packed.pack()
    sys.info = batch.info(0)
    return sys


def str_iosystem(controller=None, experiment="CP-2", observer_pole=None, name="str"):
    """The paper's self-tuning regulator as a discrete-time python-control system.

    Parameters
    ----------
    controller : SelfTuningRegulator, optional
        The STR (default :func:`~molding.experiments.str_controller` of ``experiment``'s
        settings, initial estimate :func:`~molding.experiments.default_theta0`); it is reset,
        and its arrays serve as scratch.
    experiment : str, default "CP-2"
        Table 3 experiment of the default STR.
    observer_pole : float, optional
        The default STR's observer pole (None: the plain form).
    name : str, default "str"
        The system's name.

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``p``, ``p_valid``, ``r``, ``closed_loop`` (the press system's outputs of
        those names); output ``u`` (%); states the estimate ``theta[0..1]``, its covariance
        ``P[0..3]`` and the rest of the STR's memory; ``x0`` the reset state. Before
        take-over it runs as :class:`~molding.testbed.contract.ControllerAdapter` runs the
        STR: set-point the reading, ``u_manual = u_start``.
    """
    if controller is None:
        s = table3_settings(experiment)
        controller = str_controller(
            s["forgetting"], s["u_min"], s["u_max"], observer_pole=observer_pole
        )
    if not isinstance(controller, SelfTuningRegulator):
        raise ValueError(
            f"controller must be a SelfTuningRegulator, got {type(controller).__name__}"
        )
    ctl = controller
    ctl.reset()
    th, P, P0, opts, rstate = ctl.rls.kernel_arrays()
    memory, design, work, fz = ctl.kernel_arrays()
    arrays = [th, P, memory, design, rstate, work, fz]
    sizes = [a.size for a in arrays]
    u_start = C.Task().u_start

    def load(x):
        at = 0
        for a, size in zip(arrays, sizes, strict=True):
            a.reshape(-1)[:] = x[at : at + size]
            at += size

    def pack():
        return np.concatenate([a.reshape(-1) for a in arrays])

    def run(x, u):
        load(x)
        p, valid, r, closed = (float(val) for val in u)
        y = p if valid else math.nan
        manual = not closed
        uk = SK.str_step(
            ctl.settings, memory, design, th, P, P0, opts, rstate, work,
            *ctl.kernel_filter, fz, y if manual else r, y, u_start if manual else math.nan,
            True,
        )  # fmt: skip
        if memory[SK.MEM_STATUS] == SK.STEP_BAD_OUTPUT:
            raise ValueError("the STR's output is not finite (v must be finite)")
        return uk

    def update(t, x, u, params):
        run(x, u)
        return pack()

    def output(t, x, u, params):
        return np.array([run(x, u)])

    labels = ["theta[0]", "theta[1]", "P[0]", "P[1]", "P[2]", "P[3]"]
    labels += [f"mem[{j}]" for j in range(sum(sizes) - len(labels))]
    sys = _control().NonlinearIOSystem(
        update, output, inputs=["p", "p_valid", "r", "closed_loop"], outputs=["u"],
        states=labels, dt=C.Task().dt, name=name,
    )  # fmt: skip
    sys.x0 = pack()
    return sys


def press_feedback(controller, press=None, offset=None, name="loop"):
    """Close the loop of the press with a discrete-time controller on the error.

    The valve command is ``offset + C e`` with ``e = r - p``: before take-over the set-point
    is the reading itself, so ``e = 0`` and, with the controller at rest, the command is the
    offset, ``u_start`` by default: the loop takes over without a bump.

    Parameters
    ----------
    controller : control.InputOutputSystem
        A SISO system from the error ``e`` (MPa) to the valve command's part (%) with the
        press's sampling time, e.g. a :class:`control.TransferFunction` PI with ``dt``.
    press : control.NonlinearIOSystem, optional
        The press system (default :func:`press_iosystem`'s).
    offset : float, optional
        Added to the controller's output (%; default the task's ``u_start``).
    name : str, default "loop"
        The closed loop's name.

    Returns
    -------
    control.InterconnectedSystem
        No input; outputs the press's outputs and ``u``; its ``x0`` the press's initial
        state with the controller's at zero.

    Raises
    ------
    ValueError
        If the controller is continuous-time or of another sampling time (python-control
        does not mix timebases: discretise it first, e.g. ``controller.sample(press.dt,
        method="tustin")`` or :func:`control.c2d`), or is not SISO.
    """
    ct = _control()
    press = press_iosystem() if press is None else press
    if not isinstance(controller, ct.InputOutputSystem):
        raise ValueError(
            f"controller must be a python-control system, got {type(controller).__name__}"
        )
    if controller.dt == 0 or controller.dt is None or (
        controller.dt is not True and not math.isclose(controller.dt, press.dt)
    ):  # fmt: skip
        raise ValueError(
            f"controller must be discrete-time with dt = {press.dt} s (it has dt = {controller.dt}): "
            "python-control does not mix timebases; discretise it first, e.g. "
            f"controller.sample({press.dt}, method='tustin') or control.c2d(controller, {press.dt})"
        )
    if controller.ninputs != 1 or controller.noutputs != 1:
        raise ValueError("controller must be SISO: the error r - p (MPa) in, the opening (%) out")
    u0 = float(press.info["u_start"] if offset is None else offset)
    ctl = ct.ss(controller) if isinstance(controller, ct.LTI) else controller.copy()
    ctl.name = "controller"
    ctl.set_inputs(["e"])
    ctl.set_outputs(["v"])
    error = ct.summing_junction(inputs=["r", "-p"], output="e", dt=press.dt, name="error")
    bias = ct.NonlinearIOSystem(None, lambda t, x, u, params: np.array([u0]), inputs=0,
                                outputs=["u0"], dt=press.dt, name="offset")  # fmt: skip
    valve = ct.summing_junction(inputs=["u0", "v"], output="u", dt=press.dt, name="valve")
    loop = ct.interconnect(
        [press, error, ctl, bias, valve], inputs=[], outputs=[*OUTPUTS, "u"], name=name,
        dt=press.dt,
    )  # fmt: skip
    loop.x0 = np.concatenate([press.x0, np.zeros(ctl.nstates)])
    return loop
