"""A recorded cycle of a real press: reading it, the filling-window rule, and
``python -m molding identify`` against the identification functions on the same cycle."""

import json

import numpy as np
import pytest

from molding import __main__ as cli
from molding.experiments import identification_rows, phase_start, records
from molding.experiments.openloop import dynamic_open_loop, packing_fit, static_open_loop
from molding.reporting import own_press


@pytest.fixture(scope="module")
def cycle():
    """The example's cycle, in memory."""
    return dynamic_open_loop(seed=0, cycle=0)


def test_the_committed_example_is_the_press_cycle_it_says(tmp_path):
    fresh = records.write_example(tmp_path / "x.csv")
    assert fresh.read_bytes() == records.EXAMPLE.read_bytes(), (
        "data/examples/table1_cycle.csv is stale: rerun molding.experiments.records.write_example()"
    )
    header = records.EXAMPLE.read_text(encoding="utf-8").splitlines()[0].split(",")
    assert "p_true_MPa" not in header and "fill_fraction" not in header


def test_identify_command_recovers_the_in_memory_identification(cycle, tmp_path, capsys):
    out = tmp_path / "report"
    assert cli.main(["identify", str(records.EXAMPLE), "--output", str(out)]) == 0
    printed = capsys.readouterr().out
    report = json.loads((out / "identify.json").read_text(encoding="utf-8"))
    i0, i1 = phase_start(cycle, "filling"), phase_start(cycle, "packing")
    assert (report["window"]["first_sample"], report["window"]["last_sample"] + 1) == (i0, i1)
    assert report["window"]["phase_source"] == "column"
    rows, fits = identification_rows(cycle)
    _, in_process = own_press.identify_file(records.EXAMPLE)
    assert len(report["table4"]) == len(rows) == 8
    # the record keeps 6 significant digits (the pressures are whole ADC steps of 0.01 MPa, so
    # exact): the same numbers to 1e-9; identify.json rounds them to 6 significant digits
    for rel, table in ((1e-9, in_process["table4"]), (5e-6, report["table4"])):
        for got, want in zip(table, rows, strict=True):
            for key, x in want.items():
                if isinstance(x, float) and np.isnan(x):
                    assert got[key] is None or np.isnan(got[key]), key
                else:
                    assert got[key] == pytest.approx(x, rel=rel), key
    a1, b1 = fits[(1, 0.75)].theta
    assert report["design"]["a1"] == pytest.approx(a1, rel=5e-6)
    assert report["design"]["b1_MPa_per_percent"] == pytest.approx(b1, rel=5e-6)
    g0 = -(0.7 + a1) / b1
    assert report["design"]["g0_percent_per_MPa"] == pytest.approx(g0, rel=5e-6)
    table = (out / "table4.csv").read_text(encoding="utf-8").splitlines()
    assert table[0].startswith("model_order,forgetting,vn_apriori_MPa2") and len(table) == 9
    assert (out / "identify.svg").read_text(encoding="utf-8").startswith("<?xml")
    loop = (out / "closed_loop.csv").read_text(encoding="utf-8").splitlines()
    assert loop[0] == "t_s,r_MPa,y_plain_MPa,u_plain_percent,y_observer_MPa,u_observer_percent"
    assert len(loop) - 1 == i1 - i0  # the filling time, sample for sample
    assert f"{report['closed_loop']['plain']['rms_error_MPa']:.3f} MPa" in printed


def test_the_closed_loop_on_the_model_tracks_the_ramp():
    """A first-order model under the STR: the ramp error settles at a constant lag (type-0
    loop): by eq (22), r -> e is (1 - z^-1) / (1 - t1 z^-1), so a ramp rising slope dt per
    sample leaves e = slope dt / (1 - t1)."""
    a1, b1, t1, slope, dt = -0.95, 0.02, 0.7, 3.0, 0.02
    run = records.model_closed_loop(a1, b1, t1, slope, 2.0, dt, p_of=1.0)
    lag = run["r"][-1] - run["y"][-1]
    assert lag == pytest.approx(slope * dt / (1 - t1), rel=1e-6)
    assert run["saturated"] == 0.0


def test_the_tau_p_interval_covers_the_truth_and_narrows_with_data():
    rng = np.random.default_rng(7)
    widths = []
    for n in (20, 80):
        t = np.linspace(0.0, 0.4, n)
        p = 10 + 8 * (1 - np.exp(-t / 0.08)) + rng.normal(0.0, 0.1, n)
        p_ef, p_pp, tau = packing_fit(t, p)
        lo, hi = records.tau_p_interval(t, p, tau)
        assert lo < tau < hi and lo < 0.08 < hi
        widths.append(hi - lo)
    assert widths[1] < widths[0] / 1.5
    with pytest.raises(ValueError, match="level must be"):
        records.tau_p_interval(t, p, tau, level=1.0)


def test_the_pressure_rule_against_the_phase_column():
    """The rule was written looking at press seeds 0-2; measured here on seeds 3-5: the
    melt's arrival exact, switch-over within one sample (late) on Table 2's constant
    openings and within 4 samples on Table 1's square wave (a cavity that fills while the
    valve is nearly shut packs only when it reopens)."""
    worst = {"static": 0, "dynamic": 0}
    for seed in (3, 4, 5):
        recs = [("dynamic", dynamic_open_loop(seed=seed, cycle=c)) for c in range(4)]
        recs += [("static", r) for r in static_open_loop(cycles_per_opening=1, seed=seed).records]
        for kind, r in recs:
            i0, i1 = records.filling_window(r.t, r.p)
            assert i0 == phase_start(r, "filling")
            err = i1 - phase_start(r, "packing")
            worst[kind] = max(worst[kind], abs(err))
            if kind == "static":
                assert err in (0, 1)
    assert worst["static"] <= 1 and worst["dynamic"] <= 4, worst


