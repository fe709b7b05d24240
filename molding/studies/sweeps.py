"""Beyond-the-paper studies behind notebooks 06-10 (experiments layer).

Tuning maps on the batch engine, integral action and windup, measurement
filtering, a Monte Carlo comparison against open loop and a fixed-gain PI.
Pressures in MPa, time in s, valve opening in %.
"""

from __future__ import annotations

import numpy as np

from molding.algorithms.controllers import pole_from_time_constant
from molding.algorithms.rst import RSTController, pi_design, rst_design
from molding.experiments import (
    CLOSED_LOOP_DURATION,
    closed_loop_cycle,
    compiled,
    default_theta0,
    smoothed_peak,
    table3_settings,
)
from molding.experiments.batch import METRICS, progress_bar, run_closed_loop_batch
from molding.press.machine import InjectionMoldingMachine, load_machine_params, run_cycle
from molding.utils import validation as v

__all__ = [
    "MAP_METRICS",
    "tuning_map",
    "recommended_region",
    "quality",
    "open_loop_campaign",
    "controller_campaign",
    "monte_carlo",
    "integral_designs",
    "simulate_arx_loop",
    "windup_runs",
    "filter_study",
]

#: Map metrics: tracking_metrics keys, with ``|peak error|`` in place of the signed one.
MAP_METRICS = ("rms_error", "lag", "saturated", "u_tv", "abs_peak_error")


def _tau_to_pole(tau_o, dt):
    """alpha_o for an observer time constant (s); 0 or None gives the plain STR (NaN)."""
    return np.nan if tau_o in (None, 0) else pole_from_time_constant(tau_o, dt)


def tuning_map(
    axis_x,
    x_values,
    axis_y,
    y_values,
    n_per_cell,
    experiment="CP-2",
    seed=0,
    duration=CLOSED_LOOP_DURATION,
    dt=0.02,
    progress=None,
    **fixed,
):
    """Mean and sd of the tracking metrics over a 2-D grid of the STR tuning.

    Every cell runs the same seeded cycles 0 to ``n_per_cell - 1`` (common random numbers), on
    :func:`molding.experiments.batch.run_closed_loop_batch`.

    Parameters
    ----------
    axis_x, axis_y : str
        The varied settings, among ``forgetting``, ``t1``, ``tau_o`` (observer time constant
        in s; 0 for the plain STR), ``u_max`` and ``slope``.
    x_values, y_values : sequence of float
        Their grid values.
    n_per_cell : int
        Cycles per cell.
    experiment : str, default "CP-2"
        The Table 3 experiment of the settings not varied (``t1 = 0.7`` and ``tau_o = 0.04``
        unless given in ``fixed``).
    seed : int, default 0
        Press seed.
    duration : float, default 5
        Seconds simulated from injection start.
    dt : float, default 0.02
        Sampling interval (s).
    progress : bool or None, optional
        A progress bar (:func:`~molding.experiments.batch.progress_bar`).
    **fixed
        Settings held at other values.

    Returns
    -------
    dict
        ``{"x", "y", "mean": {metric: array (len(y), len(x))}, "sd": ..., "n_per_cell"}`` with
        the metrics of :data:`MAP_METRICS`.
    """
    n = v.nonneg_int("n_per_cell", n_per_cell, minimum=2)
    names = ("forgetting", "t1", "tau_o", "u_max", "slope")
    for axis in (axis_x, axis_y):
        if axis not in names:
            raise ValueError(f"axis must be one of {names}, got {axis!r}")
    base = dict(table3_settings(experiment), t1=0.7, tau_o=0.04)
    base.update(fixed)
    xs, ys = np.asarray(x_values, float), np.asarray(y_values, float)
    gx, gy = np.meshgrid(xs, ys)  # (len(y), len(x))
    cells = gx.size
    grid = {k: np.full(cells, float(base[k])) for k in names}
    grid[axis_x], grid[axis_y] = gx.ravel(), gy.ravel()
    per_run = {k: np.repeat(val, n) for k, val in grid.items()}
    alpha = np.array([_tau_to_pole(t, dt) for t in per_run["tau_o"]])
    res = run_closed_loop_batch(
        cells * n,
        per_run["forgetting"],
        per_run["t1"],
        base["u_min"],
        per_run["u_max"],
        per_run["slope"],
        observer_pole=alpha,
        seed=seed,
        dt=dt,
        duration=duration,
        cycles=np.tile(np.arange(n), cells),
        progress=progress,
    )
    m = dict(res.metrics)
    m["abs_peak_error"] = np.abs(m["peak_error"])
    shape = (len(ys), len(xs), n)
    mean = {k: np.nanmean(m[k].reshape(shape), axis=2) for k in MAP_METRICS}
    sd = {k: np.nanstd(m[k].reshape(shape), axis=2, ddof=1) for k in MAP_METRICS}
    return {"x": xs, "y": ys, "mean": mean, "sd": sd, "n_per_cell": n, "axes": (axis_x, axis_y)}


