"""Many cycles of the press stepped by one sampling interval in one compiled call, and any
controller of the contract run on them.

:class:`PressBatch` holds N cycles, any mix of presses, seeds, cycle indices and fault
scenarios (:data:`~molding.press.scenarios.SCENARIOS`) on one task, and steps them all by one
interval per :meth:`PressBatch.step`. The press's side of each sample is the compiled
closed-loop cycle's own (:func:`molding.experiments.compiled.first_reading`,
:func:`~molding.experiments.compiled.sample_setpoint` and
:func:`~molding.experiments.compiled.sample_advance`: the press kernel, the faults, the
set-point schedule and the transducers' draws in their order), so a cycle here is the cycle
:func:`~molding.experiments.closed_loop_cycle` and the batch engine run. :func:`run_controller`
runs a controller of the contract (:mod:`molding.testbed.contract`) on them and returns a
:class:`Rollout`. Pressures in MPa, time in s, valve opening in %.
"""

from __future__ import annotations

import functools
import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from molding.experiments.compiled import first_reading, sample_advance, sample_setpoint
from molding.press import kernel as K
from molding.press.faults import SPIKES, PlantChange, fault_rows
from molding.press.machine import InjectionMoldingMachine, initial_state, params_vector
from molding.press.scenarios import draw_faults, make_faults
from molding.testbed import contract as C
from molding.testbed.contract import (
    N_OBS,
    check_output,
    make_task,
    observe,
    press_identity,
    resolve_press,
)
from molding.utils import validation as v
from molding.utils.jit import njit, threads

__all__ = ["PressBatch", "Rollout", "run_controller"]


@njit
def begin_rows(rows, press, task, live, OBS):
    """Start the cycles ``rows`` (indices): fault states, schedule and spike cursor cleared,
    the first cavity reading, the set-point of sample 0, the observation."""
    S, Cc, PRM, PRMF, DRAWS, SPK, FK, FS, FST, NF, CURSOR, SCHED, NSUB, METHOD, SD, SDN, Q = press
    dt, slope, p_pp, tau_p, start_fill, u_start, u_min, u_max = task
    R, MANUAL, LAST, ULAST, CLIPPED, PTRUE = live
    for i in rows:
        nf = NF[i]
        FST[i] = 0.0
        CURSOR[i] = 0
        SCHED[i] = math.nan
        LAST[i] = 0.0
        ULAST[i] = u_start
        CLIPPED[i] = 0
        PTRUE[i] = S[i, K.P]
        y = first_reading(S[i], FK[i, :nf], FS[i, :nf], FST[i, :nf], SPK[i], CURSOR[i], DRAWS[i],
                          SD[i], Q[i])  # fmt: skip
        r, manual = sample_setpoint(S[i], PRM[i], FK[i, :nf], FS[i, :nf], FST[i, :nf], SCHED[i],
                                    0.0, y, dt, slope, p_pp, tau_p, start_fill)  # fmt: skip
        R[i], MANUAL[i] = r, manual
        observe(i, 0, dt, y, math.nan, r, manual, S[i, K.PHASE], LAST, ULAST, OBS)


@njit(nogil=True)
def advance_rows(lo, hi, k, U, press, task, live, OBS):
    """Hold row ``i``'s opening ``U[i]`` (%) over interval ``k`` for the rows ``lo`` to
    ``hi - 1``: ``u_start`` before take-over, the output clipped to ``[u_min, u_max]`` (and
    counted) after; then the reading, the set-point and the observation of sample ``k + 1``."""
    S, Cc, PRM, PRMF, DRAWS, SPK, FK, FS, FST, NF, CURSOR, SCHED, NSUB, METHOD, SD, SDN, Q = press
    dt, slope, p_pp, tau_p, start_fill, u_start, u_min, u_max = task
    R, MANUAL, LAST, ULAST, CLIPPED, PTRUE = live
    for i in range(lo, hi):
        nf = NF[i]
        if MANUAL[i]:
            u = u_start
        else:
            u = min(max(U[i], u_min), u_max)
            if u != U[i]:
                CLIPPED[i] += 1
        ULAST[i] = u
        y, noz = sample_advance(S[i], Cc[i], PRM[i], PRMF[i], FK[i, :nf], FS[i, :nf], FST[i, :nf],
                                SPK[i], CURSOR[i], DRAWS[i], k, u, dt, NSUB[i], METHOD[i], SD[i],
                                SDN[i], Q[i])  # fmt: skip
        PTRUE[i] = S[i, K.P]
        t = (k + 1) * dt
        r, manual = sample_setpoint(S[i], PRM[i], FK[i, :nf], FS[i, :nf], FST[i, :nf], SCHED[i], t,
                                    y, dt, slope, p_pp, tau_p, start_fill)  # fmt: skip
        R[i], MANUAL[i] = r, manual
        observe(i, k + 1, dt, y, noz, r, manual, S[i, K.PHASE], LAST, ULAST, OBS)


