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
(:data:`RESPONSES`):

* ``sensor`` (``dropout``, ``above_nozzle``, ``stuck``, ``relation``): the
  reading is replaced by the virtual reading ``p_n - d`` on the relation
  frozen at its last good value, and estimation is rolled back to its value
  ``chi2_window`` samples before the alarm (these detectors fire within a
  few samples of the fault; the estimator learnt from the bad data until
  then) and frozen;
* ``valve``: estimation rolled back ``window`` samples (the valve detector
  needs the command to swing, long after the fault began) and frozen: the
  valve did not apply the opening the estimator sees;
* ``relation change``: a ``relation`` alarm that outlasts ``max_virtual``
  samples: the frozen relation is taken to be stale, relearnt, and the
  reading trusted again;
* ``plant`` (``innovation``) and ``set-point`` (``excitation``): an alarm
  record only -- the data still describe the plant, and adaptation is the
  remedy (freezing estimation while the set-point stands still lets the
  model go stale as the cavity fills).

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
>>> sup.alarms[-1]["detector"], sup.mode
('relation', 'virtual sensor')
"""

from __future__ import annotations

import math
import statistics
from collections import deque
from dataclasses import dataclass, fields

import numpy as np

from molding.utils import validation as chk

__all__ = [
    "DETECTORS",
    "RESPONSES",
    "MARGIN",
    "QUANTILE",
    "Thresholds",
    "MONITOR",
    "Supervisor",
    "thresholds_from_statistics",
]

#: Detector names, in the order of :attr:`Supervisor.history` columns.
DETECTORS = ("dropout", "above_nozzle", "stuck", "relation", "innovation", "valve", "excitation")
#: The cause each detector's alarm is attributed to by default (a ``relation``
#: alarm can be re-attributed: see the module docstring).
_CAUSE = {
    "dropout": "sensor",
    "above_nozzle": "sensor",
    "stuck": "sensor",
    "relation": "sensor",
    "innovation": "plant",
    "valve": "valve",
    "excitation": "set-point",
}
#: Cause -> response (see the module docstring).
RESPONSES = {
    "sensor": "virtual sensor, estimation rolled back and frozen",
    "valve": "estimation rolled back and frozen",
    "set-point": "alarm only",
    "plant": "alarm only",
    "relation change": "relation relearned, alarm only",
}
#: The threshold rule: this many times the ``QUANTILE`` (1: the largest) of
#: the per-cycle fault-free maxima.
MARGIN = 1.25
QUANTILE = 1.0


@dataclass(frozen=True)
class Thresholds:
    """Alarm thresholds of the detectors (an alarm while the statistic exceeds one).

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

    ``inf`` disables a detector (its statistic is still recorded):
    :data:`MONITOR` disables all but ``dropout``.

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


def _span(x):
    """``max(x) - min(x)`` of a non-empty sequence."""
    return max(x) - min(x)


