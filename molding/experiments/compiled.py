"""Compiled closed-loop cycle under faults, optionally supervised.

One cycle of :func:`molding.experiments.closed_loop_cycle` on a
:class:`molding.press.faults.FaultyMachine`, with the self-tuning regulator (any of its
options: measurement filter, estimator safeguards) or a fixed
:class:`molding.algorithms.rst.RSTController`, optionally under the
:class:`molding.algorithms.supervision.Supervisor`, as one numba kernel. It composes the
blocks' own kernels: the press (:mod:`molding.press.kernel`), the faults
(:func:`~molding.press.faults.sensor_fault` and its twins), the STR, RST controller, filter
and set-point schedule (:mod:`molding.algorithms.kernels`) and the supervisor
(:func:`~molding.algorithms.supervision.supervise`), with the press's transducer draws, so
a cycle is bit-identical to the objects stepped one at a time (``tests/test_faultloop.py``).
:func:`~molding.experiments.closed_loop_cycle` (with its own press),
:func:`molding.studies.reliability.fault_cycle` and the campaigns of
:mod:`molding.studies.sweeps` run on it. Pressures in MPa, time in s, opening in %.

The batch engine (:mod:`molding.experiments.batch`) runs this same cycle over many cycles
(:func:`run_cycles`, one thread per core).

Faults are rows of ``FK`` (kind codes of :mod:`molding.press.faults`) and ``FS``
(:attr:`~molding.press.faults.Fault.spec`), applied in order on each channel as the
machine applies its fault list. A kernel that meets a case the classes answer with an
exception (a non-finite set-point or controller output) returns a non-zero status instead:
the caller reruns that cycle on the classes, which raise it.
"""

from __future__ import annotations

import dataclasses
import math
from collections import namedtuple

import numpy as np

from molding.algorithms import kernels as SK
from molding.algorithms import supervision as SV
from molding.algorithms.controllers import SelfTuningRegulator
from molding.algorithms.rst import RSTController
from molding.algorithms.setpoint import peak_for_slope
from molding.algorithms.supervision import DETECTORS
from molding.experiments.result import ClosedLoopResult, cycle_settings, tracking_metrics
from molding.experiments.settings import LOOP
from molding.press import kernel as K
from molding.press.faults import (
    N_FAULT_STATE,
    PLANT,
    SPIKES,
    PlantChange,
    fault_rows,
    sensor_fault,
    setpoint_fault,
    valve_fault,
)
from molding.press.machine import PHASES, CycleRecord, InjectionMoldingMachine, params_vector
from molding.utils.jit import borrowed, njit

N_DET = SV.N_DET
#: Status codes.
OK, BAD_SETPOINT, BAD_OUTPUT = 0, 1, 2


@njit
def _sensor_channel(FK, FS, FST, spikes, cursor, t, y):
    """The machine's sensor channel: every fault's :func:`~molding.press.faults.sensor_fault`
    in order (a spike fault takes its two draws from ``spikes`` at every reading)."""
    for j in range(FK.shape[0]):
        hit = sign = 0.0
        if FK[j] == SPIKES:
            hit, sign = spikes[cursor[0]], spikes[cursor[0] + 1]
            cursor[0] += 2
        y = sensor_fault(FK[j], FS[j], FST[j], t, y, hit, sign)
    return y


@njit
def _valve_channel(FK, FS, FST, t, u):
    """The machine's valve channel; returns ``(u, plant change active)``."""
    plant = False
    for j in range(FK.shape[0]):
        if FK[j] == PLANT:
            plant = FS[j, 0] <= t < FS[j, 1]
        else:
            u = valve_fault(FK[j], FS[j], FST[j], t, u)
    return u, plant


@njit
def _setpoint_channel(FK, FS, FST, t, r):
    for j in range(FK.shape[0]):
        r = setpoint_fault(FK[j], FS[j], FST[j], t, r)
    return r


