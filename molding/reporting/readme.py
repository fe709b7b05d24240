"""Keep the generated blocks of the README and of the documentation pages equal to the files
in ``results/``.

A block is written in ``README.md`` or a page ``docs/*.md`` (:func:`documents`) as::

    <!-- results/claims.md -->
    ... (the file's text, inserted by this tool)
    <!-- /results/claims.md -->

Usage::

    python -m molding.reporting.readme          # results/figures.md, then every block
    python -m molding.reporting.readme --check  # exit 1, naming the stale blocks, if any differs

``make reproduce`` and ``make bench`` rewrite the blocks after regenerating
the results; ``make test`` checks them (``tests/test_readme.py``), so a
number in a generated table cannot go stale.

Prose (the README and the pages outside their blocks, the notebooks' Markdown cells) quotes
no result: :func:`unsourced_numbers` lists every number in it that is neither
one of the paper's (``data/paper/*.csv``) nor a setting of
:data:`PROSE_SETTINGS`, and ``make test`` fails on any. Results in prose are
rendered by code cells from ``results/`` or computed values.
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import sys

from molding.reporting import gallery
from molding.utils import paths

_BLOCK = re.compile(r"(<!-- (results/[\w./-]+) -->\n)(.*?)(<!-- /\2 -->)", re.S)


def blocks(text):
    """``{results file: block text}`` of the generated blocks in ``text``."""
    return {m.group(2): m.group(3) for m in _BLOCK.finditer(text)}


def render(text, root=None):
    """``text`` with every block replaced by its file (below ``root``)."""
    root = paths.checkout() if root is None else root

    def fill(m):
        body = (root / m.group(2)).read_text(encoding="utf-8")
        return m.group(1) + body + m.group(4)

    return _BLOCK.sub(fill, text)


def documents(root=None):
    """The Markdown files that may hold generated blocks: ``README.md`` and the documentation
    pages ``docs/**/*.md`` (the build folder and the linked notebooks aside)."""
    root = paths.checkout() if root is None else root
    docs = root / "docs"
    pages = [] if not docs.is_dir() else [
        p for p in sorted(docs.rglob("*.md"))
        if p.relative_to(docs).parts[0] not in ("_build", "notebooks")
    ]  # fmt: skip
    return [root / "README.md", *pages]


def stale(path=None, root=None):
    """The blocks of ``path`` (default ``README.md``) whose text differs from their file."""
    root = paths.checkout() if root is None else root
    path = root / "README.md" if path is None else path
    text = path.read_text(encoding="utf-8")
    fresh = blocks(render(text, root))
    return [name for name, body in blocks(text).items() if fresh[name] != body]


def stale_documents(root=None):
    """``[(document, block)]`` of every stale block of every document (:func:`documents`),
    the document relative to ``root``."""
    root = paths.checkout() if root is None else root
    return [
        (str(doc.relative_to(root)), name) for doc in documents(root) for name in stale(doc, root)
    ]


#: Numbers the prose may quote besides the paper's: inputs and definitions
#: of this replication (a setting, not a result; changing one is a code change).
PROSE_SETTINGS = {
    "0.0625": "reference step of the Euler integrator, ms (molding.studies.accuracy)",
    "0.25": "old Euler substep, ms (molding.studies.accuracy)",
    "0.5": "paper's lower valve bound; Ellis and test settings",
    "0.95": "lambda of CP-1 (Table 3)",
    "0.75": "lambda of CP-2..4 (Table 3)",
    "0.99": "largest lambda of Table 4",
    "0.90": "lambda of Table 4",
    "0.9": "lambda of Table 4",
    "0.02": "sampling interval, s (Tables 1 and 3)",
    "0.04": "observer time constant and static sampling interval, s",
    "0.05": "transducer noise, MPa (molding.calibration.REALISTIC_NOISE)",
    "0.01": "ADC step, MPa (press parameter quantisation)",
    "0.3": "power-law index of PS (press parameter)",
    "1.5": "tuning-rule factor of notebook 06 (RMS <= 1.5 x the best)",
    "2.5": "burn-in as a multiple of the largest n (molding.experiments.BURN_IN)",
    "20.81": "eq 34's peak for CP-1/2's 3.1 MPa/s: 18.95 + 0.6 x 3.1",
    "4.0": "cooling time constant of the sealed part, s (press parameter)",
    "0.1": "filter and detector settings",
    "0.12": "illustrative compressibility time constant of notebook 01, s",
    "0.056": "beta = -0.02 / ln 0.7, s: follows from the paper's t_1 = 0.7",
}
_NUMBER = re.compile(r"(?<![\w.§])\d+\.\d+(?![\w.])")


def paper_numbers(root=None):
    """Every number printed in the paper's tables and constants (``data/paper``),
    as written and normalised (``0.020`` also as ``0.02``)."""
    root = paths.checkout() if root is None else root
    out = set()
    for path in sorted((root / "data" / "paper").glob("*.csv")):
        with path.open(encoding="utf-8") as fh:
            for row in csv.reader(fh):
                for cell in row:
                    for x in re.findall(r"\d+(?:\.\d+)?", cell):
                        out.update({x, x.rstrip("0").rstrip(".") if "." in x else x})
    return out


def prose(root=None):
    """``{place: text}`` of every document (:func:`documents`) outside its blocks and of every
    notebook Markdown cell."""
    root = paths.checkout() if root is None else root
    out = {
        str(doc.relative_to(root)): _BLOCK.sub("", doc.read_text(encoding="utf-8"))
        for doc in documents(root)
    }
    for nb in sorted((root / "notebooks").glob("[0-9][0-9]-*.ipynb")):
        cells = json.loads(nb.read_text(encoding="utf-8"))["cells"]
        for i, cell in enumerate(cells):
            if cell["cell_type"] == "markdown":
                out[f"{nb.name} cell {i}"] = "".join(cell["source"])
    return out


def unsourced_numbers(root=None):
    """``[(place, number)]``: decimal numbers in prose that are neither the
    paper's nor in :data:`PROSE_SETTINGS` (a quoted result that could go stale)."""
    root = paths.checkout() if root is None else root
    allowed = paper_numbers(root) | set(PROSE_SETTINGS)
    return [
        (place, x) for place, text in prose(root).items() for x in _NUMBER.findall(text)
        if x not in allowed
    ]  # fmt: skip