#: The arrays of :attr:`PressBatch.press` a new cycle of a row rewrites (its state, constants,
#: parameters under a plant change, transducer and spike draws, fault specifications).
STAGED = (0, 1, 3, 4, 5, 7)


def _changed(params, faults, prm):
    """The parameter vector under the faults' plant change (``prm`` without one)."""
    return next(
        (params_vector(f.changed(params)) for f in faults if isinstance(f, PlantChange)), prm
    )


#: Rows a thread steps at least: below ``2 * ROWS_PER_THREAD`` rows one thread steps them all.
ROWS_PER_THREAD = 256


@functools.cache
def _pool():
    return ThreadPoolExecutor(threads(), thread_name_prefix="molding-testbed")


def _per_row(name, value, n):
    """``value`` as a list of ``n`` items (a scalar, a string or a press repeated)."""
    if isinstance(value, (str, tuple)) or value is None or not hasattr(value, "__len__"):
        return [value] * n
    items = list(value)
    if len(items) != n:
        raise ValueError(f"{name} must have one entry per cycle ({n}), got {len(items)}")
    return items


def _length(*values):
    lengths = {len(x) for x in values if not isinstance(x, (str, tuple)) and hasattr(x, "__len__")}
    if len(lengths) > 1:
        raise ValueError(
            f"presses, seeds, cycles and scenarios must have one length, got {lengths}"
        )
    return lengths.pop() if lengths else 1