# -- the press's side of a sample: one implementation for every compiled route ---------------
# fault_cycle below runs them around its controller; the testbed's batch stepper
# (molding.testbed.stepper) runs them around any controller's outputs.


@njit
def cavity_fill(s, prm):
    """The cavity's filled fraction (0-1) of the press state ``s`` with parameters ``prm``."""
    return min(max((s[K.VF] - prm[K.V_RUNNER]) / (prm[K.LENGTH] * prm[K.WIDTH] * prm[K.THICK]),
                   0.0), 1.0)  # fmt: skip


@njit
def first_reading(s, FK, FS, FST, spikes, cursor, draws, sd, q):
    """The cavity reading at injection start (MPa; :meth:`~molding.press.faults.FaultyMachine.measure`
    before the first interval): the transducer's first draw ``draws[0]`` through the sensor
    faults ``FK, FS`` (states ``FST``; ``spikes`` and ``cursor`` the spike faults' draws)."""
    y = K.sensor(0.0 if s[K.PHASE] == K.RUNNER else s[K.P], sd, q, draws[0])
    if FK.shape[0]:
        y = _sensor_channel(FK, FS, FST, spikes, cursor, round(s[K.T], 9), y)
    return y


@njit
def sample_setpoint(s, prm, FK, FS, FST, sched, t, y, dt, slope, p_pp, tau_p, start_fill):
    """The set-point of the sample at ``t`` (s) with the reading ``y`` (MPa): the schedule
    :func:`molding.algorithms.kernels.setpoint_schedule` on the press's fill and phase
    (state ``s``, parameters ``prm``), then, from take-over on, the set-point faults.
    Returns ``(r, manual)``: ``manual`` is true before take-over (``r`` is then ``y``)."""
    r = SK.setpoint_schedule(
        sched,
        t,
        y,
        cavity_fill(s, prm),
        s[K.PHASE] >= K.PACKING,
        dt,
        slope,
        p_pp,
        tau_p,
        start_fill,
    )
    manual = math.isnan(sched[SK.SCHED_T_START])
    if not manual and FK.shape[0]:
        r = _setpoint_channel(FK, FS, FST, t, r)
    return r, manual


@njit
def sample_advance(s, c, prm, prm_fault, FK, FS, FST, spikes, cursor, draws, k, u, dt, n_sub,
                   method, sd, sd_n, q):  # fmt: skip
    """Hold the opening ``u`` (%) over interval ``k`` (:meth:`~molding.press.faults.FaultyMachine.step`:
    the valve faults, the press kernel on ``prm`` or, under a plant change, ``prm_fault``, the
    sensor faults), then read the nozzle (``run_cycle``'s order of draws: ``draws[1 + 2 k]``
    the cavity, ``draws[2 + 2 k]`` the nozzle). Returns ``(cavity reading, nozzle reading)``
    in MPa; ``s`` is stepped in place."""
    nf = FK.shape[0]  # no fault: the channels pass their values through
    tn = round(s[K.T], 9)
    if nf:
        ua, plant = _valve_channel(FK, FS, FST, tn, u)
    else:
        ua, plant = u, False
    K.step(s, c, prm_fault if plant else prm, ua, dt, n_sub, method)
    y = K.sensor(0.0 if s[K.PHASE] == K.RUNNER else s[K.P], sd, q, draws[1 + 2 * k])
    if nf:
        y = _sensor_channel(FK, FS, FST, spikes, cursor, tn + dt, y)
    return y, K.sensor(prm[K.RATIO] * s[K.PH], sd_n, q, draws[2 + 2 * k])


