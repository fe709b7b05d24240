"""Batch engine: many closed-loop cycles (press + RLS + STR + set-point) at once.

:func:`run_closed_loop_batch` replays :func:`molding.experiments.closed_loop_cycle`
for many cycles, with the tuning (lambda, t1, alpha_o, valve bounds, slope)
given per cycle, so that tuning maps and Monte Carlo studies take seconds.
Each cycle is the compiled closed-loop cycle itself
(:func:`molding.experiments.compiled.fault_cycle`, without faults or supervisor), run by
:func:`~molding.experiments.compiled.run_cycles` one after the other in each of
:func:`molding.utils.jit.threads` threads (the kernels release the GIL): cycle ``i`` is
``closed_loop_cycle(seed=seed, cycle=cycles[i], ...)``, the same numbers
(``tests/test_batch.py``). Without numba (or with ``MOLDING_NUMBA=0``) the same kernels run
as plain Python in one thread: the pure-NumPy path, identical in results and much slower.
Pressures in MPa, time in s, opening in %.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from contextlib import nullcontext
from dataclasses import dataclass, field

import numpy as np

from molding.algorithms import supervision as SV
from molding.algorithms.controllers import SelfTuningRegulator
from molding.algorithms.setpoint import EQ34_COEFFICIENT, EQ34_INTERCEPT
from molding.experiments.closedloop import default_theta0
from molding.experiments.compiled import run_cycles, work_arrays
from molding.experiments.result import ClosedLoopResult, tracking_metrics
from molding.experiments.settings import LOOP
from molding.press import kernel as K
from molding.press.machine import (
    PHASES,
    CycleRecord,
    InjectionMoldingMachine,
    initial_state,
    load_machine_params,
    params_vector,
)
from molding.utils import validation as v
from molding.utils.jit import threads

__all__ = ["run_closed_loop_batch", "BatchResult", "METRICS", "progress_bar"]

#: Per-cycle metrics of :func:`molding.experiments.tracking_metrics`.
METRICS = ("rms_error", "lag", "realized_slope", "saturated", "u_tv", "peak", "peak_error")


def _per_cycle(value, n):
    """``value`` broadcast to one float per cycle."""
    return np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()


def progress_bar(progress, total, desc):
    """A tqdm progress bar, or none.

    Parameters
    ----------
    progress : bool or None
        True: shown; False: none; None: shown only on a terminal.
    total : int
        Steps.
    desc : str
        Its label.

    Returns
    -------
    tqdm.tqdm or None
        The bar (None for ``progress=False``).
    """
    if progress is False:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, disable=None if progress is None else False, leave=False)


@dataclass
class BatchResult:
    """Many closed-loop cycles.

    Arrays are over (cycle, control instant k).

    Parameters
    ----------
    t : numpy.ndarray
        The control instants (s).
    p : numpy.ndarray
        The measured cavity pressure the controller saw (MPa).
    u : numpy.ndarray
        The opening applied (%).
    r : numpy.ndarray
        The set-point (MPa).
    v : numpy.ndarray
        The preliminary output (%, NaN in open loop).
    theta : numpy.ndarray
        Estimates (cycle, k, 2: a1, b1).
    active : numpy.ndarray of bool
        Closed loop.
    phase : numpy.ndarray of int
        Codes into :data:`molding.press.machine.PHASES`.
    p_true : numpy.ndarray
        True cavity pressure at the end of interval k (MPa).
    p_end : numpy.ndarray
        The measurement at the end of interval k (MPa).
    dt : float
        Sampling interval (s).
    seed : int
        Press seed.
    cycles : numpy.ndarray
        Cycle numbers.
    settings : dict
        The per-cycle tuning arrays.
    metrics : dict, optional
        The per-cycle :func:`~molding.experiments.result.tracking_metrics` (arrays), filled by
        :meth:`compute_metrics`.
    """

    t: np.ndarray
    p: np.ndarray
    u: np.ndarray
    r: np.ndarray
    v: np.ndarray
    theta: np.ndarray
    active: np.ndarray
    phase: np.ndarray
    p_true: np.ndarray
    p_end: np.ndarray
    dt: float
    seed: int
    cycles: np.ndarray
    settings: dict
    metrics: dict = field(default_factory=dict)

    def __len__(self):
        return len(self.cycles)

    @property
    def n_samples(self):
        """Samples per cycle (the length of each row of ``p``, ``u``, ``r`` and ``v``)."""
        return self.p.shape[1]

    def result(self, i):
        """One cycle as a :class:`~molding.experiments.result.ClosedLoopResult`.

        Parameters
        ----------
        i : int
            Index of the cycle in this batch.

        Returns
        -------
        ClosedLoopResult
            The cycle (record fields the batch does not keep, ``p_n``, ``p_h``, ``fill``, are NaN).
        """
        n = self.n_samples
        phase = np.asarray(PHASES)[self.phase[i]]
        nan = np.full(n, np.nan)
        rec = CycleRecord(
            t=self.t + self.dt,
            u=self.u[i],
            p=self.p_end[i],
            p_true=self.p_true[i],
            p_n=nan,
            p_h=nan,
            fill=nan,
            phase=np.append(phase[1:], phase[-1]),
            dt=self.dt,
            cycle=int(self.cycles[i]),
            seed=self.seed,
        )
        settings = {
            k: (float(a[i]) if isinstance(a, np.ndarray) else a) for k, a in self.settings.items()
        }
        if math.isnan(settings["observer_pole"]):
            settings["observer_pole"] = None
        return ClosedLoopResult(
            rec, self.t, self.p[i], self.u[i], phase, self.r[i], self.v[i], self.theta[i],
            self.active[i], settings, {}, engine="batch",
        )  # fmt: skip

    def compute_metrics(self, progress=False):
        """Fill ``metrics`` with the per-cycle tracking metrics.

        Parameters
        ----------
        progress : bool or None, default False
            A progress bar (:func:`progress_bar`).

        Returns
        -------
        dict
            ``{metric: array over cycles}``, also kept in ``metrics``.
        """
        out = {k: np.empty(len(self)) for k in METRICS}
        bar = progress_bar(progress, len(self), "metrics")
        for i in range(len(self)):
            m = tracking_metrics(self.result(i))
            for k in METRICS:
                out[k][i] = m[k]
            if bar is not None:
                bar.update()
        if bar is not None:
            bar.close()
        self.metrics = out
        return out


def run_closed_loop_batch(
    n_cycles,
    forgetting,
    t1,
    u_min,
    u_max,
    slope,
    observer_pole=None,
    seed=0,
    dt=0.02,
    duration=13.0,
    cycles=None,
    u_start=LOOP.u_start,
    start_fill=LOOP.start_fill,
    tau_p=LOOP.tau_p,
    theta0=None,
    p0=LOOP.p0,
    params=None,
    metrics=True,
    progress=None,
    chunk=256,
):
    """Run ``n_cycles`` closed-loop cycles of Table 3 at once.

    Parameters
    ----------
    n_cycles : int
        Number of runs (>= 1).
    forgetting, t1, u_min, u_max, slope : float or array_like
        Tuning per run, broadcast to ``(n_cycles,)``: lambda in (0, 1], t1 in
        [0, 1), valve bounds in %, slope set-point in MPa/s (> 0).
    observer_pole : None, float or array_like
        ``alpha_o`` in [0, 1) per run; None or NaN for the plain STR.
    seed : int
        Press seed.
    dt, duration : float
        Sampling interval and simulated time (s).
    cycles : array_like of int, optional
        Cycle index of each run (default ``0 .. n_cycles-1``); run ``i``
        replays ``closed_loop_cycle(seed=seed, cycle=cycles[i])``.
    u_start, start_fill, tau_p, theta0, p0, params
        As :func:`molding.experiments.closed_loop_cycle` (``theta0`` default
        :func:`~molding.experiments.default_theta0`).
    metrics : bool
        Compute the per-cycle tracking metrics (about 1 ms per cycle).
    progress : bool or None
        tqdm progress bars: True, False, or None for "only on a terminal".
    chunk : int
        Runs per kernel call (progress granularity).

    Returns
    -------
    BatchResult

    Examples
    --------
    >>> b = run_closed_loop_batch(2, 0.75, 0.7, 0.5, 90.0, [3.1, 5.19], duration=3.0, progress=False)
    >>> b.p.shape, bool(b.metrics["realized_slope"][1] > b.metrics["realized_slope"][0])
    ((2, 150), True)
    """
    n = v.nonneg_int("n_cycles", n_cycles, minimum=1)
    # the STR's tuning is validated by the STRs built below
    lam, t1, lo, hi = (_per_cycle(x, n) for x in (forgetting, t1, u_min, u_max))
    alpha = _per_cycle(np.nan if observer_pole is None else observer_pole, n)
    slope = _per_cycle(slope, n)
    for x in slope:
        v.positive("slope", x)
    seed = v.nonneg_int("seed", seed)
    dt = v.positive("dt", dt)
    steps = int(round(v.positive("duration", duration) / dt))
    u_start = v.in_range("u_start", u_start, 0.0, 100.0)
    start_fill = v.in_range("start_fill", start_fill, 0.0, 1.0, high_open=True)
    tau_p = v.positive("tau_p", tau_p)
    p0 = v.positive("p0", p0)
    cycles = np.arange(n) if cycles is None else np.asarray(cycles)
    if cycles.shape != (n,) or not np.issubdtype(cycles.dtype, np.integer) or cycles.min() < 0:
        raise ValueError(f"cycles must be {n} integers >= 0, got {cycles!r}")
    params = load_machine_params() if params is None else params
    th0 = default_theta0(seed, params) if theta0 is None else theta0
    # per cycle, the STR's settings vector as the class builds it (one STR per distinct tuning;
    # it validates the tuning and theta0)
    tunings = np.column_stack([lam, t1, alpha, lo, hi])
    strs = {}
    for row in tunings:
        if row.tobytes() not in strs:
            f, t, a, u_lo, u_hi = row
            pole = None if math.isnan(a) else a
            strs[row.tobytes()] = SelfTuningRegulator(f, t, u_lo, u_hi, th0, p0, pole)
    cfg = np.array([strs[row.tobytes()].settings for row in tunings])
    rls = next(iter(strs.values())).rls  # the estimator's start and options, alike for all

    machine = InjectionMoldingMachine(params, dt=dt, seed=seed)
    S0 = np.empty((n, K.N_STATE))
    C = np.empty((n, K.N_CONST))
    draws = np.empty((n, 2 * steps + 1))
    for i, cyc in enumerate(cycles):
        S0[i], C[i] = initial_state(params, machine.cycle_variation(int(cyc)))
        np.random.default_rng([seed, int(cyc), 1]).standard_normal(out=draws[i])
    p_pp = EQ34_INTERCEPT + EQ34_COEFFICIENT * slope
    prm = params_vector(params)
    empty = np.zeros(0)
    shared = (
        (prm, prm, empty, machine.n_sub, machine.method, params.pressure_noise,
         params.nozzle_noise, params.quantisation),
        (steps, dt, u_start, start_fill, tau_p),
        (rls.theta0, rls.p0, rls.kernel_options(), np.zeros(1), np.zeros(1), empty, False,
         np.zeros(1), empty, empty, empty, empty),
        (np.zeros(0, np.int64), np.zeros((0, 4))),
        (False, np.zeros(SV.N_SCFG), np.zeros(SV.N_SMEM), empty, np.zeros((2, SV.N_DET)),
         np.zeros((0, SV.N_ALARM_COLUMNS))),
    )  # fmt: skip
    per_cycle = (S0, C, draws, slope, p_pp, cfg)
    out = {
        "Y": np.empty((n, steps)), "U": np.empty((n, steps)), "R": np.empty((n, steps)),
        "V": np.full((n, steps), np.nan), "TH": np.empty((n, steps, 2)),
        "ACT": np.zeros((n, steps), dtype=bool), "PHC": np.empty((n, steps), dtype=np.int8),
        "PT": np.empty((n, steps)), "P_END": np.empty((n, steps)),
    }  # fmt: skip
    outputs = tuple(out.values())

    def run_part(part):  # one thread's cycles, with its own scratch and working state
        scratch = (np.empty(steps), np.empty((steps, 2, 2)), np.empty((6, steps)),
                   np.zeros((SV.N_DET, steps)), np.zeros(steps, np.bool_),
                   np.zeros(steps, np.int64), np.zeros(steps))  # fmt: skip
        bad = run_cycles(
            part[0], part[1], shared, per_cycle, outputs, scratch, tuple(work_arrays())
        )
        if bad >= 0:
            raise ValueError(f"cycle {int(cycles[bad])}: a non-finite set-point or controller "
                             "output (run it with closed_loop_cycle to see where)")  # fmt: skip

    chunk = v.nonneg_int("chunk", chunk, minimum=1)
    bar = progress_bar(progress, n, "closed-loop cycles")
    workers = min(threads(), chunk, n)
    with ThreadPoolExecutor(workers) if workers > 1 else nullcontext() as pool:
        for a in range(0, n, chunk):
            stop = min(a + chunk, n)
            edges = np.linspace(a, stop, workers + 1).astype(np.int64)
            parts = zip(edges[:-1], edges[1:], strict=True)
            list(pool.map(run_part, parts) if pool is not None else map(run_part, parts))
            if bar is not None:
                bar.update(stop - a)
    if bar is not None:
        bar.close()
    res = BatchResult(
        t=np.arange(steps) * dt,
        p=out["Y"],
        u=out["U"],
        r=out["R"],
        v=out["V"],
        theta=out["TH"],
        active=out["ACT"],
        phase=out["PHC"],
        p_true=out["PT"],
        p_end=out["P_END"],
        dt=dt,
        seed=seed,
        cycles=cycles,
        settings={
            "forgetting": lam,
            "t1": t1,
            "observer_pole": alpha,
            "u_min": lo,
            "u_max": hi,
            "slope": slope,
            "p_pp_target": p_pp,
            "seed": seed,
            "p0": p0,
            "u_start": u_start,
            "start_fill": start_fill,
        },
    )
    if metrics:
        res.compute_metrics(progress=progress)
    return res