_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
#: Where the built documentation site lies (``make docs``); links into it are checked only once
#: it is built.
SITE = "docs/_build/html"


def broken_links(root=None, built=False):
    """The README's links to files of the repository that do not resolve.

    Parameters
    ----------
    root : pathlib.Path, optional
        The checkout (default :func:`molding.utils.paths.checkout`).
    built : bool, default False
        Whether to check the links into the built site (:data:`SITE`) too; before
        ``make docs`` they cannot resolve, so they are skipped.

    Returns
    -------
    list of str
        The link targets (as written) that name no file or folder below ``root``; web
        addresses and anchors are not checked.
    """
    root = paths.checkout() if root is None else root
    text = (root / "README.md").read_text(encoding="utf-8")
    out = []
    for target in _LINK.findall(text):
        path = target.split("#", 1)[0]
        if not path or re.match(r"[a-z]+:", path):
            continue
        if path.startswith(SITE) and not built:
            continue
        if not (root / path).exists():
            out.append(target)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(
        description="Refresh or check the generated blocks of the README and the docs pages."
    )
    ap.add_argument("--check", action="store_true", help="list stale blocks, unsourced numbers")
    ap.add_argument(
        "--links", action="store_true", help="list the README's broken links, the built site's too"
    )
    args = ap.parse_args(argv)
    if args.links:
        bad = broken_links(built=True)
        for target in bad:
            print(f"README.md: the link {target} does not resolve")
        return 1 if bad else 0
    if args.check:
        bad = stale_documents()
        for doc, name in bad:
            print(f"{doc}: the block of {name} is stale (run python -m molding.reporting.readme)")
        loose = unsourced_numbers()
        for place, x in loose:
            print(f"{place}: {x} is quoted in prose but comes neither from the paper nor a setting")
        return 1 if bad or loose else 0
    gallery.write_gallery()  # the figures beside the paper's, a block of docs/claims.md
    for doc in documents():
        text = doc.read_text(encoding="utf-8")
        fresh = render(text)
        if fresh != text:
            paths.atomic_write_text(doc, fresh)
    return 0


if __name__ == "__main__":
    sys.exit(main())
