"""Beyond-the-paper tools: integral RST and anti-windup, PI design, filters, studies."""

import numpy as np
import pytest
from scipy import signal

from molding.algorithms import filters, rst
from molding.algorithms.controllers import pole_from_time_constant
from molding.reporting import claims, explore
from molding.studies import sweeps as studies

A1, B1 = -0.78, 0.072
ALPHA = pole_from_time_constant(0.04, 0.02)


@pytest.mark.parametrize("pole", [None, ALPHA])
def test_integral_design_solves_the_diophantine_identity_and_has_unit_static_gain(pole):
    f, g, h = rst.rst_design(A1, B1, 0.7, pole, integral=True)
    a_o = [1.0] if pole is None else [1.0, -pole]
    lhs = np.convolve(f, [1.0, A1])
    zbg = np.convolve([0.0, B1], g)
    lhs[: len(zbg)] += zbg
    rhs = np.convolve([1.0, -0.7], a_o)
    rhs = np.concatenate([rhs, np.zeros(len(lhs) - len(rhs))])
    np.testing.assert_allclose(lhs, rhs, atol=1e-12)
    assert f.sum() == pytest.approx(0.0, abs=1e-12)  # F(1) = 0: an integrator
    for mismatch in (0.5, 1.0, 1.4):  # unit static gain whatever the plant gain
        an = rst.loop_analysis([1.0, A1], [mismatch * B1], f, g, h, 0.02)
        assert an["stable"] and an["dc_gain"] == pytest.approx(1.0, abs=1e-9)


def test_paper_design_has_an_offset_under_mismatch():
    f, g, h = rst.rst_design(A1, B1, 0.7)
    an = rst.loop_analysis([1.0, A1], [0.7 * B1], f, g, h, 0.02)
    expected = 0.7 * B1 * h[0] / (1 + A1 + 0.7 * B1 * g[0])
    assert an["dc_gain"] == pytest.approx(expected, rel=1e-9) and abs(an["dc_gain"] - 1) > 0.1


def test_margins_agree_with_python_control_without_integrator():
    import control

    f, g, h = rst.rst_design(-0.9, 0.05, 0.7, ALPHA)
    an = rst.loop_analysis([1.0, -0.9], [0.05], f, g, h, 0.02)
    gm, pm, *_ = control.stability_margins(rst.loop_tf([1.0, -0.9], [0.05], f, g, 0.02))
    assert an["phase_margin_deg"] == pytest.approx(pm, abs=0.05)


def test_pi_design_places_a_double_pole():
    d = rst.pi_design(A1, B1, 0.02, 0.7)
    poles = rst.loop_analysis([1.0, A1], [B1], d["f"], d["g"], d["h"], 0.02)["poles"]
    np.testing.assert_allclose(np.sort(np.abs(poles)), [0.7, 0.7], atol=1e-6)


def test_rst_without_saturation_is_the_same_in_both_forms():
    f, g, h = rst.rst_design(A1, B1, 0.7, ALPHA, integral=True)
    r = np.r_[np.zeros(5), np.full(60, 5.0)]
    naive = studies.simulate_arx_loop(rst.RSTController(f, g, h, 0.0, 100.0), [1, A1], [B1], r)
    obs = studies.simulate_arx_loop(
        rst.RSTController(f, g, h, 0.0, 100.0, observer=[1.0, -ALPHA]), [1, A1], [B1], r
    )
    np.testing.assert_allclose(naive["u"], obs["u"], atol=1e-9)
    assert naive["y"][-1] == pytest.approx(5.0, abs=1e-6)


def test_naive_integral_winds_up_and_the_observer_form_does_not():
    f, g, h = rst.rst_design(A1, B1, 0.7, ALPHA, integral=True)
    r = np.where(np.arange(150) < 50, 20.0, 8.0)  # 20 MPa is out of reach at u_max = 40 %
    naive = studies.simulate_arx_loop(rst.RSTController(f, g, h, 0.5, 40.0), [1, A1], [B1], r)
    obs = studies.simulate_arx_loop(
        rst.RSTController(f, g, h, 0.5, 40.0, observer=[1.0, -ALPHA]), [1, A1], [B1], r
    )
    assert naive["v"].max() > 300.0 and obs["v"].max() < 100.0

    def settle(run):  # seconds after the step down until |y - 8| stays below 0.2 MPa
        bad = np.flatnonzero(np.abs(run["y"][50:] - 8.0) > 0.2)
        return 0.0 if not bad.size else (bad[-1] + 1) * 0.02

    assert settle(naive) > settle(obs) + 0.3
    assert abs(obs["y"][-1] - 8.0) < 0.01
    for run in (naive, obs):
        assert run["u"].min() >= 0.5 and run["u"].max() <= 40.0


