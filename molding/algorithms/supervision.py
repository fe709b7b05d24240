"""Supervision of the self-tuning regulator: detect, fall back, recover.

A :class:`Supervisor` wraps a :class:`~molding.algorithms.controllers.SelfTuningRegulator`
the way :class:`molding.press.faults.FaultyMachine` wraps the press. Before each
sample it is told the time, the second transducer's reading (the nozzle
pressure ``p_n``, MPa) and whether melt is flowing into the cavity
(:meth:`Supervisor.observe`, a machine signal: the screw has not reached the
switch-over point); :meth:`Supervisor.step` then takes the cavity reading and
returns the valve opening like the STR does. Supervision acts while melt
flows in (the filling phase): the detectors learn from the start of filling
and raise alarms in the closed loop (after take-over); in packing the STR runs
unsupervised.

Detectors (each a statistic per sample; an alarm while it exceeds its
threshold, cleared once it has stayed below for ``clear_samples``; a NaN
statistic, "no evidence", leaves the alarm state as it is):

* ``dropout`` -- the cavity reading is not a number;
* ``above_nozzle`` -- ``max(0, y - p_n)`` (MPa): while melt flows in, the
  cavity pressure cannot exceed the nozzle pressure that drives the flow;
* ``stuck`` -- the number of consecutive identical cavity readings while the
  nozzle reading moves by at least ``nozzle_move`` MPa (a frozen channel);
* ``relation`` -- ``|y - (p_n - d)|`` (MPa), ``d`` the median pressure drop
  nozzle -> cavity over the last ``window`` good samples (the cycle's learnt
  relation, a parity equation with the second transducer; a drift or an
  offset of the reading departs from it). The drop depends on the flow, so
  the relation is only evaluated (NaN otherwise) while the nozzle pressure is
  quasi-steady (``nozzle_steady``) and once it has relearnt ``window``
  samples after the flow last moved: a valve step (``valve_jump``), a
  set-point step larger than the relation threshold, or a nozzle move under a
  still valve (``valve_steady``: the melt path changed, e.g. a blocked gate);
* ``innovation`` -- the mean square normalised a-priori prediction error of
  the STR's model (eq 12), ``e^2 / (1 + phi^T P phi)``, over the last
  ``chi2_window`` samples (MPa², a windowed χ² statistic up to the noise
  variance): spikes and sudden plant changes;
* ``valve`` -- the span of the *commanded* opening over the last
  ``chi2_window`` samples over the span of the nozzle pressure (% per MPa,
  the nozzle span floored at ``nozzle_move``): the hydraulics answer a valve
  move within a sample, so a command that swings while the nozzle pressure
  stays put is a valve that does not follow (stuck, slow);
* ``excitation`` -- the number of consecutive closed-loop samples with an
  unchanged set-point (lost excitation of the ramp).

Every threshold comes from fault-free cycles by one rule fixed in advance
(:func:`thresholds_from_statistics`): 1.25 times the largest per-cycle
maximum of the statistic over the fault-free training cycles.

Each alarm is attributed to a cause, and the cause sets the response
(:data:`RESPONSES`). The supervisor cannot know the fault, so a response touches the loop only
where the evidence itself shows the reading to be wrong, and records the alarm where it cannot
tell that acting helps:

* ``sensor`` (``dropout``, ``above_nozzle``, ``stuck``): a reading that is missing, above the
  pressure that drives the flow, or frozen while the nozzle moves, is wrong by itself. It is
  replaced by the virtual reading ``p_n - d`` on the relation frozen at its last good value,
  estimation is frozen (nothing to learn from a virtual reading) and, for a stuck reading,
  rolled back over the run of identical readings it learnt (a missing reading or one above
  the nozzle is flagged on its first sample, before the estimator saw it). The virtual reading
  needs a model the STR can close the loop with: while the estimate's gain ``b1`` is not above
  its floor (an opening must raise the pressure), the reading is left as it is and the STR
  holds its output on a missing one. The evidence is
  the sample itself, so a reading is replaced only while its own statistic is beyond the
  threshold (the alarm record keeps its ``clear_samples`` hysteresis); the next good reading
  goes to the STR. A sensor alarm that outlasts ``max_virtual`` samples becomes ``stale
  relation``: the frozen relation no longer stands in for the reading, and the STR gets the
  reading itself again;
* ``relation``: a departure from the learnt nozzle -> cavity relation is what a drifting
  reading does, and also what a change of the melt path does (a partly blocked gate, a
  viscosity change move the drop); acting on it (a virtual reading on the old relation)
  made a changed melt path worse and, once a drift had been learnt into the relation, a
  drifting one too. An alarm record only;
* ``valve``: a command that swings while the nozzle hardly answers is what a stuck or slow
  valve does, and also what a plant that needs more opening does; freezing estimation made a
  slow valve worse. An alarm record only;
* ``plant`` (``innovation``) and ``set-point`` (``excitation``): an alarm record only -- the
  data still describe the plant, and adaptation is the remedy (freezing estimation while the
  set-point stands still lets the model go stale as the cavity fills).

The STR keeps running throughout (on the virtual reading under a sensor
alarm), so resuming is bumpless: once the alarms have cleared, the real
reading and estimation return. Each onset is an alarm record (time,
detector, cause, evidence, threshold, clearing time) in
:attr:`Supervisor.alarms`.

This module is an algorithm: it imports neither the press nor the
experiments. Pressures in MPa, time in s, valve opening in %.

References
----------
R. Isermann, *Fault-Diagnosis Systems*, Springer, 2006, ch. 7 (limit and
plausibility checks), ch. 10 (parity equations with a second measurement) and
ch. 14 (innovation tests of parameter estimators); M. Basseville and
I. V. Nikiforov, *Detection of Abrupt Changes*, Prentice Hall, 1993, sec. 2.1
(windowed χ² tests); K. J. Astrom and B. Wittenmark, *Adaptive Control*, 2nd
ed., 1995, sec. 11.3 (conditional updating, freezing estimation without
excitation).

Examples
--------
>>> from molding.algorithms.controllers import SelfTuningRegulator
>>> sup = Supervisor(SelfTuningRegulator(0.75, 0.7, 0.5, 90.0, theta0=[-0.9, 0.05]),
...                  Thresholds(relation=0.6))
>>> for k in range(12):  # cavity 8 MPa below the nozzle, both steady
...     sup.observe(0.02 * k, 12.0, filling=True)
...     _ = sup.step(r=4.0, y=4.0)
>>> sup.observe(0.24, 12.0, filling=True)
>>> _ = sup.step(r=4.0, y=5.5)  # the reading jumps 1.5 MPa, the nozzle does not
>>> sup.alarms[-1]["detector"], sup.alarms[-1]["cause"], sup.mode
('relation', 'relation', 'normal')
>>> sup.observe(0.26, 12.0, filling=True)
>>> _ = sup.step(r=4.0, y=float("nan"))  # the reading is missing
>>> sup.alarms[-1]["detector"], sup.mode
('dropout', 'virtual sensor')
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from molding.algorithms import kernels as SK
from molding.utils import validation as chk
from molding.utils.jit import njit

__all__ = [
    "DETECTORS",
    "UNITS",
    "RESPONSES",
    "MARGIN",
    "QUANTILE",
    "Thresholds",
    "MONITOR",
    "Supervisor",
    "thresholds_from_statistics",
    "supervise",
    "supervise_after",
    "buffer_size",
]

#: Detector names, in the order of :attr:`Supervisor.history` columns.
DETECTORS = ("dropout", "above_nozzle", "stuck", "relation", "innovation", "valve", "excitation")
#: The unit of each detector's statistic.
UNITS = {
    "dropout": "indicator",
    "above_nozzle": "MPa",
    "stuck": "samples",
    "relation": "MPa",
    "innovation": "MPa^2",
    "valve": "% per MPa",
    "excitation": "samples",
}
#: The cause each detector's alarm is attributed to (a ``sensor`` alarm that outlasts
#: ``max_virtual`` samples becomes ``stale relation``: see the module docstring).
_CAUSE = {
    "dropout": "sensor",
    "above_nozzle": "sensor",
    "stuck": "sensor",
    "relation": "relation",
    "innovation": "plant",
    "valve": "valve",
    "excitation": "set-point",
}
#: Cause -> response (see the module docstring): the loop is touched only where the evidence
#: itself shows the reading to be wrong.
RESPONSES = {
    "sensor": "virtual sensor, estimation frozen (rolled back over a stuck run)",
    "relation": "alarm only: a drifting reading and a changed melt path look alike",
    "valve": "alarm only: a valve that answers less and a plant that needs more look alike",
    "set-point": "alarm only",
    "plant": "alarm only",
    "stale relation": "alarm only: the frozen relation no longer stands in for the reading",
}
#: Alarm causes, in the order the kernels code them (``ALARMS[:, 5]``).
CAUSES = tuple(RESPONSES)
SENSOR, STALE = (CAUSES.index(c) for c in ("sensor", "stale relation"))
#: The cause code of each detector, in the order of :data:`DETECTORS`.
DETECTOR_CAUSE = np.array([CAUSES.index(_CAUSE[d]) for d in DETECTORS], dtype=np.int64)
N_DET = len(DETECTORS)
#: The modes of :attr:`Supervisor.mode`, in the order the kernels code them.
MODES = ("normal", "virtual sensor")
#: Columns of an alarm record row (``ALARMS``): onset time (s), detector index, evidence,
#: threshold, clearing time (s, NaN while active), cause code, sample index.
A_T, A_DETECTOR, A_EVIDENCE, A_THRESHOLD, A_CLEARED, A_CAUSE, A_K, N_ALARM_COLUMNS = range(8)
#: Slots of the supervisor's settings vector (:attr:`Supervisor.settings`): the thresholds
#: (one per detector, in order), then the options of :class:`Supervisor`.
(SC_WINDOW, SC_CHI2, SC_CLEAR, SC_SETTLE, SC_MAX_VIRTUAL, SC_NOZZLE_MOVE, SC_NOZZLE_STEADY,
 SC_VALVE_STEADY, SC_VALVE_JUMP, N_SCFG) = range(N_DET, N_DET + 10)  # fmt: skip
#: Slots of the supervisor's memory (:attr:`Supervisor.memory`): the fill of its buffers,
#: the relation's state, the last sample's (y, u, r), the runs of equal readings and
#: set-points, sample counters, the alarm count, the mode and this sample's outcome
#: (supervised, a sensor fault, estimation frozen, the reading handed to the STR).
(SM_N_PN, SM_N_DROPS, SM_N_U, SM_N_E2, SM_N_EST, SM_STEADY, SM_LEARNT, SM_HAVE_PREV, SM_Y, SM_U,
 SM_R, SM_RUN_EQUAL, SM_RUN_N, SM_RUN_HI, SM_RUN_LO, SM_RUN_R, SM_N_CLOSED, SM_K, SM_N_ALARMS,
 SM_MODE, SM_SUPERVISED, SM_SENSOR_BAD, SM_FREEZE, SM_Y_USED, N_SMEM) = range(25)  # fmt: skip


def buffer_size(window, chi2_window):
    """Length of the supervisor's buffer vector (``_buffers``).

    Parameters
    ----------
    window : int
        Samples of the detectors' moving statistics.
    chi2_window : int
        Samples of the innovation chi-square test.

    Returns
    -------
    int
    """
    return 2 * chi2_window + 3 * window + 6 * window


@njit
def _buffers(buf, window, chi2):
    """Views of the buffer vector: nozzle readings (chi2), learnt drops (window), commanded
    openings (window), normalised squared errors (chi2), scratch (window), and the last
    estimates (window rows of 6: a1, b1, P; row i at ``6 i``)."""
    a = chi2
    b = a + window
    c = b + window
    d = c + chi2
    e = d + window
    return (
        buf[:a],
        buf[a:b],
        buf[b:c],
        buf[c:d],
        buf[d:e],
        buf[e : e + 6 * window],
    )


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
    """The median of ``buf[:n]`` (the mean of the middle two for even ``n``), sorted in
    ``work`` by insertion in ``numpy.sort``'s order (NaN last): the buffers are a window
    long, and numba's general sort would cost every fresh clone seconds of compilation."""
    for i in range(n):
        x = buf[i]
        j = i
        while j > 0 and (work[j - 1] > x or (work[j - 1] != work[j - 1] and x == x)):
            work[j] = work[j - 1]
            j -= 1
        work[j] = x
    if n % 2:
        return work[n // 2]
    return (work[n // 2 - 1] + work[n // 2]) / 2


@njit
def _statistics(scfg, smem, buf, stats, th, P, p_n, r, y, closed):
    """Every detector's statistic for a filling sample (into ``stats``) and the state it
    keeps: the nozzle readings, the relation's steadiness and relearning, the runs of equal
    readings and set-points, the normalised squared errors."""
    window, chi2 = int(scfg[SC_WINDOW]), int(scfg[SC_CHI2])
    pn_buf, drops, u_buf, e2, work, _ = _buffers(buf, window, chi2)
    have_prev = smem[SM_HAVE_PREV] != 0.0
    n_u = int(smem[SM_N_U])
    stats[0] = 0.0 if math.isfinite(y) else 1.0
    ok = math.isfinite(y) and math.isfinite(p_n)
    n_pn = _push(pn_buf, int(smem[SM_N_PN]), chi2, p_n)
    smem[SM_N_PN] = n_pn
    finite_pn = True
    for i in range(n_pn):
        finite_pn = finite_pn and math.isfinite(pn_buf[i])
    pn_span = _span(pn_buf, 0, n_pn) if finite_pn else math.nan
    steady = pn_span <= scfg[SC_NOZZLE_STEADY]
    smem[SM_STEADY] = steady
    # the flow moved -- by a valve step, a set-point step, or by itself (the nozzle
    # moved under a still valve: the melt path changed) -- and with it the drop
    lo_u = max(n_u - chi2, 0)
    u_span = _span(u_buf, lo_u, n_u) if n_u - lo_u > 1 else 0.0
    u_still = n_u == window and _span(u_buf, 0, n_u) <= scfg[SC_VALVE_STEADY]
    r_step = have_prev and closed and abs(r - smem[SM_R]) > scfg[3]
    if u_span > scfg[SC_VALVE_JUMP] or r_step or (not steady and u_still):
        smem[SM_LEARNT] = 0.0
    n_drops = int(smem[SM_N_DROPS])
    if ok:
        stats[1] = max(0.0, y - p_n)
        if n_drops == window:
            # no evidence either way while the nozzle swings or until the relation has
            # relearnt `window` samples after a flow move (NaN holds the alarm state)
            if steady and smem[SM_LEARNT] >= window:
                stats[3] = abs(y - (p_n - _median(drops, n_drops, work)))
            else:
                stats[3] = math.nan
    if have_prev and ok and y == smem[SM_Y]:
        smem[SM_RUN_EQUAL] += 1.0
        run_n = smem[SM_RUN_N]
        smem[SM_RUN_HI] = max(smem[SM_RUN_HI], p_n) if run_n else p_n
        smem[SM_RUN_LO] = min(smem[SM_RUN_LO], p_n) if run_n else p_n
        smem[SM_RUN_N] = run_n + 1.0
    else:
        smem[SM_RUN_EQUAL] = 0.0
        smem[SM_RUN_N] = 1.0 if ok else 0.0
        smem[SM_RUN_HI] = smem[SM_RUN_LO] = p_n
    if smem[SM_RUN_EQUAL] and smem[SM_RUN_HI] - smem[SM_RUN_LO] >= scfg[SC_NOZZLE_MOVE]:
        stats[2] = smem[SM_RUN_EQUAL]
    if have_prev and closed and r == smem[SM_R]:
        smem[SM_RUN_R] += 1.0
    else:
        smem[SM_RUN_R] = 0.0
    stats[6] = smem[SM_RUN_R]
    if have_prev and ok and math.isfinite(smem[SM_Y]):
        # the squared a-priori error over 1 + phi^T P phi: the noise variance whatever
        # the estimate's uncertainty
        f0, f1 = -smem[SM_Y], smem[SM_U]
        err = y - (f0 * th[0] + f1 * th[1])
        q0 = f0 * P[0, 0] + f1 * P[1, 0]
        q1 = f0 * P[0, 1] + f1 * P[1, 1]
        n_e2 = _push(e2, int(smem[SM_N_E2]), chi2, err * err / (1.0 + (q0 * f0 + q1 * f1)))
        smem[SM_N_E2] = n_e2
        acc = 0.0
        for i in range(n_e2):
            acc += e2[i]
        stats[4] = acc / n_e2
    if n_u - lo_u >= chi2 and math.isfinite(pn_span):
        stats[5] = u_span / max(pn_span, scfg[SC_NOZZLE_MOVE])


@njit
def _alarms(scfg, smem, det, stats, ALARMS, t, sup):
    """Open an alarm record when a statistic exceeds its threshold (supervised samples),
    clear it after ``clear_samples`` below; outside supervision clear every alarm."""
    kk = smem[SM_K]
    open_rec, below = det[0], det[1]
    n_alarms = int(smem[SM_N_ALARMS])
    if sup:
        for d in range(N_DET):
            if stats[d] > scfg[d]:
                below[d] = 0.0
                if open_rec[d] < 0:
                    a = ALARMS[n_alarms]
                    a[A_T], a[A_DETECTOR], a[A_EVIDENCE], a[A_THRESHOLD] = t, d, stats[d], scfg[d]
                    a[A_CLEARED], a[A_CAUSE], a[A_K] = math.nan, DETECTOR_CAUSE[d], kk
                    open_rec[d] = n_alarms
                    n_alarms += 1
            elif open_rec[d] >= 0 and not math.isnan(stats[d]):
                below[d] += 1.0
                if below[d] >= scfg[SC_CLEAR]:
                    ALARMS[int(open_rec[d]), A_CLEARED] = t
                    open_rec[d] = -1.0
    else:
        for d in range(N_DET):
            if open_rec[d] >= 0:
                ALARMS[int(open_rec[d]), A_CLEARED] = t
                open_rec[d] = -1.0
    smem[SM_N_ALARMS] = n_alarms


@njit
def _latency(det, stats, ALARMS, kk):
    """Samples of bad data the estimator learnt before the sensor alarms of this sample: none
    for a missing reading or one above the nozzle (each flagged on its first bad sample), the
    run of identical readings for a stuck one."""
    rec = int(det[0][2])
    return int(stats[2]) if rec >= 0 and ALARMS[rec, A_K] == kk else 0


@njit
def supervise(scfg, smem, buf, det, stats, ALARMS, th, P, design, str_cfg, t, p_n, filling, r,
              y, closed):  # fmt: skip
    """The supervisor's work on one sample before the STR's step (see the module docstring).

    The detectors' statistics, the alarms, the causes and the responses: a rollback of the
    estimate (and the redesign of the STR) and the reading handed to the STR.

    Parameters
    ----------
    scfg : numpy.ndarray
        Thresholds and options (slots ``SC_*``).
    smem : numpy.ndarray
        The supervisor's memory (slots ``SM_*``), updated.
    buf : numpy.ndarray
        Its buffers (:func:`buffer_size`), updated.
    det : numpy.ndarray
        Per detector its open alarm record (-1 for none) and its samples below threshold.
    stats : numpy.ndarray
        Receives the detectors' statistics of this sample.
    ALARMS : numpy.ndarray
        The alarm records (rows), appended to.
    th, P : numpy.ndarray
        The STR's estimate and covariance, rolled back in place on a response.
    design : numpy.ndarray
        The STR's design vector, redesigned after a rollback.
    str_cfg : numpy.ndarray
        The STR's settings (for the redesign).
    t : float
        Time (s).
    p_n : float
        Nozzle reading (MPa).
    filling : bool
        Whether melt flows into the cavity.
    r : float
        Set-point (MPa).
    y : float
        Cavity reading (MPa).
    closed : bool
        Whether the loop is closed.

    Returns
    -------
    float
        The reading handed to the STR (MPa): ``y``, or the virtual reading ``p_n - d`` on a
        sensor alarm. After the STR's step, call :func:`supervise_after`.
    """
    window, chi2 = int(scfg[SC_WINDOW]), int(scfg[SC_CHI2])
    _, drops, _, _, work, est = _buffers(buf, window, chi2)
    smem[SM_K] += 1.0
    kk = smem[SM_K]
    smem[SM_N_CLOSED] = smem[SM_N_CLOSED] + 1.0 if filling and closed else 0.0
    sup = smem[SM_N_CLOSED] > scfg[SC_SETTLE]
    for d in range(N_DET):
        stats[d] = 0.0
    if filling:
        _statistics(scfg, smem, buf, stats, th, P, p_n, r, y, closed)
    _alarms(scfg, smem, det, stats, ALARMS, t, sup)
    open_rec = det[0]
    sensor_bad = False
    for d in range(N_DET):
        rec = int(open_rec[d])
        if rec >= 0 and ALARMS[rec, A_CAUSE] == SENSOR:
            if kk - ALARMS[rec, A_K] >= scfg[SC_MAX_VIRTUAL]:
                # a virtual reading on a frozen relation drifts from the truth as the fill
                # goes on: past max_virtual samples the STR gets the reading itself again
                ALARMS[rec, A_CAUSE] = STALE
            elif stats[d] > scfg[d]:
                # the evidence is the sample itself: a reading is replaced while it is missing,
                # above the nozzle or stuck, and the next good one goes to the STR
                sensor_bad = True
    n_est = int(smem[SM_N_EST])
    back = min(_latency(det, stats, ALARMS, kk), n_est)
    if sensor_bad and smem[SM_MODE] == 0.0 and back:
        # roll back to the estimate from before the bad data the estimator learnt
        i = 6 * (n_est - back)
        e = est[i : i + 6]
        th[0], th[1] = e[0], e[1]
        P[0, 0], P[0, 1], P[1, 0], P[1, 1] = e[2], e[3], e[4], e[5]
        SK.str_design(th[0], th[1], str_cfg[SK.CFG_T1], str_cfg[SK.CFG_ALPHA],
                      str_cfg[SK.CFG_B1_MIN], design)  # fmt: skip
    y_used = y
    if sensor_bad and th[1] > str_cfg[SK.CFG_B1_MIN]:
        # a virtual reading only for a model the STR can close the loop with: an opening
        # raises the pressure (b1 > 0); with a wrong-signed estimate the reading is left as it
        # is, and the STR holds its output on a missing one
        n_drops = int(smem[SM_N_DROPS])
        y_used = p_n - _median(drops, n_drops, work) if n_drops else math.nan
    smem[SM_MODE] = 1.0 if sensor_bad else 0.0
    # the virtual reading is the relation's, not the press's: nothing to learn from it
    smem[SM_SUPERVISED], smem[SM_SENSOR_BAD], smem[SM_FREEZE] = sup, sensor_bad, sensor_bad
    smem[SM_Y_USED] = y_used
    return y_used


@njit
def supervise_after(scfg, smem, buf, th, P, p_n, filling, r, y, u):
    """The supervisor's work after the STR's step on the sample of :func:`supervise`: the
    relation learns, the estimate is kept for a rollback.

    Parameters
    ----------
    scfg, smem, buf : numpy.ndarray
        As for :func:`supervise`.
    th, P : numpy.ndarray
        The STR's estimate and covariance after its step.
    p_n : float
        Nozzle reading (MPa).
    filling : bool
        Whether melt flows into the cavity.
    r : float
        Set-point (MPa).
    y : float
        The reading the STR saw (MPa).
    u : float
        The STR's output (%).
    """
    window, chi2 = int(scfg[SC_WINDOW]), int(scfg[SC_CHI2])
    _, drops, u_buf, _, _, est = _buffers(buf, window, chi2)
    if filling and smem[SM_STEADY] != 0.0 and smem[SM_SENSOR_BAD] == 0.0 and math.isfinite(y):
        smem[SM_N_DROPS] = _push(drops, int(smem[SM_N_DROPS]), window, p_n - y)
        smem[SM_LEARNT] += 1.0
    smem[SM_HAVE_PREV] = 1.0
    smem[SM_Y], smem[SM_U], smem[SM_R] = y, u, r  # the (y, u, r) of the last sample
    n_est = int(smem[SM_N_EST])
    if n_est == window:
        for i in range(6 * (window - 1)):
            est[i] = est[i + 6]
        n_est -= 1
    e = est[6 * n_est : 6 * n_est + 6]
    e[0], e[1], e[2], e[3], e[4], e[5] = th[0], th[1], P[0, 0], P[0, 1], P[1, 0], P[1, 1]
    smem[SM_N_EST] = n_est + 1
    smem[SM_N_U] = _push(u_buf, int(smem[SM_N_U]), window, u)


#: The threshold rule: this many times the ``QUANTILE`` (1: the largest) of
#: the per-cycle fault-free maxima.
MARGIN = 1.25
QUANTILE = 1.0


@dataclass(frozen=True)
class Thresholds:
    """Alarm thresholds of the detectors (an alarm while the statistic exceeds one).

    ``inf`` disables a detector (its statistic is still recorded): :data:`MONITOR` disables
    all but ``dropout``.

    Parameters
    ----------
    dropout : float
        On the 0/1 indicator of a non-finite reading (default 0.5: always).
    above_nozzle : float
        MPa, on ``max(0, y - p_n)``, >= 0.
    stuck : float
        Samples, on the run of identical readings, >= 0.
    relation : float
        MPa, on ``|y - (p_n - d)|``, >= 0.
    innovation : float
        MPa², on the windowed mean square STR prediction error, >= 0.
    valve : float
        % per MPa, on the command span over the nozzle span, >= 0.
    excitation : float
        Samples, on the run of unchanged set-points, >= 0.

    Raises
    ------
    ValueError
        If a threshold is negative or NaN.
    """

    dropout: float = 0.5
    above_nozzle: float = math.inf
    stuck: float = math.inf
    relation: float = math.inf
    innovation: float = math.inf
    valve: float = math.inf
    excitation: float = math.inf

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or math.isnan(value) or value < 0:
                raise ValueError(f"{f.name} must be a threshold in [0, inf], got {value!r}")


#: Record every statistic, raise nothing but dropouts (the training mode).
MONITOR = Thresholds()


def thresholds_from_statistics(history, margin=MARGIN, quantile=QUANTILE):
    """Thresholds from fault-free statistics by the rule fixed in advance.

    Each detector's threshold is ``margin`` times the ``quantile`` of its
    per-cycle maximum over the training cycles' supervised samples: a
    per-cycle false-alarm budget of ``1 - quantile`` on the training cycles,
    widened by ``margin``. ``dropout`` keeps its fixed 0.5 (a missing reading
    is never plausible).

    Parameters
    ----------
    history : sequence of dict
        :attr:`Supervisor.history` of fault-free training cycles (run with
        :data:`MONITOR`).
    margin : float
        Factor >= 1 (default :data:`MARGIN`).
    quantile : float
        In (0, 1] (default :data:`QUANTILE`).

    Returns
    -------
    Thresholds

    Raises
    ------
    ValueError
        If ``margin`` < 1, ``quantile`` is outside (0, 1], ``history`` is
        empty or holds an infinite statistic (NaN marks a sample on which the
        detector had no evidence and is skipped).
    """
    margin = chk.in_range("margin", margin, 1.0, math.inf, high_open=True)
    quantile = chk.in_range("quantile", quantile, 0.0, 1.0, low_open=True)
    history = list(history)
    if not history:
        raise ValueError("history must hold at least one fault-free cycle")
    out = {}
    for name in DETECTORS:
        if name == "dropout":  # keeps its fixed threshold
            continue
        peaks = []
        for h in history:
            x = np.asarray(h[name], float)[np.asarray(h["supervised"], bool)]
            if np.isinf(x).any():
                raise ValueError(f"history[{name!r}] must be finite on fault-free cycles")
            x = x[~np.isnan(x)]  # NaN: not evaluated on that sample
            peaks.append(x.max() if x.size else 0.0)
        out[name] = margin * float(np.quantile(peaks, quantile, method="higher"))
    return Thresholds(**out)


class Supervisor:
    """A supervised self-tuning regulator (see the module docstring).

    Parameters
    ----------
    controller : SelfTuningRegulator
        The STR it supervises (reset with the supervisor).
    thresholds : Thresholds, optional
        Alarm thresholds (default :data:`MONITOR`: record only).
    window : int, optional
        Samples (>= 2) over which the nozzle -> cavity drop ``d`` is learnt
        (median) (default 10 = 0.2 s).
    chi2_window : int, optional
        Samples (>= 1) of the windowed statistics (default 4).
    clear_samples : int, optional
        Samples (>= 1) a statistic must stay below its threshold before its
        alarm clears (default 5 = 0.1 s at 20 ms).
    settle : int, optional
        Closed-loop samples (>= 0) after take-over before alarms are raised:
        the STR's own take-over transient (default 5 = 0.1 s).
    max_virtual : int, optional
        Samples (>= 1) a sensor alarm may keep the virtual reading (default 50 = 1 s): the
        frozen relation drifts from the truth as the flow changes, so past them the alarm
        stays on record (cause ``"stale relation"``) and the STR gets the reading itself
        again (held where it is missing).
    nozzle_move : float, optional
        MPa (> 0): the nozzle range over a run of identical cavity readings
        that makes the run a stuck reading (default 0.3, three times the
        nozzle transducer's noise).
    nozzle_steady : float, optional
        MPa (> 0): the relation check runs, and the relation learns, only
        while the nozzle readings of the last ``chi2_window`` samples span at
        most this much (default 1.0): the static drop nozzle -> cavity holds
        in quasi-steady flow, not while the valve swings.
    valve_steady : float, optional
        % (> 0): a commanded opening spanning at most this much over the last
        ``window`` samples is still (default 2.0); a nozzle move under a
        still valve is a change of the melt path.
    valve_jump : float, optional
        % (> 0): a commanded opening spanning more than this over the last
        ``chi2_window`` samples is a valve step (default 10, far beyond the
        ramp's sample-to-sample moves).

    Attributes
    ----------
    alarms : list of dict
        One record per alarm onset: ``t`` (s), ``detector``, ``cause``,
        ``evidence`` (the statistic), ``threshold``, ``cleared`` (s, NaN
        while active) and ``k`` (the sample index); read from :attr:`alarm_table`.
    history : dict of lists
        Per sample: ``t``, ``supervised`` (closed loop while melt flows in),
        ``mode``, ``y_used`` (the reading handed to the STR, MPa) and each
        detector's statistic.
    mode : str
        ``"normal"`` or ``"virtual sensor"`` (a sensor alarm's response: estimation frozen,
        and the STR on the virtual reading where its model allows it, see ``y_used``).
    settings, memory, buffers, detectors, alarm_table : numpy.ndarray
        The kernels' state: the thresholds and options (slots ``SC_*``), the memory
        (slots ``SM_*``), the buffers (:func:`buffer_size`), each detector's open alarm
        (-1: none) and samples below threshold (2 x 7), and the alarm records (rows of
        columns ``A_*``).

    Notes
    -----
    The arithmetic is :func:`supervise` and :func:`supervise_after`, compiled: the class
    validates and holds the state; the compiled closed-loop cycle runs the same kernels.
    """

    def __init__(
        self,
        controller,
        thresholds=MONITOR,
        window=10,
        chi2_window=4,
        clear_samples=5,
        settle=5,
        max_virtual=50,
        nozzle_move=0.3,
        nozzle_steady=1.0,
        valve_steady=2.0,
        valve_jump=10.0,
    ):
        if not all(hasattr(controller, a) for a in ("rls", "step", "settings", "design_vector")):
            raise TypeError("controller must be a SelfTuningRegulator")
        self.controller = controller
        self.window = chk.nonneg_int("window", window, minimum=2)
        self.chi2_window = chk.nonneg_int("chi2_window", chi2_window, minimum=1)
        self.clear_samples = chk.nonneg_int("clear_samples", clear_samples, minimum=1)
        self.settle = chk.nonneg_int("settle", settle)
        self.max_virtual = chk.nonneg_int("max_virtual", max_virtual, minimum=1)
        self.nozzle_move = chk.positive("nozzle_move", nozzle_move)
        self.nozzle_steady = chk.positive("nozzle_steady", nozzle_steady)
        self.valve_steady = chk.positive("valve_steady", valve_steady)
        self.valve_jump = chk.positive("valve_jump", valve_jump)
        self.settings = np.array(
            [
                *np.zeros(N_DET),  # the thresholds (set below)
                self.window, self.chi2_window, self.clear_samples, self.settle,
                self.max_virtual, self.nozzle_move, self.nozzle_steady, self.valve_steady,
                self.valve_jump,
            ],
            dtype=float,
        )  # fmt: skip
        self.thresholds = thresholds
        self.reset()

    @property
    def thresholds(self):
        """The alarm :class:`Thresholds` (assigning new ones takes effect at the next step)."""
        return self._thresholds

    @thresholds.setter
    def thresholds(self, thresholds):
        if not isinstance(thresholds, Thresholds):
            raise TypeError(f"thresholds must be Thresholds, got {type(thresholds).__name__}")
        self._thresholds = thresholds
        self.settings[:N_DET] = [getattr(thresholds, name) for name in DETECTORS]

    # the STR's interface, for closed_loop_cycle
    @property
    def theta(self):
        """The STR's estimate ``[a1, b1]``."""
        return self.controller.theta

    @property
    def v(self):
        """The STR's last preliminary output (%)."""
        return self.controller.v

    @property
    def rls(self):
        """The STR's estimator."""
        return self.controller.rls

    @property
    def n_skipped(self):
        """Samples the STR skipped (non-finite reading handed to it)."""
        return self.controller.n_skipped

    def reset(self):
        """Start a cycle: the STR, every detector and the records."""
        self.controller.reset()
        self._obs = (math.nan, math.nan, False)
        self.memory = np.zeros(N_SMEM)
        self.buffers = np.zeros(buffer_size(self.window, self.chi2_window))
        self.detectors = np.zeros((2, N_DET))
        self.detectors[0] = -1.0
        self.alarm_table = np.zeros((4 * N_DET, N_ALARM_COLUMNS))
        self._stats = np.zeros(N_DET)
        self.history = {k: [] for k in ("t", "supervised", "mode", "y_used", *DETECTORS)}

    @property
    def mode(self):
        """``"normal"`` or ``"virtual sensor"`` (of the last sample)."""
        return MODES[int(self.memory[SM_MODE])]

    @property
    def alarms(self):
        """The alarm records (a new list of dicts, see the class docstring)."""
        return [
            {
                "t": float(a[A_T]),
                "detector": DETECTORS[int(a[A_DETECTOR])],
                "cause": CAUSES[int(a[A_CAUSE])],
                "evidence": float(a[A_EVIDENCE]),
                "threshold": getattr(self.thresholds, DETECTORS[int(a[A_DETECTOR])]),
                "cleared": float(a[A_CLEARED]),
                "k": int(a[A_K]),
            }
            for a in self.alarm_table[: int(self.memory[SM_N_ALARMS])]
        ]

    def reserve(self, n):
        """Make room in ``alarm_table`` for ``n`` more samples' alarms (each may open one per
        detector).

        Parameters
        ----------
        n : int
            Samples to come.
        """
        need = int(self.memory[SM_N_ALARMS]) + N_DET * n
        if need > len(self.alarm_table):
            grown = np.zeros((max(need, 2 * len(self.alarm_table)), N_ALARM_COLUMNS))
            grown[: len(self.alarm_table)] = self.alarm_table
            self.alarm_table = grown

    def observe(self, t, p_n, filling):
        """Hand over what the next :meth:`step` needs besides the cavity reading.

        Parameters
        ----------
        t : float
            Time (s from injection start).
        p_n : float
            Nozzle pressure reading (MPa).
        filling : bool
            Whether melt flows into the cavity.
        """
        self._obs = (float(t), float(p_n), bool(filling))

    def step(self, r, y, u_manual=None):
        """One supervised sample.

        The nozzle reading, time and phase come from the last :meth:`observe` (without one, the
        sample is not supervised).

        Parameters
        ----------
        r : float
            Set-point (MPa).
        y : float
            Cavity pressure reading (MPa).
        u_manual : float, optional
            Manual valve opening (%), as for
            :meth:`~molding.algorithms.controllers.SelfTuningRegulator.step`.

        Returns
        -------
        float
            The valve opening ``u(k)`` (%).
        """
        t, p_n, filling = self._obs
        self._obs = (math.nan, math.nan, False)
        y = float(y)
        ctl = self.controller
        th, P = ctl.rls.kernel_arrays()[:2]
        self.reserve(1)
        y_used = supervise(
            self.settings, self.memory, self.buffers, self.detectors, self._stats,
            self.alarm_table, th, P, ctl.design_vector, ctl.settings, t, p_n, filling,
            float(r), y, u_manual is None,
        )  # fmt: skip
        u = ctl.step(r, y_used, u_manual, adapt=not self.memory[SM_FREEZE])
        supervise_after(self.settings, self.memory, self.buffers, th, P, p_n, filling, r, y, u)
        h = self.history
        for key, val in (
            ("t", t),
            ("supervised", bool(self.memory[SM_SUPERVISED])),
            ("mode", self.mode),
            ("y_used", y_used),
        ):
            h[key].append(val)
        for name, stat in zip(DETECTORS, self._stats.tolist(), strict=True):
            h[name].append(stat)
        return u
