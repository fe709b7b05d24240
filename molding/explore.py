"""Interactive exploration of one CP cycle (notebook 10).

:func:`explore_cycle` reruns one closed-loop cycle for a tuning and
:func:`build_explorer` wraps it in ipywidgets sliders that redraw a Fig 5-style
plot. Headless runs (papermill) build the widgets without displaying them.
"""

from __future__ import annotations

from .controllers import pole_from_time_constant
from .experiments import closed_loop_cycle, default_theta0
from .plotting import plot_closed_loop

__all__ = ["DEFAULTS", "explore_cycle", "explore_figure", "build_explorer"]

#: The paper's CP-2 tuning (Table 3, tau_o = 0.04 s).
DEFAULTS = {"forgetting": 0.75, "t1": 0.7, "tau_o": 0.04, "u_max": 90.0, "slope": 3.1, "seed": 0}

_THETA0 = {}


def explore_cycle(forgetting, t1, tau_o, u_max, slope, seed, cycle=0, u_min=0.5, duration=4.0):
    """One closed-loop cycle: ``tau_o`` in s (0 for the plain STR), bounds in %, slope in MPa/s."""
    if seed not in _THETA0:
        _THETA0[seed] = default_theta0(seed)
    pole = None if tau_o == 0 else pole_from_time_constant(tau_o, 0.02)
    return closed_loop_cycle(
        forgetting, u_min, u_max, slope, t1=t1, observer_pole=pole, seed=seed, cycle=cycle,
        duration=duration, theta0=_THETA0[seed],
    )  # fmt: skip


def explore_figure(**tuning):
    """:func:`explore_cycle` and its Fig 5-style plot; returns ``(figure, result)``."""
    res = explore_cycle(**tuning)
    title = ", ".join(f"{k} {val:g}" for k, val in tuning.items())
    return plot_closed_loop(res, title=title), res


def build_explorer(defaults=None):
    """Sliders for lambda, t1, tau_o, u_max, slope and seed, and an output that redraws.

    Returns ``(ui, redraw)``: display ``ui`` in JupyterLab; ``redraw(**tuning)``
    draws one state (used once when headless).
    """
    import ipywidgets as w
    import matplotlib.pyplot as plt
    from IPython.display import display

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
    out = w.Output()

    def redraw(**tuning):
        with out:
            out.clear_output(wait=True)
            fig, res = explore_figure(**tuning)
            display(fig)
            plt.close(fig)
            m = res.metrics
            print(
                f"rms {m['rms_error']:.3f} MPa, lag {m['lag']:.2f} s, saturated {m['saturated']:.2f},"
                f" u_tv {m['u_tv']:.1f} %/s, peak {m['peak']:.2f} MPa ({m['peak_error']:+.2f} vs eq 34)"
            )

    w.interactive_output(redraw, controls)
    ui = w.VBox([w.HBox(list(controls.values())[:3]), w.HBox(list(controls.values())[3:]), out])
    return ui, redraw