def test_rst_bad_input():
    with pytest.raises(ValueError, match="observer must have its roots inside the unit circle"):
        rst.RSTController([1.0, -1.0], [1.0], [1.0], 0.0, 100.0, observer=[1.0, -1.5])
    with pytest.raises(ValueError, match="f must be monic"):
        rst.RSTController([2.0, -1.0], [1.0], [1.0], 0.0, 100.0)
    with pytest.raises(ValueError, match="b1 must be non-zero"):
        rst.rst_design(-0.9, 0.0, 0.7)


def test_digital_filter_matches_lfilter_and_rejects_unstable_designs():
    b, a = filters.butterworth(2, 5.0, 0.02)
    x = np.random.default_rng(0).normal(size=200) + 10.0
    f = filters.DigitalFilter(b, a)
    out = np.array([f.step(v) for v in x])
    ref = signal.lfilter(b, a, x, zi=signal.lfilter_zi(b, a) * x[0])[0]
    np.testing.assert_allclose(out, ref, atol=1e-12)
    with pytest.raises(ValueError, match="a must have its roots inside the unit circle"):
        filters.DigitalFilter([1.0], [1.0, -1.2])
    with pytest.raises(ValueError, match=r"cutoff must be in \(0.0, 25.0\)"):
        filters.butterworth(2, 30.0, 0.02)


def test_str_with_filters_runs_on_the_press():
    cfg = {
        "none": None,
        "loop": (filters.first_order_filter(0.04, 0.02), "loop"),
        "estimator": (filters.first_order_filter(0.04, 0.02), "estimator"),
    }
    out = studies.filter_study(cfg, 2, duration=3.0, progress=False)
    assert set(out) == set(cfg)
    assert not np.array_equal(out["none"]["rms_error"], out["loop"]["rms_error"])
    for vals in out.values():
        assert np.all(np.isfinite(vals["rms_error"]))


def test_tuning_map_shapes_and_region():
    m = studies.tuning_map("forgetting", [0.75, 0.95], "t1", [0.6, 0.7, 0.8], 2, progress=False)
    assert m["mean"]["rms_error"].shape == (3, 2) and m["n_per_cell"] == 2
    region = studies.recommended_region(m["mean"], rms_factor=100.0, peak_tol=100.0)
    assert region.dtype == bool and region.any()
    with pytest.raises(ValueError, match="axis must be one of"):
        studies.tuning_map("colour", [1], "t1", [0.7], 2)


def test_monte_carlo_small_run():
    mc = studies.monte_carlo(3, progress=False)
    assert len(mc["methods"]) == 4
    for m in mc["methods"].values():
        assert m["peak"].shape == (3,) and np.all(np.isfinite(m["integral"]))
    ol = next(m for k, m in mc["methods"].items() if k.startswith("open loop"))
    assert "rms_error" not in ol


def test_explore_runs_headless():
    fig, res = explore.explore_figure(**explore.DEFAULTS)
    assert res.metrics["n_samples"] > 10 and fig.axes
    for live in (True, False):
        ui, show = explore.build_explorer(live=live)
        assert type(ui).__name__ == "VBox" and len(ui.children) == 3
    res = show(**dict(explore.DEFAULTS, tau_o=0.0, u_max=30.0))
    assert res.u[res.active].max() <= 30.0


def test_forced_saturation_row():
    fs = claims.forced_saturation(n_cycles=4, u_maxes=(15.0,))
    row = claims.forced_saturation_row(fs)
    assert row["id"] == "C9b" and row["verdict"] in {"reproduced", "partially", "not reproduced"}
    assert 0.0 < fs[15.0]["plain"] < 1.0  # the valve does saturate at 15 %
