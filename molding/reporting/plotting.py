"""Plotting and result-writing helpers for the notebooks (deterministic output).

Figures are saved as PNG and SVG with a fixed SVG hash salt and no date
metadata, and tables as CSV/JSON written atomically with rounded numbers,
so that a rerun of ``make reproduce`` is bit-identical.
"""

from __future__ import annotations

import math
import os

import matplotlib

if not os.environ.get("DISPLAY") and "MPLBACKEND" not in os.environ:
    matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker as mticker  # noqa: E402
import numpy as np  # noqa: E402

from molding.utils import paths

matplotlib.rcParams.update(
    {
        "svg.hashsalt": "molding",
        "figure.dpi": 100,
        "savefig.dpi": 100,
        "figure.figsize": (7.0, 4.2),
        "axes.grid": True,
        "grid.alpha": 0.3,
    }
)

__all__ = [
    "save_figure",
    "write_json",
    "csv_text",
    "write_csv",
    "write_text",
    "plot_open_loop",
    "plot_theta_history",
    "plot_prediction_errors",
    "plot_eq35_readings",
    "plot_static",
    "plot_peak_slope",
    "plot_closed_loop",
    "plot_identified",
    "plot_step_and_pz",
    "plot_fault_runs",
    "plot_supervised_runs",
    "plot_safeguard_traces",
    "plot_maps",
    "plot_compare",
    "plot_distributions",
    "plot_traces",
    "plot_verdict_robustness",
    "plot_benchmark",
    "plot_learning_curves",
]


def save_figure(fig, name):
    """Save ``figures/<name>.png`` and ``.svg`` deterministically (fixed SVG hash salt, no dates).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    name : str
        File stem below :func:`molding.utils.paths.figures`.

    Returns
    -------
    pathlib.Path
        The PNG file.
    """
    png = paths.figures(f"{name}.png")
    fig.savefig(png, metadata={"Software": None})
    fig.savefig(paths.figures(f"{name}.svg"), metadata={"Date": None, "Creator": None})
    return png


def write_json(name, obj, digits=6):
    """Write ``results/<name>`` as sorted JSON (atomically).

    Parameters
    ----------
    name : str
        File name below :func:`molding.utils.paths.results`.
    obj : object
        JSON-serialisable data (numpy scalars and arrays included).
    digits : int, default 6
        Significant digits of every float.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    return paths.atomic_write_text(paths.results(name), paths.json_text(obj, digits))


def csv_text(columns, digits=6):
    """CSV text of columns; put the units in the headers.

    Parameters
    ----------
    columns : dict
        ``{header: sequence}``, every sequence of the same length.
    digits : int, default 6
        Significant digits of every float; non-finite floats are written empty.

    Returns
    -------
    str
        The CSV text, a header row then one row per index.
    """
    keys = list(columns)
    n = len(columns[keys[0]])
    lines = [",".join(keys)]
    for i in range(n):
        cells = []
        for k in keys:
            x = columns[k][i]
            if isinstance(x, (float, np.floating)):
                cells.append("" if not math.isfinite(x) else f"{float(x):.{digits}g}")
            else:
                s = str(x)
                cells.append(f'"{s}"' if ("," in s or '"' in s) else s)
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"


def write_csv(name, columns, digits=6):
    """Write ``results/<name>`` from columns (:func:`csv_text`, atomically).

    Parameters
    ----------
    name : str
        File name below :func:`molding.utils.paths.results`.
    columns : dict
        ``{header (with unit): sequence}``.
    digits : int, default 6
        Significant digits of every float.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    return paths.atomic_write_text(paths.results(name), csv_text(columns, digits))


