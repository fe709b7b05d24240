"""Compiled closed-loop cycle under faults, optionally supervised.

One cycle of :func:`molding.experiments.closed_loop_cycle` on a
:class:`molding.press.faults.FaultyMachine`, with the self-tuning regulator (any of its
options: measurement filter, estimator safeguards) or a fixed
:class:`molding.algorithms.rst.RSTController`, optionally under the
:class:`molding.algorithms.supervision.Supervisor`, as one numba kernel. It composes the
blocks' own kernels: the press (:mod:`molding.press.kernel`), the faults
(:func:`~molding.press.faults.sensor_fault` and its twins), the STR, RST controller, filter
and set-point schedule (:mod:`molding.algorithms.kernels`), with the press's transducer
draws, so a cycle is bit-identical to the objects stepped one at a time
(``tests/test_faultloop.py``). :func:`~molding.experiments.closed_loop_cycle` (with its own
press), :func:`molding.studies.reliability.fault_cycle` and the campaigns of
:mod:`molding.studies.sweeps` run on it. Pressures in MPa, time in s, opening in %.

The batch engine (:mod:`molding.experiments.batch`) runs the same STR and schedule kernels
over many cycles in its own parallel loop (no faults, supervisor or filter).

Faults are rows of ``FK`` (kind codes of :mod:`molding.press.faults`) and ``FS``
(:attr:`~molding.press.faults.Fault.spec`), applied in order on each channel as the
machine applies its fault list. Still a second implementation here: the supervisor's
detectors and responses (the arithmetic of :class:`~molding.algorithms.supervision.Supervisor`,
replayed in its order). A kernel that meets a case the classes answer with an exception
(a non-finite set-point or controller output) returns a non-zero status instead: the
caller reruns that cycle on the classes, which raise it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from molding.algorithms import kernels as SK
from molding.algorithms.controllers import SelfTuningRegulator
from molding.algorithms.rst import RSTController
from molding.algorithms.setpoint import peak_for_slope
from molding.algorithms.supervision import _CAUSE, DETECTORS, RESPONSES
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
from molding.utils.jit import njit

#: Supervisor modes (``MODE``), in the strings of :attr:`Supervisor.mode`.
MODES = ("normal", "frozen", "virtual sensor")
#: Alarm causes (``ALARMS[:, 5]`` indexes them), as the supervisor's responses name them.
CAUSES = tuple(RESPONSES)
SENSOR, VALVE, RELATION_CHANGE = (CAUSES.index(c) for c in ("sensor", "valve", "relation change"))
#: The cause of each detector, in the order of :data:`molding.algorithms.supervision.DETECTORS`.
DETECTOR_CAUSE = np.array([CAUSES.index(_CAUSE[d]) for d in DETECTORS], dtype=np.int64)
N_DET = len(DETECTORS)
#: Status codes.
OK, BAD_SETPOINT, BAD_OUTPUT = 0, 1, 2


@njit
def _push(buf, n, cap, x):
    """Append ``x`` to the deque ``buf[:n]`` of capacity ``cap``; return its new length."""
    if n == cap:
        for i in range(cap - 1):
            buf[i] = buf[i + 1]
        buf[cap - 1] = x
        return n
    buf[n] = x
    return n + 1


@njit
def _span(buf, lo, n):
    """``max - min`` of ``buf[lo:n]``."""
    a = b = buf[lo]
    for i in range(lo + 1, n):
        a = max(a, buf[i])
        b = min(b, buf[i])
    return a - b


@njit
def _median(buf, n, work):
    """``statistics.median(buf[:n])``."""
    for i in range(n):
        work[i] = buf[i]
    w = np.sort(work[:n])
    if n % 2:
        return w[n // 2]
    return (w[n // 2 - 1] + w[n // 2]) / 2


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


@njit
def fault_cycle(
    s, c, prm, prm_fault, draws, spikes, n, dt, n_sub, method, sd, sd_n, q,
    u_start, start_fill, slope, p_pp, tau_p,
    cfg, theta0, P0, rls_opts, fb, fa, fzi,
    rst, rf, rg, rh, rao, rdiff,
    FK, FS,
    supervised, thr, window, chi2, clear, settle, max_virtual,
    nozzle_move, nozzle_steady, valve_steady, valve_jump,
    T, Y, PHC, R, V, ACT, TH, COV, U, PT, REC, STATS, SUP, MODE, YU, ALARMS,
):  # fmt: skip
    """Run one cycle in place into the output arrays; return ``(status, n_alarms, n_skipped)``.

    ``draws`` are the press's transducer draws (``2 n + 1``: the first reading,
    then cavity and nozzle per interval), ``spikes`` the fault generator's
    uniform draws (two per spike fault and reading). Outputs per sample ``k``:
    ``T`` (s), ``Y`` (reading seen), ``PHC`` (phase code), ``R``, ``V``,
    ``ACT``, ``TH`` (n x 2), ``COV`` (n x 2 x 2), ``U`` (%), ``PT`` (true p
    after the interval); supervised also ``STATS`` (7 x n, the detectors'
    statistics), ``SUP``, ``MODE`` (index of :data:`MODES`), ``YU`` (reading
    handed to the STR) and the alarm records ``ALARMS`` (rows ``t, detector,
    evidence, threshold, cleared, cause, k``) and ``REC`` (6 x n, after each
    interval: ``t``, the reading, the nozzle reading, ``p_h``, fill, phase code).

    The STR is :func:`molding.algorithms.kernels.str_step` with the settings ``cfg``
    (:attr:`~molding.algorithms.controllers.SelfTuningRegulator.settings`), the estimator
    started at ``theta0`` and ``P0`` with the safeguards ``rls_opts``
    (:meth:`~molding.algorithms.estimation.RecursiveLeastSquares.kernel_options`) and the
    measurement filter ``fb, fa, fzi`` (as the STR holds it). With ``rst`` the controller
    is a fixed :class:`~molding.algorithms.rst.RSTController` instead
    (:func:`molding.algorithms.kernels.rst_step` on its ``kernel_polynomials``); ``TH`` is
    then ``theta0`` (the model it reports) and ``COV`` NaN.
    """
    vr = prm[K.V_RUNNER]
    vcav = prm[K.LENGTH] * prm[K.WIDTH] * prm[K.THICK]
    ratio = prm[K.RATIO]
    FST = np.zeros((FK.shape[0], N_FAULT_STATE))  # the faults' states (a stuck valve's last
    # opening starts at 0)
    cursor = np.zeros(1, dtype=np.int64)
    # the STR (SelfTuningRegulator.reset)
    t1, alpha, b1_min = cfg[SK.CFG_T1], cfg[SK.CFG_ALPHA], cfg[SK.CFG_B1_MIN]
    u_min, u_max = cfg[SK.CFG_U_MIN], cfg[SK.CFG_U_MAX]
    th = theta0.copy()
    P = P0.copy()
    rls_state = np.zeros(SK.N_STATE)
    design = np.zeros(3)
    work = np.zeros((3, 2))
    mem = np.zeros(SK.N_MEM)
    mem[SK.MEM_V_OUT] = math.nan
    fz = np.zeros((2, fzi.shape[0]))  # the measurement filters' states (for y and for u)
    SK.str_design(th[0], th[1], t1, alpha, b1_min, design)
    # the supervisor (Supervisor.reset)
    pn_buf = np.empty(chi2)
    n_pn = 0
    drops = np.empty(window)
    n_drops = 0
    u_buf = np.empty(window)
    n_u = 0
    e2 = np.empty(chi2)
    n_e2 = 0
    est = np.empty((window, 6))
    n_est = 0
    med_work = np.empty(window)
    steady = False
    learnt = 0
    have_sprev = False
    sp_y = sp_u = sp_r = 0.0
    run_equal = 0
    run_n = 0
    run_hi = run_lo = 0.0
    run_r = 0
    n_closed = 0
    kk = 0
    open_rec = np.full(N_DET, -1, dtype=np.int64)
    below = np.zeros(N_DET, dtype=np.int64)
    n_alarms = 0
    mode = 0
    stats = np.zeros(N_DET)
    # the RST controller (RSTController.reset)
    rbuf = np.zeros((4, max(rf.shape[0], rg.shape[0], rh.shape[0], rao.shape[0])))
    rmem = np.zeros(SK.N_RST_MEM)
    rmem[SK.RST_V] = math.nan
    # the loop (closed_loop_cycle on run_cycle)
    y = K.sensor(0.0 if s[K.PHASE] == K.RUNNER else s[K.P], sd, q, draws[0])
    y = _sensor_channel(FK, FS, FST, spikes, cursor, round(s[K.T], 9), y)
    last_nozzle = math.nan
    sched = np.full(SK.N_SCHED, math.nan)
    for k in range(n):
        t = k * dt
        fill = min(max((s[K.VF] - vr) / vcav, 0.0), 1.0)
        T[k], Y[k] = t, y
        PHC[k] = np.int8(s[K.PHASE])
        r = SK.setpoint_schedule(
            sched, t, y, fill, s[K.PHASE] >= K.PACKING, dt, slope, p_pp, tau_p, start_fill
        )
        filling = s[K.PHASE] == K.FILLING
        manual = math.isnan(sched[SK.SCHED_T_START])
        if manual:
            if not math.isfinite(r):
                return BAD_SETPOINT, n_alarms, int(mem[SK.MEM_SKIPPED] + rmem[SK.RST_SKIPPED])
        else:
            r = _setpoint_channel(FK, FS, FST, t, r)
        R[k] = r
        y_used = y
        adapt = True
        sensor_bad = False
        if supervised:  # Supervisor.step up to the STR's step
            p_n = last_nozzle
            kk += 1
            closed = not manual
            n_closed = n_closed + 1 if filling and closed else 0
            sup = n_closed > settle
            for d in range(N_DET):
                stats[d] = 0.0
            if filling:  # Supervisor._statistics
                stats[0] = 0.0 if math.isfinite(y) else 1.0
                ok = math.isfinite(y) and math.isfinite(p_n)
                n_pn = _push(pn_buf, n_pn, chi2, p_n)
                finite_pn = True
                for i in range(n_pn):
                    finite_pn = finite_pn and math.isfinite(pn_buf[i])
                pn_span = _span(pn_buf, 0, n_pn) if finite_pn else math.nan
                steady = pn_span <= nozzle_steady
                lo_u = max(n_u - chi2, 0)
                u_span = _span(u_buf, lo_u, n_u) if n_u - lo_u > 1 else 0.0
                u_still = n_u == window and _span(u_buf, 0, n_u) <= valve_steady
                r_step = have_sprev and closed and abs(r - sp_r) > thr[3]
                if u_span > valve_jump or r_step or (not steady and u_still):
                    learnt = 0
                if ok:
                    stats[1] = max(0.0, y - p_n)
                    if n_drops == window:
                        if steady and learnt >= window:
                            stats[3] = abs(y - (p_n - _median(drops, n_drops, med_work)))
                        else:
                            stats[3] = math.nan
                if have_sprev and ok and y == sp_y:
                    run_equal += 1
                    run_hi = max(run_hi, p_n) if run_n else p_n
                    run_lo = min(run_lo, p_n) if run_n else p_n
                    run_n += 1
                else:
                    run_equal = 0
                    run_n = 1 if ok else 0
                    run_hi = run_lo = p_n
                if run_equal and run_hi - run_lo >= nozzle_move:
                    stats[2] = float(run_equal)
                if have_sprev and closed and r == sp_r:
                    run_r += 1
                else:
                    run_r = 0
                stats[6] = float(run_r)
                if have_sprev and ok and math.isfinite(sp_y):
                    f0, f1 = -sp_y, sp_u
                    err = y - (f0 * th[0] + f1 * th[1])
                    q0 = f0 * P[0, 0] + f1 * P[1, 0]
                    q1 = f0 * P[0, 1] + f1 * P[1, 1]
                    n_e2 = _push(e2, n_e2, chi2, err * err / (1.0 + (q0 * f0 + q1 * f1)))
                    acc = 0.0
                    for i in range(n_e2):
                        acc += e2[i]
                    stats[4] = acc / n_e2
                if n_u - lo_u >= chi2 and math.isfinite(pn_span):
                    stats[5] = u_span / max(pn_span, nozzle_move)
            if sup:  # Supervisor._update_alarms
                for d in range(N_DET):
                    if stats[d] > thr[d]:
                        below[d] = 0
                        if open_rec[d] < 0:
                            a = ALARMS[n_alarms]
                            a[0], a[1], a[2], a[3] = t, d, stats[d], thr[d]
                            a[4], a[5], a[6] = math.nan, DETECTOR_CAUSE[d], kk
                            open_rec[d] = n_alarms
                            n_alarms += 1
                    elif open_rec[d] >= 0 and not math.isnan(stats[d]):
                        below[d] += 1
                        if below[d] >= clear:
                            ALARMS[open_rec[d], 4] = t
                            open_rec[d] = -1
            else:
                for d in range(N_DET):
                    if open_rec[d] >= 0:
                        ALARMS[open_rec[d], 4] = t
                        open_rec[d] = -1
            rel = open_rec[3]
            if rel >= 0 and ALARMS[rel, 5] == SENSOR and kk - ALARMS[rel, 6] >= max_virtual:
                ALARMS[rel, 5] = RELATION_CHANGE  # relearn the relation
                n_drops = 0
            valve_bad = False
            for d in range(N_DET):
                if open_rec[d] >= 0:
                    cause = ALARMS[open_rec[d], 5]
                    sensor_bad = sensor_bad or cause == SENSOR
                    valve_bad = valve_bad or cause == VALVE
            freeze = sensor_bad or valve_bad
            if freeze and mode == 0 and n_est:
                back = min(chi2 if sensor_bad else window, n_est)
                e = est[n_est - back]
                th[0], th[1] = e[0], e[1]
                P[0, 0], P[0, 1], P[1, 0], P[1, 1] = e[2], e[3], e[4], e[5]
                SK.str_design(th[0], th[1], t1, alpha, b1_min, design)
            if sensor_bad:
                y_used = p_n - _median(drops, n_drops, med_work) if n_drops else math.nan
            mode = 2 if sensor_bad else 1 if freeze else 0
            adapt = not freeze
        u_manual = u_start if manual else math.nan
        if rst:  # RSTController.step
            uk = SK.rst_step(rf, rg, rh, rao, rdiff, rbuf, rmem, r, y_used, u_manual, u_min, u_max)
            status, v_last = rmem[SK.RST_STATUS], rmem[SK.RST_V]
        else:  # SelfTuningRegulator.step
            uk = SK.str_step(cfg, mem, design, th, P, P0, rls_opts, rls_state, work, fb, fa, fzi,
                             fz, r, y_used, u_manual, adapt)  # fmt: skip
            status, v_last = mem[SK.MEM_STATUS], mem[SK.MEM_V_OUT]
        if status == SK.STEP_BAD_OUTPUT:
            return BAD_OUTPUT, n_alarms, int(mem[SK.MEM_SKIPPED] + rmem[SK.RST_SKIPPED])
        if supervised:  # the rest of Supervisor.step
            if filling and steady and not sensor_bad and math.isfinite(y):
                n_drops = _push(drops, n_drops, window, p_n - y)
                learnt += 1
            have_sprev = True
            sp_y, sp_u, sp_r = y, uk, r  # the (y, u, r) of the last sample
            if n_est == window:
                for i in range(window - 1):
                    est[i] = est[i + 1]
                n_est -= 1
            e = est[n_est]
            e[0], e[1], e[2], e[3], e[4], e[5] = th[0], th[1], P[0, 0], P[0, 1], P[1, 0], P[1, 1]
            n_est += 1
            n_u = _push(u_buf, n_u, window, uk)
            for d in range(N_DET):
                STATS[d, k] = stats[d]
            SUP[k], MODE[k], YU[k] = sup, mode, y_used
        if not manual:
            V[k] = v_last
            ACT[k] = True
        TH[k, 0], TH[k, 1] = th[0], th[1]
        if rst:
            COV[k] = math.nan
        else:
            COV[k] = P
        U[k] = uk
        # FaultyMachine.step, then the nozzle reading of run_cycle
        tn = round(s[K.T], 9)
        ua, plant = _valve_channel(FK, FS, FST, tn, uk)
        K.step(s, c, prm_fault if plant else prm, ua, dt, n_sub, method)
        y = K.sensor(0.0 if s[K.PHASE] == K.RUNNER else s[K.P], sd, q, draws[1 + 2 * k])
        y = _sensor_channel(FK, FS, FST, spikes, cursor, tn + dt, y)
        PT[k] = s[K.P]
        last_nozzle = K.sensor(ratio * s[K.PH], sd_n, q, draws[2 + 2 * k])
        REC[0, k], REC[1, k], REC[2, k], REC[3, k] = s[K.T], y, last_nozzle, s[K.PH]
        REC[4, k] = min(max((s[K.VF] - vr) / vcav, 0.0), 1.0)
        REC[5, k] = s[K.PHASE]
    return OK, n_alarms, int(mem[SK.MEM_SKIPPED] + rmem[SK.RST_SKIPPED])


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
    :class:`~molding.algorithms.supervision.Supervisor` around the default STR of these
    settings) the cycle is supervised and the supervisor's ``alarms``,
    ``history`` and ``mode`` are left as the one-at-a-time run leaves them.
    With ``controller`` (an :class:`~molding.algorithms.rst.RSTController`) that fixed
    controller runs instead of the STR. ``str_options`` may give the STR a
    ``measurement_filter`` and its ``filter_mode``, ``rls_options`` its
    estimator's safeguards. ``metrics`` computes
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
    if rows is None or (controller is not None and type(controller) is not RSTController):
        return None
    fk, fs = rows
    n = int(round(duration / dt))
    press = InjectionMoldingMachine(params, dt=dt, seed=seed)
    press.reset(cycle)
    s, c = press._s, press._c
    draws = np.random.default_rng([seed, cycle, 1]).normal(size=2 * n + 1)
    n_spikes = int(np.sum(fk == SPIKES))
    spikes = np.random.default_rng([seed, cycle, 2]).random(2 * n_spikes * (n + 1))
    prm = params_vector(params)
    prm_fault = next(
        (params_vector(f.changed(params)) for f in faults if isinstance(f, PlantChange)), prm
    )
    rst, sup = controller, supervisor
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
    else:  # the supervisor's STR, or the one of closed_loop_cycle with these arguments
        polys = (np.zeros(1), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0))
        ctl = sup.controller if sup is not None else SelfTuningRegulator(
            float(settings["forgetting"]), d["t1"], float(settings["u_min"]),
            float(settings["u_max"]), theta0=theta0, p0=d["p0"], observer_pole=observer_pole,
            rls_options=rls_options, **(str_options or {}),
        )  # fmt: skip
        theta0, P0, rls_opts = ctl.rls.theta0, ctl.rls.p0, ctl.rls.kernel_options()
        cfg, flt = ctl.settings, ctl.kernel_filter
    thr = np.zeros(N_DET)
    if sup is not None:
        thr = np.array([getattr(sup.thresholds, name) for name in DETECTORS], float)
    win, chi2 = (sup.window, sup.chi2_window) if sup else (2, 1)
    t, y, u, r, pt = (np.empty(n) for _ in range(5))
    v, phase, active = np.full(n, np.nan), np.empty(n, np.int8), np.zeros(n, bool)
    theta, cov, rec = np.empty((n, 2)), np.empty((n, 2, 2)), np.empty((6, n))
    stats, flags = np.zeros((7, n)), np.zeros(n, np.bool_)
    mode, y_used, alarms = np.zeros(n, np.int64), np.zeros(n), np.empty((7 * n, 7))
    p_pp = peak_for_slope(settings["slope"])
    status, n_alarms, n_skipped = fault_cycle(
        s, c, prm, prm_fault, draws, spikes, n, dt, press.n_sub, press.method,
        params.pressure_noise, params.nozzle_noise, params.quantisation,
        d["u_start"], d["start_fill"], float(settings["slope"]), p_pp, d["tau_p"],
        cfg, np.asarray(theta0, float), P0, rls_opts, *flt, rst is not None, *polys, fk, fs,
        sup is not None, thr, win, chi2,
        *((sup.clear_samples, sup.settle, sup.max_virtual, sup.nozzle_move, sup.nozzle_steady,
           sup.valve_steady, sup.valve_jump) if sup else (1, 0, 1, 1.0, 1.0, 1.0, 1.0)),
        t, y, phase, r, v, active, theta, cov, u, pt, rec, stats, flags, mode, y_used, alarms,
    )  # fmt: skip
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
        sup.alarms = [
            {
                "t": float(a[0]),
                "detector": DETECTORS[int(a[1])],
                "cause": CAUSES[int(a[5])],
                "evidence": float(a[2]),
                "threshold": getattr(sup.thresholds, DETECTORS[int(a[1])]),
                "cleared": float(a[4]),
                "k": int(a[6]),
            }
            for a in alarms[:n_alarms]
        ]
        sup.history = {
            "t": t.copy(),
            "supervised": flags,
            "mode": np.asarray(MODES)[mode],
            "y_used": y_used,
            **dict(zip(DETECTORS, stats, strict=True)),
        }
        sup.mode = MODES[mode[-1]] if n else "normal"
    return res
