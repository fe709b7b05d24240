"""Interactive exploration of one CP cycle (notebook 10).

:func:`explore_cycle` reruns one closed-loop cycle for a tuning and
:func:`build_explorer` wraps it in ipywidgets sliders that redraw a Fig 5-style
plot (:func:`show_cycle`). Headless runs (papermill) build the widgets unwired and
undisplayed and call :func:`show_cycle` once by hand.
"""

from __future__ import annotations

from molding.algorithms.controllers import pole_from_time_constant
from molding.experiments import CLOSED_LOOP_DURATION, closed_loop_cycle, default_theta0
from molding.reporting.plotting import plot_closed_loop

__all__ = ["DEFAULTS", "explore_cycle", "explore_figure", "show_cycle", "build_explorer"]

#: The paper's CP-2 tuning (Table 3, tau_o = 0.04 s).
DEFAULTS = {"forgetting": 0.75, "t1": 0.7, "tau_o": 0.04, "u_max": 90.0, "slope": 3.1, "seed": 0}

_THETA0 = {}


def explore_cycle(
    forgetting, t1, tau_o, u_max, slope, seed, cycle=0, u_min=0.5, duration=CLOSED_LOOP_DURATION
):
    """One closed-loop cycle of the explorer.

    Parameters
    ----------
    forgetting : float
        Forgetting factor.
    t1 : float
        Desired closed-loop pole.
    tau_o : float
        Observer time constant (s), 0 for the plain STR.
    u_max : float
        Upper valve bound (%).
    slope : float
        Ramp of the set-point (MPa/s).
    seed : int
        Press seed.
    cycle : int, default 0
        Cycle.
    u_min : float, default 0.5
        Lower valve bound (%).
    duration : float, default 5
        Seconds simulated.

    Returns
    -------
    ClosedLoopResult
        The cycle.
    """
    if seed not in _THETA0:
        _THETA0[seed] = default_theta0(seed)
    pole = None if tau_o == 0 else pole_from_time_constant(tau_o, 0.02)
    return closed_loop_cycle(
        forgetting, u_min, u_max, slope, t1=t1, observer_pole=pole, seed=seed, cycle=cycle,
        duration=duration, theta0=_THETA0[seed],
    )  # fmt: skip


def explore_figure(**tuning):
    """:func:`explore_cycle` and its Fig 5-style plot.

    Parameters
    ----------
    **tuning
        Keyword arguments of :func:`explore_cycle`.

    Returns
    -------
    tuple
        ``(figure, result)``.
    """
    res = explore_cycle(**tuning)
    title = ", ".join(f"{k} {val:g}" for k, val in tuning.items())
    return plot_closed_loop(res, title=title), res


def show_cycle(**tuning):
    """Draw one state in the current output: the Fig 5-style plot and a line of metrics.

    This is what every slider move of :func:`build_explorer` shows.

    Parameters
    ----------
    **tuning
        Keyword arguments of :func:`explore_cycle`.

    Returns
    -------
    ClosedLoopResult
        The cycle drawn.
    """
    import matplotlib.pyplot as plt
    from IPython.display import display

    fig, res = explore_figure(**tuning)
    display(fig)
    plt.close(fig)
    m = res.metrics
    print(
        f"rms {m['rms_error']:.3f} MPa, lag {m['lag']:.2f} s, saturated {m['saturated']:.2f},"
        f" u_tv {m['u_tv']:.1f} %/s, peak {m['peak']:.2f} MPa ({m['peak_error']:+.2f} vs eq 34)"
    )
    return res


def build_explorer(defaults=None, live=True):
    """Sliders for lambda, t1, tau_o, u_max, slope and seed above an output that redraws.

    Parameters
    ----------
    defaults : dict, optional
        Starting slider values; missing keys come from :data:`DEFAULTS`.
    live : bool, default True
        Wire the sliders to :func:`show_cycle` with ``ipywidgets.interactive_output``
        (which draws the starting state at once). ``live=False`` builds the same widgets
        unwired, for headless runs: when a kernel client such as nbclient (papermill)
        keeps an Output widget in sync it sends comm messages on the shell channel while
        it waits there for the cell's reply, and that race intermittently loses the reply
        and hangs the run (seen in about 1 run in 5 under CPU load).

    Returns
    -------
    ui : ipywidgets.VBox
        Display it in JupyterLab.
    show : callable
        :func:`show_cycle`, to draw one state by hand.
    """
    import ipywidgets as w

    d = dict(DEFAULTS, **(defaults or {}))
    controls = {
        "forgetting": w.FloatSlider(
            value=d["forgetting"], min=0.5, max=1.0, step=0.01, description="λ"
        ),
        "t1": w.FloatSlider(value=d["t1"], min=0.0, max=0.95, step=0.01, description="t1"),
        "tau_o": w.FloatSlider(value=d["tau_o"], min=0.0, max=0.2, step=0.01, description="τo (s)"),
        "u_max": w.FloatSlider(
            value=d["u_max"], min=5.0, max=100.0, step=1.0, description="u_max (%)"
        ),
        "slope": w.FloatSlider(
            value=d["slope"], min=0.5, max=8.0, step=0.1, description="slope (MPa/s)"
        ),
        "seed": w.IntSlider(value=d["seed"], min=0, max=20, description="seed"),
    }
    for c in controls.values():
        c.style.description_width = "initial"  # room for "slope (MPa/s)"
    out = w.interactive_output(show_cycle, controls) if live else w.Output()
    sliders = list(controls.values())
    return w.VBox([w.HBox(sliders[:3]), w.HBox(sliders[3:]), out]), show_cycle
