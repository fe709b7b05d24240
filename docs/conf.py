"""Sphinx configuration of molding's documentation site (``make docs``).

The API reference is generated from each subpackage's ``__all__`` (:func:`api_pages`), so a new
public name gets its page without an edit here. The notebooks are the executed ones that
``make reproduce`` committed (``docs/notebooks`` links ``notebooks/``), rendered without being
run again. MathJax is served from the site itself (``make setup-docs`` installs npm's
``mathjax`` package below ``.venv``): nothing is loaded from a CDN, at build time or by a reader.
"""

from __future__ import annotations

import importlib
import inspect
import os
import pkgutil
from pathlib import Path

os.environ.setdefault("MOLDING_NUMBA", "0")  # the kernels as the Python functions they compile from
import molding  # noqa: E402
from sphinx.util.nodes import make_refnode  # noqa: E402

HERE = Path(__file__).resolve().parent
#: Where ``make setup-docs`` puts MathJax's browser build (a folder holding ``mathjax/``).
STATIC = Path(os.environ.get("MOLDING_DOCS_STATIC", HERE.parent / ".venv" / "docs-static"))
if not (STATIC / "mathjax" / "tex-chtml.js").is_file():
    raise RuntimeError(
        f"MathJax is missing ({STATIC / 'mathjax'}): run 'make setup-docs' "
        "(npm install of the mathjax package), or set MOLDING_DOCS_STATIC"
    )

project = "molding"
author = "the molding authors"
copyright = "2026, the molding authors"
release = version = molding.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_nb",
]
exclude_patterns = ["_build", "_templates", "notebooks/README.md", "**.ipynb_checkpoints"]
templates_path = ["_templates"]
nitpicky = True
#: Names of outside libraries that numpydoc or autodoc turn into references that cannot resolve
#: (no intersphinx: nothing is downloaded at build time).
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|np|scipy|control|matplotlib|dask|distributed|numba|pathlib|gymnasium)\..*"),
]

# the notebooks as make reproduce committed them
nb_execution_mode = "off"
nb_merge_streams = True
# the notebooks' Markdown outputs (the generated readings and tables) parsed as the pages are:
# CommonMark, myst-nb's default, has no tables
nb_render_markdown_format = "myst"
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3

# the API reference
autosummary_generate = True
autodoc_typehints = "none"
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_xref_param_type = False

html_theme = "pydata_sphinx_theme"
html_title = f"molding {release}"
html_static_path = ["_static", str(STATIC)]
mathjax_path = "mathjax/tex-chtml.js"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
}
html_sidebars = {"**": ["sidebar-nav-bs"]}
html_context = {"default_mode": "light"}  # the theme warns on the console without one
html_last_updated_fmt = None
html_show_sourcelink = False


def modules_of(pkg):
    """The modules of subpackage ``pkg`` (``__main__`` aside), in name order."""
    sub = importlib.import_module(f"molding.{pkg}")
    names = [m.name for m in pkgutil.iter_modules(sub.__path__) if m.name != "__main__"]
    return [importlib.import_module(f"molding.{pkg}.{name}") for name in sorted(names)]


def public_names(module):
    """The names a module's page lists: its ``__all__``, then the other functions and classes
    it defines without a leading underscore (the kernels among them)."""
    names = list(getattr(module, "__all__", ()))
    return names + [
        name for name, obj in vars(module).items()
        if not name.startswith("_") and name not in names
        and getattr(obj, "__module__", None) == module.__name__
        and (inspect.isfunction(obj) or inspect.isclass(obj))
    ]  # fmt: skip


def api_pages(out=HERE / "api"):
    """Write ``api/<subpackage>.rst`` for every subpackage: its docstring, then one section per
    module (its docstring and an autosummary table of its public names, one generated page
    each, under the name of the module that defines them); returns the subpackages."""
    out.mkdir(exist_ok=True)
    for pkg in molding.SUBPACKAGES:
        title = f"``molding.{pkg}``"
        parts = [f"{title}\n{'=' * len(title)}\n\n.. automodule:: molding.{pkg}\n   :no-members:\n"]
        for module in modules_of(pkg):
            names = public_names(module)
            head = f"``{module.__name__}``"
            parts.append(
                f"{head}\n{'-' * len(head)}\n\n.. automodule:: {module.__name__}\n   :no-members:\n\n"
                f".. currentmodule:: {module.__name__}\n"
            )
            if names:
                rows = "\n".join(f"   {name}" for name in names)
                parts.append(f".. autosummary::\n   :toctree: generated\n\n{rows}\n")
        text = "\n".join(parts)
        path = out / f"{pkg}.rst"
        if not path.is_file() or path.read_text() != text:
            path.write_text(text)
    return molding.SUBPACKAGES



def locate(name):
    """``(object, owner)`` for a dotted name below ``molding`` (``owner``: the module or class
    that holds it), or None."""
    parts = name.split(".")
    if parts[0] != "molding":
        return None
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        owner = None
        for attr in parts[cut:]:
            if inspect.isclass(obj) and not hasattr(obj, attr):  # an instance attribute
                return None, obj
            if not hasattr(obj, attr):
                return None
            owner, obj = obj, getattr(obj, attr)
        return obj, owner
    return None


def home(name, py):
    """``(docname, anchor, title)`` of the page that documents ``name``: a function or class
    under the module that defines it (``molding.closed_loop_cycle`` and
    ``molding.experiments.closed_loop_cycle`` are documented as
    ``molding.experiments.closedloop.closed_loop_cycle``), a module's constant on its module's
    section, an attribute of a class on the class's page; None if it has none."""
    if name in py.objects:
        entry = py.objects[name]
        return entry.docname, entry.node_id, name
    if name in py.modules:
        entry = py.modules[name]
        return entry.docname, entry.node_id, name
    found = locate(name)
    if found is None:
        return None
    obj, owner = found
    if inspect.ismodule(obj):
        return home(obj.__name__, py) if obj.__name__ != name else None
    if inspect.isfunction(obj) or inspect.isclass(obj):
        canonical = f"{obj.__module__}.{obj.__qualname__}"
        return home(canonical, py) if canonical != name else None
    if owner is None:
        return None
    base = owner.__name__ if inspect.ismodule(owner) else f"{owner.__module__}.{owner.__qualname__}"
    attr = name.rsplit(".", 1)[1]
    if f"{base}.{attr}" != name and f"{base}.{attr}" in py.objects:
        return home(f"{base}.{attr}", py)
    return home(base, py) if base != name else None


def resolve(app, env, node, contnode):
    """Resolve a Python reference Sphinx did not find (see :func:`home`), relative to the
    module and class of the docstring it appears in, then as written."""
    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"].lstrip("~.")
    module, cls = node.get("py:module"), node.get("py:class")
    candidates = [target]
    if module:
        candidates.insert(0, f"{module}.{target}")
        if cls:
            candidates.insert(0, f"{module}.{cls}.{target}")
    py = env.get_domain("py")
    for name in candidates:
        found = home(name, py)
        if found:
            docname, anchor, title = found
            return make_refnode(app.builder, node["refdoc"], docname, anchor, contnode, title)
    return None


def setup(app):
    app.connect("missing-reference", resolve)


api_pages()
