"""Keep the README's generated blocks equal to the files in ``results/``.

A block is written in ``README.md`` as::

    <!-- results/claims.md -->
    ... (the file's text, inserted by this tool)
    <!-- /results/claims.md -->

Usage::

    python -m molding.readme          # rewrite every block from results/
    python -m molding.readme --check  # exit 1, naming the stale blocks, if any differs

``make reproduce`` and ``make bench`` rewrite the blocks after regenerating
the results; ``make test`` checks them (``tests/test_readme.py``), so a
number in a generated table cannot go stale.
"""

from __future__ import annotations

import argparse
import re
import sys

from . import paths

README = paths.ROOT / "README.md"
_BLOCK = re.compile(r"(<!-- (results/[\w./-]+) -->\n)(.*?)(<!-- /\2 -->)", re.S)


def blocks(text):
    """``{results file: block text}`` of the generated blocks in ``text``."""
    return {m.group(2): m.group(3) for m in _BLOCK.finditer(text)}


def render(text, root=paths.ROOT):
    """``text`` with every block replaced by its file (below ``root``)."""

    def fill(m):
        body = (root / m.group(2)).read_text(encoding="utf-8")
        return m.group(1) + body + m.group(4)

    return _BLOCK.sub(fill, text)


def stale(path=README, root=paths.ROOT):
    """The blocks of ``path`` whose text differs from their file."""
    text = path.read_text(encoding="utf-8")
    fresh = blocks(render(text, root))
    return [name for name, body in blocks(text).items() if fresh[name] != body]


def main(argv=None):
    ap = argparse.ArgumentParser(description="Refresh or check the README's generated blocks.")
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args(argv)
    if args.check:
        bad = stale()
        for name in bad:
            print(f"README.md: the block of {name} is stale (run python -m molding.readme)")
        return 1 if bad else 0
    text = README.read_text(encoding="utf-8")
    paths.atomic_write_text(README, render(text))
    return 0


if __name__ == "__main__":
    sys.exit(main())
