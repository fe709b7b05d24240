"""The README's generated tables are the files in results/ (no stale numbers)."""

import json

from molding.reporting import readme
from molding.utils import paths


def test_readme_blocks_are_fresh():
    assert readme.stale() == []


def test_readme_has_the_generated_blocks():
    names = set(readme.blocks((paths.ROOT / "README.md").read_text(encoding="utf-8")))
    assert {"results/claims.md", "results/bench.md", "results/integrator_accuracy.md"} <= names


def test_a_stale_block_is_found(tmp_path):
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "x.md").write_text("| a | 2 |\n")
    doc = tmp_path / "README.md"
    doc.write_text("text\n<!-- results/x.md -->\n| a | 1 |\n<!-- /results/x.md -->\nmore\n")
    assert readme.stale(doc, tmp_path) == ["results/x.md"]
    doc.write_text(readme.render(doc.read_text(), tmp_path))
    assert readme.stale(doc, tmp_path) == []
    assert doc.read_text().endswith("| a | 2 |\n<!-- /results/x.md -->\nmore\n")


def test_prose_quotes_no_unsourced_number():
    assert readme.unsourced_numbers() == []


def test_a_planted_result_in_prose_is_caught(tmp_path):
    (tmp_path / "data" / "paper").mkdir(parents=True)
    (tmp_path / "data" / "paper" / "t.csv").write_text(
        "lambda,V_N (MPa^2),coefficient (s)\n0.95,0.0230,0.6\n"
    )
    (tmp_path / "notebooks").mkdir()
    nb = {
        "cells": [
            {"cell_type": "markdown", "source": ["V_N is 0.023 at 0.95, RMS 3.47 MPa"]},
            {"cell_type": "code", "source": ["x = 9.99"]},
        ]
    }
    (tmp_path / "notebooks" / "01-x.ipynb").write_text(json.dumps(nb))
    (tmp_path / "README.md").write_text(
        "eq 34: 0.6 s\n<!-- results/x.md -->\n7.77\n<!-- /results/x.md -->\n"
    )
    assert readme.unsourced_numbers(tmp_path) == [("01-x.ipynb cell 0", "3.47")]