def test_a_record_without_phase_column(cycle, tmp_path):
    path = tmp_path / "no_phase.csv"
    cycle.to_csv(path, columns=("t", "u", "p"))
    rec = records.read_record(path)
    assert rec.extra["phase_source"] == "pressure rule"
    assert np.isnan(rec.p_n).all() and np.isnan(rec.p_true).all()
    report = records.identify_record(rec)
    assert report["window"]["first_sample"] == phase_start(cycle, "filling")
    assert report["peak"]["nozzle_MPa"] is None
    want = {(r["model_order"], r["forgetting"]): r for r in identification_rows(cycle)[0]}
    for r in report["table4"]:  # the same window here: the same numbers
        assert r["vn_apriori_burn"] == pytest.approx(
            want[(r["model_order"], r["forgetting"])]["vn_apriori_burn"], rel=0.05
        )


def test_a_column_mapping(cycle, tmp_path):
    path = tmp_path / "mapped.csv"
    cycle.to_csv(path, columns=("t", "u", "p", "phase"))
    text = path.read_text(encoding="utf-8").replace(
        "t_s,u_percent,p_MPa", "time_s,valve_percent,cav_MPa", 1
    )
    path.write_text(text, encoding="utf-8")
    cols = own_press.parse_columns("t=time_s, u=valve_percent,p=cav_MPa")
    rec = records.read_record(path, cols)
    assert np.array_equal(rec.phase, cycle.phase)
    with pytest.raises(ValueError, match="not NAME=HEADER"):
        own_press.parse_columns("t:time_s")


def _csv(tmp_path, text, name="bad.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


GOOD = "t_s,u_percent,p_MPa\n" + "".join(f"{0.02 * (k + 1):g},50,{k:g}\n" for k in range(40))


@pytest.mark.parametrize(
    "text, match",
    [
        ("t_s,p_MPa\n0.02,1\n", r"bad.csv: missing column 'u_percent' \(u\)"),
        ("t,u_percent,p_MPa\n0.02,1,1\n", r"missing column 't_s' \(t\) \(found 't': units absent"),
        (
            GOOD.replace("0.1,50,4", "0.08,50,4"),
            r"bad.csv, row 6, column 't_s': time not increasing",
        ),
        (
            GOOD.replace("0.1,50,4", "0.1,50,nan"),
            r"bad.csv, row 6, column 'p_MPa': nan is not finite",
        ),
        (
            GOOD.replace("0.1,50,4", "0.1,fifty,4"),
            r"row 6, column 'u_percent': 'fifty' is not a number",
        ),
        (
            GOOD.replace("0.1,50,4", "0.1,120,4"),
            r"row 6, column 'u_percent': opening 120 outside 0-100 %",
        ),
        (GOOD.replace("0.1,50,4", "0.11,50,4"), r"row 6, column 't_s': not uniformly sampled"),
        (GOOD.replace("0.1,50,4\n", "0.1,50\n"), r"row 6: missing value in column 'p_MPa'"),
        (
            "t_s,u_percent,p_MPa\n" + "".join(f"{0.02 * (k + 1):g},50,0\n" for k in range(40)),
            "never rises 0.5 MPa",
        ),
        (
            "t_s,u_percent,p_MPa\n"
            + "".join(f"{0.02 * (k + 1):g},50,{min(k, 12) ** 2:g}\n" for k in range(40)),
            "filling window of .* samples .* needs at least 18",
        ),
    ],
    ids=[
        "missing",
        "no_unit",
        "time_back",
        "nan",
        "text",
        "range",
        "uneven",
        "short_row",
        "no_fill",
        "short_window",
    ],
)
def test_bad_records_name_file_row_column_and_write_nothing(tmp_path, capsys, text, match):
    path = _csv(tmp_path, text)
    with pytest.raises(ValueError, match=match):
        records.read_record(path)
    out = tmp_path / "report"
    assert cli.main(["identify", str(path), "--output", str(out)]) == 2
    assert "python -m molding identify: " in capsys.readouterr().err
    assert not out.exists()


def test_bad_options_and_mapping(cycle, tmp_path):
    with pytest.raises(ValueError, match=r"column 'time' \(t\) has no unit in its header"):
        records.read_record(records.EXAMPLE, {"t": "time"})
    with pytest.raises(ValueError, match="unknown name"):
        records.read_record(records.EXAMPLE, {"x": "x_s"})
    with pytest.raises(ValueError, match="no such file"):
        records.read_record(tmp_path / "absent.csv")
    with pytest.raises(ValueError, match="forgetting must be one of lambdas"):
        records.identify_record(cycle, forgetting=0.5)
    with pytest.raises(ValueError, match="slope must be"):
        records.identify_record(cycle, slope=-1.0)


def test_the_module_command_lists_its_commands(capsys):
    assert cli.main([]) == 0
    assert "identify RECORD.csv" in capsys.readouterr().out
    assert cli.main(["nonsense"]) == 2