def recommended_region(mean, rms_factor=1.25, peak_tol=1.0):
    """The recommended cells of a tuning map, by a rule fixed in advance.

    Parameters
    ----------
    mean : dict
        ``tuning_map(...)["mean"]``.
    rms_factor : float, default 1.25
        A cell's mean RMS error must be within this factor of the best cell's.
    peak_tol : float, default 1.0
        Largest mean ``|peak error|`` (MPa).

    Returns
    -------
    numpy.ndarray of bool
        True where the RMS and peak rules hold and the u oscillation is at most the map's
        median.
    """
    rms, peak, tv = mean["rms_error"], mean["abs_peak_error"], mean["u_tv"]
    return (rms <= rms_factor * np.nanmin(rms)) & (peak <= peak_tol) & (tv <= np.nanmedian(tv))


# -- part-quality proxies and the Monte Carlo comparison -----------------------------------------


def quality(p_end, dt):
    """Part-quality proxies of one cycle from its measured pressure.

    Parameters
    ----------
    p_end : numpy.ndarray
        Measured pressure at the end of each interval (MPa).
    dt : float
        Sampling interval (s).

    Returns
    -------
    tuple of float
        The peak (smoothed as :func:`~molding.experiments.openloop.peak_pressure`, MPa) and the
        pressure integral (MPa s).
    """
    p = np.asarray(p_end, dtype=float)
    return smoothed_peak(p, 5), float(np.sum(p) * dt)


def open_loop_campaign(
    n_cycles, opening, seed=0, duration=CLOSED_LOOP_DURATION, dt=0.02, progress=None
):
    """A fixed valve opening over cycles 0 to ``n_cycles - 1``: per-cycle peak and integral.

    Parameters
    ----------
    n_cycles : int
        Cycles, >= 1.
    opening : float
        Valve opening (%).
    seed : int, default 0
        Press seed.
    duration : float, default 5
        Seconds simulated from injection start.
    dt : float, default 0.02
        Sampling interval (s).
    progress : bool or None, optional
        A progress bar (:func:`~molding.experiments.batch.progress_bar`).

    Returns
    -------
    dict
        ``{"peak": array (MPa), "integral": array (MPa s)}``.
    """
    n = v.nonneg_int("n_cycles", n_cycles, minimum=1)
    machine = InjectionMoldingMachine(load_machine_params(), dt=dt, seed=seed)
    peak, integral = np.empty(n), np.empty(n)
    bar = progress_bar(progress, n, f"open loop {opening:g} %")
    for c in range(n):
        machine.reset(c)
        rec = run_cycle(machine, opening, duration=duration)
        peak[c], integral[c] = quality(rec.p, dt)
        if bar is not None:
            bar.update()
    if bar is not None:
        bar.close()
    return {"peak": peak, "integral": integral}


def controller_campaign(
    n_cycles,
    make_controller,
    experiment="CP-2",
    seed=0,
    duration=CLOSED_LOOP_DURATION,
    dt=0.02,
    progress=None,
    desc="controller",
):
    """A fixed controller on the Table 3 set-point over cycles 0 to ``n_cycles - 1``.

    Parameters
    ----------
    n_cycles : int
        Cycles, >= 1.
    make_controller : callable
        Returns the controller, for instance an :class:`~molding.algorithms.rst.RSTController`.
    experiment : str, default "CP-2"
        The Table 3 experiment.
    seed : int, default 0
        Press seed.
    duration : float, default 5
        Seconds simulated from injection start.
    dt : float, default 0.02
        Sampling interval (s).
    progress : bool or None, optional
        A progress bar (:func:`~molding.experiments.batch.progress_bar`).
    desc : str, default "controller"
        Label of the progress bar.

    Returns
    -------
    dict
        Per-cycle arrays of ``peak``, ``integral`` and the tracking metrics.
    """
    n = v.nonneg_int("n_cycles", n_cycles, minimum=1)
    s = table3_settings(experiment)
    params = load_machine_params()
    machine = InjectionMoldingMachine(params, dt=dt, seed=seed)
    ctl = make_controller()
    out = {k: np.empty(n) for k in ("peak", "integral", *METRICS)}
    bar = progress_bar(progress, n, desc)
    for c in range(n):
        # one compiled call for a fixed RST controller (bit-identical), the objects otherwise
        res = compiled.run([], s, None, seed, c, None, params, duration, controller=ctl, dt=dt,
                             metrics=True)  # fmt: skip
        if res is None:
            res = closed_loop_cycle(
                **s, seed=seed, cycle=c, dt=dt, duration=duration, params=params,
                machine=machine, controller=ctl, theta0=[0.0, 1.0],
            )  # fmt: skip
        out["peak"][c], out["integral"][c] = quality(res.record.p, dt)
        for k in METRICS:
            out[k][c] = res.metrics[k]
        if bar is not None:
            bar.update()
    if bar is not None:
        bar.close()
    return out


