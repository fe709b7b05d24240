"""The closed-loop experiments of Table 3 on the press: one cycle of the self-tuning
regulator (compiled, :mod:`~molding.experiments.compiled`, or stepping the objects) and
campaigns of cycles. Pressures in MPa, time in s, valve opening in %.
"""

from __future__ import annotations

import math

import numpy as np

from molding.algorithms import kernels as SK
from molding.algorithms.controllers import SelfTuningRegulator
from molding.algorithms.estimation import identify_arx
from molding.algorithms.setpoint import peak_for_slope
from molding.experiments import compiled
from molding.experiments.openloop import dynamic_open_loop
from molding.experiments.result import ClosedLoopResult, cycle_settings, tracking_metrics
from molding.experiments.settings import CLOSED_LOOP_DURATION, LOOP
from molding.press.machine import (
    InjectionMoldingMachine,
    load_machine_params,
    run_cycle,
)
from molding.utils import validation as v

__all__ = [
    "default_theta0",
    "str_controller",
    "closed_loop_cycle",
    "closed_loop_campaign",
]


def default_theta0(seed=0, params=None):
    """Initial ``[a1, b1]`` for the STR.

    The lambda = 1 first-order RLS fit of the filling phase of the dynamic open-loop
    experiment (the paper does not say how it initialised the estimator).

    Parameters
    ----------
    seed : int, default 0
        Press seed of the open-loop cycle.
    params : MachineParams, optional
        Press parameters (default the calibrated reference press).

    Returns
    -------
    numpy.ndarray
        ``[a1, b1]``.
    """
    rec = dynamic_open_loop(seed=seed, cycle=0, params=params)
    sel = rec.mask("filling")
    return identify_arx(rec.p[sel], rec.u[sel], 1, 1, forgetting=1.0).theta


def str_controller(
    forgetting,
    u_min,
    u_max,
    t1=None,
    observer_pole=None,
    theta0=None,
    p0=LOOP.p0,
    rls_options=None,
    str_options=None,
):
    """The STR of :func:`closed_loop_cycle` (same defaults), for instance to wrap it in a
    :class:`molding.algorithms.supervision.Supervisor`.

    Parameters
    ----------
    forgetting, u_min, u_max
        See :class:`molding.algorithms.controllers.SelfTuningRegulator`.
    t1 : float, optional
        Desired closed-loop pole (default :data:`~molding.experiments.settings.T1`).
    observer_pole : float, optional
        The observer pole (None: the plain STR).
    theta0 : array_like, optional
        Initial estimate (default :func:`default_theta0` of seed 0).
    p0 : float, default 100
        Initial covariance ``P0 = p0 I``.
    rls_options : dict, optional
        Estimator safeguards.
    str_options : dict, optional
        Further keyword arguments of the STR.

    Returns
    -------
    SelfTuningRegulator
        A new controller.
    """
    return SelfTuningRegulator(
        forgetting,
        LOOP.t1 if t1 is None else t1,
        u_min,
        u_max,
        theta0=default_theta0() if theta0 is None else theta0,
        p0=p0,
        observer_pole=observer_pole,
        rls_options=rls_options,
        **(str_options or {}),
    )


