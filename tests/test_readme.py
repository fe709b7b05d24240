"""The README's generated tables are the files in results/ (no stale numbers)."""

from molding import readme


def test_readme_blocks_are_fresh():
    assert readme.stale() == []


def test_readme_has_the_generated_blocks():
    names = set(readme.blocks(readme.README.read_text(encoding="utf-8")))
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
