"""The documentation site as a reader meets it: the built site (``make docs``) served from a local
HTTP server to headless Chromium (``make test-browser``).

Checks that the index, one API page and one notebook page render with no console or page error,
every image loaded and every formula typeset by the site's own MathJax; that the pages request
nothing outside the local server (the site works offline: no CDN); and that the site's search
finds ``forgetting``. Screenshots go to ``.venv/browser/`` (ignored by git).
"""

from __future__ import annotations

import functools
import http.server
import threading
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SITE = ROOT / "docs" / "_build" / "html"
PAGES = {
    "index": "index.html",
    "api": "api/generated/molding.algorithms.estimation.RecursiveLeastSquares.html",
    "notebook": "notebooks/02-open-loop-identification.html",
    "testbed": "testbed.html",
    "benchmark": "benchmark.html",
}


@pytest.fixture(scope="module")
def site():
    """The built site on a free port of 127.0.0.1; yields its base URL."""
    if not (SITE / "index.html").is_file():
        pytest.fail(f"the site is not built ({SITE}): run 'make docs' first")
    handler = functools.partial(_QuietHandler, directory=str(SITE))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):  # no access log on the test's output
        pass


@pytest.fixture
def reader(page, site):
    """The test page, with every request outside the local server refused and recorded."""
    page.outside = []

    def route(r):
        if r.request.url.startswith(site):
            r.continue_()
        else:
            page.outside.append(r.request.url)
            r.abort()

    page.route("**/*", route)
    return page


def typeset(page):
    """Wait until MathJax has typeset the page (or found nothing to do)."""
    page.wait_for_function(
        "() => window.MathJax && MathJax.startup && MathJax.startup.promise"
        " && MathJax.startup.promise.then(() => true)",
        timeout=30_000,
    )


@pytest.mark.parametrize("name", list(PAGES))
def test_page_renders_offline(reader, site, shots, name):
    reader.goto(f"{site}/{PAGES[name]}")
    reader.wait_for_load_state("networkidle")
    if reader.locator(".math, div.math, span.math").count():
        typeset(reader)
        assert reader.locator("mjx-container").count() > 0, "no formula typeset"
        assert reader.locator("mjx-merror").count() == 0, "a formula failed to typeset"
    images = reader.locator("article img")
    broken = reader.evaluate(
        "() => [...document.querySelectorAll('article img')]"
        ".filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.src)"
    )
    reader.screenshot(path=str(shots / f"docs-{name}.png"), full_page=False)
    assert broken == [], f"images not shown: {broken}"
    assert reader.outside == [], f"requests outside the site: {reader.outside}"
    assert reader.errors == [], reader.errors
    if name == "notebook":
        assert images.count() >= 3, "the notebook's figures are missing"
        assert reader.locator("mjx-container").count() > 10
    if name == "testbed":  # the contract, the example, the generated reference scores
        assert reader.locator("h1", has_text="Your controller on the press").count() == 1
        assert reader.locator("div.highlight-python pre", has_text="run_controller").count() == 1
        scores = reader.locator("article table", has_text="STR plain")
        assert scores.count() == 1 and scores.locator("tbody tr").count() >= 4
        link = reader.locator("a", has_text="notebook 15")
        assert link.count() >= 1 and link.first.get_attribute("href").endswith(".html")
    if name == "benchmark":  # the entries, the generated tables and the reading
        assert reader.locator("h1", has_text="Which controller should hold").count() == 1
        tables = reader.locator("article table", has_text="STR plain, lambda 0.75")
        assert tables.count() >= 6  # per task: fault-free and under the faults
        assert reader.locator("article li", has_text="peak-pressure finding on").count() == 1
        link = reader.locator("a", has_text="notebook 16")
        assert link.count() >= 1 and link.first.get_attribute("href").endswith(".html")
    if name == "api":
        assert reader.locator("dl.py.class > dt.sig").count() == 1
        assert reader.locator("dl.field-list dt", has_text="Parameters").count() >= 1


def test_search_finds_forgetting(reader, site, shots):
    reader.goto(f"{site}/search.html?q=forgetting")
    hits = reader.locator("#search-results ul.search li")
    hits.first.wait_for(timeout=30_000)
    reader.screenshot(path=str(shots / "docs-search.png"))
    assert hits.count() >= 5
    assert reader.errors == [], reader.errors
    assert reader.outside == [], f"requests outside the site: {reader.outside}"


def test_notebook_markdown_outputs_render_their_tables(reader, site):
    """The notebooks' generated readings are Markdown outputs; their tables render as tables (not
    as lines of pipes: myst-nb's default CommonMark has no tables, ``nb_render_markdown_format``)."""
    reader.goto(f"{site}/notebooks/13-supervision.html")
    reader.wait_for_load_state("networkidle")
    raw = reader.evaluate(
        "() => [...document.querySelectorAll('.output p, .cell_output p')]"
        ".filter(p => /\\|\\s*[-—]{1,3}\\s*\\|/.test(p.textContent)).length"
    )
    assert raw == 0, f"{raw} Markdown tables shown as text"
    tables = reader.locator(".cell_output table")
    assert tables.count() >= 4  # the supervision table, across presses (3), the set-point's step
    assert reader.errors == [], reader.errors