def write_text(name, text):
    """Write ``results/<name>`` (Markdown and other text), atomically.

    Parameters
    ----------
    name : str
        File name below :func:`molding.utils.paths.results`.
    text : str
        The content.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    return paths.atomic_write_text(paths.results(name), text)


# -- figures --------------------------------------------------------------------------------------


def plot_open_loop(record, window=None, title=None):
    """Fig 3 style: cavity pressure (and nozzle) with the valve opening below.

    Parameters
    ----------
    record : CycleRecord
        An open-loop cycle (:func:`molding.press.machine.run_cycle`).
    window : slice or numpy.ndarray of bool, optional
        The samples shown (default all).
    title : str, optional
        Title of the first panel.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (save it with :func:`save_figure`).
    """
    sel = slice(None) if window is None else window
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    ax1.plot(record.t[sel], record.p[sel], label="cavity p (measured)")
    ax1.plot(record.t[sel], record.p_n[sel], lw=0.8, alpha=0.7, label="nozzle p_n")
    ax1.set_ylabel("pressure (MPa)")
    ax1.legend(loc="upper left")
    ax2.step(record.t[sel], record.u[sel], where="pre", color="k", lw=0.8)
    ax2.set_ylabel("valve opening u (%)")
    ax2.set_xlabel("time since injection start (s)")
    if title:
        ax1.set_title(title)
    fig.tight_layout()
    return fig


def plot_theta_history(t, fits, labels, names=None, title=None):
    """Parameter trajectories of several :class:`~molding.algorithms.estimation.ArxFit`.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times (s) of the record; each fit is drawn against its last ``n_samples``.
    fits : sequence of ArxFit
        Fits with the same number of parameters.
    labels : sequence of str
        One legend label per fit.
    names : sequence of str, optional
        Axis label per parameter (default ``theta[i]``).
    title : str, optional
        Title of the first panel.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (save it with :func:`save_figure`).
    """
    n = fits[0].n_params
    names = names or [f"theta[{i}]" for i in range(n)]
    fig, axes = plt.subplots(n, 1, sharex=True, figsize=(7, 1.6 * n + 1))
    axes = np.atleast_1d(axes)
    for fit, lab in zip(fits, labels, strict=True):
        for i, ax in enumerate(axes):
            ax.plot(t[-fit.n_samples :], fit.theta_history[:, i], label=lab)
            ax.set_ylabel(names[i])
    axes[0].legend(ncol=len(fits), fontsize=8)
    axes[-1].set_xlabel("time (s)")
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    return fig


def plot_prediction_errors(t, fits, labels, burn_in=0, title=None):
    """Per-sample a-priori errors ``e(k)^2 / 2`` of several fits (log scale), the terms whose
    mean is V_N of eq (35); a shaded band marks the burn-in.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times (s) of the record.
    fits : sequence of ArxFit
        The fits.
    labels : sequence of str
        One legend label per fit.
    burn_in : int, default 0
        Samples shaded as the burn-in.
    title : str, optional
        Title of the first panel.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (save it with :func:`save_figure`).
    """
    fig, ax = plt.subplots(figsize=(7, 3.2))
    for fit, lab in zip(fits, labels, strict=True):
        tk = t[-fit.n_samples :]
        ax.semilogy(tk, np.maximum(0.5 * fit.prediction_errors**2, 1e-8), lw=1, label=lab)
    if burn_in:
        tk = t[-fits[0].n_samples :]
        ax.axvspan(tk[0], tk[min(burn_in, len(tk) - 1)], color="0.85", label=f"burn-in ({burn_in})")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("e(k)²/2 (MPa²)")
    ax.legend(ncol=3, fontsize=8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig


def plot_eq35_readings(summary, paper_vn=None, names=None):
    """V_N of eq (35) per Table 4 row under each reading of y_e: first and second order
    against lambda, one panel per reading (log scale).

    Parameters
    ----------
    summary : dict
        ``results/identification.json``
        (:func:`molding.studies.summaries.identification_summary`): per reading its
        ``vn_MPa2`` (first order by lambda, then second order) and ``lambdas``.
    paper_vn : sequence of float, optional
        Table 4's printed V_N in the same order (MPa^2), drawn in each panel.
    names : dict, optional
        ``{reading: panel title}`` (default the readings of
        :data:`molding.experiments.READINGS` by their key).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (save it with :func:`save_figure`).
    """
    names = names or {r: r for r in ("apriori", "aposteriori", "final_estimate", "simulation")}
    lam = np.asarray(summary["lambdas"], float)
    n = len(lam)
    fig, axes = plt.subplots(1, len(names), figsize=(10, 3.2), sharey=True)
    for ax, (key, title) in zip(np.atleast_1d(axes), names.items(), strict=True):
        vn = np.asarray(summary[key]["vn_MPa2"], float)
        ax.semilogy(lam, vn[:n], "o-", label="first order")
        ax.semilogy(lam, vn[n:], "s-", label="second order")
        if paper_vn is not None:
            p = np.asarray(paper_vn, float)
            ax.semilogy(lam, p[:n], "o:", color="0.5", label="paper, first")
            ax.semilogy(lam, p[n:], "s:", color="0.7", label="paper, second")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("λ")
    np.atleast_1d(axes)[0].set_ylabel("V_N (MPa²)")
    np.atleast_1d(axes)[0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot_static(result, openings=None):
    """Fig 4 style: nozzle and cavity pressure traces, first cycle of each opening.

    Parameters
    ----------
    result : StaticResult
        The static experiment (:func:`molding.experiments.openloop.static_open_loop`).
    openings : collection of float, optional
        The openings (%) drawn (default every one).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (save it with :func:`save_figure`).
    """
    fig, ax = plt.subplots(figsize=(7, 4.5))
    shown = set()
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for rec, u in zip(result.records, result.opening, strict=True):
        if u in shown or (openings is not None and u not in openings):
            continue
        c = colors[len(shown) % len(colors)]
        shown.add(u)
        ax.plot(rec.t, rec.p_n, color=c, lw=0.8, ls="--")
        ax.plot(rec.t, rec.p, color=c, lw=1.2, label=f"u = {u:g} %")
    ax.set_xlim(0, 4)
    ax.set_xlabel("time since injection start (s)")
    ax.set_ylabel("pressure (MPa)")
    ax.set_title("nozzle (dashed) and cavity (solid) pressure")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_peak_slope(slope, peak, fit, paper=(18.95, 0.6)):
    """Eq 34: peak pressure against filling slope, our fit and the paper's line.

    Parameters
    ----------
    slope : numpy.ndarray
        Filling slope per cycle (MPa/s).
    peak : numpy.ndarray
        Peak cavity pressure per cycle (MPa).
    fit : PeakSlopeFit
        Our fit (``intercept``, ``coefficient``).
    paper : tuple of float, default (18.95, 0.6)
        The paper's intercept (MPa) and coefficient (s) of eq 34.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (save it with :func:`save_figure`).
    """
    fig, ax = plt.subplots()
    ax.plot(slope, peak, "o", ms=4, label="virtual press, one cycle each")
    s = np.linspace(0, np.nanmax(slope) * 1.05, 50)
    ax.plot(
        s,
        fit.intercept + fit.coefficient * s,
        label=(f"fit: {fit.intercept:.2f} + {fit.coefficient:.3f} slope (R² {fit.r2:.2f})"),
    )
    ax.plot(s, paper[0] + paper[1] * s, "k--", label=f"paper eq 34: {paper[0]} + {paper[1]} slope")
    ax.set_xlabel("filling slope (MPa/s)")
    ax.set_ylabel("peak cavity pressure (MPa)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_closed_loop(result, title=None, packing=True):
    """Figs 5-8 style: (a) cavity pressure and set-point, (b) valve opening.

    Parameters
    ----------
    result : ClosedLoopResult
        A closed-loop cycle (:func:`molding.experiments.closedloop.closed_loop_cycle`).
    title : str, optional
        Title of the first panel.
    packing : bool, default True
        Draw the packing and holding phases too (else the filling only).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (save it with :func:`save_figure`).
    """
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5.5))
    sel = np.isin(result.phase, ("filling", "packing", "holding") if packing else ("filling",))
    t = result.t[sel]
    ax1.plot(t, result.y[sel], label="cavity pressure (measured)")
    act = sel & result.active
    ax1.plot(result.t[act], result.r[act], "k--", label="set-point")
    ax1.set_ylabel("pressure (MPa)")
    ax1.legend(loc="upper left", fontsize=8)
    ax1.set_title("(a)" if title is None else f"{title} (a)", loc="left", fontsize=10)
    ax2.step(t, result.u[sel], where="post", color="C2")
    s = result.settings
    for b in (s["u_min"], s["u_max"]):
        ax2.axhline(b, color="r", lw=0.7, ls=":")
    ax2.set_ylabel("valve opening u (%)")
    ax2.set_xlabel("time since injection start (s)")
    ax2.set_title("(b)", loc="left", fontsize=10)
    fig.tight_layout()
    return fig


def plot_identified(record, report):
    """A recorded cycle and its answers (:func:`molding.experiments.records.identify_record`).

    Panels: (a) the cavity (and nozzle) pressure with the filling window, (b) the STR's closed
    loop on the identified model, plain and with the observer, against the set-point ramp,
    (c) their valve openings.

    Parameters
    ----------
    record : CycleRecord
        The recorded cycle (:func:`molding.experiments.records.read_record`).
    report : dict
        Its answers, as :func:`molding.experiments.records.identify_record` returns them.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (save it with :func:`save_figure`).
    """
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(7, 7.5))
    w = report["window"]
    ax1.plot(record.t, record.p, label="cavity p (measured)")
    if np.isfinite(record.p_n).all():
        ax1.plot(record.t, record.p_n, lw=0.8, alpha=0.7, label="nozzle p_n")
    ax1.axvspan(w["t_start_s"], w["t_end_s"], color="C1", alpha=0.15,
                label=f"filling window ({w['phase_source']})")  # fmt: skip
    ax1.set_xlabel("time (s)")
    ax1.set_ylabel("pressure (MPa)")
    ax1.legend(loc="upper right", fontsize=8)
    ax1.set_title("(a) the record", loc="left", fontsize=10)
    tr = report["traces"]
    ax2.plot(tr["plain"]["t"], tr["plain"]["r"], "k--", label="set-point (eq 32)")
    for name, style in (("plain", "C0"), ("observer", "C3")):
        ax2.plot(tr[name]["t"], tr[name]["y"], color=style, label=f"{name} STR")
        ax3.step(tr[name]["t"], tr[name]["u"], where="post", color=style, label=f"{name} STR")
    d = report["design"]
    ax2.set_ylabel("pressure (MPa)")
    ax2.legend(loc="upper left", fontsize=8)
    ax2.set_title(f"(b) STR on the identified model (lambda = {d['forgetting']:g}, "
                  f"t1 = {d['t1']:g})", loc="left", fontsize=10)  # fmt: skip
    ax3.set_xlabel("time since the start of filling (s)")
    ax3.set_ylabel("valve opening (%)")
    ax3.set_title("(c) valve", loc="left", fontsize=10)
    fig.tight_layout()
    return fig


def plot_step_and_pz(systems, labels, t_end=1.0):
    """Step responses and pole-zero maps of discrete systems (python-control).

    Parameters
    ----------
    systems : sequence of control.TransferFunction
        Discrete-time systems (``dt`` set).
    labels : sequence of str
        One legend label per system.
    t_end : float, default 1.0
        Length of the step responses (s).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (save it with :func:`save_figure`).
    """
    from scipy import signal

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.8))
    lo, hi, top = -1.0, 1.0, 1.0  # the unit circle's box, widened to every marker
    for sys, lab in zip(systems, labels, strict=True):
        n = int(round(t_end / sys.dt)) + 1
        # the difference equation run by lfilter (no BLAS: the same bits on every machine)
        num, den = np.ravel(sys.num[0][0]), np.ravel(sys.den[0][0])
        num = np.concatenate([np.zeros(len(den) - len(num)), num])  # in powers of z^-1
        ax1.step(
            np.arange(n) * sys.dt, signal.lfilter(num, den, np.ones(n)), where="post", label=lab
        )
        # poles and zeros come from an eigen-decomposition, whose last bits follow the BLAS
        # kernel: they reach the axis limits only snapped to quarter units (below), so that
        # the axes' box (and the SVG clip-path id hashed from it) does not follow them
        p, z = sys.poles(), sys.zeros()
        ax2.plot(np.real(p), np.imag(p), "x", ms=8, label=f"{lab} poles")
        if len(z):
            ax2.plot(np.real(z), np.imag(z), "o", mfc="none", ms=8, label=f"{lab} zeros")
        pz = np.r_[p, z]
        lo, hi = min(lo, *np.real(pz)), max(hi, *np.real(pz))
        top = max(top, *np.abs(np.imag(pz)))
    th = np.linspace(0, 2 * np.pi, 200)
    ax2.plot(np.cos(th), np.sin(th), "k:", lw=0.7)

    def snap(x, up):  # the next quarter unit beyond a margin of 0.1
        return 0.25 * (math.ceil(4.0 * (x + 0.1)) if up else math.floor(4.0 * (x - 0.1)))

    top = snap(top, True)
    ax2.set(xlim=(snap(lo, False), snap(hi, True)), ylim=(-top, top), aspect="equal")
    ax2.set_xlabel("Re z")
    ax2.set_ylabel("Im z")
    ax1.set_xlabel("time (s)")
    ax1.set_ylabel("p (MPa) per % step")
    ax1.legend(fontsize=8)
    ax2.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _run_grid(n):
    """Figure with pressure (top) and valve (bottom) panels for ``n`` runs."""
    fig, axes = plt.subplots(2, n, sharex=True, sharey="row", figsize=(2.6 * n + 1, 4.8))
    return fig, np.asarray(axes).reshape(2, n)


def _finish_run_grid(fig, axes):
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    axes[0, 0].set_ylabel("pressure (MPa)")
    axes[1, 0].set_ylabel("valve opening u (%)")
    axes[0, 0].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return fig


def plot_fault_runs(runs, reference=None, spans=None):
    """True cavity pressure, set-point and valve opening of fault runs, one column each.

    Parameters
    ----------
    runs : dict
        ``{name: result}`` of :func:`molding.studies.reliability.fault_cycle`.
    reference : ClosedLoopResult, optional
        The fault-free run, drawn thin in every panel.
    spans : dict, optional
        ``{name: (start, stop)}`` of each fault (s), shaded.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (save it with :func:`save_figure`).
    """
    fig, axes = _run_grid(len(runs))
    for j, (name, run) in enumerate(runs.items()):
        ax1, ax2 = axes[:, j]
        act = run["active"]
        if reference is not None:
            ax1.plot(reference["t"], reference["true_p"], color="0.6", lw=0.8, label="fault-free p")
            ax2.step(reference["t"], reference["u"], where="post", color="0.6", lw=0.8)
        ax1.plot(run["t"], run["true_p"], color="C0", label="true cavity p")
        ax1.plot(run["t"][act], run["r"][act], "k--", lw=0.8, label="set-point")
        ax2.step(run["t"], run["u"], where="post", color="C2")
        for ax in (ax1, ax2):
            if spans and name in spans:
                ax.axvspan(*spans[name], color="r", alpha=0.12)
        ax1.set_title(name, fontsize=9)
    return _finish_run_grid(fig, axes)


def plot_supervised_runs(runs, spans=None, xlim=None):
    """Unsupervised against supervised fault runs, one column per scenario.

    The supervised run's alarms are shaded orange, from onset to clearing.

    Parameters
    ----------
    runs : dict
        ``{name: (unsupervised, supervised)}`` results of
        :func:`molding.studies.reliability.fault_cycle` (the supervised one with its
        ``alarms``).
    spans : dict, optional
        ``{name: (start, stop)}`` of each fault (s), shaded red.
    xlim : tuple of float, optional
        The time window shown (s), default the whole run.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (save it with :func:`save_figure`).
    """
    fig, axes = _run_grid(len(runs))
    for j, (name, (plain, sup)) in enumerate(runs.items()):
        ax1, ax2 = axes[:, j]
        act = sup["active"]
        ax1.plot(plain["t"], plain["true_p"], color="C0", lw=0.9, label="true p, unsupervised")
        ax1.plot(sup["t"], sup["true_p"], color="C1", lw=0.9, label="true p, supervised")
        ax1.plot(sup["t"][act], sup["r"][act], "k--", lw=0.8, label="set-point")
        ax2.step(plain["t"], plain["u"], where="post", color="C0", lw=0.9)
        ax2.step(sup["t"], sup["u"], where="post", color="C1", lw=0.9)
        end = float(sup["t"][-1])
        for ax in (ax1, ax2):
            if spans and name in spans:
                ax.axvspan(*spans[name], color="r", alpha=0.10)
            for a in sup["alarms"]:
                stop = a["cleared"] if math.isfinite(a["cleared"]) else end
                ax.axvspan(a["t"], max(stop, a["t"] + 0.01), color="orange", alpha=0.25)
        if xlim is not None:
            ax1.set_xlim(*xlim)
        ax1.set_title(name, fontsize=9)
    return _finish_run_grid(fig, axes)


def plot_safeguard_traces(traces, key, ylabel, log=False, title=None):
    """One line per safeguard of an estimator quantity against the sample index.

    Parameters
    ----------
    traces : dict
        ``{name: {key: array}}``, one entry per safeguard.
    key : str
        The quantity drawn (a key of every trace).
    ylabel : str
        Its axis label, with unit.
    log : bool, default False
        Logarithmic y axis.
    title : str, optional
        Title of the first panel.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (save it with :func:`save_figure`).
    """
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for name, tr in traces.items():
        ax.plot(tr[key], lw=1.0, label=name)
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("sample k")
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def plot_maps(x, y, maps, xlabel, ylabel, mark=None, region=None, title=None):
    """Heat maps over a grid, one panel per metric.

    Parameters
    ----------
    x, y : numpy.ndarray
        Grid values of the columns and rows.
    maps : dict
        ``{label: 2-D array of shape (len(y), len(x))}``.
    xlabel, ylabel : str
        Axis labels, with units.
    mark : tuple of float, optional
        ``(x0, y0)`` drawn as a star (the paper's choice).
    region : numpy.ndarray of bool, optional
        Cells outlined (the recommended region), same shape as the maps.
    title : str, optional
        Title of the first panel.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (save it with :func:`save_figure`).
    """
    n = len(maps)
    # two maps per row, 7.2 in wide: at the 100 dpi of the notebook display the figure fits a
    # JupyterLab column unscaled, so 9 pt text stays about 12 px high
    ncols = min(n, 2)
    nrows = math.ceil(n / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(7.2, 3.0 * nrows + 0.4), squeeze=False)
    axes = axes.ravel()
    for ax in axes[n:]:
        ax.set_visible(False)
    xi, yi = np.arange(len(x)), np.arange(len(y))
    for ax, (label, z) in zip(axes[:n], maps.items(), strict=True):
        im = ax.imshow(np.asarray(z, float), origin="lower", aspect="auto", cmap="viridis")
        cb = fig.colorbar(im, ax=ax, shrink=0.9)
        cb.ax.tick_params(labelsize=9)
        ax.set_xticks(xi, [f"{v:g}" for v in x], fontsize=9, rotation=90)
        ax.set_yticks(yi, [f"{v:g}" for v in y], fontsize=9)
        ax.set_xlabel(xlabel, fontsize=9)
        ax.set_ylabel(ylabel, fontsize=9)
        ax.set_title(label, fontsize=10)
        ax.grid(False)
        if region is not None:
            for j, i in zip(*np.nonzero(region), strict=True):
                ax.add_patch(plt.Rectangle((i - 0.5, j - 0.5), 1, 1, fill=False, ec="w", lw=1.2))
        if mark is not None and mark[0] in list(x) and mark[1] in list(y):
            ax.plot(list(x).index(mark[0]), list(y).index(mark[1]), "r*", ms=11, mec="k")
    if title:
        fig.suptitle(title, fontsize=10, wrap=True)
    fig.tight_layout()
    return fig


def plot_compare(results, title=None, t_max=None):
    """Several closed-loop runs overlaid: measured pressure (set-point dashed) and opening.

    Parameters
    ----------
    results : dict
        ``{label: ClosedLoopResult}``.
    title : str, optional
        Title of the first panel.
    t_max : float, optional
        Last time drawn (s), default the whole runs.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (save it with :func:`save_figure`).
    """
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5.2))
    for i, (label, res) in enumerate(results.items()):
        c = f"C{i}"
        sel = slice(None) if t_max is None else res.t <= t_max
        ax1.plot(res.t[sel], res.y[sel], color=c, lw=1.0, label=label)
        act = res.active & (res.t <= (t_max if t_max is not None else np.inf))
        ax1.plot(res.t[act], res.r[act], color=c, ls="--", lw=0.8)
        ax2.step(res.t[sel], res.u[sel], where="post", color=c, lw=1.0)
    ax1.set_ylabel("pressure (MPa)")
    ax1.legend(fontsize=7, loc="upper left")
    ax2.set_ylabel("valve opening u (%)")
    ax2.set_xlabel("time since injection start (s)")
    if title:
        ax1.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def plot_distributions(groups, xlabel, title=None, bins=40):
    """Overlaid histograms of several groups of values (NaN dropped).

    Parameters
    ----------
    groups : dict
        ``{label: values}``.
    xlabel : str
        Axis label, with unit.
    title : str, optional
        Title of the first panel.
    bins : int, default 40
        Histogram bins over the pooled range.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (save it with :func:`save_figure`).
    """
    fig, ax = plt.subplots(figsize=(7, 3.6))
    finite = [np.asarray(v, float)[np.isfinite(v)] for v in groups.values()]
    allv = np.concatenate(finite)
    edges = np.linspace(np.min(allv), np.max(allv), bins + 1)
    for label, vals in zip(groups, finite, strict=True):
        ax.hist(
            vals,
            bins=edges,
            histtype="step",
            lw=1.3,
            label=f"{label} (sd {np.std(vals, ddof=1):.3g})",
        )
    ax.set_xlabel(xlabel)
    ax.set_ylabel("cycles")
    ax.legend(fontsize=7)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def plot_traces(t, runs, r=None, u_max=None, title=None):
    """Pressure and opening of simulated runs against time.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times (s).
    runs : dict
        ``{label: {"y": pressure (MPa), "u": opening (%)}}``.
    r : numpy.ndarray, optional
        The set-point (MPa), drawn dashed.
    u_max : float, optional
        Upper valve bound (%), drawn dotted.
    title : str, optional
        Title of the first panel.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (save it with :func:`save_figure`).
    """
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    for label, run in runs.items():
        ax1.plot(t, run["y"], label=label)
        ax2.step(t, run["u"], where="post")
    if r is not None:
        ax1.plot(t, r, "k--", lw=0.8, label="set-point")
    if u_max is not None:
        ax2.axhline(u_max, color="r", ls=":", lw=0.8)
    ax1.set_ylabel("pressure (MPa)")
    ax2.set_ylabel("valve opening u (%)")
    ax2.set_xlabel("time (s)")
    ax1.legend(fontsize=7)
    if title:
        ax1.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


#: Marker colour of each verdict.
VERDICT_COLOURS = {
    "reproduced": "tab:green",
    "partially": "tab:orange",
    "not reproduced": "tab:red",
}


def plot_verdict_robustness(table, lines, reference="reference"):
    """Each claim's quantity across the presses of the ensemble (one panel per claim).

    Points are coloured by verdict, the reference press is ringed, the dashed lines are the
    verdict threshold or band and the black diamond the paper's value (where it prints one).

    Parameters
    ----------
    table : dict
        The columns of :func:`molding.ensemble.verdict_table`.
    lines : dict
        ``{claim: threshold or (low, high)}`` (``CLAIM_QUANTITIES``).
    reference : str, default "reference"
        The name of the reference press in ``table``.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (save it with :func:`save_figure`).
    """
    claims_ = list(dict.fromkeys(table["claim"]))
    ncol = 4
    nrow = -(-len(claims_) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(10.0, 2.3 * nrow))
    axes = np.atleast_1d(axes).ravel()
    for ax, cid in zip(axes, claims_, strict=False):
        idx = [i for i, c in enumerate(table["claim"]) if c == cid]
        for j, i in enumerate(idx):
            x = table["value"][i]
            ax.scatter([x], [j], color=VERDICT_COLOURS[table["verdict"][i]], s=22, zorder=3)
            if table["press"][i] == reference:
                ax.scatter([x], [j], facecolors="none", edgecolors="k", s=70, zorder=4)
        for x in lines[cid]:
            ax.axvline(x, color="0.3", ls="--", lw=1)
        paper_v = table["paper_value"][idx[0]]
        if math.isfinite(paper_v):
            ax.scatter([paper_v], [-1], marker="D", color="k", s=25, zorder=3)
        ax.set_title(cid, fontsize=9, loc="left")
        ax.set_ylim(-1.5, len(idx) - 0.5)
        ax.set_yticks([])
        ax.tick_params(labelsize=7)
    for ax in axes[len(claims_) :]:
        ax.axis("off")
    handles = [plt.Line2D([], [], ls="", marker="o", color=c, label=v)
               for v, c in VERDICT_COLOURS.items()]  # fmt: skip
    handles += [plt.Line2D([], [], ls="", marker="D", color="k", label="the paper's value"),
                plt.Line2D([], [], ls="--", color="0.3", label="verdict threshold"),
                plt.Line2D([], [], ls="", marker="o", mfc="none", mec="k", label="reference press")]  # fmt: skip
    axes[-1].legend(handles=handles, loc="center", fontsize=8, frameon=False)
    fig.tight_layout()
    return fig


def plot_benchmark(points, title=None):
    """Every entry's mean RMS error against its mean abs peak error, per task, fault-free
    (filled) and averaged over the fault scenarios (open), both axes logarithmic.

    Parameters
    ----------
    points : dict
        ``{task: {entry: (rms fault-free, peak fault-free, rms faults, peak faults)}}`` (MPa).
    title : str, optional
        Title of the figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (save it with :func:`save_figure`).
    """
    tasks = list(points)
    fig, axes = plt.subplots(1, len(tasks), figsize=(3.6 * len(tasks) + 2.6, 3.8), squeeze=False)
    entries = list(points[tasks[0]])
    markers = "osD^v<>pPX*h"
    for ax, task in zip(axes[0], tasks, strict=True):
        for i, e in enumerate(entries):
            rms, peak, rms_f, peak_f = points[task][e]
            colour = f"C{i % 10}"
            m = markers[i % len(markers)]
            ax.plot(rms, peak, m, color=colour, label=e if task == tasks[0] else None)
            ax.plot(rms_f, peak_f, m, mfc="none", color=colour)
            ax.plot([rms, rms_f], [peak, peak_f], "-", color=colour, lw=0.6, alpha=0.6)
        for axis, scale in ((ax.xaxis, ax.set_xscale), (ax.yaxis, ax.set_yscale)):
            scale("log")
            axis.set_major_locator(mticker.LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(mticker.FuncFormatter(lambda x, _: f"{x:g}"))
            axis.set_minor_formatter(mticker.NullFormatter())
        ax.set_xlabel("RMS tracking error (MPa)")
        ax.set_title(task, fontsize=10)
    axes[0][0].set_ylabel("abs peak error (MPa)")
    fig.legend(loc="center right", fontsize=7, title="filled: fault-free\nopen: faults (mean)",
               title_fontsize=7)  # fmt: skip
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1 - 2.2 / (3.6 * len(tasks) + 2.6), 1))
    return fig


def plot_learning_curves(ilc, policy, title=None):
    """The ILC's RMS error per cycle (beside its feedback alone) and the learned policy's per
    generation.

    Parameters
    ----------
    ilc : dict
        ``{task: {label: RMS per cycle}}`` (MPa).
    policy : list of dict
        Per generation: ``mean_rms_MPa`` (the search's mean) and ``best_rms_MPa``.
    title : str, optional
        Title of the figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (save it with :func:`save_figure`).
    """
    fig, (a, b) = plt.subplots(1, 2, figsize=(9.5, 3.6))
    for i, (task, curves) in enumerate(ilc.items()):
        for style, (label, values) in zip(("-", ":"), curves.items(), strict=False):
            a.plot(np.arange(len(values)), values, style, color=f"C{i}", label=f"{task}: {label}")
    a.set_xlabel("cycle of a press")
    a.set_ylabel("RMS error, mean over presses (MPa)")
    a.set_title("ILC, fault-free evaluation cycles", fontsize=10)
    a.legend(fontsize=6)
    g = [row["generation"] for row in policy]
    b.plot(g, [row["mean_rms_MPa"] for row in policy], label="the search's mean")
    b.plot(g, [row["best_rms_MPa"] for row in policy], lw=0.8, label="best candidate")
    b.set_xlabel("generation")
    b.set_ylabel("RMS error on tuning cycles (MPa)")
    b.set_title("learned linear policy (cross-entropy search)", fontsize=10)
    b.legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig
