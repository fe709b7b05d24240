"""An ensemble of admissible presses and the claims' verdicts across them, on Dask distributed.

Usage::

    python -m molding.ensemble [--k 12] [--maxiter N] [--popsize N] [--span DECADES]
                               [--variants cross_wlf flow_length second_order] [--around 3]
                               [--workers N | --scheduler tcp://host:port]
                               [--presses data/presses] [--results results/ensemble]
                               [--quick]    # the tiny ensemble of the tests
                               [--reevaluate]  # first recompute the saved presses' reports

``--reevaluate`` is for a change of how the press is integrated (not of its
equations or parameters): every saved press keeps its parameters, its report,
shortfalls and admissibility are recomputed against the reference
(:func:`reevaluate`), and the claim evaluations are then redone.

Every verdict of ``results/claims.csv`` rests on one calibrated press
(``data/machine_params.json``, the *reference*). The real press is unknown
and other parameter sets meet the paper's static facts about as well, so this
module asks whether a verdict survives a change of press:

1. **Calibrations** (one task per search seed 1..K): the search of
   :func:`molding.calibration.calibrate` (same targets, same typical ranges)
   in a box of ``span`` decades around the reference, from a Sobol start of
   its own seed. Its cost is the :func:`molding.calibration.excess` of each
   target's shortfall over the reference's, zero exactly on the admissible
   set below, and it stops at the first generation that reaches zero (the
   hinge cost of ``python -m molding.calibration`` trades one target against
   another, and a press that meets the slope range but misses the eq 34
   coefficient is no better than the reference). Then the structural variants
   (:data:`VARIANTS`, :data:`molding.press.STRUCTURES`): each calibrated by the reference's
   own last search (:data:`VARIANT_SEARCH`) from the reference's parameters on the
   variant's structure, and :data:`AROUND` presses searched around it as the parameter
   ensemble is around the reference (they start when their centre is saved). Each press is
   saved at once, atomically, as
   ``data/presses/<id>.json`` with its provenance (seed, variant, command,
   every target's value, :func:`molding.calibration.shortfalls`, the
   admissibility verdict).
2. **Admissibility** (:func:`admissibility`): *strict* when every required
   target is met; *as good as the reference* when no target is missed by
   more than the reference press misses it (it misses the eq 34 R^2 and the
   low end of the slope range by a little, so the strict rule admits no
   press we have found; this second rule is what the verdicts are assessed
   on, and the reference belongs to it by definition). Otherwise the press
   is rejected, naming the targets it misses beyond the reference.
3. **Claim evaluations** (one task per admissible press and the
   reference): :func:`molding.studies.summaries.press_results` and
   :func:`molding.reporting.claims.forced_saturation` at the notebooks' full budgets,
   saved at once as ``results/ensemble/<id>.json``. Notebook
   ``12-verdict-robustness`` turns them into ``results/verdict_robustness.csv``
   with :func:`verdict_table` and :func:`robustness_summary`.
4. **The studies the notebooks read** (:mod:`molding.ensemble.saved`), each saved with the
   sha256 of every input unless the saved one is current (not with ``--quick`` or other
   folders): notebook 13's supervision study across presses (its thresholds, its supervised
   fault table on every press of the saved ensemble it judges, its false alarms and set-point
   budget: ``results/ensemble/supervision.json``, :mod:`molding.ensemble.supervision`) and
   notebook 06's tuning maps (``results/ensemble/tuning_maps.json``,
   :mod:`molding.ensemble.maps`).

The engine is Dask distributed: a ``LocalCluster`` of worker processes (one
per core, one thread each) that the command starts itself, or an existing
scheduler (``--scheduler``). Every task is seeded by its own spec, never by
the worker, so results are bit-identical for any number of workers; a task
whose worker dies is rerun by the scheduler (``distributed.scheduler.
allowed-failures``); finished outputs are skipped on a rerun (the press
file's spec must match; an evaluation must name the press file's hash), so
a run killed midway loses nothing already saved.

Other machines: start ``dask scheduler`` on one (it prints
``tcp://host:8786``), ``dask worker tcp://host:8786 --nthreads 1`` on each
(one per core, in a checkout of this repository with ``pip install -e .``),
then ``python -m molding.ensemble --scheduler tcp://host:8786``. Outputs are
written by the command, on the machine that runs it.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import time
import uuid
from pathlib import Path

import numpy as np

from molding.calibration import search as calibration
from molding.press.machine import (
    STRUCTURES,
    MachineParams,
    admissible_presses,
    load_machine_params,
)
from molding.reporting import claims
from molding.studies import summaries
from molding.utils import paths

__all__ = [
    "K",
    "MAXITER",
    "POPSIZE",
    "SPAN",
    "QUICK",
    "PRESSES",
    "EVALUATIONS",
    "REFERENCE_ID",
    "task_specs",
    "admissibility",
    "calibration_task",
    "reevaluate_press",
    "reevaluate",
    "evaluation_task",
    "run",
    "load_members",
    "member_claims",
    "CLAIM_QUANTITIES",
    "paper_quantities",
    "claim_numbers",
    "verdict_table",
    "robustness_summary",
    "robust_column",
    "robustness_markdown",
    "press_table",
    "structure_of",
    "VARIANTS",
    "VARIANT_SEARCH",
    "AROUND",
    "saved_robustness",
    "parameter_spread",
    "NEAR_EDGE",
    "near_edge",
    "robustness_reading",
]

#: Calibrations of the default ensemble.
K = 12
#: Search budget of each calibration (generations, population per parameter).
MAXITER, POPSIZE = 30, 5
#: Half-width of each search box around the reference press, decades.
SPAN = 0.1
#: The tiny budget of ``make test`` (``--quick``): two seeds, one generation,
#: the notebooks' quick cycle counts.
QUICK = {"k": 2, "maxiter": 1, "popsize": 1, "span": SPAN, "variants": ("second_order",),
         "around": 1, "variant_search": {"maxiter": 1, "popsize": 1, "span": None},
         "budget": {"n_ident": 2, "cycles_per_opening": 2, "n_closed": 3, "n_forced": 20}}  # fmt: skip
#: The notebooks' full cycle counts (what ``results/claims.csv`` is computed with).
FULL_BUDGET = {"n_ident": summaries.N_IDENT, "cycles_per_opening": summaries.CYCLES_PER_OPENING,
               "n_closed": summaries.N_CLOSED, "n_forced": 200}  # fmt: skip
#: The saved ensemble's presses, as the package carries them (``data/presses``; read by
#: default, written only in a source checkout: elsewhere :func:`run` and :func:`reevaluate`
#: write below :func:`molding.utils.paths.user_data`).
#:
#: :meta hide-value:
PRESSES = paths.DATA / "presses"
#: Where the claim evaluations are saved (``make ensemble``'s ``results/ensemble`` below
#: :func:`molding.utils.paths.output_root`; a notebook run with another output folder still
#: reads these).
#:
#: :meta hide-value:
EVALUATIONS = paths.output_root() / "results" / "ensemble"
#: The member id of ``data/machine_params.json``.
REFERENCE_ID = "reference"
#: The structural variants of the ensemble (choices of :data:`molding.press.STRUCTURES`):
#: each is calibrated from the reference's parameters, then :data:`AROUND` presses are
#: searched around it.
VARIANTS = ("cross_wlf", "flow_length", "second_order")
#: The search of a variant's own calibration: the reference's own last search (stage 5 of
#: ``data/machine_params.json``'s provenance: the full typical ranges, 60 generations of 12
#: per parameter, its start in the first population), started from the reference's
#: parameters; a new structure moves what the same parameters give by more than a box
#: around the reference holds.
VARIANT_SEARCH = {"maxiter": 60, "popsize": 12, "span": None}
#: Presses searched around each variant's calibrated press (box :data:`SPAN`).
AROUND = 3
STRICT, AS_REFERENCE = "strict", "as good as the reference"


def structure_of(variant):
    """The :class:`~molding.press.MachineParams` structure fields of a variant name.

    Parameters
    ----------
    variant : str
        A choice of :data:`molding.press.STRUCTURES` (for instance ``"cross_wlf"``), or
        ``"reference"``.

    Returns
    -------
    dict
        ``{field: choice}`` to pass to :meth:`~molding.press.MachineParams.replace`.

    Raises
    ------
    ValueError
        For a name that is no variant.
    """
    if variant == REFERENCE_ID:
        return {}
    for name, choices in STRUCTURES.items():
        if variant in choices[1:]:
            return {name: variant}
    raise ValueError(f"variant must be one of {[c for v in STRUCTURES.values() for c in v[1:]]}, "
                     f"got {variant!r}")  # fmt: skip


def task_specs(k=K, maxiter=MAXITER, popsize=POPSIZE, span=SPAN, variants=VARIANTS,
               around=AROUND, variant_search=None):  # fmt: skip
    """The calibration tasks of the ensemble: one per search seed 1..k, then per structural
    variant its own calibration and ``around`` searches around it.

    Seed 0 is not used: the reference's own searches used low seeds, and 1..k keeps the ids
    stable when k grows. A variant's calibration (id the variant's name) is the search of
    :data:`VARIANT_SEARCH` from the reference's parameters with the variant's structure;
    the presses around it (ids ``<variant>-s01`` ..) are searched in a
    box of ``span`` around the variant's calibrated press, as the parameter ensemble is
    around the reference.

    Parameters
    ----------
    k : int, default 12
        Number of calibrations.
    maxiter, popsize : int, default 30 and 5
        Differential-evolution generations and population factor of each search.
    span : float, default 0.1
        Half-width of the search box around the reference press (decades).
    variants : sequence of str, default :data:`VARIANTS`
        The structural variants (:func:`structure_of`).
    around : int, default 3
        Presses searched around each variant's calibrated press.
    variant_search : dict, optional
        ``{"maxiter", "popsize", "span"}`` of a variant's own calibration (default
        :data:`VARIANT_SEARCH`).

    Returns
    -------
    list of dict
        ``{"id", "seed", "variant", "maxiter", "popsize", "span"}`` per task, and for a
        structural variant's tasks ``"structure"`` (the variant) and ``"centre"`` (the id of
        the press its box is centred on: ``"reference"`` or the variant's).
    """
    for name, x, lo in (("k", k, 1), ("maxiter", maxiter, 1), ("popsize", popsize, 1)):
        if not isinstance(x, (int, np.integer)) or isinstance(x, bool) or x < lo:
            raise ValueError(f"{name} must be an integer >= {lo}, got {x!r}")
    if not (isinstance(span, (int, float)) and math.isfinite(span) and 0 < span <= 3):
        raise ValueError(f"span must be in (0, 3] decades, got {span!r}")
    if not isinstance(around, (int, np.integer)) or isinstance(around, bool) or around < 0:
        raise ValueError(f"around must be an integer >= 0, got {around!r}")
    for variant in variants:
        structure_of(variant)
    budget = {"maxiter": int(maxiter), "popsize": int(popsize)}
    specs = [
        {"id": f"s{seed:02d}", "seed": seed, "variant": "search around the reference",
         **budget, "span": float(span)}
        for seed in range(1, k + 1)
    ]  # fmt: skip
    for variant in variants:
        specs.append({"id": variant, "seed": 1, "variant": f"the {variant} structure, from "
                      "the reference's parameters", **(variant_search or VARIANT_SEARCH),
                      "structure": variant,
                      "centre": REFERENCE_ID})  # fmt: skip
        specs += [
            {"id": f"{variant}-s{seed:02d}", "seed": seed,
             "variant": f"search around the {variant} press", **budget, "span": float(span),
             "structure": variant, "centre": variant}
            for seed in range(1, around + 1)
        ]  # fmt: skip
    return specs


def admissibility(shortfalls, reference):
    """Whether a press is admissible, judged against the reference press.

    Parameters
    ----------
    shortfalls : dict
        ``{target: miss}`` of the press (:func:`molding.calibration.shortfalls`, 0 when met).
    reference : dict
        The same for the reference press.

    Returns
    -------
    tuple
        ``(rule, reasons)``: ``rule`` is ``"strict"`` when every shortfall is 0, ``"as good as
        the reference"`` when none exceeds the reference's, else None; ``reasons`` names each
        target missed beyond the reference (``"target: miss (reference miss)"``).
    """
    if set(shortfalls) != set(reference):
        raise ValueError(f"shortfalls must name the targets {sorted(reference)}")
    if all(x == 0 for x in shortfalls.values()):
        return STRICT, []
    worse = [f"{k}: {shortfalls[k]:.3g} (reference {reference[k]:.3g})"
             for k in reference if not shortfalls[k] <= reference[k]]  # fmt: skip
    return (AS_REFERENCE, []) if not worse else (None, worse)


def calibration_task(spec, reference_text, centre_text=None):
    """Run one calibration of :func:`task_specs` around the reference press (or around the
    spec's ``centre``).

    A structural variant's own calibration starts from the reference's parameters (they
    join the first population: when they already meet the targets as well as the reference
    does on the variant's structure, the search stops there); every other search draws its
    own population in its box. The same targets, the same typical ranges, the same
    admissibility rule (against the reference's shortfalls) for all.

    Parameters
    ----------
    spec : dict
        One task of :func:`task_specs`.
    reference_text : str
        The reference press as JSON text (:meth:`MachineParams.to_json`).
    centre_text : str, optional
        The press of the spec's ``centre`` as JSON text, when that is not the reference.

    Returns
    -------
    str
        The calibrated press as JSON text, with the spec, the reference's (and the centre's)
        hash, the shortfalls and the admissibility in its provenance.
    """
    ref = MachineParams.from_json(reference_text)
    allowed = calibration.shortfalls(ref.provenance["residuals"])
    own_centre = spec.get("centre", REFERENCE_ID) != REFERENCE_ID
    if own_centre and centre_text is None:
        raise ValueError(f"centre_text: the task {spec['id']!r} needs its centre press")
    centre = MachineParams.from_json(centre_text) if own_centre else ref
    centre = centre.replace(**structure_of(spec.get("structure", REFERENCE_ID)))
    press = calibration.calibrate(
        seed=spec["seed"], maxiter=spec["maxiter"], popsize=spec["popsize"], base=centre,
        workers=1, log=None, start=centre, span=spec["span"],
        include_start="structure" in spec and not own_centre, allowed=allowed, stop_at=0.0,
    )  # fmt: skip
    press.provenance.pop("seconds")  # wall time varies; outputs stay bit-identical
    press.provenance.update(command="python -m molding.ensemble", ensemble=spec)
    if own_centre:
        press.provenance["centre_sha256"] = _digest(centre_text)
    return _judged(press, allowed, reference_text)


def _judged(press, allowed, reference_text):
    """``press`` as JSON text, its shortfalls, the reference's hash and its admissibility
    against the reference's shortfalls ``allowed`` written into its provenance."""
    miss = calibration.shortfalls(press.provenance["residuals"])
    rule, why = admissibility(miss, allowed)
    press.provenance.update(shortfalls=miss, reference_sha256=_digest(reference_text),
                            admissible=rule, not_admissible_because=why)  # fmt: skip
    return press.to_json()


def reevaluate_press(press_text, reference_text, centre_text=None, note=None):
    """Recompute a saved press's report on the current integration of the press.

    The parameters are unchanged (:func:`molding.calibration.reevaluate`); the report,
    shortfalls and admissibility are recomputed against the reference.

    Parameters
    ----------
    press_text : str
        The saved press as JSON text.
    reference_text : str
        The reference press as JSON text.
    centre_text : str, optional
        The press it was searched around (when that is not the reference), as re-evaluated
        already: its hash replaces the press's ``centre_sha256``, so that :func:`run` does not
        search it again (the centre's parameters, and so its box, are unchanged).
    note : str, optional
        Why the report was recomputed (default :func:`molding.calibration.reevaluate`'s).

    Returns
    -------
    str
        The press as JSON text with its new report in the provenance.
    """
    ref = MachineParams.from_json(reference_text)
    kw = {} if note is None else {"note": note}
    press = calibration.reevaluate(MachineParams.from_json(press_text), **kw)
    if centre_text is not None:
        press.provenance["centre_sha256"] = _digest(centre_text)
    return _judged(press, calibration.shortfalls(ref.provenance["residuals"]), reference_text)


def reevaluate(presses=None, reference=None, log=print, note=None):
    """Re-evaluate every saved press of ``presses`` (:func:`reevaluate_press`) in place.

    Their claim evaluations then no longer match and :func:`run` recomputes them.

    Parameters
    ----------
    presses : str or pathlib.Path, optional
        Folder of the saved presses (default ``presses`` below
        :func:`molding.utils.paths.user_data`: the checkout's ``data/presses`` in a checkout).
    reference : str or pathlib.Path, optional
        The reference press (default ``data/machine_params.json``).
    log : callable, default print
        Called with one line per press.
    note : str, optional
        Why the reports were recomputed (:func:`reevaluate_press`).

    Returns
    -------
    dict
        ``{id: admissibility rule or None}``.
    """
    ref_text = load_machine_params(reference).to_json()
    texts = {f.stem: f.read_text(encoding="utf-8")
             for f in sorted(Path(_writable(presses)).glob("*.json"))}  # fmt: skip

    def centre(member):
        return (
            json.loads(texts[member])["provenance"].get("ensemble", {}).get("centre", REFERENCE_ID)
        )

    status, done = {}, {}
    for member in sorted(texts, key=lambda m: (centre(m) != REFERENCE_ID, m)):  # centres first
        c = centre(member)
        out = reevaluate_press(texts[member], ref_text, done.get(c) if c != REFERENCE_ID else None,
                               note)  # fmt: skip
        paths.atomic_write_text(Path(_writable(presses)) / f"{member}.json", out)
        done[member] = out
        status[member] = json.loads(out)["provenance"]["admissible"]
        log(f"{member}: {status[member] or 'not admissible'}")
    return {m: status[m] for m in sorted(status)}


def _digest(text):
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def evaluation_task(member, press_text, budget=None):
    """The claim evaluation of one press.

    Parameters
    ----------
    member : str
        The press's id.
    press_text : str
        The press as JSON text (:meth:`MachineParams.to_json`).
    budget : dict, optional
        Cycle counts of the evaluation (default the notebooks' full budget, seed 0).

    Returns
    -------
    dict
        ``{"id", "press_sha256", "budget", "results", "forced_saturation"}``, rounded as the
        results JSON.
    """
    budget = dict(FULL_BUDGET if budget is None else budget)
    params = MachineParams.from_json(press_text)
    res = summaries.press_results(
        params, 0, budget["n_ident"], budget["cycles_per_opening"], budget["n_closed"]
    )
    fs = summaries.rounded(claims.forced_saturation(budget["n_forced"], params=params))
    return {"id": member, "press_sha256": _digest(press_text), "budget": budget,
            "results": res, "forced_saturation": fs}  # fmt: skip


def member_claims(evaluation):
    """The claims rows C1-C10 and C9b of one evaluation, judged now from its saved summaries.

    Parameters
    ----------
    evaluation : dict
        One result of :func:`evaluation_task`.

    Returns
    -------
    list of dict
        Rows as :func:`molding.reporting.claims.evaluate_claims` gives them, then C9b.
    """
    fs = {float(u): r for u, r in evaluation["forced_saturation"].items()}
    return claims.evaluate_claims(evaluation["results"]) + [claims.forced_saturation_row(fs)]


def _read(path):
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


class _Bar:
    """A one-line terminal progress bar over the finished tasks."""

    def __init__(self, total, log):
        self.total, self.done, self.log, self.t0 = total, 0, log, time.perf_counter()

    def step(self, what):
        self.done += 1
        filled = int(30 * self.done / max(self.total, 1))
        self.log(f"[{'#' * filled}{'.' * (30 - filled)}] {self.done}/{self.total} "
                 f"{time.perf_counter() - self.t0:6.0f} s  {what}")  # fmt: skip


def _client(workers, scheduler):
    from distributed import Client, LocalCluster

    if scheduler is not None:
        return Client(scheduler), None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=":0")  # fmt: skip
    return Client(cluster), cluster


def run(k=K, maxiter=MAXITER, popsize=POPSIZE, span=SPAN, presses=None, results=None,
        budget=None, workers=None, scheduler=None, client=None, log=print, reference=None,
        variants=VARIANTS, around=AROUND, variant_search=None, saved=False):  # fmt: skip
    """Run (or resume) the ensemble; return ``{id: admissibility}`` of every press.

    Parameters
    ----------
    k, maxiter, popsize, span, variants, around, variant_search
        The calibration tasks (:func:`task_specs`); a search around a variant's press
        starts when that press is saved.
    presses, results : path
        Folders of the presses (default ``data/presses`` below
        :func:`molding.utils.paths.user_data`: the checkout's own in a source checkout) and of
        the claim evaluations (default :data:`EVALUATIONS`).
    budget : dict, optional
        Cycle counts of the evaluations (default: the notebooks' full runs).
    workers : int, optional
        Worker processes of the LocalCluster (default: one per core).
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:port``) instead.
    client : distributed.Client, optional
        An existing client (tests); neither a cluster nor a client is closed then.
    log : callable
        Progress printer (the bar, the dashboard address).
    reference : path, optional
        The reference press (default ``data/machine_params.json``): the centre
        of every search box and the yardstick of admissibility.
    saved : bool, default False
        Then also compute and save the studies the notebooks read (:mod:`molding.ensemble.saved`:
        the supervision study across the bundled presses, the tuning maps, the controller
        benchmark) unless the saved ones are current.

    Returns
    -------
    dict
        ``{member id: "strict" | "as good as the reference" | None}``,
        the reference included.
    """
    from distributed import as_completed

    specs = task_specs(k, maxiter, popsize, span, variants, around, variant_search)
    presses = _writable(presses)
    results = Path(EVALUATIONS if results is None else results)
    ref_text = load_machine_params(reference).to_json()
    own = client is None
    cluster = None
    if own:
        client, cluster = _client(workers, scheduler)
    try:
        log(f"Dask dashboard: {client.dashboard_link}")
        status = {REFERENCE_ID: AS_REFERENCE}
        texts = {REFERENCE_ID: ref_text}
        todo, waiting = [], {}  # waiting: {centre id: specs searched around it}
        for s in specs:
            centre = s.get("centre", REFERENCE_ID)
            if centre != REFERENCE_ID and centre not in texts:  # its centre is recalibrated
                waiting.setdefault(centre, []).append(s)
                continue
            on_disk = _read(presses / f"{s['id']}.json")
            pv = {} if on_disk is None else on_disk["provenance"]
            valid = pv.get("ensemble") == s and pv.get("reference_sha256") == _digest(ref_text)
            if centre != REFERENCE_ID:
                valid = valid and pv.get("centre_sha256") == _digest(texts[centre])
            if valid:
                status[s["id"]] = pv["admissible"]
                texts[s["id"]] = (presses / f"{s['id']}.json").read_text(encoding="utf-8")
            else:
                todo.append(s)
        evals = [m for m in texts
                 if _scored(status[m], texts[m]) and not _evaluated(results, m, texts[m], budget)]  # fmt: skip
        bar = _Bar(len(todo) + sum(map(len, waiting.values())) + len(evals), log)
        futures = as_completed()

        def calibrate(s):
            centre = s.get("centre", REFERENCE_ID)
            centre_text = None if centre == REFERENCE_ID else texts[centre]
            futures.add(client.submit(calibration_task, s, ref_text, centre_text,
                                      key=_key("calibrate", s["id"])))  # fmt: skip

        for s in todo:
            calibrate(s)
        for m in evals:
            futures.add(_submit_eval(client, m, texts[m], budget))
        for fut in futures:
            out = fut.result()
            if isinstance(out, str):  # a press
                pv = json.loads(out)["provenance"]
                member = pv["ensemble"]["id"]
                paths.atomic_write_text(presses / f"{member}.json", out)
                status[member], texts[member] = pv["admissible"], out
                bar.step(f"{member}: {pv['admissible'] or 'not admissible'}")
                if _scored(pv["admissible"], out):
                    bar.total += 1
                    futures.add(_submit_eval(client, member, out, budget))
                for s in waiting.pop(member, []):
                    calibrate(s)
            else:
                paths.atomic_write_text(results / f"{out['id']}.json", paths.json_text(out))
                bar.step(f"{out['id']}: claims evaluated")
        if saved:
            from molding.ensemble import leaderboard, maps, supervision

            for study in (supervision, maps, leaderboard):
                study.update(client, log, key=lambda label: _key(label, "saved"))
        return status
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()


def _scored(admissible, press_text):
    """Whether a press's claims are evaluated: an admissible press, and every press of a
    structural variant (admissible or not: its verdicts are shown beside the robustness,
    not counted in it)."""
    return bool(admissible) or "structure" in json.loads(press_text)["provenance"].get(
        "ensemble", {}
    )


def _key(kind, member):
    """A task key the dashboard can name (unique per submission: outputs never depend on it)."""
    return f"{kind}-{member}-{uuid.uuid4().hex[:8]}"


def _submit_eval(client, member, text, budget):
    return client.submit(evaluation_task, member, text, budget, key=_key("evaluate", member))


def _evaluated(results, member, text, budget):
    saved = _read(Path(results) / f"{member}.json")
    want = dict(FULL_BUDGET if budget is None else budget)
    return (saved is not None and saved.get("press_sha256") == _digest(text)
            and saved.get("budget") == want)  # fmt: skip


def _writable(presses):
    """The folder of presses to write: ``presses``, default ``user_data("presses")``."""
    return paths.user_data("presses") if presses is None else Path(presses)


def load_members(presses=None, results=None):
    """The saved ensemble: its presses and their claim evaluations.

    Parameters
    ----------
    presses : str or pathlib.Path, optional
        Folder of the saved presses (default the bundled ``data/presses``, :data:`PRESSES`).
    results : str or pathlib.Path, optional
        Folder of the saved claim evaluations (default :data:`EVALUATIONS`).

    Returns
    -------
    tuple of dict
        ``(presses, evaluations)``: ``presses`` is ``{id: {"ensemble", "admissible",
        "not_admissible_because", "shortfalls", "structure", "filling_samples"}}`` from each
        press's provenance (``structure``: :attr:`~molding.press.MachineParams.structure_name`;
        ``filling_samples``: its Table 1 record on seed 0, from its calibration report), sorted
        by id;
        ``evaluations`` is ``{id: evaluation}`` of the reference, of the admissible presses and
        of every structural variant's press, whose evaluation names the saved press's hash (a
        stale or orphaned evaluation is left out).
    """
    presses = PRESSES if presses is None else presses
    results = Path(EVALUATIONS if results is None else results)
    texts = {REFERENCE_ID: load_machine_params().to_json()}
    out_p = {}
    for f in sorted(Path(presses).glob("*.json")):
        text = f.read_text(encoding="utf-8")
        pv = json.loads(text)["provenance"]
        out_p[f.stem] = {k: pv.get(k) for k in ("ensemble", "admissible",
                                                 "not_admissible_because", "shortfalls")}  # fmt: skip
        out_p[f.stem]["structure"] = MachineParams.from_json(text).structure_name
        out_p[f.stem]["filling_samples"] = pv["residuals"]["per_seed"]["0"]["filling_samples"]
        if _scored(pv.get("admissible"), text):
            texts[f.stem] = text
    ev = {}
    for member, text in texts.items():
        saved = _read(results / f"{member}.json")
        if saved is not None and saved.get("press_sha256") == _digest(text):
            ev[member] = saved
    return out_p, ev


#: The number each claim's verdict turns on: ``{id: (quantity, rule, lines)}``. The rule
#: of :func:`molding.reporting.claims.evaluate_claims` compares the quantity with ``lines`` (one
#: threshold, or a band); z is a paired mean difference over its standard error (a paired
#: claim needs z > 2). Where a verdict has two conditions, the quantity is the first.
CLAIM_QUANTITIES = {
    "C1": ("smallest V_N(2nd)/V_N(1st) over lambda, a-priori", "> 1", (1.0,)),
    "C2": ("smallest FPE(2nd)/FPE(1st) over lambda, a-priori", "> 1", (1.0,)),
    "C3": ("smallest rise of V_N(1st) between lambdas, a-priori (MPa^2)", "> 0", (0.0,)),
    "C4": ("eq 34 coefficient on the static staircase (s)", "0.54 .. 0.66", (0.54, 0.66)),
    "C5": ("fraction of cycles with tau_p in 0.05-0.16 s", "= 1", (1.0,)),
    "C6": ("z of the lag difference lambda 0.95 - 0.75 at 3.1 MPa/s", "> 2", (2.0,)),
    "C7": ("z of the RMS difference lambda 0.95 - 0.75 at 1.74 MPa/s", "> 2", (2.0,)),
    "C8": ("z of the u total-variation difference u_max 90 - 80 %", "> 2", (2.0,)),
    "C9": ("z of the saturated-fraction difference plain - observer", "> 2", (2.0,)),
    "C9b": ("smallest z of plain - observer saturation over the lowered bounds", "> 2", (2.0,)),
    "C10": ("worst relative slope error of CP-1..4", "<= 0.2", (0.2,)),
}


def _orders(vn, fpe):
    """C1-C3's quantities from per-row means (rows: first order by lambda, then second)."""
    vn, fpe = np.asarray(vn, float), np.asarray(fpe, float)
    n = len(vn) // 2
    return {"C1": float(np.min(vn[n:] / vn[:n])), "C2": float(np.min(fpe[n:] / fpe[:n])),
            "C3": float(np.min(np.diff(vn[:n])))}  # fmt: skip


def paper_quantities():
    """The quantities the paper prints for the claims of :data:`CLAIM_QUANTITIES`.

    C1-C3 on Table 4, C4's eq 34 coefficient, C5's "all tau_p in 0.05-0.16 s" (the other claims
    are qualitative).

    Returns
    -------
    dict
        ``{claim id: value}``.
    """
    from molding.paper import tables as paper

    t4 = paper.table4()
    return {**_orders(t4["vn_MPa2"], t4["fpe_MPa2"]), "C4": 0.6, "C5": 1.0}


def claim_numbers(evaluation):
    """The quantity of each claim of :data:`CLAIM_QUANTITIES` in one evaluation.

    Parameters
    ----------
    evaluation : dict
        One result of :func:`evaluation_task`.

    Returns
    -------
    dict
        ``{claim id: quantity}``, NaN where it cannot be computed.
    """
    res, fs = evaluation["results"], evaluation["forced_saturation"]
    ident, cp, cl = res["identification"], res["cp_runs"], res["closed_loop"]
    pa = cl["paired"]
    out = _orders(ident["apriori_vn_MPa2"], ident["apriori_fpe_MPa2"])

    def slope_error(r):
        s, want = r["realized_slope"], r["settings"]["slope"]
        return math.inf if s is None else abs(s - want) / want

    out.update({
        "C4": res["static"]["eq34"]["coefficient"],
        "C5": res["static"]["fraction_tau_in_paper_range"],
        "C6": claims.z_score(pa["A_lag_095_minus_075"]),
        "C7": claims.z_score(pa["D_rms_095_minus_075"]),
        "C8": claims.z_score(pa["B_tv_90_minus_80"]),
        "C9": claims.z_score(pa["C_sat_plain_minus_observer"]),
        "C9b": min(claims.z_score(r["diff"]) for r in fs.values()),
        "C10": max(slope_error(r) for r in cp.values()),
    })  # fmt: skip
    return {k: float(out[k]) for k in CLAIM_QUANTITIES}


def verdict_table(evaluations, structures=None):
    """The claim x press table of ``results/verdict_robustness.csv``.

    Parameters
    ----------
    evaluations : dict
        ``{press id: evaluation}`` (:func:`load_members`).
    structures : dict, optional
        ``{press id: structure name}`` (:func:`load_members`' ``structure``; default
        ``"reference"`` for every press).

    Returns
    -------
    dict
        Columns ``claim, press, structure, quantity, value, rule, paper_value, verdict``
        (lists), one row per claim and press; ``paper_value`` is NaN where the paper prints
        none.
    """
    paper_q = paper_quantities()
    structures = structures or {}
    cols = {k: [] for k in ("claim", "press", "structure", "quantity", "value", "rule",
                            "paper_value", "verdict")}  # fmt: skip
    verdicts = {m: {r["id"]: r["verdict"] for r in member_claims(ev)}
                for m, ev in evaluations.items()}  # fmt: skip
    numbers = {m: claim_numbers(ev) for m, ev in evaluations.items()}
    for cid, (quantity, rule, _) in CLAIM_QUANTITIES.items():
        for member in evaluations:
            row = (cid, member, structures.get(member, REFERENCE_ID), quantity,
                   numbers[member][cid], rule, paper_q.get(cid, math.nan),
                   verdicts[member][cid])  # fmt: skip
            for col, x in zip(cols, row, strict=True):
                cols[col].append(x)
    return cols


def robustness_summary(table, reference=REFERENCE_ID):
    """Per claim, its verdicts across the presses and whether it is robust.

    Parameters
    ----------
    table : dict
        The columns of :func:`verdict_table`.
    reference : str, default "reference"
        The id of the reference press.

    Returns
    -------
    dict
        ``{claim id: {"reference_verdict", "presses", <count per verdict>, "value_min",
        "value_max", "robust", "robust_reference_structure", "structures"}}``; ``robust``
        when every press of every structure gives the reference's verdict,
        ``robust_reference_structure`` when every press of the reference's structure does
        (the ensemble before structures were added), ``structures`` ``{structure: {"presses",
        "agree"}}`` (how many presses of each structure give the reference's verdict).
    """
    out = {}
    structure = table.get("structure", [REFERENCE_ID] * len(table["claim"]))
    for cid in dict.fromkeys(table["claim"]):
        idx = [i for i, c in enumerate(table["claim"]) if c == cid]
        verdicts = [table["verdict"][i] for i in idx]
        values = np.array([table["value"][i] for i in idx], float)
        ref = next(table["verdict"][i] for i in idx if table["press"][i] == reference)
        by = {}
        for i in idx:
            b = by.setdefault(structure[i], {"presses": 0, "agree": 0})
            b["presses"] += 1
            b["agree"] += table["verdict"][i] == ref
        own = by.get(REFERENCE_ID, {"presses": 0, "agree": 0})
        out[cid] = {
            "reference_verdict": ref,
            "presses": len(idx),
            **{v: verdicts.count(v) for v in (claims.REPRODUCED, claims.PARTIAL, claims.NOT)},
            "value_min": float(np.nanmin(values)) if np.any(np.isfinite(values)) else math.nan,
            "value_max": float(np.nanmax(values)) if np.any(np.isfinite(values)) else math.nan,
            "robust": all(v == ref for v in verdicts),
            "robust_reference_structure": own["agree"] == own["presses"],
            "structures": by,
        }
    return out


def press_table(presses, evaluations):
    """Per press: its structure, admissibility, CP-4's saturated fraction and Table 1's
    filling record length (the two facts C9 and Table 4 turn on).

    Parameters
    ----------
    presses : dict
        The presses of :func:`load_members`.
    evaluations : dict
        ``{press id: evaluation}`` (:func:`load_members`).

    Returns
    -------
    dict
        Columns ``press, structure, admissible`` (the rule, or ``"no"``),
        ``cp4_saturated_fraction, table1_filling_samples`` (lists), the reference first; the saturated fraction is NaN
        for a press without an evaluation (one not admissible), the record length comes from
        the evaluation or else from the press's calibration report (the same run: seed 0,
        cycle 0).
    """
    ids = [REFERENCE_ID, *presses]
    cols = {k: [] for k in ("press", "structure", "admissible", "cp4_saturated_fraction",
                            "table1_filling_samples")}  # fmt: skip
    for m in ids:
        ev = evaluations.get(m)
        res = None if ev is None else ev["results"]
        cols["press"].append(m)
        cols["structure"].append(REFERENCE_ID if m == REFERENCE_ID else presses[m]["structure"])
        cols["admissible"].append(
            AS_REFERENCE if m == REFERENCE_ID else presses[m]["admissible"] or "no"
        )
        cols["cp4_saturated_fraction"].append(
            math.nan if res is None else float(res["cp_runs"]["CP-4"]["saturated"])
        )
        cols["table1_filling_samples"].append(
            int(res["identification"]["n_samples_filling_cycle0"]) if res is not None
            else presses.get(m, {}).get("filling_samples", math.nan))  # fmt: skip
    return cols


def robustness_markdown(summary, presses, evaluations=None):
    """The robustness table of ``results/verdict_robustness.md``.

    Parameters
    ----------
    summary : dict
        :func:`robustness_summary`.
    presses : dict
        The presses of :func:`load_members`.
    evaluations : dict, optional
        The evaluations of :func:`load_members`: with them, the table of :func:`press_table`.

    Returns
    -------
    str
        Markdown: per claim the reference's verdict, the verdict counts over the admissible
        presses, the range of the claim's quantity and whether the verdict is robust over the
        reference's structure and over every structure; the presses per structure; one line
        per rejected press with the targets it misses; the per-press facts.
    """
    n_adm = sum(1 for p in presses.values() if p["admissible"])
    structures = dict.fromkeys([REFERENCE_ID, *(p["structure"] for p in presses.values())])
    lines = [
        f"{len(presses)} calibrations, {n_adm} admissible "
        f"({sum(1 for p in presses.values() if p['admissible'] == STRICT)} strictly), over "
        f"{len(structures)} press structures; verdicts on the reference and the admissible ones.",
        "",
        "| claim | quantity | rule | reference verdict | reproduced | partially | not | "
        "quantity across presses | robust, reference structure | robust, every structure |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for cid, s in summary.items():
        quantity, rule, _ = CLAIM_QUANTITIES[cid]
        lines.append(
            f"| {cid} | {quantity} | {rule} | {s['reference_verdict']} | "
            f"{s[claims.REPRODUCED]} | {s[claims.PARTIAL]} | {s[claims.NOT]} | "
            f"{s['value_min']:.3g} .. {s['value_max']:.3g} | "
            f"{'yes' if s['robust_reference_structure'] else '**no**'} | "
            f"{'yes' if s['robust'] else '**no**'} |"
        )
    first = next(iter(summary.values()))["structures"]
    lines += ["", "Presses whose claims are evaluated, per structure (the reference and the "
              "admissible ones): " + ", ".join(f"{k} {v['presses']}" for k, v in first.items())
              + "."]  # fmt: skip
    rejected = {m: p for m, p in presses.items() if not p["admissible"]}
    if rejected:
        lines += ["", "Not admissible (targets missed by more than the reference misses them):", ""]
        lines += [f"- {m}: {'; '.join(p['not_admissible_because'])}" for m, p in rejected.items()]
    shown = [m for m in (evaluations or {}) if m != REFERENCE_ID and not presses[m]["admissible"]]
    if shown:
        short = {"reproduced": "yes", "partially": "part", "not reproduced": "no"}
        verdicts = {m: {r["id"]: r["verdict"] for r in member_claims(evaluations[m])}
                    for m in (REFERENCE_ID, *shown)}  # fmt: skip
        lines += ["", "Verdicts on the structural variants' presses that are not admissible (for "
                  "information, not counted above; yes = reproduced, part = partially, no = not "
                  "reproduced):", "", "| claim | reference | " + " | ".join(shown) + " |",
                  "|---|---|" + "---|" * len(shown)]  # fmt: skip
        for cid in CLAIM_QUANTITIES:
            cells = [short[verdicts[m][cid]] for m in (REFERENCE_ID, *shown)]
            lines.append(f"| {cid} | " + " | ".join(cells) + " |")
    if evaluations is not None:
        t = press_table(presses, evaluations)
        lines += ["", "Per press: CP-4's saturated fraction of the closed-loop fill (C9 needs the "
                  "valve at its bounds) and the Table 1 filling record (samples, cycle 0; Table "
                  "4 implies about 100):", "",
                  "| press | structure | admissible | CP-4 saturated | Table 1 record |",
                  "|---|---|---|---|---|"]  # fmt: skip
        for i, m in enumerate(t["press"]):
            sat, n = t["cp4_saturated_fraction"][i], t["table1_filling_samples"][i]
            lines.append(f"| {m} | {t['structure'][i]} | {t['admissible'][i]} | "
                         + ("–" if math.isnan(sat) else f"{100 * sat:.1f} %") + " | "
                         + ("–" if isinstance(n, float) else f"{n}") + " |")  # fmt: skip
    return "\n".join(lines) + "\n"


def saved_robustness(presses=None, results=None):
    """The saved ensemble judged: its presses, the verdict table and its summary.

    Parameters
    ----------
    presses : str or pathlib.Path, optional
        Folder of the saved presses (default the bundled ``data/presses``, :data:`PRESSES`).
    results : str or pathlib.Path, optional
        Folder of the saved claim evaluations (default :data:`EVALUATIONS`).

    Returns
    -------
    tuple
        ``(presses, table, summary)`` of :func:`load_members`, :func:`verdict_table` and
        :func:`robustness_summary` over the reference and the admissible presses (a variant's
        press that is not admissible is evaluated but not counted); ``table`` and ``summary``
        are None when no evaluation is saved.
    """
    members, evaluations = load_members(presses, results)
    counted = {m: e for m, e in evaluations.items()
               if m == REFERENCE_ID or members[m]["admissible"]}  # fmt: skip
    if not counted:
        return members, None, None
    table = verdict_table(counted, {m: p["structure"] for m, p in members.items()})
    return members, table, robustness_summary(table)


def parameter_spread(presses=None, reference=None):
    """How far the admissible presses of the reference's structure lie from the reference, per
    calibrated parameter.

    Parameters
    ----------
    presses : str or pathlib.Path, optional
        Folder of the saved presses (default the bundled ``data/presses``, :data:`PRESSES`).
    reference : str or pathlib.Path, optional
        The reference press (default ``data/machine_params.json``).

    Returns
    -------
    dict
        ``{parameter: (lowest, highest)}`` of log10(admissible press / reference) in decades
        (the search box is ``+-span``); empty when no press is admissible.
    """
    ref = load_machine_params(reference)
    rows = [
        [math.log10(getattr(p, k) / getattr(ref, k)) for k in calibration.CALIBRATED]
        for _, p in admissible_presses(PRESSES if presses is None else presses, REFERENCE_ID)
    ]
    if not rows:
        return {}
    a = np.array(rows)
    return {k: (float(lo), float(hi))
            for k, lo, hi in zip(calibration.CALIBRATED, a.min(0), a.max(0), strict=True)}  # fmt: skip


#: A parameter whose spread reaches this fraction of the search box's half-width ``span``
#: on some admissible press is near an edge of the box.
NEAR_EDGE = 0.8


def near_edge(spread, span, fraction=NEAR_EDGE):
    """The parameters that reach the edge of the search box on some admissible press.

    Parameters
    ----------
    spread : dict
        :func:`parameter_spread`.
    span : float
        Half-width of the search box (decades).
    fraction : float, default 0.8
        The share of ``span`` that counts as near the edge.

    Returns
    -------
    list of str
        Parameter names, in the order of ``spread``.
    """
    return [k for k, (lo, hi) in spread.items() if max(-lo, hi) >= fraction * span]


def robustness_reading(summary, spread, span, presses=None):
    """The reading of the robustness summary, as notebook 12 prints it.

    Parameters
    ----------
    summary : dict
        :func:`robustness_summary`.
    spread : dict
        :func:`parameter_spread` (the presses of the reference's structure).
    span : float
        Half-width of the search box (decades).
    presses : dict, optional
        The presses of :func:`load_members`: with them, the structures saved without an
        admissible press are named.

    Returns
    -------
    str
        Markdown: the claims robust over the ensemble, the rest with their value ranges, the
        verdicts whose robustness the structural variants changed, and what the ensemble
        leaves out.
    """
    robust = [c for c, s in summary.items() if s["robust"]]
    fragile = [
        f"{c} ({s['value_min']:.3g} .. {s['value_max']:.3g})"
        for c, s in summary.items()
        if not s["robust"]
    ]
    first = next(iter(summary.values()))
    n = first["presses"]
    variants = [k for k in first["structures"] if k != REFERENCE_ID]
    changed = [c for c, s in summary.items() if s["robust_reference_structure"] != s["robust"]]
    lost = {
        c: [k for k, b in s["structures"].items() if b["agree"] < b["presses"]]
        for c, s in summary.items()
        if c in changed
    }
    saved = dict.fromkeys(p["structure"] for p in (presses or {}).values())
    missing = [k for k in saved if k != REFERENCE_ID and k not in first["structures"]]
    structures_text = (
        f"* Across structures: the structural variants with an admissible press "
        f"({', '.join(variants)}) beside the reference's"
        + (
            f"; none of {', '.join(missing)} has one (their presses' verdicts are listed "
            "beside the table, not counted)"
            if missing
            else ""
        )
        + ". "
        + (
            "Robust over the reference's structure but not over every structure: "
            + "; ".join(f"{c} (differs on {', '.join(k)})" for c, k in lost.items())
            + "."
            if changed
            else "No verdict changed its robustness when the variants were added."
        )
        + "\n"
        if variants
        else "* One press structure only: no structural variant is saved.\n"
    )
    return (
        f"* Claims evaluated on {n} presses (the reference and the admissible ones).\n"
        f"* Robust (same verdict on every press of every structure): {', '.join(robust) or 'none'}.\n"
        f"* Not robust: {', '.join(fragile) or 'none'} — the verdict of these "
        "depends on which admissible press stands for the real one; the claims table marks them "
        "in its `robust` column.\n"
        + structures_text
        + "* A robust verdict is robust only over this ensemble: searches around the reference "
        "and around each variant's calibrated press, judged by how well they meet the paper's "
        "static facts. Other structures, or presses far from these, are not in it. "
        f"{len(near_edge(spread, span))} of the {len(spread)} "
        "calibrated parameters reach near an edge of the box on some admissible press of the "
        "reference's structure, so the admissible set is larger than the box: a wider search "
        "could only add disagreement."
    )


def robust_column(rows, summary):
    """The claims table's ``robust`` column.

    Parameters
    ----------
    rows : list of dict
        Claims rows (:func:`molding.reporting.claims.evaluate_claims` and C9b).
    summary : dict or None
        :func:`robustness_summary` of the saved ensemble (None when none is saved).

    Returns
    -------
    list of str
        Per row ``"yes (N presses)"``, ``"no (r reproduced, p partially, n not, of N)"`` or
        ``"not assessed"`` (no ensemble saved, or the reference verdict differs from the row's).
    """
    out = []
    for r in rows:
        s = None if summary is None else summary.get(r["id"])
        if s is None or s["reference_verdict"] != r["verdict"]:
            out.append("not assessed")
        elif s["robust"]:
            out.append(f"yes ({s['presses']} presses)")
        else:
            out.append(f"no ({s[claims.REPRODUCED]} reproduced, {s[claims.PARTIAL]} partially, "
                       f"{s[claims.NOT]} not, of {s['presses']})")  # fmt: skip
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(
        prog="python -m molding.ensemble", description=__doc__.splitlines()[0]
    )
    ap.add_argument("--k", type=int, default=K, help=f"calibrations (default {K})")
    ap.add_argument("--maxiter", type=int, default=MAXITER)
    ap.add_argument("--popsize", type=int, default=POPSIZE)
    ap.add_argument("--span", type=float, default=SPAN, help="decades around the reference")
    ap.add_argument(
        "--variants",
        nargs="*",
        default=list(VARIANTS),
        help=f"structural variants (default {' '.join(VARIANTS)}; none: no variant)",
    )
    ap.add_argument("--around", type=int, default=AROUND,
                    help=f"presses searched around each variant (default {AROUND})")  # fmt: skip
    ap.add_argument("--workers", type=int, help="LocalCluster worker processes (default: cores)")
    ap.add_argument("--scheduler", help="an existing Dask scheduler, tcp://host:port")
    ap.add_argument("--presses", default=None, help="default data/presses (the checkout's)")
    ap.add_argument("--results", default=None, help="default results/ensemble")
    ap.add_argument("--quick", action="store_true", help="the tiny ensemble of make test")
    ap.add_argument("--reevaluate", action="store_true",
                    help="first recompute the saved presses' reports (parameters unchanged)")  # fmt: skip
    a = ap.parse_args(argv)
    if a.reevaluate:
        reevaluate(a.presses)
    kw = dict(k=a.k, maxiter=a.maxiter, popsize=a.popsize, span=a.span,
              variants=tuple(a.variants), around=a.around)  # fmt: skip
    budget = None
    if a.quick:
        kw = {k: QUICK[k] for k in ("k", "maxiter", "popsize", "span", "variants", "around",
                                    "variant_search")}  # fmt: skip
        budget = QUICK["budget"]
    # the saved studies run on the bundled presses (notebooks 06 and 13 read them from there)
    bundled = not (a.quick or a.presses or a.results)
    status = run(**kw, presses=a.presses, results=a.results, budget=budget, workers=a.workers,
                 scheduler=a.scheduler, saved=bundled)  # fmt: skip
    ok = [m for m, s in status.items() if s]
    print(f"{len(ok)} of {len(status)} presses admissible (reference included): "
          f"{sum(1 for s in status.values() if s == STRICT)} strictly")  # fmt: skip
    for f in sorted(_writable(a.presses).glob("*.json")):
        pv = json.loads(f.read_text(encoding="utf-8"))["provenance"]
        if not pv.get("admissible"):
            print(f"  {f.stem} not admissible: {'; '.join(pv.get('not_admissible_because', []))}")
    return 0
