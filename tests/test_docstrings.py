"""Every public name has a numpydoc docstring (the way python-control tests its docstrings).

The public API is every name in ``__all__`` of ``molding`` (which is every subpackage's
``__all__``): each function and class, and each public method and property a class defines
itself, is run through ``numpydoc.validate`` and must pass :data:`CHECKS`.
"""

from __future__ import annotations

import importlib
import inspect
import warnings

import pytest
from numpydoc.validate import validate

import molding

#: The numpydoc checks every public name must pass.
CHECKS = {
    "GL08": "the object has no docstring",
    "SS01": "no summary",
    "GL06": "an unknown section",
    "GL07": "sections in the wrong order",
    "PR01": "a parameter is not documented",
    "PR02": "a documented parameter does not exist",
    "RT01": "no Returns section (the function returns something)",
}


def public_api():
    """Dotted names (module of definition) of every public function, class, method, property."""
    names = []
    for name in molding.__all__:
        obj = getattr(molding, name)
        if not (inspect.isfunction(obj) or inspect.isclass(obj)):
            continue  # constants and subpackages
        qual = f"{obj.__module__}.{obj.__qualname__}"
        if qual in names:
            continue
        names.append(qual)
        if inspect.isclass(obj):
            for attr, value in vars(obj).items():
                if attr.startswith("_"):
                    continue
                if inspect.isfunction(value) or isinstance(
                    value, (property, classmethod, staticmethod)
                ):
                    names.append(f"{qual}.{attr}")
    return names


def shown(name):
    """The name whose docstring the reader sees for ``name``: the name itself, or, for a method
    that overrides a documented one without a docstring of its own, the overridden method
    (Sphinx shows the inherited docstring; the signatures must agree)."""
    owner_name, _, attr = name.rpartition(".")
    owner = _resolve(owner_name)
    if not inspect.isclass(owner) or inspect.getattr_static(owner, attr).__doc__:
        return name
    own = inspect.getattr_static(owner, attr)
    for base in owner.__mro__[1:]:
        if attr in vars(base) and vars(base)[attr].__doc__:
            if inspect.isfunction(own):
                assert inspect.signature(own) == inspect.signature(vars(base)[attr]), name
            return f"{base.__module__}.{base.__qualname__}.{attr}"
    return name


def _resolve(name):
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for attr in parts[cut:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(name)


def failures(name):
    """``[(check, message)]`` of ``name`` (:func:`shown`) against :data:`CHECKS`."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = validate(shown(name))
    errors = [(code, msg) for code, msg in result["errors"] if code in CHECKS]
    errors += [("GL06", str(w.message)) for w in caught if "Unknown section" in str(w.message)]
    return errors


def test_the_public_api_is_large():
    names = public_api()
    assert len(names) > 250
    assert "molding.algorithms.estimation.RecursiveLeastSquares.update" in names


@pytest.mark.parametrize("name", public_api())
def test_docstring(name):
    bad = failures(name)
    assert not bad, f"{name}: " + "; ".join(f"{code} {msg}" for code, msg in bad)