def _normalised_error2(rls, phi, y):
    """Squared a-priori error of ``rls`` at ``(phi, y)`` over ``1 + phi^T P phi``: its
    variance is the noise variance whatever the estimate's uncertainty."""
    phi = np.asarray(
        phi, float
    )  # sums in index order, whatever the BLAS (molding.experiments.compiled)
    err = y - float((phi * rls.theta).sum())
    return err * err / (1.0 + float(((phi[:, None] * rls.P).sum(axis=0) * phi).sum()))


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
        (median), and the rollback of the estimate on a valve alarm (default
        10 = 0.2 s).
    chi2_window : int, optional
        Samples (>= 1) of the windowed statistics, and the rollback of the
        estimate on a sensor alarm (default 4).
    clear_samples : int, optional
        Samples (>= 1) a statistic must stay below its threshold before its
        alarm clears (default 5 = 0.1 s at 20 ms).
    settle : int, optional
        Closed-loop samples (>= 0) after take-over before alarms are raised:
        the STR's own take-over transient (default 5 = 0.1 s).
    max_virtual : int, optional
        Samples (>= 1) a ``relation`` alarm may keep the virtual reading
        (default 50 = 1 s): the frozen relation drifts from the truth as the
        flow changes, so a departure that lasts longer is taken for a change
        of the relation (cause ``"relation change"``: relearned, the reading
        trusted again).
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
        while active) and ``k`` (the sample index).
    history : dict of lists
        Per sample: ``t``, ``supervised`` (closed loop while melt flows in),
        ``mode``, ``y_used`` (the reading handed to the STR, MPa) and each
        detector's statistic.
    mode : str
        ``"normal"``, ``"frozen"`` (estimation frozen) or ``"virtual sensor"``
        (also the reading replaced).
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
        if not hasattr(controller, "rls") or not hasattr(controller, "step"):
            raise TypeError("controller must be a SelfTuningRegulator-like object with rls")
        if not isinstance(thresholds, Thresholds):
            raise TypeError(f"thresholds must be Thresholds, got {type(thresholds).__name__}")
        self.controller = controller
        self.thresholds = thresholds
        self.window = chk.nonneg_int("window", window, minimum=2)
        self.chi2_window = chk.nonneg_int("chi2_window", chi2_window, minimum=1)
        self.clear_samples = chk.nonneg_int("clear_samples", clear_samples, minimum=1)
        self.settle = chk.nonneg_int("settle", settle)
        self.max_virtual = chk.nonneg_int("max_virtual", max_virtual, minimum=1)
        self.nozzle_move = chk.positive("nozzle_move", nozzle_move)
        self.nozzle_steady = chk.positive("nozzle_steady", nozzle_steady)
        self.valve_steady = chk.positive("valve_steady", valve_steady)
        self.valve_jump = chk.positive("valve_jump", valve_jump)
        self.reset()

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
        self._drops = deque(maxlen=self.window)
        self._pn = deque(maxlen=self.chi2_window)  # recent nozzle readings
        self._u = deque(maxlen=self.window)  # recent commanded openings
        self._steady = False
        self._learnt_since_move = 0  # relation samples learnt since the flow last moved
        self._e2 = deque(maxlen=self.chi2_window)
        self._estimates = deque(maxlen=self.window)  # (theta, P) of the last samples
        self._prev = None  # (y, u, p_n, r) of the last sample
        self._run_equal = 0
        self._run_pn = []  # nozzle readings over the current run of equal readings
        self._run_r = 0
        self._n_closed = 0  # closed-loop filling samples so far
        self._k = 0  # samples so far
        self._active = {}  # detector -> its open alarm record
        self._below = dict.fromkeys(DETECTORS, 0)
        self.alarms = []
        self.history = {k: [] for k in ("t", "supervised", "mode", "y_used", *DETECTORS)}
        self.mode = "normal"

    def observe(self, t, p_n, filling):
        """Hand over the time ``t`` (s), the nozzle reading ``p_n`` (MPa) and whether
        melt flows into the cavity, for the next :meth:`step`."""
        self._obs = (float(t), float(p_n), bool(filling))

    # -- detectors ------------------------------------------------------------
    def _statistics(self, r, y, p_n, closed):
        """Every detector's statistic for this sample (0 until it has data)."""
        s = dict.fromkeys(DETECTORS, 0.0)
        s["dropout"] = 0.0 if math.isfinite(y) else 1.0
        ok = math.isfinite(y) and math.isfinite(p_n)
        prev = self._prev
        self._pn.append(p_n)
        pn_span = _span(self._pn) if all(map(math.isfinite, self._pn)) else math.nan
        self._steady = pn_span <= self.nozzle_steady
        # the flow moved -- by a valve step, a set-point step, or by itself (the nozzle
        # moved under a still valve: the melt path changed) -- and with it the drop
        u_recent = list(self._u)[-self.chi2_window :]
        u_span = _span(u_recent) if len(u_recent) > 1 else 0.0
        u_still = len(self._u) == self.window and _span(self._u) <= self.valve_steady
        r_step = prev is not None and closed and abs(r - prev[3]) > self.thresholds.relation
        if u_span > self.valve_jump or r_step or (not self._steady and u_still):
            self._learnt_since_move = 0
        if ok:
            s["above_nozzle"] = max(0.0, y - p_n)
            if len(self._drops) == self.window:
                # no evidence either way while the nozzle swings or until the relation
                # has relearnt `window` samples after a flow move (NaN holds the alarm state)
                valid = self._steady and self._learnt_since_move >= self.window
                s["relation"] = abs(y - (p_n - self._drop())) if valid else math.nan
        if prev is not None and ok and y == prev[0]:
            self._run_equal += 1
            self._run_pn.append(p_n)
        else:
            self._run_equal, self._run_pn = 0, [p_n] if ok else []
        if self._run_equal and _span(self._run_pn) >= self.nozzle_move:
            s["stuck"] = float(self._run_equal)
        if prev is not None and closed and r == prev[3]:
            self._run_r += 1
        else:
            self._run_r = 0
        s["excitation"] = float(self._run_r)
        if prev is not None and ok and math.isfinite(prev[0]):
            self._e2.append(_normalised_error2(self.controller.rls, [-prev[0], prev[1]], y))
            s["innovation"] = sum(self._e2) / len(self._e2)
        if len(u_recent) >= self.chi2_window and math.isfinite(pn_span):
            s["valve"] = u_span / max(pn_span, self.nozzle_move)
        return s

    def _drop(self):
        """The learnt nozzle -> cavity drop ``d`` (MPa): the median of the window."""
        return statistics.median(self._drops)

    def _update_alarms(self, t, stats):
        for name in DETECTORS:
            limit = getattr(self.thresholds, name)
            if stats[name] > limit:
                self._below[name] = 0
                if name not in self._active:
                    cause = _CAUSE[name]
                    rec = {
                        "t": t,
                        "detector": name,
                        "cause": cause,
                        "evidence": stats[name],
                        "threshold": limit,
                        "cleared": math.nan,
                        "k": self._k,
                    }
                    self._active[name] = rec
                    self.alarms.append(rec)
            elif name in self._active and not math.isnan(stats[name]):
                self._below[name] += 1
                if self._below[name] >= self.clear_samples:
                    self._active.pop(name)["cleared"] = t

    def step(self, r, y, u_manual=None):
        """One supervised sample: return the valve opening ``u(k)`` (%).

        Parameters and return as :meth:`SelfTuningRegulator.step`; the nozzle
        reading, time and phase come from the last :meth:`observe` (without
        one, the sample is not supervised).
        """
        t, p_n, filling = self._obs
        self._obs = (math.nan, math.nan, False)
        self._k += 1
        y = float(y)
        closed = u_manual is None
        self._n_closed = self._n_closed + 1 if filling and closed else 0
        supervised = self._n_closed > self.settle
        stats = self._statistics(r, y, p_n, closed) if filling else dict.fromkeys(DETECTORS, 0.0)
        if supervised:
            self._update_alarms(t, stats)
        else:
            for rec in self._active.values():
                rec["cleared"] = t
            self._active.clear()
        rel = self._active.get("relation")
        if rel is not None and rel["cause"] == "sensor" and self._k - rel["k"] >= self.max_virtual:
            # a virtual reading on a frozen relation drifts from the truth as the fill goes
            # on: past max_virtual samples the relation, not the reading, is taken to have
            # changed
            rel["cause"] = "relation change"
            self._drops.clear()
        causes = {rec["cause"] for rec in self._active.values()}
        sensor_bad = "sensor" in causes
        freeze = sensor_bad or "valve" in causes
        if freeze and self.mode == "normal" and self._estimates:
            # roll back to the estimate from before the bad data: a sensor fault is flagged
            # within a few samples, a valve fault only once the command has swung
            back = min(self.chi2_window if sensor_bad else self.window, len(self._estimates))
            self.controller.restore_estimate(*self._estimates[-back])
        y_used = y
        if sensor_bad:
            y_used = p_n - self._drop() if self._drops else math.nan
        self.mode = "virtual sensor" if sensor_bad else "frozen" if freeze else "normal"
        u = self.controller.step(r, y_used, u_manual, adapt=not freeze)
        if filling and self._steady and not sensor_bad and math.isfinite(y):
            self._drops.append(p_n - y)
            self._learnt_since_move += 1
        self._prev = (y, u, p_n, r)
        self._estimates.append((self.controller.rls.theta, self.controller.rls.P))
        self._u.append(u)
        h = self.history
        for key, val in (
            ("t", t),
            ("supervised", supervised),
            ("mode", self.mode),
            ("y_used", y_used),
        ):
            h[key].append(val)
        for name in DETECTORS:
            h[name].append(stats[name])
        return u