#: What :func:`fault_cycle` takes, as named records: the press (its kernel state ``s, c``,
#: parameter vectors healthy and under a plant change, transducer and spike draws, the
#: integrator's substeps and method, the transducers' noise and quantisation); the loop's
#: schedule; the controller (the STR's settings, initial estimate, covariance, safeguards
#: and filter, or a fixed RST controller's polynomials); the fault table; the supervisor's
#: state; the output arrays; and the working state (:func:`work_arrays`).
Press = namedtuple("Press", "s c prm prm_fault draws spikes n_sub method sd sd_n q")
Loop = namedtuple("Loop", "n dt u_start start_fill slope p_pp tau_p")
Controller = namedtuple("Controller", "cfg theta0 P0 rls_opts fb fa fzi rst rf rg rh rao rdiff")
Faults = namedtuple("Faults", "kinds specs")
SupervisorState = namedtuple("SupervisorState", "on settings memory buffers detectors alarms")
Outputs = namedtuple("Outputs", "T Y PHC R V ACT TH COV U PT REC STATS SUP MODE YU")
Work = namedtuple("Work", "th P state design work mem fz stats rbuf rmem fst cursor sched")


def work_arrays(n_filter=0, n_rst=1, n_faults=0):
    """The working state of :func:`fault_cycle` (a :class:`Work`): the STR's estimate,
    covariance, estimator counters, design, scratch, memory and measurement-filter states
    (``n_filter`` taps), the supervisor's statistics of a sample, the RST controller's past
    values (``n_rst`` terms) and memory, the faults' states (``n_faults``), the spike cursor
    and the set-point schedule. One set serves any number of cycles, one after the other."""
    return Work(np.zeros(2), np.zeros((2, 2)), np.zeros(SK.N_STATE), np.zeros(3), np.zeros((3, 2)),
                np.zeros(SK.N_MEM), np.zeros((2, n_filter)), np.zeros(N_DET),
                np.zeros((4, n_rst)), np.zeros(SK.N_RST_MEM), np.zeros((n_faults, N_FAULT_STATE)),
                np.zeros(1, np.int64), np.zeros(SK.N_SCHED))  # fmt: skip


