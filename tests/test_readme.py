"""The generated tables of the README and of the docs pages are the files in results/ (no stale
numbers); the README is a landing page whose links resolve."""

import json

from molding.reporting import gallery, readme
from molding.utils import paths


def test_readme_blocks_are_fresh():
    assert readme.stale() == []


def test_every_document_block_is_fresh():
    assert readme.stale_documents() == []


def _blocks(relpath):
    return set(readme.blocks((paths.ROOT / relpath).read_text(encoding="utf-8")))


def test_the_generated_blocks_are_where_their_text_is():
    assert _blocks("README.md") == {"results/claims.md", "results/benchmark_leaderboard.md"}
    pages = {
        "docs/claims.md": {
            "results/claims.md", "results/claims_changes.md", "results/claims_why.md",
            "results/eq35_readings.md", "results/figures.md",
        },
        "docs/press.md": {"results/calibration_targets.md", "results/machine_params.md",
                          "results/structures.md"},
        "docs/robustness.md": {"results/verdict_robustness.md"},
        "docs/reliability.md": {"results/supervision.md", "results/supervision_presses.md",
                                "results/supervision_setpoint_step.md"},
        "docs/performance.md": {"results/bench.md", "results/integrator_accuracy.md"},
        "docs/replication-notes.md": {"results/errata.md"},
        "docs/benchmark.md": {"results/benchmark.md"},
    }  # fmt: skip
    for page, names in pages.items():
        assert _blocks(page) == names, page


def test_the_documents_are_the_readme_and_the_pages():
    docs = [str(p.relative_to(paths.ROOT)) for p in readme.documents()]
    assert docs[0] == "README.md" and "docs/architecture.md" in docs
    assert not any(d.startswith(("docs/_build/", "docs/notebooks/")) for d in docs)


def test_the_readme_is_a_landing_page():
    lines = (paths.ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 200


def test_readme_links_resolve():
    assert readme.broken_links() == []


def test_a_broken_link_is_found(tmp_path):
    (tmp_path / "data").mkdir()
    (tmp_path / "README.md").write_text(
        "[ok](data) [gone](nope.md) ![fig](figures/x.png) [web](https://x.org) [a](#top) "
        "[site](docs/_build/html/index.html)\n"
    )
    assert readme.broken_links(tmp_path) == ["nope.md", "figures/x.png"]
    assert readme.broken_links(tmp_path, built=True)[-1] == "docs/_build/html/index.html"


def test_the_figure_gallery_is_fresh():
    """``results/figures.md`` is what :mod:`molding.reporting.gallery` writes from the results."""
    committed = (paths.ROOT / "results" / gallery.GALLERY).read_text(encoding="utf-8")
    assert committed == gallery.gallery_text(paths.ROOT / "results")
    rows = gallery.gallery_rows(paths.ROOT / "results")
    assert [fig["figure"] for fig, _ in rows] == [3, 4, 5, 6, 7, 8]
    assert all(len(r) == 3 for _, table in rows for r in table)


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
