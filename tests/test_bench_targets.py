"""The targets of ``make bench`` on its committed results (``results/bench.json``).

Timings are never asserted in a unit test (they differ several-fold between machines); what is
asserted is the committed bench: every row with a target meets it, or is listed in
:data:`MISSED` with the reason, so that a rerun that breaks a target fails ``make test`` until
someone says why, and a row that comes to meet its target leaves :data:`MISSED`.
"""

from __future__ import annotations

import json
import re

import pytest

from molding.utils import paths

BENCH = json.loads((paths.ROOT / "results" / "bench.json").read_text(encoding="utf-8"))
ROWS = {k: r for k, r in BENCH.items() if isinstance(r, dict) and "value" in r}

#: Rows that miss their target in the committed bench, and why.
MISSED = {
    "batch_throughput speed-up": "against the pre-change press on one noisy 2-core day; side by "
    "side with the commit before the batch ran the compiled cycle it took 1.01-1.06x the time",
    "fresh_clone_make_test": "the target predates the browser, docs and install tests and the "
    "kernel check's second quick run",
    "integrator_accuracy": "the second-order valve's p_true at the switch-over sample "
    "(tests/test_structures.py holds it to its ratchet)",
    "make_reproduce_wall": "16 notebooks: side by side in one run, the 15 of the commit before "
    "notebook 16 took 61.8 s on this machine that day (55.0 s when the target was last met) and "
    "notebook 16 adds 3.4 s; each notebook pays about 4 s of papermill, kernel start and imports",
}


def _meets(row):
    """Whether a row meets its target; None when the target is not a number of its unit."""
    target, value = row["target"], row["value"]
    if m := re.fullmatch(r"(\d+) of \1", target):
        return value == int(m.group(1))
    m = re.match(r"(<=|>=) ([\d.]+) ?(x|s)?\b", target)
    if m is None or (m.group(3) or row["unit"]) != row["unit"]:
        return None  # e.g. a speed-up target quoted beside a row in ms
    bound = float(m.group(2))
    return value <= bound if m.group(1) == "<=" else value >= bound


@pytest.mark.parametrize("name", sorted(k for k, r in ROWS.items() if _meets(r) is not None))
def test_bench_row_meets_its_target_or_says_why(name):
    met = _meets(ROWS[name])
    assert met != (name in MISSED), (
        f"{name}: {ROWS[name]['value']} {ROWS[name]['unit']} against {ROWS[name]['target']}; "
        + ("listed as missed: leave MISSED" if met else "missed: say why in MISSED")
    )


def test_every_missed_row_is_a_target_row():
    assert set(MISSED) <= {k for k, r in ROWS.items() if _meets(r) is not None}