def monte_carlo(
    n_cycles,
    seed=0,
    experiment="CP-2",
    opening=None,
    duration=CLOSED_LOOP_DURATION,
    dt=0.02,
    progress=None,
):
    """Cycle-to-cycle spread of the part-quality proxies under four strategies.

    * open loop at a fixed opening (default: the opening the STR uses on average over the
      closed-loop fill of the first cycles);
    * a fixed-gain PI from :func:`molding.algorithms.rst.pi_design` on the identified model
      (``default_theta0``), double pole at ``t1 = 0.7``, anti-windup by the observer form with
      ``A_o = 1 - alpha_o z^-1``;
    * the STR plain and in observer form (batch engine).

    Parameters
    ----------
    n_cycles : int
        Cycles per strategy.
    seed : int, default 0
        Press seed.
    experiment : str, default "CP-2"
        The Table 3 experiment.
    opening : float, optional
        The open-loop opening (%).
    duration : float, default 5
        Seconds simulated from injection start.
    dt : float, default 0.02
        Sampling interval (s).
    progress : bool or None, optional
        A progress bar.

    Returns
    -------
    dict
        ``{"methods": {name: {"peak", "integral", ...}}, "opening", "pi"}``.
    """
    n = v.nonneg_int("n_cycles", n_cycles, minimum=2)
    s = table3_settings(experiment)
    theta0 = default_theta0(seed)
    alpha = pole_from_time_constant(0.04, dt)
    methods = {}
    for name, pole in (("STR plain", None), ("STR observer", alpha)):
        b = run_closed_loop_batch(
            n, s["forgetting"], 0.7, s["u_min"], s["u_max"], s["slope"], observer_pole=pole,
            seed=seed, dt=dt, duration=duration, theta0=theta0, progress=progress,
        )  # fmt: skip
        peak, integral = np.empty(n), np.empty(n)
        for i in range(n):
            peak[i], integral[i] = quality(b.p_end[i], dt)
        methods[name] = {"peak": peak, "integral": integral, **b.metrics}
        if opening is None and pole is None:
            act = b.active & (b.phase == 1)
            opening = float(np.round(np.mean(b.u[: min(n, 20)][act[: min(n, 20)]]), 1))
    d = pi_design(theta0[0], theta0[1], dt, 0.7)

    def make_pi():
        return RSTController(d["f"], d["g"], d["h"], s["u_min"], s["u_max"], observer=[1.0, -alpha])

    methods = {
        f"open loop {opening:g} %": open_loop_campaign(n, opening, seed, duration, dt, progress),
        "PI (fixed gains)": controller_campaign(
            n, make_pi, experiment, seed, duration, dt, progress, "PI"
        ),
        **methods,
    }
    return {"methods": methods, "opening": opening, "pi": d}


def integral_designs(theta, t1=0.7, observer_pole=None):
    """The paper's design (F = 1) and the integral design (F with 1 - z^-1) at ``theta``.

    Parameters
    ----------
    theta : array_like
        The model ``[a1, b1]``.
    t1 : float, default 0.7
        Desired closed-loop pole.
    observer_pole : float, optional
        The observer pole (None: naive form).

    Returns
    -------
    dict
        ``{"paper (F = 1)": design, "integral": design}`` of
        :func:`~molding.algorithms.rst.rst_design`.
    """
    a1, b1 = theta
    return {
        "paper (F = 1)": rst_design(a1, b1, t1, observer_pole),
        "integral": rst_design(a1, b1, t1, observer_pole, integral=True),
    }


