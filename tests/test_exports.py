"""A press's export as it comes (molding.experiments.exports): every way the committed example
record may be rewritten gives its answers, and bad files are refused with row and column.

The fixtures are written here from the example record (``exports.write_export``), not
committed. Tolerances: a lossless rewrite (byte-order mark, comments, semicolons and decimal
commas, bar, ms, jittered timestamps, a 0-10 V opening) gives the same a1, b1 and tau_p to
1e-9 and the same filling window; a record sampled faster than 20 ms (1 kHz, 10 kHz: the
example interpolated band-limited) is filtered and decimated back, which attenuates the top of
the band where the example's white transducer noise lies: a1 within 1 %, b1 within 2 %, tau_p
within 5 %, the filling window to one sample.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from molding import __main__ as cli
from molding.experiments import exports, records

LOSSLESS = {
    "bom": {"bom": True},
    "comments": {"comments": ("exported by a data logger", "cycle 0, mould 3")},
    "semicolon_decimal_comma": {"delimiter": ";", "decimal": ","},
    "tab_decimal_comma": {"delimiter": "\t", "decimal": ","},
    "bar": {"units": {"p": "bar", "p_n": "bar"}},
    "kpa_psi": {"units": {"p": "kPa", "p_n": "psi"}},
    "ms": {"units": {"t": "ms"}},
    "fraction": {"units": {"u": "fraction"}},
    "jitter_4ms": {"jitter": 0.004},
    "volt_0_10": {"units": {"u": "V"}, "u_range": (0.0, 10.0)},
}
FASTER = {"1kHz": 0.001, "10kHz": 0.0001}


@pytest.fixture(scope="module")
def example():
    record = records.read_record(records.EXAMPLE)
    return record, records.identify_record(record)


def _answers(report):
    d, w = report["design"], report["window"]
    return (d["a1"], d["b1_MPa_per_percent"], report["packing"]["tau_p_s"],
            w["first_sample"], w["last_sample"])  # fmt: skip


def _read(path, how):
    return records.read_record(path, u_range=how.get("u_range"))


@pytest.mark.parametrize("name", sorted(LOSSLESS))
def test_a_lossless_rewrite_gives_the_examples_answers(example, tmp_path, name):
    record, report = example
    how = dict(LOSSLESS[name])
    if "jitter" in how:
        how["rng"] = np.random.default_rng(0)
    path = exports.write_export(record, tmp_path / f"{name}.csv", **how)
    again = records.identify_record(_read(path, how))
    a1, b1, tau, i0, i1 = _answers(again)
    want = _answers(report)
    assert (i0, i1) == want[3:]
    assert (a1, b1, tau) == pytest.approx(want[:3], rel=1e-9)
    columns = again["read"]["columns"]
    assert {c["to"] for c in columns.values()} <= {"s", "percent", "MPa"}


@pytest.mark.parametrize("name", sorted(FASTER))
def test_a_faster_record_is_resampled_to_the_design_interval(example, tmp_path, name):
    record, report = example
    path = exports.write_export(record, tmp_path / f"{name}.csv", every=FASTER[name])
    read = records.read_record(path)
    assert read.dt == 0.02 and len(read) == len(record)
    np.testing.assert_array_equal(read.u, record.u)  # the command held, never filtered
    np.testing.assert_array_equal(read.phase, record.phase)
    sampling = read.extra["read"]["sampling"]
    assert sampling["record_dt_s"] == FASTER[name]
    assert sampling["resampled"]["down"] == round(0.02 / FASTER[name])
    a1, b1, tau, i0, i1 = _answers(records.identify_record(read))
    want = _answers(report)
    assert a1 == pytest.approx(want[0], rel=0.01)
    assert b1 == pytest.approx(want[1], rel=0.02)
    assert tau == pytest.approx(want[2], rel=0.05)
    assert abs(i0 - want[3]) <= 1 and abs(i1 - want[4]) <= 1


def test_another_design_interval_translates_the_papers_values(example, tmp_path):
    record, _ = example
    path = exports.write_export(record, tmp_path / "1kHz.csv", every=0.001)
    report = records.identify_record(records.read_record(path, dt=0.01))
    ps = report["design"]["per_sample"]
    assert ps["dt_s"] == 0.01 and set(ps["translated"]) == {"lambdas", "t1", "forgetting"}
    assert report["design"]["forgetting"] == pytest.approx(0.75**0.5)
    assert report["design"]["t1"] == pytest.approx(0.7**0.5)
    assert ps["lambdas"] == pytest.approx([x**0.5 for x in records.LAMBDAS])
    given = records.identify_record(records.read_record(path, dt=0.01), t1=0.7)
    assert given["design"]["t1"] == 0.7 and "t1" not in given["design"]["per_sample"]["translated"]


def test_the_command_reads_an_export_and_reports_what_it_read(example, tmp_path, capsys):
    record, report = example
    path = exports.write_export(record, tmp_path / "logger.csv", delimiter=";", decimal=",",
                                units={"t": "ms", "p": "bar", "p_n": "bar", "u": "V"},
                                u_range=(0.0, 10.0), bom=True, comments=("logger",),
                                every=0.001)  # fmt: skip
    out = tmp_path / "report"
    assert cli.main(["identify", str(path), "--u-range", "0,10", "--output", str(out)]) == 0
    text = capsys.readouterr().out
    assert "read: semicolon-delimited, decimal mark ','" in text and "byte-order mark" in text
    assert "p: column 'p_bar', bar x 0.1 -> MPa" in text and "V 0-10 -> 0-100 %" in text
    assert "resampled to the design's 0.02 s (x 1/20)" in text
    saved = json.loads((out / "identify.json").read_text(encoding="utf-8"))
    assert saved["read"]["columns"]["t"] == {"header": "t_ms", "unit": "ms", "to": "s",
                                            "factor": 0.001}  # fmt: skip
    assert saved["design"]["a1"] == pytest.approx(report["design"]["a1"], rel=0.01)


def _rows(text, lines):
    head, *rows = text.splitlines()
    return "\n".join([head, *lines(rows)]) + "\n"


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda r: r[:10] + r[11:], r"row 12, column 't_s': a gap of 0.04 s"),
        (lambda r: r[:10] + [r[11], r[10]] + r[12:], r"row 13, column 't_s': time not increasing"),
        (lambda r: r[:10] + [r[10].replace(",70,", ",seventy,", 1)] + r[11:],
         r"row 12, column 'u_percent': 'seventy' is not a number"),
        (lambda r: r[::2], r"samples every 0.04 s, slower than the design's 0.02 s"),
    ],
    ids=["gap", "backwards", "text", "slower"],
)  # fmt: skip
def test_a_bad_export_is_refused_with_row_and_column_and_nothing_written(
    tmp_path, capsys, edit, match
):
    path = tmp_path / "bad.csv"
    path.write_text(_rows(records.EXAMPLE.read_text(encoding="utf-8"), edit), encoding="utf-8")
    with pytest.raises(ValueError, match=match):
        records.read_record(path)
    out = tmp_path / "report"
    assert cli.main(["identify", str(path), "--output", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("python -m molding identify: ") and "bad.csv" in err
    assert not out.exists()


def test_units_are_refused_by_name(tmp_path):
    text = records.EXAMPLE.read_text(encoding="utf-8")
    mbar = tmp_path / "mbar.csv"
    mbar.write_text(text.replace("p_MPa", "p_mbar", 1), encoding="utf-8")
    with pytest.raises(
        ValueError, match=r"column 'p_mbar'.*unknown unit 'mbar' of p; accepted MPa, bar"
    ):
        records.read_record(mbar)
    volt = tmp_path / "volt.csv"
    volt.write_text(text.replace("u_percent", "u_V", 1), encoding="utf-8")
    with pytest.raises(ValueError, match=r"unknown unit 'V' of u.*--u-range LOW,HIGH"):
        records.read_record(volt)
    bare = tmp_path / "bare.csv"
    bare.write_text(text.replace("p_MPa", "p", 1), encoding="utf-8")
    assert records.read_record(bare, units={"p": "MPa"}).p == pytest.approx(
        records.read_record(records.EXAMPLE).p
    )
    with pytest.raises(ValueError, match="units: unknown name"):
        records.read_record(records.EXAMPLE, units={"x": "s"})
    with pytest.raises(ValueError, match="u_range must be two different"):
        records.read_record(volt, u_range=(5.0, 5.0))