def closed_loop_cycle(
    forgetting,
    u_min,
    u_max,
    slope,
    t1=LOOP.t1,
    observer_pole=None,
    seed=0,
    cycle=0,
    dt=0.02,
    duration=CLOSED_LOOP_DURATION,
    u_start=LOOP.u_start,
    start_fill=LOOP.start_fill,
    tau_p=LOOP.tau_p,
    theta0=None,
    p0=LOOP.p0,
    params=None,
    machine=None,
    rls_options=None,
    str_options=None,
    controller=None,
):
    """One closed-loop cycle of Table 3 on the press.

    The valve is held at ``u_start`` % (open loop, the estimator learning)
    until the screw has filled ``start_fill`` of the cavity; then the STR
    takes over bumplessly and tracks ``p_of + slope (t - t_start)`` (eq 32,
    ``p_of`` the measured pressure at take-over) until switch-over, then eq
    (33) towards ``p_pp`` from eq (34) with ``tau_p`` (Table 3: 0.16 s).

    Parameters
    ----------
    forgetting, t1, u_min, u_max, observer_pole
        See :class:`molding.algorithms.controllers.SelfTuningRegulator`.
    slope : float
        Slope set-point (MPa/s), > 0.
    seed, cycle : int
        Press seed and cycle index.
    dt : float, default 0.02
        Sampling interval (s).
    duration : float
        Seconds simulated from injection start.
    u_start : float, default 10
        Valve opening (%) held in open loop until take-over.
    start_fill : float, default 0.25
        Fraction of the cavity filled at take-over.
    tau_p : float, default 0.16
        Time constant of the packing set-point, eq (33) (s).
    theta0 : array_like, optional
        Initial ``[a1, b1]``; default :func:`default_theta0`.
    p0 : float
        Initial RLS covariance (not given in the paper).
    params : MachineParams, optional
        Press parameters (default the calibrated ones).
    machine : InjectionMoldingMachine, optional
        A press to use instead of a new one, e.g. a
        :class:`molding.press.faults.FaultyMachine`. If it has a ``setpoint(t, r)``
        method, the set-point passes through it (set-point faults such as
        lost excitation).
    rls_options : dict, optional
        Estimator safeguards, see :class:`molding.algorithms.controllers.SelfTuningRegulator`.
    str_options : dict, optional
        Further keyword arguments of the STR (e.g. ``measurement_filter``).
    controller : object, optional
        Any controller with ``step(r, y, u_manual=None) -> u``, ``v`` and
        ``theta`` (e.g. :class:`molding.algorithms.rst.RSTController`) to run instead of
        the STR; ``forgetting``, ``t1``, ``observer_pole``, ``theta0`` and
        ``p0`` are then unused. It is reset first if it has ``reset()``. If it
        has ``observe(t, p_n, filling)`` (a
        :class:`molding.algorithms.supervision.Supervisor`), that is called before every
        step with the time, the last nozzle reading (MPa) and whether the
        press is filling.

    Returns
    -------
    ClosedLoopResult

    Notes
    -----
    With its own press and STR (no ``machine`` or ``controller``; a
    ``measurement_filter`` in ``str_options`` and every estimator safeguard are fine)
    the cycle runs as one compiled call (:mod:`molding.experiments.compiled`), on the
    same kernels as the objects and bit-identical to stepping them
    (``tests/test_faultloop.py``); otherwise the objects are stepped one sample at a time.
    """
    slope = v.positive("slope", slope)
    start_fill = v.in_range("start_fill", start_fill, 0.0, 1.0, high_open=True)
    u_start = v.in_range("u_start", u_start, 0.0, 100.0)
    params = load_machine_params() if params is None else params
    if controller is not None:
        ctl = controller
        if hasattr(ctl, "reset"):
            ctl.reset()
    else:
        if theta0 is None:
            theta0 = default_theta0(seed, params)
        ctl = str_controller(
            forgetting, u_min, u_max, t1, observer_pole, theta0, p0, rls_options, str_options
        )
    duration, tau_p = v.positive("duration", duration), v.positive("tau_p", tau_p)
    if controller is None and machine is None:
        # the same cycle in one compiled call (molding.experiments.compiled; bit-identical to the objects)
        res = compiled.run(
            [], {"forgetting": forgetting, "u_min": u_min, "u_max": u_max, "slope": slope},
            observer_pole, seed, cycle, theta0, params, duration, controller=ctl,
            rls_options=rls_options, dt=dt, metrics=True, t1=t1, u_start=u_start,
            start_fill=start_fill, tau_p=tau_p, p0=p0,
        )  # fmt: skip
        if res is not None:
            return res
    if machine is None:
        machine = InjectionMoldingMachine(params, dt=dt, seed=seed)
    machine.reset(cycle)
    p_pp = peak_for_slope(slope)
    n = int(round(v.positive("duration", duration) / dt))
    r = np.full(n, np.nan)
    vv = np.full(n, np.nan)
    theta = np.empty((n, 2))
    cov = np.empty((n, 2, 2))
    active = np.zeros(n, bool)
    t_k, y_k, u_k = np.empty(n), np.empty(n), np.empty(n)
    phase = np.empty(n, dtype="<U8")
    sched = np.full(SK.N_SCHED, np.nan)

    def policy(k, t, y):
        st = machine.state
        t_k[k], y_k[k], phase[k] = t, y, st.phase
        r[k] = SK.setpoint_schedule(
            sched, t, y, st.fill, st.phase in ("packing", "holding"), machine.dt, slope, p_pp,
            tau_p, start_fill,
        )  # fmt: skip
        if hasattr(ctl, "observe"):  # a supervisor reads the nozzle transducer and the phase
            ctl.observe(t, getattr(machine, "last_nozzle", math.nan), st.phase == "filling")
        if math.isnan(sched[SK.SCHED_T_START]):  # open loop until take-over
            u = ctl.step(y, y, u_manual=u_start)
        else:
            if hasattr(machine, "setpoint"):
                r[k] = machine.setpoint(t, r[k])
            u = ctl.step(r[k], y)
            vv[k] = ctl.v
            active[k] = True
        theta[k] = ctl.theta
        cov[k] = ctl.rls.P if getattr(ctl, "rls", None) is not None else np.nan
        u_k[k] = u
        return u

    rec = run_cycle(machine, policy, duration=duration)
    settings = cycle_settings(
        forgetting, u_min, u_max, slope, t1, observer_pole, seed, cycle, p0, u_start, start_fill,
        p_pp, rls_options,
    )  # fmt: skip
    res = ClosedLoopResult(
        rec,
        t_k,
        y_k,
        u_k,
        phase,
        r,
        vv,
        theta,
        active,
        settings,
        {},
        getattr(ctl, "n_skipped", 0),
        cov,
    )
    res.metrics = tracking_metrics(res)
    return res


def closed_loop_campaign(n_cycles, seed=0, first_cycle=0, **settings):
    """Run :func:`closed_loop_cycle` on cycles ``first_cycle`` to ``first_cycle + n_cycles - 1``.

    The STR's initial estimate is computed once.

    Parameters
    ----------
    n_cycles : int
        Cycles, >= 1.
    seed : int, default 0
        Press seed.
    first_cycle : int, default 0
        First cycle.
    **settings
        Keyword arguments of :func:`closed_loop_cycle`.

    Returns
    -------
    dict
        ``{metric: array over cycles}`` plus ``"results"`` (the list of
        :class:`~molding.experiments.result.ClosedLoopResult`).
    """
    n_cycles = v.nonneg_int("n_cycles", n_cycles, minimum=1)
    params = settings.pop("params", None) or load_machine_params()
    if settings.get("theta0") is None:
        settings["theta0"] = default_theta0(seed, params)
    machine = InjectionMoldingMachine(params, dt=settings.get("dt", 0.02), seed=seed)
    results = [
        closed_loop_cycle(
            seed=seed, cycle=first_cycle + i, params=params, machine=machine, **settings
        )
        for i in range(n_cycles)
    ]
    out = {k: np.array([r.metrics[k] for r in results]) for k in results[0].metrics}
    out["results"] = results
    return out
