"""A recorded cycle of a real press, answered as the paper answers it for its own.

A record is a CSV file of one open-loop injection cycle in the layout of
:meth:`molding.press.machine.CycleRecord.to_csv`: time ``t_s`` (s), valve opening
``u_percent`` (%) and measured cavity pressure ``p_MPa`` (MPa) are required; the nozzle
pressure ``p_n_MPa`` (MPa) and a ``phase`` column are used where present; the columns only
the virtual press has (``p_true_MPa``, ``p_h_MPa``, ``fill_fraction``) are ignored.
:func:`identify_record` then reports what the paper reports for its press: the filling window,
Table 4 (V_N and FPE of both model orders at each forgetting factor, eq 35), tau_p of the
packing rise (eq 33) and the pole it implies (eq 25), the STR design for a chosen pole (eqs 26,
28-30) and that STR's closed loop on the identified model with a set-point ramp (eq 32).
``python -m molding identify RECORD.csv`` runs it from a shell
(:mod:`molding.reporting.own_press`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from molding.algorithms.controllers import (
    SelfTuningRegulator,
    pole_from_time_constant,
    pole_placement_first_order,
)
from molding.algorithms.rst import rst_design
from molding.algorithms.setpoint import filling_setpoint
from molding.experiments import exports
from molding.experiments.identification import BURN_IN, ORDERS, identification_rows
from molding.experiments.openloop import (
    _packing_window,
    _smooth,
    dynamic_open_loop,
    packing_fit,
    phase_start,
    smoothed_peak,
)  # fmt: skip
from molding.experiments.settings import LOOP, table3_settings
from molding.paper import tables as paper
from molding.press.machine import CycleRecord
from molding.utils import exact, paths
from molding.utils import validation as v

__all__ = [
    "RECORD_COLUMNS",
    "DESIGN_DT",
    "ONSET",
    "read_record",
    "filling_window",
    "EXAMPLE",
    "write_example",
    "identify_record",
    "model_closed_loop",
    "tau_p_interval",
    "LAMBDAS",
    "per_sample",
]

#: The columns a record may hold: name -> (header in the package's own layout, required). The
#: header carries the unit (``t_s``: seconds, ``u_percent``: %, ``p_MPa``, ``p_n_MPa``: MPa);
#: :func:`read_record` also reads other units (``t_ms``, ``p_bar``, ...).
RECORD_COLUMNS = {
    "t": ("t_s", True),
    "u": ("u_percent", True),
    "p": ("p_MPa", True),
    "p_n": ("p_n_MPa", False),
    "phase": ("phase", False),
}
#: The quantities with a unit (the columns but ``phase``).
_QUANTITIES = ("t", "u", "p", "p_n")
#: The design's sampling interval (s): the paper's 20 ms of Tables 1 and 3.
DESIGN_DT = paper.constant("dt_control")
#: Rise of the cavity pressure above its first sample that marks the melt's arrival at the
#: gate sensor (MPa), when a record has no phase column (:func:`filling_window`).
ONSET = 0.5
#: The defaults of the simulated closed loop: CP-2 of Table 3 (forgetting, valve bounds,
#: slope) and the paper's observer time constant (s).
CP2 = table3_settings("CP-2")
TAU_O = paper.constant("tau_o")
#: Phases a phase column may name.
_PHASES = {"runner", "filling", "packing", "holding"}


#: The committed example record: cycle 0 of Table 1's experiment on the reference press
#: (:func:`write_example`), with only what a real press records.
#:
#: :meta hide-value:
EXAMPLE = paths.DATA / "examples" / "table1_cycle.csv"
#: The columns of :data:`EXAMPLE`.
EXAMPLE_COLUMNS = ("t", "u", "p", "p_n", "phase")


def write_example(path=None, params=None):
    """Export the example record: cycle 0 (seed 0) of Table 1's experiment as a real press gives it.

    Parameters
    ----------
    path : path, optional
        Where to write (default ``data/examples/table1_cycle.csv`` below
        :func:`molding.utils.paths.user_data`, the checkout's own in a source checkout).
    params : MachineParams, optional
        The press (default the calibrated reference press).

    Returns
    -------
    pathlib.Path
        The file: :func:`~molding.experiments.openloop.dynamic_open_loop`'s record with only
        :data:`EXAMPLE_COLUMNS` (no true pressure, no fill).
    """
    path = paths.user_data("examples/table1_cycle.csv") if path is None else Path(path)
    dynamic_open_loop(seed=0, cycle=0, params=params).to_csv(path, columns=EXAMPLE_COLUMNS)
    return path


def read_record(path, columns=None, units=None, u_range=None, dt=DESIGN_DT):
    """Read a recorded cycle (CSV, as a press or a data logger exports it) into a
    :class:`~molding.press.machine.CycleRecord`.

    The format (byte-order mark, comment lines, delimiter, decimal comma), the units and the
    sampling are read as :mod:`molding.experiments.exports` describes; ``extra["read"]``
    reports what was read and what it became.

    Parameters
    ----------
    path : path
        The CSV file: a header row, then one row per sample.
    columns : dict, optional
        Header of each column where it differs from :data:`RECORD_COLUMNS`, e.g.
        ``{"t": "time_s", "p": "cavity_MPa"}``. The unit is the header's suffix after its last
        underscore unless ``units`` names it; ``phase`` has none.
    units : dict, optional
        Unit of each column whose header does not carry it (or carries another), e.g.
        ``{"p": "bar", "t": "ms"}``: time s or ms; pressures MPa, bar, kPa or psi; the valve
        opening percent, fraction, or a command signal's unit with ``u_range``.
    u_range : tuple of float, optional
        ``(value at 0 %, value at 100 %)`` of a valve command signal, e.g. ``(0, 10)`` for
        0-10 V: the opening column is then that signal, whatever its unit.
    dt : float, default 0.02
        The design's sampling interval (s; the paper's 20 ms). A record sampled faster is
        resampled to it; one sampled slower is refused.

    Returns
    -------
    CycleRecord
        In s, % and MPa, sampled every ``dt``. ``p_true``, ``p_h`` and ``fill`` are NaN (a real
        press has none); ``p_n`` is NaN without a nozzle column; without a phase column,
        ``phase`` comes from the pressure record by :func:`filling_window`
        (``extra["phase_source"]`` says which). ``extra["path"]`` is the file.

    Raises
    ------
    ValueError
        Naming the file, and the row and column where it applies: a missing column, a header
        without its unit, an unknown unit, a value that is not a number or not finite, time
        not increasing, a gap, timestamps off a uniform grid, a record slower than ``dt``, an
        opening outside 0-100 %, an unknown phase, or a filling window too short for the
        second-order model.
    """
    dt = v.positive("dt", dt)
    columns = {} if columns is None else dict(columns)
    units = {} if units is None else dict(units)
    accepted = {"columns": RECORD_COLUMNS, "units": _QUANTITIES}
    for option, given in (("columns", columns), ("units", units)):
        unknown = sorted(set(given) - set(accepted[option]))
        if unknown:
            raise ValueError(
                f"{option}: unknown name(s) {unknown}; accepted {sorted(accepted[option])}"
            )
    table = exports.read_table(path)
    path = table.path
    where = {}
    for name in _QUANTITIES:
        default, required = RECORD_COLUMNS[name]
        found = exports.locate(table, name, default, columns.get(name), units.get(name))
        if found is None and required:
            raise ValueError(f"{path}: missing column {columns.get(name, default)!r} ({name}); "
                             f"header {table.header}")  # fmt: skip
        if found is not None:
            where[name] = found
    phase_header = columns.get("phase", RECORD_COLUMNS["phase"][0])
    if phase_header in table.header:
        where["phase"] = (table.header.index(phase_header), phase_header, None)
    data = {name: [] for name in where}
    lines = []
    for line, row in table.rows:
        if not any(cell.strip() for cell in row):
            continue
        for name, (j, header, _) in where.items():
            if j >= len(row):
                raise ValueError(f"{path}, row {line}: missing value in column {header!r}")
            if name == "phase":
                cell = row[j].strip()
                if cell not in _PHASES:
                    raise ValueError(f"{path}, row {line}, column {header!r}: unknown phase "
                                     f"{cell!r}; accepted {sorted(_PHASES)}")  # fmt: skip
                data[name].append(cell)
            else:
                data[name].append(table.number(row[j], line, header))
        lines.append(line)
    n = len(lines)
    if n < 3:
        raise ValueError(f"{path}: {n} samples; a cycle needs many more")
    read = {"format": table.described(), "columns": {}}
    values = {}
    for name in _QUANTITIES:
        if name in where:
            j, header, unit = where[name]
            values[name], conv = exports.convert(name, unit, np.array(data[name]),
                                                 u_range if name == "u" else None,
                                                 f"{path}, column {header!r}")  # fmt: skip
            read["columns"][name] = {"header": header, **conv}
    u_header = where["u"][1]
    out = np.flatnonzero((values["u"] < 0) | (values["u"] > 100))
    if len(out):
        raise ValueError(f"{path}, row {lines[out[0]]}, column {u_header!r}: opening "
                         f"{values['u'][out[0]]:g} outside 0-100 %")  # fmt: skip
    t, dt_record, deviation = exports.on_grid(values["t"], lines, (path, where["t"][1]))
    sampling = {"record_dt_s": dt_record, "grid_deviation_max_s": deviation,
                "grid_tolerance_s": exports.GRID_TOLERANCE * dt_record, "design_dt_s": dt,
                "resampled": None}  # fmt: skip
    phase = np.array(data["phase"], dtype="<U8") if "phase" in data else None
    if dt_record > dt * (1 + 1e-9):
        raise ValueError(
            f"{path}: the record samples every {dt_record:g} s, slower than the design's {dt:g} s:"
            f" it cannot give a model at the faster interval; design at the record's own with "
            f"dt={dt_record:g} (--dt {dt_record:g})"
        )
    if dt_record < dt * (1 - 1e-9):
        smooth = {k: values[k] for k in ("p", "p_n") if k in values}
        held = {"u": values["u"], **({"phase": phase} if phase is not None else {})}
        smooth, held, sampling["resampled"] = exports.to_interval(dt_record, dt, smooth, held)
        values.update(smooth, u=held["u"])
        phase = held.get("phase")
        t = t[0] + dt * np.arange(len(values["u"]))
    read["sampling"] = sampling
    p = values["p"]
    n = len(p)
    nan = np.full(n, np.nan)
    if phase is not None:
        source = "column"
    else:
        i0, i1 = filling_window(t, p)
        phase = np.full(n, "runner", dtype="<U8")
        phase[i0:i1] = "filling"
        phase[i1:] = "packing"
        source = "pressure rule"
    record = CycleRecord(
        t=t, u=values["u"], p=p, p_true=nan, p_n=values.get("p_n", nan.copy()),
        p_h=nan.copy(), fill=nan.copy(), phase=phase, dt=dt, cycle=0, seed=-1,
        extra={"path": str(path), "phase_source": source, "read": read},
    )  # fmt: skip
    n_fill = int(record.mask("filling").sum())
    need = BURN_IN + 2 * max(sum(nab) for nab in ORDERS.values())
    if n_fill < need:
        raise ValueError(
            f"{path}: filling window of {n_fill} samples (phase from the {source}); the "
            f"second-order model needs at least {need}"
        )
    return record


def filling_window(t, p, onset=ONSET):
    """The filling window ``(i0, i1)`` of a pressure record without a phase column.

    The rule: the melt reaches the gate sensor at the first sample whose cavity pressure
    exceeds the record's first sample by ``onset`` MPa (:data:`ONSET`, ten times the noise of
    a typical transducer); switch-over is the first sample of the steep rise to the peak: the
    largest one-sample rise between the arrival and the peak of the 5-sample moving average,
    extended back over the samples just before it whose rise is at least half of it. Filling is
    ``i0 <= k < i1``.

    A real press knows its switch-over from the screw position; the pressure shows it only when
    the valve is open: under Table 1's square wave a cavity that fills while the valve is
    nearly shut packs a few samples later. ``tests/test_records.py`` measures the rule against
    the phase column of the press's own records (Tables 1 and 2).

    Parameters
    ----------
    t, p : array_like
        Time (s) and measured cavity pressure (MPa).
    onset : float
        Pressure rise marking the melt's arrival (MPa), > 0.

    Returns
    -------
    i0, i1 : int

    Raises
    ------
    ValueError
        When the pressure never rises by ``onset`` or peaks right after it.
    """
    t = v.finite_array("t", t, min_len=3)
    p = v.finite_array("p", p, min_len=3)
    v.same_length(t=t, p=p)
    onset = v.positive("onset", onset)
    above = np.flatnonzero(p > p[0] + onset)
    if not len(above):
        raise ValueError(
            f"p: the cavity pressure never rises {onset:g} MPa above its first sample "
            f"({p[0]:g} MPa): no filling in this record"
        )
    i0 = int(above[0])
    ipk = i0 + int(np.argmax(_smooth(p)[i0:]))
    rise = np.diff(p)  # rise[k - 1] = p[k] - p[k - 1]
    if ipk - i0 < 2:
        raise ValueError("p: the pressure peaks right after the melt arrives; no filling window")
    i1 = i0 + 2 + int(np.argmax(rise[i0 + 1 : ipk]))
    steep = rise[i1 - 1]
    while i1 - 1 > i0 + 1 and rise[i1 - 2] >= 0.5 * steep:
        i1 -= 1
    return i0, i1


def tau_p_interval(t, p, tau_p, level=0.95):
    """Confidence interval of eq (33)'s tau_p on one packing rise, by profile least squares.

    For each tau the model is linear in ``(p_ef, p_pp)``; the interval is the tau whose
    residual sum of squares stays below ``RSS_min (1 + F / (n - 3))`` (``F`` the ``level``
    quantile of Fisher's F(1, n - 3); Bates and Watts, *Nonlinear Regression Analysis*, 1988,
    sec. 6.1). An end that the data cannot bound within ``[1e-4 s, 100 x the window]`` is None.

    Parameters
    ----------
    t, p : array_like
        Time (s) and cavity pressure (MPa) of the rise (``t[0]`` its origin), n >= 5.
    tau_p : float
        The least-squares tau_p (s), e.g. from :func:`~molding.experiments.openloop.packing_fit`.
    level : float
        Confidence level in (0, 1).

    Returns
    -------
    lo, hi : float or None
        Seconds.
    """
    from scipy.optimize import brentq
    from scipy.stats import f as fisher

    t = v.finite_array("t", t, min_len=5)
    p = v.finite_array("p", p, min_len=5)
    v.same_length(t=t, p=p)
    tau_p = v.positive("tau_p", tau_p)
    level = v.in_range("level", level, 0.0, 1.0, low_open=True, high_open=True)
    t = t - t[0]
    n = len(t)

    def rss(log_tau):
        basis = np.column_stack(
            [np.exp(-t / math.exp(log_tau)), 1.0 - np.exp(-t / math.exp(log_tau))]
        )
        coef = exact.lstsq(basis, p)  # the same bits under any BLAS kernel
        return float(np.sum((p - exact.rowdot(basis, coef)) ** 2))

    x0 = math.log(tau_p)
    limit = rss(x0) * (1.0 + fisher.ppf(level, 1, n - 3) / (n - 3))
    ends = []
    for edge in (math.log(1e-4), math.log(100 * max(t[-1], 1e-6))):
        if rss(edge) <= limit:
            ends.append(None)
        else:
            ends.append(math.exp(brentq(lambda x: rss(x) - limit, min(x0, edge), max(x0, edge))))
    return ends[0], ends[1]


def model_closed_loop(
    a1, b1, t1, slope, duration, dt, p_of=0.0, forgetting=CP2["forgetting"], observer_pole=None,
    u_min=CP2["u_min"], u_max=CP2["u_max"],
):  # fmt: skip
    """The STR of the paper on the first-order model ``y(k) = -a1 y(k-1) + b1 u(k-1)``.

    The model is the plant (no noise), the STR starts from it (``theta0 = [a1, b1]``) and
    adapts with ``forgetting``; the set-point is the ramp of eq (32) from ``p_of`` with
    ``slope`` over ``duration`` seconds.

    Parameters
    ----------
    a1, b1 : float
        The identified model (eq 12), b1 in MPa per %.
    t1 : float
        Closed-loop pole in [0, 1) (eq 25).
    slope : float
        Set-point slope (MPa/s), > 0.
    duration, dt : float
        Seconds simulated and the sampling interval (s).
    p_of : float
        Pressure at the start (MPa).
    forgetting, observer_pole, u_min, u_max
        See :class:`~molding.algorithms.controllers.SelfTuningRegulator`.

    Returns
    -------
    dict
        ``t`` (s), ``r``, ``y`` (MPa), ``u`` (%), arrays; ``rms_error`` (MPa) of ``y - r``
        after the first sample and ``saturated`` (fraction of samples whose preliminary
        output lay outside the valve bounds).
    """
    slope = v.positive("slope", slope)
    dt = v.positive("dt", dt)
    n = max(int(round(v.positive("duration", duration) / dt)), 2)
    str_ = SelfTuningRegulator(forgetting, t1, u_min, u_max, theta0=[a1, b1], p0=LOOP.p0,
                               observer_pole=observer_pole)  # fmt: skip
    t = np.arange(n) * dt
    r = filling_setpoint(t, p_of, slope)
    y, u = np.empty(n), np.empty(n)
    sat = 0
    y_k, u_prev = float(p_of), 0.0
    for k in range(n):
        if k:
            y_k = -a1 * y[k - 1] + b1 * u_prev
        y[k] = y_k
        u[k] = u_prev = str_.step(r=float(r[k]), y=y_k)
        sat += not (u_min <= str_.v <= u_max)
    e = y[1:] - r[1:]
    return {"t": t, "r": r, "y": y, "u": u, "rms_error": float(np.sqrt(np.mean(e**2))),
            "saturated": sat / n}  # fmt: skip


#: The paper's forgetting factors of Table 4 (per 20 ms sample).
LAMBDAS = (0.75, 0.90, 0.95, 0.99)


def per_sample(value, dt):
    """A per-sample factor of the paper (a forgetting factor, a pole; per 20 ms) at ``dt`` s.

    ``value ** (dt / 0.02)``: the same memory or time constant in seconds.

    Parameters
    ----------
    value : float
        The paper's factor per 20 ms sample, in (0, 1].
    dt : float
        The design's sampling interval (s).

    Returns
    -------
    float

    Examples
    --------
    >>> round(per_sample(0.75, 0.01), 4), per_sample(0.7, 0.02)
    (0.866, 0.7)
    """
    return float(value) ** (float(dt) / DESIGN_DT)


def identify_record(
    record, lambdas=None, t1=None, forgetting=None,
    tau_o=TAU_O, slope=CP2["slope"], u_min=CP2["u_min"], u_max=CP2["u_max"],
):  # fmt: skip
    """What the paper reports for its press, on one recorded cycle.

    Parameters
    ----------
    record : CycleRecord
        From :func:`read_record` (or a record of the virtual press).
    lambdas : sequence of float, optional
        Forgetting factors of Table 4, per sample of the record (default the paper's
        :data:`LAMBDAS`, translated to the record's interval by :func:`per_sample`).
    t1 : float, optional
        The chosen closed-loop pole, per sample (default the paper's 0.7, translated).
    forgetting : float, optional
        The forgetting factor whose first-order fit the STR design uses, per sample (default
        CP-2's 0.75, translated); one of ``lambdas``.
    tau_o : float
        Observer time constant (s; default Table 3's 0.04 s).
    slope : float
        Set-point slope of the simulated closed loop (MPa/s; default CP-2's 3.1).
    u_min, u_max : float
        Valve bounds of that loop (%).

    Returns
    -------
    dict
        ``window`` (first and last filling sample, their times, the filling time t_f, where
        the phase came from), ``table4`` (rows of
        :func:`~molding.experiments.identification.identification_rows`: every reading of
        y_e), ``packing`` (p_ef, p_pp, tau_p of eq 33 and the pole exp(-dt/tau_p) of eq 25
        with beta = tau_p; the 95 % interval of tau_p (:func:`tau_p_interval`) and the pole
        range it implies; or the reason there is none), ``peak`` (smoothed cavity and nozzle
        peaks, MPa), ``design`` (the model used, g0 and h of eq 26, the observer form's
        polynomials; ``per_sample``: the paper's per-20-ms values beside the ones used at the
        record's interval), ``closed_loop`` (:func:`model_closed_loop` for the plain STR and
        the observer form; arrays under ``traces``), ``read`` (what :func:`read_record` read
        and converted; None for a record of the virtual press).
    """
    paper_values = {"dt_s": DESIGN_DT, "lambdas": list(LAMBDAS), "t1": LOOP.t1,
                    "forgetting": CP2["forgetting"]}  # fmt: skip
    translated = [k for k, x in (("lambdas", lambdas), ("t1", t1), ("forgetting", forgetting))
                  if x is None]  # fmt: skip
    if lambdas is None:
        lambdas = [per_sample(x, record.dt) for x in LAMBDAS]
    t1 = per_sample(LOOP.t1, record.dt) if t1 is None else t1
    forgetting = per_sample(CP2["forgetting"], record.dt) if forgetting is None else forgetting
    lambdas = tuple(float(x) for x in lambdas)
    if forgetting not in lambdas:
        raise ValueError(f"forgetting must be one of lambdas {lambdas}, got {forgetting}")
    slope = v.positive("slope", slope)
    tau_o = v.positive("tau_o", tau_o)
    sel = record.mask("filling")
    idx = np.flatnonzero(sel)
    i0, i1 = int(idx[0]), int(idx[-1])
    window = {
        "first_sample": i0, "last_sample": i1, "n_samples": int(sel.sum()),
        "t_start_s": float(record.t[i0]), "t_end_s": float(record.t[i1]),
        "filling_time_s": float(record.t[i1] - record.t[i0] + record.dt),
        "dt_s": float(record.dt), "phase_source": record.extra.get("phase_source", "press"),
    }  # fmt: skip
    rows, fits = identification_rows(record, lambdas)
    packing = {"p_ef_MPa": None, "p_pp_MPa": None, "tau_p_s": None, "t1": None,
               "tau_p_95_s": None, "t1_range": None, "reason": None}  # fmt: skip
    win = _packing_window(record) if phase_start(record, "packing") is not None else None
    if win is None:
        packing["reason"] = "the record has no packing phase"
    else:
        try:
            p_ef, p_pp, tau_p = packing_fit(record.t[win], record.p[win])
        except ValueError as exc:
            packing["reason"] = str(exc)
        else:
            lo, hi = tau_p_interval(record.t[win], record.p[win], tau_p)
            pole = [None if x is None else pole_from_time_constant(x, record.dt) for x in (lo, hi)]
            packing.update(p_ef_MPa=p_ef, p_pp_MPa=p_pp, tau_p_s=tau_p,
                           t1=pole_from_time_constant(tau_p, record.dt), tau_p_95_s=[lo, hi],
                           t1_range=pole)  # fmt: skip
    fit = fits[(1, forgetting)]
    a1, b1 = (float(x) for x in fit.theta)
    g0, h = pole_placement_first_order(a1, b1, t1)
    alpha_o = pole_from_time_constant(tau_o, record.dt)
    f, g, hh = rst_design(a1, b1, t1, observer_pole=alpha_o)
    design = {
        "forgetting": forgetting, "a1": a1, "b1_MPa_per_percent": b1, "t1": float(t1),
        "g0_percent_per_MPa": g0, "h_percent_per_MPa": h, "tau_o_s": tau_o,
        "alpha_o": alpha_o, "observer_F": [float(x) for x in f],
        "observer_G": [float(x) for x in g], "observer_H": [float(x) for x in hh],
        "per_sample": {"dt_s": float(record.dt), "lambdas": list(lambdas),
                       "paper": paper_values, "translated": translated},
    }  # fmt: skip
    p_of = float(record.p[i0])
    loops, traces = {}, {}
    for name, pole in (("plain", None), ("observer", alpha_o)):
        run = model_closed_loop(a1, b1, t1, slope, window["filling_time_s"], record.dt,
                                p_of=p_of, forgetting=forgetting, observer_pole=pole,
                                u_min=u_min, u_max=u_max)  # fmt: skip
        loops[name] = {"rms_error_MPa": run["rms_error"], "saturated": run["saturated"]}
        traces[name] = run
    peak = {"cavity_MPa": smoothed_peak(record.p),
            "nozzle_MPa": smoothed_peak(record.p_n) if np.isfinite(record.p_n).all() else None}  # fmt: skip
    return {
        "record": paths.shown(record.extra.get("path")),
        "window": window,
        "table4": rows,
        "packing": packing,
        "peak": peak,
        "design": design,
        "closed_loop": {
            "slope_MPa_per_s": slope,
            "u_min_percent": u_min,
            "u_max_percent": u_max,
            "p_of_MPa": p_of,
            **loops,
        },  # fmt: skip
        "traces": traces,
        "read": record.extra.get("read"),
    }