@njit(nogil=True)
def fault_cycle(press, loop, ctl, faults, supervisor, out, work_):
    """Run one cycle in place into the output arrays; return ``(status, n_skipped)``.

    The arguments are the records :class:`Press`, :class:`Loop`, :class:`Controller`,
    :class:`Faults`, :class:`SupervisorState`, :class:`Outputs` and :class:`Work` (the
    cycle's working state, reset here: :func:`work_arrays`; one set serves cycle after
    cycle). ``draws`` are the press's transducer draws (``2 n + 1``: the first reading,
    then cavity and nozzle per interval), ``spikes`` the fault generator's
    uniform draws (two per spike fault and reading). Outputs per sample ``k``:
    ``T`` (s), ``Y`` (reading seen), ``PHC`` (phase code), ``R``, ``V``,
    ``ACT``, ``TH`` (n x 2), ``COV`` (n x 2 x 2), ``U`` (%), ``PT`` (true p
    after the interval); supervised also ``STATS`` (detectors x n, the detectors'
    statistics), ``SUP``, ``MODE`` (index of
    :data:`~molding.algorithms.supervision.MODES`) and ``YU`` (reading handed to the STR);
    and ``REC`` (6 x n, after each interval: ``t``, the reading, the nozzle reading,
    ``p_h``, fill, phase code). Supervised, the supervisor's kernels
    (:func:`~molding.algorithms.supervision.supervise`) run on its state
    ``scfg, smem, sbuf, sdet, ALARMS`` (:class:`~molding.algorithms.supervision.Supervisor`
    holds them, and its alarm records are left in ``ALARMS``).

    The STR is :func:`molding.algorithms.kernels.str_step` with the settings ``cfg``
    (:attr:`~molding.algorithms.controllers.SelfTuningRegulator.settings`), the estimator
    started at ``theta0`` and ``P0`` with the safeguards ``rls_opts``
    (:meth:`~molding.algorithms.estimation.RecursiveLeastSquares.kernel_options`) and the
    measurement filter ``fb, fa, fzi`` (as the STR holds it). With ``rst`` the controller
    is a fixed :class:`~molding.algorithms.rst.RSTController` instead
    (:func:`molding.algorithms.kernels.rst_step` on its ``kernel_polynomials``); ``TH`` is
    then ``theta0`` (the model it reports) and ``COV`` NaN.
    """
    s, c, prm, prm_fault, draws, spikes, n_sub, method, sd, sd_n, q = press
    n, dt, u_start, start_fill, slope, p_pp, tau_p = loop
    cfg, theta0, P0, rls_opts, fb, fa, fzi, rst, rf, rg, rh, rao, rdiff = ctl
    FK, FS = faults
    supervised, scfg, smem, sbuf, sdet, ALARMS = supervisor
    T, Y, PHC, R, V, ACT, TH, COV, U, PT, REC, STATS, SUP, MODE, YU = out
    # the caller's arrays outlive the call: passed on below without reference counts
    s, c, prm, prm_fault = borrowed(s), borrowed(c), borrowed(prm), borrowed(prm_fault)
    cfg, P0, rls_opts = borrowed(cfg), borrowed(P0), borrowed(rls_opts)
    fb, fa, fzi = borrowed(fb), borrowed(fa), borrowed(fzi)
    th, P, rls_state, design, work, mem, fz, stats, rbuf, rmem, FST, cursor, sched = work_
    th, P, rls_state, design = borrowed(th), borrowed(P), borrowed(rls_state), borrowed(design)
    work, mem, fz, stats = borrowed(work), borrowed(mem), borrowed(fz), borrowed(stats)
    rbuf, rmem, FST, sched = borrowed(rbuf), borrowed(rmem), borrowed(FST), borrowed(sched)
    FST[:] = 0.0  # the faults' states (a stuck valve's last opening starts at 0)
    cursor[0] = 0
    # the STR (SelfTuningRegulator.reset)
    t1, alpha, b1_min = cfg[SK.CFG_T1], cfg[SK.CFG_ALPHA], cfg[SK.CFG_B1_MIN]
    u_min, u_max = cfg[SK.CFG_U_MIN], cfg[SK.CFG_U_MAX]
    # element by element here and below: an array-to-array assignment compiles numba's shape
    # checks, seconds of every fresh clone's first process
    th[0], th[1] = theta0[0], theta0[1]
    P[0, 0], P[0, 1], P[1, 0], P[1, 1] = P0[0, 0], P0[0, 1], P0[1, 0], P0[1, 1]
    rls_state[:] = 0.0
    design[:] = 0.0
    work[:] = 0.0
    mem[:] = 0.0
    mem[SK.MEM_V_OUT] = math.nan
    fz[:] = 0.0  # the measurement filters' states (for y and for u)
    SK.str_design(th[0], th[1], t1, alpha, b1_min, design)
    stats[:] = 0.0  # the supervisor's statistics of a sample
    # the RST controller (RSTController.reset)
    rbuf[:] = 0.0
    rmem[:] = 0.0
    rmem[SK.RST_V] = math.nan
    # the loop (closed_loop_cycle on run_cycle)
    y = first_reading(s, FK, FS, FST, spikes, cursor, draws, sd, q)
    last_nozzle = math.nan
    sched[:] = math.nan
    for k in range(n):
        t = k * dt
        T[k], Y[k] = t, y
        PHC[k] = np.int8(s[K.PHASE])
        r, manual = sample_setpoint(s, prm, FK, FS, FST, sched, t, y, dt, slope, p_pp, tau_p,
                                    start_fill)  # fmt: skip
        filling = s[K.PHASE] == K.FILLING
        if manual and not math.isfinite(r):
            return BAD_SETPOINT, int(mem[SK.MEM_SKIPPED] + rmem[SK.RST_SKIPPED])
        R[k] = r
        y_used = y
        adapt = True
        if supervised:  # Supervisor.step up to the STR's step
            p_n = last_nozzle
            y_used = SV.supervise(scfg, smem, sbuf, sdet, stats, ALARMS, th, P, design, cfg, t,
                                  p_n, filling, r, y, not manual)  # fmt: skip
            adapt = smem[SV.SM_FREEZE] == 0.0
        u_manual = u_start if manual else math.nan
        if rst:  # RSTController.step
            uk = SK.rst_step(rf, rg, rh, rao, rdiff, rbuf, rmem, r, y_used, u_manual, u_min, u_max)
            status, v_last = rmem[SK.RST_STATUS], rmem[SK.RST_V]
        else:  # SelfTuningRegulator.step
            uk = SK.str_step(cfg, mem, design, th, P, P0, rls_opts, rls_state, work, fb, fa, fzi,
                             fz, r, y_used, u_manual, adapt)  # fmt: skip
            status, v_last = mem[SK.MEM_STATUS], mem[SK.MEM_V_OUT]
        if status == SK.STEP_BAD_OUTPUT:
            return BAD_OUTPUT, int(mem[SK.MEM_SKIPPED] + rmem[SK.RST_SKIPPED])
        if supervised:  # the rest of Supervisor.step
            SV.supervise_after(scfg, smem, sbuf, th, P, p_n, filling, r, y, uk)
            for d in range(N_DET):
                STATS[d, k] = stats[d]
            SUP[k], MODE[k], YU[k] = smem[SV.SM_SUPERVISED] != 0.0, int(smem[SV.SM_MODE]), y_used
        if not manual:
            V[k] = v_last
            ACT[k] = True
        TH[k, 0], TH[k, 1] = th[0], th[1]
        if rst:
            COV[k] = math.nan
        else:
            ck = COV[k]
            ck[0, 0], ck[0, 1], ck[1, 0], ck[1, 1] = P[0, 0], P[0, 1], P[1, 0], P[1, 1]
        U[k] = uk
        y, last_nozzle = sample_advance(s, c, prm, prm_fault, FK, FS, FST, spikes, cursor, draws,
                                        k, uk, dt, n_sub, method, sd, sd_n, q)  # fmt: skip
        PT[k] = s[K.P]
        REC[0, k], REC[1, k], REC[2, k], REC[3, k] = s[K.T], y, last_nozzle, s[K.PH]
        REC[4, k] = cavity_fill(s, prm)
        REC[5, k] = s[K.PHASE]
    return OK, int(mem[SK.MEM_SKIPPED] + rmem[SK.RST_SKIPPED])