def simulate_arx_loop(controller, a, b, r, noise=None):
    """Closed loop of ``controller`` on the first-order ARX plant ``y(k) = -a1 y(k-1) + b1 u(k-1)``.

    Parameters
    ----------
    controller : object
        With ``step(r, y) -> u`` and ``v`` (for instance an RST controller).
    a : array_like
        ``[1, a1]`` of the "true" plant (which may differ from the controller's design model).
    b : array_like
        ``[b1]``.
    r : numpy.ndarray
        The set-point sequence (MPa).
    noise : numpy.ndarray, optional
        A measurement-noise sequence (MPa).

    Returns
    -------
    dict
        ``{"y", "u", "v"}`` (MPa, %, %).
    """
    a1, b1 = float(a[1]), float(b[0])
    r = v.finite_array("r", r, min_len=2)
    n = len(r)
    noise = np.zeros(n) if noise is None else v.finite_array("noise", noise)
    y, u, vv = np.zeros(n), np.zeros(n), np.zeros(n)
    if hasattr(controller, "reset"):
        controller.reset()
    for k in range(n):
        if k:
            y[k] = -a1 * y[k - 1] + b1 * u[k - 1]
        u[k] = controller.step(r[k], y[k] + noise[k])
        vv[k] = controller.v
    return {"y": y, "u": u, "v": vv}


def windup_runs(
    theta0,
    experiment="CP-4",
    u_max=20.0,
    seed=0,
    cycle=0,
    duration=CLOSED_LOOP_DURATION,
    t1=0.7,
    dt=0.02,
):
    """CP run with a low valve bound so the valve saturates on the ramp.

    Compares the paper's STR (observer form, adaptive), and the frozen-parameter integral RST
    at ``theta0`` run naively (winds up) and in the observer form (anti-windup).

    Parameters
    ----------
    theta0 : array_like
        The model ``[a1, b1]`` of the frozen designs and the STR's initial estimate.
    experiment : str, default "CP-4"
        The Table 3 experiment.
    u_max : float, default 20
        The lowered upper valve bound (%).
    seed, cycle : int, default 0
        Press seed and cycle.
    duration : float, default 5
        Seconds simulated.
    t1 : float, default 0.7
        Desired closed-loop pole.
    dt : float, default 0.02
        Sampling interval (s).

    Returns
    -------
    dict
        ``{label: ClosedLoopResult}``.
    """
    s = dict(table3_settings(experiment), u_max=u_max)
    alpha = pole_from_time_constant(0.04, dt)
    f, g, h = rst_design(theta0[0], theta0[1], t1, alpha, integral=True)
    ctls = {
        "paper STR (observer, adaptive)": None,
        "integral RST, naive": RSTController(f, g, h, s["u_min"], u_max, theta=theta0),
        "integral RST, observer form": RSTController(
            f, g, h, s["u_min"], u_max, observer=[1.0, -alpha], theta=theta0
        ),
    }
    return {
        label: closed_loop_cycle(
            **s,
            t1=t1,
            observer_pole=alpha,
            seed=seed,
            cycle=cycle,
            dt=dt,
            duration=duration,
            theta0=theta0,
            controller=ctl,
        )  # fmt: skip
        for label, ctl in ctls.items()
    }


def filter_study(
    configs,
    n_cycles,
    experiment="CP-2",
    observer_pole=None,
    seed=0,
    duration=CLOSED_LOOP_DURATION,
    progress=None,
):
    """The STR with a measurement filter in the loop or only in the estimator.

    Parameters
    ----------
    configs : dict
        ``{label: None or (filter (b, a), mode)}`` with ``mode`` in ``{"loop", "estimator"}``
        (see :class:`molding.algorithms.controllers.SelfTuningRegulator`).
    n_cycles : int
        Cycles per configuration.
    experiment : str, default "CP-2"
        The Table 3 experiment.
    observer_pole : float, optional
        The observer pole (None: the plain STR).
    seed : int, default 0
        Press seed.
    duration : float, default 5
        Seconds simulated.
    progress : bool or None, optional
        A progress bar.

    Returns
    -------
    dict
        ``{label: {metric: per-cycle array}}`` over cycles 0 to ``n_cycles - 1``.
    """
    n = v.nonneg_int("n_cycles", n_cycles, minimum=1)
    s = table3_settings(experiment)
    params = load_machine_params()
    theta0 = default_theta0(seed, params)
    out = {}
    bar = progress_bar(progress, n * len(configs), "filter study")
    for label, cfg in configs.items():
        opts = None if cfg is None else {"measurement_filter": cfg[0], "filter_mode": cfg[1]}
        vals = {k: np.empty(n) for k in METRICS}
        for c in range(n):
            res = closed_loop_cycle(  # one compiled call (molding.experiments.compiled)
                **s, observer_pole=observer_pole, seed=seed, cycle=c, duration=duration,
                theta0=theta0, params=params, str_options=opts,
            )  # fmt: skip
            for k in METRICS:
                vals[k][c] = res.metrics[k]
            if bar is not None:
                bar.update()
        out[label] = vals
    if bar is not None:
        bar.close()
    return out
