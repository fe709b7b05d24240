"""The paper's figures 3-8 beside our redrawn ones: ``results/figures.md``.

For each figure the paper's caption (``data/paper/figures.csv``), our figure from
``figures/`` and a table of what the paper printed for that experiment (Tables 1-3, eq 34,
Table 4) beside what our run measured (``results/identification.json``,
``results/static.json``, ``results/cp_runs.json``, written by notebooks 02-04). The file is
a generated block of the documentation page on the claims, written by
``python -m molding.reporting.readme`` (in ``make reproduce``) before it refreshes the blocks,
and checked by ``make test``.
"""

from __future__ import annotations

import json

from molding import paper
from molding.utils import paths

__all__ = ["GALLERY", "gallery_rows", "gallery_text", "write_gallery"]

#: The generated file, below the results folder.
GALLERY = "figures.md"


def _results(name, results):
    return json.loads((results / name).read_text(encoding="utf-8"))


def gallery_rows(results=None):
    """What the paper printed and what we measured, for each figure of :func:`molding.paper.figure_captions`.

    Parameters
    ----------
    results : pathlib.Path, optional
        The folder holding ``identification.json``, ``static.json`` and ``cp_runs.json``
        (default :func:`molding.utils.paths.results`).

    Returns
    -------
    list of tuple
        ``(figure, rows)`` with ``figure`` a row of :func:`molding.paper.figure_captions` and ``rows``
        a list of ``(quantity, paper, ours)`` strings, units included.

    Raises
    ------
    FileNotFoundError
        If a results file is missing (run ``make reproduce``).
    """
    results = paths.results() if results is None else results
    ident = _results("identification.json", results)
    static = _results("static.json", results)
    cp = _results("cp_runs.json", results)
    t3 = paper.table3_experiments()
    intercept, coefficient = paper.constant("eq34_intercept"), paper.constant("eq34_coefficient")
    eq34 = static["eq34"]
    out = []
    for fig in paper.figure_captions():
        exp = fig["experiment"]
        if exp == "Table 1":
            rows = [
                ("filling record, cycle 0 (samples)", "about 100 (implied by Table 4)",
                 f"{ident['n_samples_filling_cycle0']}"),
                ("V_N, first order, lambda 0.75 (MPa^2)", f"{ident['paper_vn_first_order_075']:g}",
                 f"{ident['vn_first_order_075']:.4g}"),
                ("the same after the burn-in (MPa^2)", "-",
                 f"{ident['vn_first_order_075_burn']:.3g}"),
            ]  # fmt: skip
        elif exp == "Table 2":
            rows = [
                ("eq 34 intercept (MPa)", f"{intercept:g}", f"{eq34['intercept']:.4g}"),
                ("eq 34 coefficient (s)", f"{coefficient:g}", f"{eq34['coefficient']:.3g}"),
                ("eq 34 R^2", "not printed", f"{eq34['r2']:.3g}"),
                ("filling slopes (MPa/s)", "not printed",
                 f"{static['slope_min']:.3g} - {static['slope_max']:.3g}"),
            ]  # fmt: skip
        else:
            i = list(t3["experiment"]).index(exp)
            run = cp[exp]
            rows = [
                ("forgetting factor", f"{t3['forgetting'][i]:g}", f"{run['settings']['forgetting']:g}"),
                ("valve bounds (%)", f"{t3['u_min_percent'][i]:g} - {t3['u_max_percent'][i]:g}",
                 f"{run['settings']['u_min']:g} - {run['settings']['u_max']:g}"),
                ("set-point slope (MPa/s)", f"{t3['slope_MPa_per_s'][i]:g}",
                 f"realised {run['realized_slope']:.2f}"),
                ("RMS tracking error (MPa)", "not printed", f"{run['rms_error']:.3f}"),
                ("valve at a bound (fraction of the fill)", "not printed",
                 f"{run['saturated']:.2f}"),
            ]  # fmt: skip
        out.append((fig, rows))
    return out


def gallery_text(results=None, figures="../figures"):
    """The Markdown of ``results/figures.md``: per figure a heading, our figure (``figures``:
    its folder as the page that shows it links it), the paper's caption and the table of
    :func:`gallery_rows`.

    Parameters
    ----------
    results : pathlib.Path, optional
        Passed to :func:`gallery_rows`.
    figures : str, default "../figures"
        The figures folder relative to the page that includes the block (``docs/``).

    Returns
    -------
    str
        The Markdown text.
    """
    parts = []
    for fig, rows in gallery_rows(results):
        table = "\n".join(f"| {q} | {p} | {o} |" for q, p, o in rows)
        parts.append(
            f"### Figure {fig['figure']} ({fig['experiment']})\n\n"
            f"![Our Figure {fig['figure']}]({figures}/{fig['file']}.png)\n\n"
            f"> **Paper, Figure {fig['figure']}.** {fig['caption']}\n\n"
            f"| quantity | paper | ours |\n|---|---|---|\n{table}\n"
        )
    return "\n".join(parts)


def write_gallery(results=None):
    """Write :func:`gallery_text` to ``results/figures.md`` (atomically).

    Parameters
    ----------
    results : pathlib.Path, optional
        The results folder (default :func:`molding.utils.paths.results`).

    Returns
    -------
    pathlib.Path
        The file written.
    """
    results = paths.results() if results is None else results
    path = results / GALLERY
    paths.atomic_write_text(path, gallery_text(results))
    return path