@njit(nogil=True)
def run_cycles(lo, hi, shared, per_cycle, outputs, scratch, work):
    """Run the cycles ``lo`` to ``hi - 1`` of a batch one after the other, each one
    :func:`fault_cycle`; return the first cycle whose status is not ``OK``, or -1.

    ``per_cycle`` holds the arrays with a row per cycle (the press's state ``S0`` and
    constants ``C``, its transducer ``draws``, the loop's ``slope`` and ``p_pp``, the STR's
    settings ``cfg``) and ``outputs`` the per-cycle outputs ``Y, U, R, V, TH, ACT, PHC, PT``
    and ``P_END`` (the reading at the end of each interval); ``shared`` the rest of the
    records (the press's without ``s, c, draws``; the loop's without ``slope, p_pp``; the
    controller's without ``cfg``; faults; supervisor), ``scratch`` the outputs no batch keeps
    (``T, COV, REC, STATS, SUP, MODE, YU``) and ``work`` a :class:`Work`. ``S0`` rows are
    stepped in place.
    """
    S0, C, draws, slope, p_pp, cfg = per_cycle
    press, loop, ctl, faults, supervisor = shared
    Y, U, R, V, TH, ACT, PHC, PT, P_END = outputs
    T, COV, REC, STATS, SUP, MODE, YU = scratch
    prm, prm_fault, spikes, n_sub, method, sd, sd_n, q = press
    n, dt, u_start, start_fill, tau_p = loop
    theta0, P0, rls_opts, fb, fa, fzi, rst, rf, rg, rh, rao, rdiff = ctl
    for i in range(lo, hi):
        status, _ = fault_cycle(
            (S0[i], C[i], prm, prm_fault, draws[i], spikes, n_sub, method, sd, sd_n, q),
            (n, dt, u_start, start_fill, slope[i], p_pp[i], tau_p),
            (cfg[i], theta0, P0, rls_opts, fb, fa, fzi, rst, rf, rg, rh, rao, rdiff),
            faults,
            supervisor,
            (T, Y[i], PHC[i], R[i], V[i], ACT[i], TH[i], COV, U[i], PT[i], REC, STATS, SUP, MODE,
             YU),
            work,
        )  # fmt: skip
        if status != OK:
            return i
        for k in range(n):
            P_END[i, k] = REC[1, k]
    return -1