class PressBatch:
    """N cycles of the press on one task, stepped together one sampling interval at a time.

    Parameters
    ----------
    presses : press or sequence of presses, optional
        As :func:`~molding.testbed.contract.resolve_press` takes them (default the reference
        press); one for every cycle or one per cycle.
    seeds, cycles : int or sequence of int, default 0
        Press seed (the cycle-to-cycle variation and the transducer noise) and cycle index,
        one or one per cycle.
    scenarios : str or sequence of str, default "none"
        Fault scenarios (:data:`~molding.press.scenarios.SCENARIOS`), one or one per cycle.
    task : str or Task, default "CP-2"
        The task (:func:`~molding.testbed.contract.make_task`).
    drawn : bool, default False
        Draw each cycle's fault onset and size (:func:`~molding.press.scenarios.draw_faults`,
        from ``numpy.random.default_rng([seed, cycle, 3])``) instead of the fixed scenario's.

    Attributes
    ----------
    n : int
        Cycles (rows).
    k : int
        The current sample (0 after :meth:`reset`; ``task.n_samples`` at the end).
    obs : numpy.ndarray
        The current observations, ``(n, N_OBS)`` (updated in place by each step).
    p_true : numpy.ndarray
        The true cavity pressure at the current sample (MPa, ``(n,)``).
    r : numpy.ndarray
        The current set-points as the schedule computed them (MPa; NaN only where the
        observation holds an earlier value).
    clipped : numpy.ndarray
        Closed-loop samples whose output was clipped to the bounds, per cycle.
    """

    def __init__(self, presses=None, seeds=0, cycles=0, scenarios="none", task="CP-2",
                 drawn=False):  # fmt: skip
        self.task = make_task(task)
        self.drawn = bool(drawn)
        n = _length(presses, seeds, cycles, scenarios)
        self.n = n
        resolved = {}  # one resolution (and parameter vector, machine, hash) per distinct press
        named = []
        for p in _per_row("presses", presses, n):
            key = p if p is None or isinstance(p, str) else id(p)
            if key not in resolved:
                resolved[key] = resolve_press(p)
            named.append(resolved[key])
        self.press_names = [name for name, _ in named]
        self.params = [params for _, params in named]
        self.seeds = [v.nonneg_int("seed", int(s)) for s in _per_row("seeds", seeds, n)]
        self.cycles = np.array(
            [v.nonneg_int("cycle", int(c)) for c in _per_row("cycles", cycles, n)], np.int64
        )
        self.scenarios = [str(s) for s in _per_row("scenarios", scenarios, n)]
        ns, dt = self.task.n_samples, self.task.dt
        kinds = {}  # per (press, scenario): fault rows, parameter vectors healthy and changed
        for p, sc in zip(self.params, self.scenarios, strict=True):
            if (id(p), sc) not in kinds:
                faults = make_faults(sc, dt)
                rows = fault_rows(faults)
                if rows is None:  # pragma: no cover - every scenario uses built-in faults
                    raise ValueError(f"scenario {sc!r} uses a fault the compiled sample lacks")
                prm = params_vector(p)
                kinds[id(p), sc] = (*rows, prm, _changed(p, faults, prm))
        per = [kinds[id(p), sc] for p, sc in zip(self.params, self.scenarios, strict=True)]
        width = max(len(fk) for fk, *_ in per)
        self._spike_len = [2 * int(np.sum(fk == SPIKES)) * (ns + 1) for fk, *_ in per]
        fk = np.zeros((n, width), np.int64)
        fs = np.zeros((n, width, 4))
        nf = np.zeros(n, np.int64)
        for i, (kind, spec, _, _) in enumerate(per):
            nf[i] = len(kind)
            fk[i, : len(kind)], fs[i, : len(kind)] = kind, spec
        self._machines, self._ids = {}, {}
        machines = [self._machine(i) for i in range(n)]
        self.press = (
            np.zeros((n, K.N_STATE)), np.zeros((n, K.N_CONST)), np.stack([x[2] for x in per]),
            np.stack([x[3] for x in per]), np.zeros((n, 2 * ns + 1)),
            np.zeros((n, max(self._spike_len + [1]))), fk, fs, np.zeros((n, width, 5)), nf,
            np.zeros((n, 1), np.int64), np.zeros((n, 4)),
            np.array([m.n_sub for m in machines], np.int64),
            np.array([m.method for m in machines], np.int64),
            np.array([p.pressure_noise for p in self.params]),
            np.array([p.nozzle_noise for p in self.params]),
            np.array([p.quantisation for p in self.params]),
        )  # fmt: skip
        t = self.task
        self._task = (t.dt, t.slope, t.p_pp, t.tau_p, t.start_fill, t.u_start, t.u_min, t.u_max)
        self.r = np.zeros(n)
        self._manual = np.zeros(n, np.bool_)
        self._last = np.zeros((n, 3))
        self.u_last = np.zeros(n)
        self.clipped = np.zeros(n, np.int64)
        self.p_true = np.zeros(n)
        self._live = (self.r, self._manual, self._last, self.u_last, self.clipped, self.p_true)
        self.obs = np.zeros((n, N_OBS))
        self.k = 0
        self._next = None  # the next cycles, prepared ahead (prefetch)
        self._share = 0.35  # of the rows this thread steps while it prepares them
        self.reset()

    def _machine(self, i):
        """A press of row ``i``'s parameters and seed (one per distinct pair): its cycle
        variation and constants, as its :meth:`~molding.press.machine.InjectionMoldingMachine.reset`
        draws them."""
        key = (id(self.params[i]), self.seeds[i])
        if key not in self._machines:
            self._machines[key] = InjectionMoldingMachine(
                self.params[i], dt=self.task.dt, seed=self.seeds[i]
            )
        return self._machines[key]

    def _load(self, i, cycle=None, into=None):
        """Row ``i``'s press state and draws for ``cycle`` (default its current cycle index;
        those of ``InjectionMoldingMachine.reset`` and of the compiled cycle), and its drawn
        faults, into ``into`` (the arrays :data:`STAGED` of :attr:`press`; default the batch's
        own)."""
        S, Cc, PRMF, DRAWS, SPK, FS = into or tuple(self.press[j] for j in STAGED)
        machine, seed = self._machine(i), self.seeds[i]
        cycle = int(self.cycles[i] if cycle is None else cycle)
        if self.drawn:
            faults = draw_faults(self.scenarios[i], np.random.default_rng([seed, cycle, 3]),
                                 self.task.dt)  # fmt: skip
            FS[i, : len(faults)] = fault_rows(faults)[1]
            PRMF[i] = _changed(machine.params, faults, self.press[2][i])
        S[i], Cc[i] = initial_state(machine.params, machine.cycle_variation(cycle))
        DRAWS[i] = np.random.default_rng([seed, cycle, 1]).normal(size=DRAWS.shape[1])
        m = self._spike_len[i]
        if m:
            SPK[i, :m] = np.random.default_rng([seed, cycle, 2]).random(m)

    def prefetch(self, cycles):
        """Prepare the next cycles while these run: from now on each :meth:`step` loads a few
        rows' press states and draws for ``cycles`` while the threads step the press (the
        Python work overlaps the compiled work), and ``reset(cycles=cycles)`` swaps them in.
        A vector environment's autoreset uses it; the numbers are those of a plain reset.

        Parameters
        ----------
        cycles : array_like of int
            The next cycle index of every row.
        """
        arrays = tuple(self.press[j].copy() for j in STAGED)
        self._next = [np.array(cycles, np.int64).reshape(self.n), arrays, 0]

    def _prefetch_some(self, count):
        cycles, arrays, done = self._next
        for i in range(done, min(done + count, self.n)):
            self._load(i, cycles[i], arrays)
        self._next[2] = min(done + count, self.n)

    def reset(self, cycles=None):
        """Start every cycle again at sample 0 (the rows run in step: one sample index).

        Parameters
        ----------
        cycles : array_like of int, optional
            New cycle indices, one per row (default the current ones).

        Returns
        -------
        numpy.ndarray
            :attr:`obs`.
        """
        ahead, self._next = self._next, None
        rows = np.arange(self.n)
        if cycles is not None:
            self.cycles[:] = cycles
        if ahead is not None and np.array_equal(ahead[0], self.cycles):
            self._next = ahead
            self._prefetch_some(self.n)
            for j, staged in zip(STAGED, ahead[1], strict=True):
                np.copyto(self.press[j], staged)
            self._next = None
        else:
            for i in rows:
                self._load(int(i))
        begin_rows(rows, self.press, self._task, self._live, self.obs)
        self.k = 0
        return self.obs

    def info(self, row=None):
        """The contract's ``info``: the task's (:meth:`~molding.testbed.contract.Task.info`),
        the press's name and content hash, and the cycle index.

        Parameters
        ----------
        row : int, optional
            One cycle's (the single form); default every cycle's, as lists (the batch form).

        Returns
        -------
        dict
        """
        out = self.task.info()
        ids = [self._press_id(i) for i in range(self.n)]
        if row is None:
            out.update(press=list(self.press_names), press_sha256=ids, cycle=self.cycles.copy())
        else:
            out.update(press=self.press_names[row], press_sha256=ids[row],
                       cycle=int(self.cycles[row]))  # fmt: skip
        return out

    def _press_id(self, i):
        key = id(self.params[i])
        if key not in self._ids:
            self._ids[key] = press_identity(self.params[i])
        return self._ids[key]

    @property
    def done(self):
        """Whether the cycles have run the task's samples."""
        return self.k >= self.task.n_samples

    @property
    def phase(self):
        """The press's phase codes now (:data:`~molding.press.machine.PHASES`), ``(n,)``."""
        return self.press[0][:, K.PHASE].astype(np.int64)

    @property
    def closed_loop(self):
        """Whether each cycle is past take-over, ``(n,)``."""
        return ~self._manual

    def step(self, u):
        """Hold the openings ``u`` (%) for one interval and advance to the next sample.

        Parameters
        ----------
        u : array_like
            One opening per cycle (finite; clipped to the task's bounds after take-over,
            ignored before: :mod:`~molding.testbed.contract`).

        Returns
        -------
        numpy.ndarray
            :attr:`obs`.

        Raises
        ------
        ValueError
            If the cycles are done, or ``u`` is not ``n`` finite numbers.
        """
        if self.done:
            raise ValueError(f"the cycles are done ({self.k} samples): reset them first")
        u = np.ascontiguousarray(u, float)
        if u.shape != (self.n,) or not np.isfinite(u).all():
            bad = "shape " + str(u.shape) if u.shape != (self.n,) else f"{u[~np.isfinite(u)][0]}"
            raise ValueError(
                f"u must be {self.n} finite openings (%) at sample {self.k}, got {bad}"
            )
        args = (
            self.k,
            u,
            self.press,
            self._task,
            self._live,
            self.obs,
        )
        parts = min(threads(), self.n // ROWS_PER_THREAD)
        if parts > 1:  # the kernel releases the GIL: rows split over threads (same numbers)
            ahead = self._next is not None and self._next[2] < self.n
            # preparing the next cycles, this thread steps fewer rows: its share follows
            # whether it waited for the others at the last step
            share = self._share if ahead else 1.0 / parts
            cut = [0, *(round(self.n * (1.0 - share) * j / (parts - 1)) for j in range(1, parts)),
                   self.n]  # fmt: skip
            futures = [_pool().submit(advance_rows, cut[j], cut[j + 1], *args)
                       for j in range(parts - 1)]  # fmt: skip
            advance_rows(cut[-2], cut[-1], *args)
            if ahead:
                left = max(self.task.n_samples - self.k, 1)
                self._prefetch_some(-(-(self.n - self._next[2]) // left))
            t0 = time.perf_counter()
            for f in futures:
                f.result()
            if ahead:
                waited = time.perf_counter() - t0 > 5e-5
                self._share = min(max(self._share + (0.01 if waited else -0.01), 0.05), 0.5)
        else:
            advance_rows(0, self.n, *args)
        self.k += 1
        return self.obs

    def row(self, i):
        """Cycle ``i`` alone, as a new batch of one (same press, seed, cycle and scenario).

        Parameters
        ----------
        i : int
            The row.

        Returns
        -------
        PressBatch
        """
        name_params = (self.press_names[i], self.params[i])
        return PressBatch(name_params, self.seeds[i], int(self.cycles[i]), self.scenarios[i],
                          self.task, self.drawn)  # fmt: skip


@dataclass
class Rollout:
    """Cycles of a controller on the press, as :func:`run_controller` returns them.

    Parameters
    ----------
    controller : str
        The controller's name.
    task : Task
        The task.
    press, scenario : list of str
        Per cycle.
    seed, cycle : numpy.ndarray
        Per cycle.
    obs : numpy.ndarray
        The observations handed to the controller, ``(N, n, N_OBS)``.
    u : numpy.ndarray
        The valve command per sample (%): ``u_start`` before take-over, the output clipped
        to the bounds after, ``(N, n)``.
    output : numpy.ndarray
        The controller's outputs as returned, ``(N, n)``.
    p_true : numpy.ndarray
        The true cavity pressure at each sample (MPa; what the fault tables score), ``(N, n)``.
    r : numpy.ndarray
        The set-point per sample (MPa), ``(N, n)``.
    clipped : numpy.ndarray
        Closed-loop samples clipped to the bounds, per cycle.
    metrics : dict, optional
        The per-cycle :meth:`score` (:func:`run_controller` fills it).
    """

    controller: str
    task: object
    press: list
    scenario: list
    seed: np.ndarray
    cycle: np.ndarray
    obs: np.ndarray
    u: np.ndarray
    output: np.ndarray
    p_true: np.ndarray
    r: np.ndarray
    clipped: np.ndarray
    metrics: dict = field(default_factory=dict)

    @property
    def t(self):
        """Sample times (s), ``(n,)``."""
        return self.obs[0, :, C.T]

    @property
    def closed_loop(self):
        """Samples past take-over, ``(N, n)``."""
        return self.obs[:, :, C.CLOSED] == 1.0

    @property
    def scored(self):
        """The samples the tracking score counts: past take-over and filling, ``(N, n)``."""
        return self.closed_loop & (self.obs[:, :, C.PHASE] == C.FILLING)

    def score(self):
        """The per-cycle metrics on the true cavity pressure.

        Returns
        -------
        dict
            Arrays over cycles: ``rms_error`` (MPa, true pressure against the set-point over
            the closed-loop fill, as the fault and supervision tables score it; NaN for a
            cycle without such a sample), ``peak`` (MPa, the highest true cavity pressure),
            ``peak_error`` (``peak`` minus eq (34)'s ``p_pp``, MPa), ``switch_over_error``
            (MPa, true pressure minus set-point at the first packing sample; NaN for a cycle
            that does not switch over), ``clipped`` (samples), ``saturated`` (fraction of the
            closed-loop fill with the command at a bound) and ``u_tv`` (%, the total variation
            of the valve command between consecutive closed-loop samples).
        """
        sel = self.scored
        n = sel.sum(axis=1)
        err = np.where(sel, self.p_true - self.r, 0.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            rms = np.sqrt((err**2).sum(axis=1) / n)
            at_bound = (self.u <= self.task.u_min) | (self.u >= self.task.u_max)
            saturated = (at_bound & sel).sum(axis=1) / n
        peak = self.p_true.max(axis=1)
        packing = self.obs[:, :, C.PHASE] >= C.PACKING
        first = packing.argmax(axis=1)
        rows = np.arange(len(first))
        switch = np.where(packing.any(axis=1), (self.p_true - self.r)[rows, first], np.nan)
        closed = self.closed_loop
        steps = np.abs(np.diff(self.u, axis=1)) * (closed[:, 1:] & closed[:, :-1])
        return {
            "rms_error": np.where(n > 0, rms, np.nan),
            "peak": peak,
            "peak_error": peak - self.task.p_pp,
            "switch_over_error": switch,
            "clipped": self.clipped.copy(),
            "saturated": np.where(n > 0, saturated, np.nan),
            "u_tv": steps.sum(axis=1),
        }


def run_controller(controller, presses=None, seeds=0, cycles=0, scenarios="none", task="CP-2",
                   drawn=False):  # fmt: skip
    """Run a controller of the contract on cycles of the press.

    A batch-form controller (``batch = True``) runs all cycles at once, one call per sample;
    a single-form one runs them one after the other, reset before each (so one object can
    learn from cycle to cycle).

    Parameters
    ----------
    controller : object
        A controller of the contract (:mod:`molding.testbed.contract`).
    presses, seeds, cycles, scenarios, task, drawn
        The cycles, as :class:`PressBatch` takes them.

    Returns
    -------
    Rollout
        With its :meth:`~Rollout.score` in ``metrics``.

    Raises
    ------
    ValueError
        If the controller breaks the contract (wrong shape, NaN or infinite output), naming
        it, the sample and the value.
    """
    if not (
        callable(getattr(controller, "reset", None)) and callable(getattr(controller, "step", None))
    ):
        raise ValueError("controller must have reset(info) and step(obs) methods (the contract)")
    press = PressBatch(presses, seeds, cycles, scenarios, task, drawn)
    N, n = press.n, press.task.n_samples
    obs, u, out = np.empty((N, n, N_OBS)), np.empty((N, n)), np.empty((N, n))
    p_true, r = np.empty((N, n)), np.empty((N, n))
    if getattr(controller, "batch", False):
        controller.reset(press.info())
        for k in range(n):
            obs[:, k], p_true[:, k] = press.obs, press.p_true
            out[:, k] = check_output(controller, controller.step(press.obs.copy()), N, k)
            r[:, k] = press.obs[:, C.R]
            press.step(out[:, k])
            u[:, k] = press.u_last
    else:
        for i in range(N):
            one = press.row(i)
            controller.reset(one.info(0))
            for k in range(n):
                obs[i, k], p_true[i, k] = one.obs[0], one.p_true[0]
                out[i, k] = check_output(controller, controller.step(one.obs[0].copy()), None, k)
                r[i, k] = one.obs[0, C.R]
                one.step(out[i, k : k + 1])
                u[i, k] = one.u_last[0]
            press.clipped[i] = one.clipped[0]
    name = getattr(controller, "name", None) or type(controller).__name__
    roll = Rollout(name, press.task, press.press_names, press.scenarios, np.array(press.seeds),
                   press.cycles.copy(), obs, u, out, p_true, r, press.clipped.copy())  # fmt: skip
    roll.metrics = roll.score()
    return roll