def run(
    faults, settings, observer_pole, seed, cycle, theta0, params, duration, supervisor=None,
    controller=None, str_options=None, rls_options=None, dt=0.02, metrics=False, **loop,
):  # fmt: skip
    """One cycle of ``closed_loop_cycle(**settings, ...)`` on ``FaultyMachine(press, faults)``.

    ``settings`` are the Table 3 settings (``forgetting, u_min, u_max,
    slope``); the other arguments as :func:`molding.studies.reliability.fault_cycle`
    (``theta0`` an array, ``params`` the press's); ``loop`` may set
    ``closed_loop_cycle``'s ``t1``, ``u_start``, ``start_fill``, ``tau_p`` and
    ``p0`` (default its defaults). With ``supervisor`` (a
    :class:`~molding.algorithms.supervision.Supervisor`) the cycle runs its STR, supervised,
    and the supervisor's state, ``alarms``, ``history`` and ``mode`` are left as the
    one-at-a-time run leaves them. With ``controller`` (a
    :class:`~molding.algorithms.controllers.SelfTuningRegulator` or an
    :class:`~molding.algorithms.rst.RSTController`) that controller runs; otherwise the STR
    of these arguments, with ``str_options`` (e.g. a ``measurement_filter`` and its
    ``filter_mode``) and ``rls_options`` (the estimator's safeguards). ``metrics`` computes
    :func:`~molding.experiments.tracking_metrics` (default: left empty).

    Returns
    -------
    ClosedLoopResult or None
        As :func:`~molding.experiments.closed_loop_cycle` returns it; None
        when the fault list holds a fault the kernel does not know or the
        cycle meets a case the objects raise on (run it on them then).
    """
    d = {**dataclasses.asdict(LOOP), **loop}
    rows = fault_rows(faults)
    if rows is None or type(controller) not in (type(None), RSTController, SelfTuningRegulator):
        return None
    fk, fs = rows
    n = int(round(duration / dt))
    press = InjectionMoldingMachine(params, dt=dt, seed=seed)
    press.reset(cycle)
    s, c = press.kernel_state
    draws = np.random.default_rng([seed, cycle, 1]).normal(size=2 * n + 1)
    n_spikes = int(np.sum(fk == SPIKES))
    spikes = np.random.default_rng([seed, cycle, 2]).random(2 * n_spikes * (n + 1))
    prm = params_vector(params)
    prm_fault = next(
        (params_vector(f.changed(params)) for f in faults if isinstance(f, PlantChange)), prm
    )
    sup = supervisor
    rst = controller if type(controller) is RSTController else None
    if rst is not None:
        polys, ctl = rst.kernel_polynomials(), None
        theta0 = rst.theta
        cfg = np.zeros(SK.N_CFG)
        cfg[SK.CFG_U_MIN], cfg[SK.CFG_U_MAX] = float(settings["u_min"]), float(settings["u_max"])
        P0, rls_opts, flt = (
            np.zeros((2, 2)),
            SK.plain_options(),
            (np.zeros(1),) * 2 + (np.zeros(0),),
        )
    else:  # the supervisor's STR, the STR given, or the one of these arguments
        polys = (np.zeros(1), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0))
        ctl = sup.controller if sup is not None else controller or SelfTuningRegulator(
            float(settings["forgetting"]), d["t1"], float(settings["u_min"]),
            float(settings["u_max"]), theta0=theta0, p0=d["p0"], observer_pole=observer_pole,
            rls_options=rls_options, **(str_options or {}),
        )  # fmt: skip
        theta0, P0, rls_opts = ctl.rls.theta0, ctl.rls.p0, ctl.rls.kernel_options()
        cfg, flt = ctl.settings, ctl.kernel_filter
    if sup is not None:  # as closed_loop_cycle does, then the kernel updates its state
        sup.reset()
        sup.reserve(n)
        sup_state = (sup.settings, sup.memory, sup.buffers, sup.detectors, sup.alarm_table)
    else:
        sup_state = (np.zeros(SV.N_SCFG), np.zeros(SV.N_SMEM), np.zeros(0), np.zeros((2, N_DET)),
                     np.zeros((0, SV.N_ALARM_COLUMNS)))  # fmt: skip
    t, y, u, r, pt = (np.empty(n) for _ in range(5))
    v, phase, active = np.full(n, np.nan), np.empty(n, np.int8), np.zeros(n, bool)
    theta, cov, rec = np.empty((n, 2)), np.empty((n, 2, 2)), np.empty((6, n))
    stats, flags = np.zeros((N_DET, n)), np.zeros(n, np.bool_)
    mode, y_used = np.zeros(n, np.int64), np.zeros(n)
    p_pp = peak_for_slope(settings["slope"])
    records = (
        Press(s, c, prm, prm_fault, draws, spikes, press.n_sub, press.method,
              params.pressure_noise, params.nozzle_noise, params.quantisation),
        Loop(n, dt, d["u_start"], d["start_fill"], float(settings["slope"]), p_pp, d["tau_p"]),
        Controller(cfg, np.asarray(theta0, float), P0, rls_opts, *flt, rst is not None, *polys),
        Faults(fk, fs),
        SupervisorState(sup is not None, *sup_state),
        Outputs(t, y, phase, r, v, active, theta, cov, u, pt, rec, stats, flags, mode, y_used),
    )  # fmt: skip
    # as plain tuples: numba's dispatcher types them faster than named ones
    n_rst = max(len(p) for p in polys[:4])
    work = work_arrays(flt[2].shape[0], n_rst, fk.shape[0])
    status, n_skipped = fault_cycle(*map(tuple, records), tuple(work))
    if status != OK:
        return None
    names = np.asarray(PHASES)
    record = CycleRecord(
        t=rec[0], u=u.copy(), p=rec[1], p_true=pt, p_n=rec[2], p_h=rec[3], fill=rec[4],
        phase=names[rec[5].astype(np.int64)], dt=dt, cycle=cycle, seed=seed,
    )  # fmt: skip
    res = ClosedLoopResult(
        record, t, y, u, names[phase], r, v, theta, active,
        cycle_settings(**settings, t1=d["t1"], observer_pole=observer_pole, seed=seed, cycle=cycle,
                       p0=d["p0"], u_start=d["u_start"], start_fill=d["start_fill"], p_pp=p_pp,
                       rls_options=rls_options),
        {}, n_skipped, cov, "compiled",
    )  # fmt: skip
    if metrics:
        res.metrics = tracking_metrics(res)
    if sup is not None:
        sup.history = {
            "t": t.copy(),
            "supervised": flags,
            "mode": np.asarray(SV.MODES)[mode],
            "y_used": y_used,
            **dict(zip(DETECTORS, stats, strict=True)),
        }
    return res
