"""Run numbered notebooks headlessly with papermill and strip volatile metadata.

Usage::

    python -m molding.reporting.run_notebooks [--quick] [--output-dir DIR] [--timings FILE]
                                    notebooks/01-*.ipynb ...

Without ``--output-dir`` the executed notebooks are written back in place (as
``make reproduce`` does); ``--quick`` passes ``quick=True`` to each notebook's
``parameters`` cell (``make test``). Runs are headless: the environment variable
``MOLDING_HEADLESS=1`` reaches every kernel, and the notebooks turn off their
progress bars and live widgets themselves (:func:`molding.utils.paths.headless`), so
``make reproduce`` injects no parameters cell into the committed notebooks.
``--jobs N`` runs up to N notebooks at once, each in its own kernel; a notebook
that reads the results of others names them in its metadata (``"molding":
{"needs": ["02-...", ...]}``) and starts once they have finished. With
``--timings FILE`` from an earlier run, the longest notebooks start first
(:func:`schedule`); without one (a fresh clone), the per-notebook times of the committed
``results/bench.json`` (``make bench``'s ``reproduce [...]`` rows: :func:`default_seconds`)
set the order. Timestamps,
durations and execution timing that papermill and nbclient stamp into a
notebook are removed, the pieces in which a kernel flushed one cell's printing
are joined (:func:`join_streams`), and the kernelspec is written as JupyterLab
writes it, so that a rerun is bit-identical and opening and saving a notebook
changes nothing.
A cell that runs past ``--cell-timeout`` seconds fails the run instead of
blocking it.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import uuid
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from functools import partial
from pathlib import Path

from jupyter_client.manager import AsyncKernelManager, KernelManager
from jupyter_core.paths import jupyter_runtime_dir

from molding.utils import paths
from molding.utils.paths import HEADLESS_ENV

#: s; far above the longest cell of a full run, so a cell past this is hung, not slow.
CELL_TIMEOUT = 900
VOLATILE_CELL_KEYS = ("execution", "papermill")
#: The kernelspec display name of ipykernel's python3 kernel (JupyterLab rewrites it on open).
KERNEL_DISPLAY_NAME = "Python 3 (ipykernel)"
VOLATILE_NB_PAPERMILL = (
    "start_time",
    "end_time",
    "duration",
    "input_path",
    "output_path",
    "environment_variables",
    "version",
)


def strip_volatile(path: Path) -> None:
    """Remove run-dependent metadata from an executed notebook in place."""
    nb = json.loads(path.read_text(encoding="utf-8"))
    nb.get("metadata", {}).pop("widgets", None)  # widget state carries random model ids
    pm = nb.get("metadata", {}).get("papermill", {})
    for key in VOLATILE_NB_PAPERMILL:
        pm.pop(key, None)
    ks = nb.get("metadata", {}).get("kernelspec")
    if ks and ks.get("name") == "python3":
        ks["display_name"] = KERNEL_DISPLAY_NAME  # as JupyterLab writes it on save
    for cell in nb.get("cells", []):
        for key in VOLATILE_CELL_KEYS:
            cell.get("metadata", {}).pop(key, None)
        if "outputs" in cell:
            cell["outputs"] = join_streams(cell["outputs"])
        if "injected-parameters" in cell.get("metadata", {}).get("tags", []):
            cell["id"] = "injected-parameters"  # papermill draws a random id for it
            src = "".join(cell["source"]).rstrip("\n")  # formatted as ruff formats cells
            cell["source"] = src.splitlines(keepends=True)
    path.write_text(
        json.dumps(nb, indent=1, ensure_ascii=False, sort_keys=True) + "\n", encoding="utf-8"
    )


def join_streams(outputs: list) -> list:
    """``outputs`` with every run of consecutive stream outputs of one name (stdout,
    stderr) joined into one: the kernel flushes its buffer on a timer, so where a cell's
    printing is cut into pieces depends on how long the work between two prints took."""
    joined = []
    for out in outputs:
        prev = joined[-1] if joined else None
        if (
            prev is not None
            and out.get("output_type") == prev.get("output_type") == "stream"
            and out.get("name") == prev.get("name")
        ):
            text = "".join(prev["text"]) + "".join(out["text"])
            prev["text"] = text.splitlines(keepends=True)  # lines, as nbformat writes them
        else:
            joined.append(out)
    return joined


def _on_unix_sockets(base):
    """``base`` (a jupyter_client kernel manager) with the kernel's sockets on Unix sockets,
    not TCP ports: kernels started at once over TCP may draw the same free port, and the
    kernel that loses the race dies ("Address already in use")."""

    class Manager(base):
        def __init__(self, **kwargs):
            super().__init__(transport="ipc", **kwargs)
            # the socket files' prefix: one per kernel (the default is the working directory's
            # "kernel-ipc", which two notebooks in one directory would share)
            os.makedirs(jupyter_runtime_dir(), exist_ok=True)
            self.ip = os.path.join(jupyter_runtime_dir(), f"molding-kernel-{uuid.uuid4()}-ipc")

    Manager.__name__ = Manager.__qualname__ = f"IPC{base.__name__}"
    return Manager


#: papermill's (nbclient's) kernel manager on Unix sockets.
IPCKernelManager = _on_unix_sockets(AsyncKernelManager)
#: nbval's kernel manager on Unix sockets (installed by the repository's ``conftest.py``).
IPCSyncKernelManager = _on_unix_sockets(KernelManager)


def run_one(nb: Path, output_dir, params, timeout) -> float:
    """Execute one notebook with papermill (in place, or into ``output_dir``) and strip it;
    return its wall time (s)."""
    import papermill as pm

    out = nb if output_dir is None else output_dir / nb.name
    out.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    print(f"[papermill] {nb} -> {out}", flush=True)
    known = pm.inspect_notebook(str(nb))  # pass only the parameters the notebook declares
    pm.execute_notebook(
        str(nb),
        str(out),
        parameters={k: val for k, val in params.items() if k in known},
        kernel_name="python3",
        cwd=str(nb.parent.resolve()),
        progress_bar=False,
        execution_timeout=timeout,
        kernel_manager_class="molding.reporting.run_notebooks.IPCKernelManager",  # see _on_unix_sockets
    )
    strip_volatile(out)
    seconds = time.perf_counter() - t0
    print(f"[papermill] {nb.name} done in {seconds:.1f} s", flush=True)
    return seconds


def needs(path: Path) -> list:
    """The notebooks whose results ``path`` reads (its ``molding.needs`` metadata)."""
    nb = json.loads(path.read_text(encoding="utf-8"))
    return list(nb.get("metadata", {}).get("molding", {}).get("needs", []))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("notebooks", nargs="*", type=Path)
    parser.add_argument(
        "--quick", action="store_true", help="pass quick=True (small run for tests)"
    )
    parser.add_argument("--output-dir", type=Path, default=None)
    parser.add_argument(
        "--cell-timeout",
        type=int,
        default=CELL_TIMEOUT,
        help=f"fail a cell that runs longer than this many seconds (default {CELL_TIMEOUT})",
    )
    parser.add_argument(
        "--timings",
        type=Path,
        default=None,
        help="write each notebook's wall time (s) to this JSON file",
    )
    parser.add_argument(
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        help="notebooks run at once (default: the number of cores)",
    )
    args = parser.parse_args(argv)
    if not args.notebooks:
        print("run_notebooks: no notebooks to run")
        return 0
    # headless: the kernels inherit MOLDING_HEADLESS, so the notebooks turn off progress bars
    # and live widgets themselves (paths.headless()); no parameters cell is injected unless a
    # run changes a parameter (--quick, --output-dir)
    os.environ[HEADLESS_ENV] = "1"
    params = {}
    if args.quick:
        params["quick"] = True
    if args.output_dir is not None:
        # quick runs write their results and figures below output_dir, never over the committed ones
        params["output_dir"] = str(args.output_dir.resolve())

    job = partial(run_one, output_dir=args.output_dir, params=params, timeout=args.cell_timeout)
    earlier = {}
    if args.timings is not None and args.timings.is_file():
        try:
            earlier = json.loads(args.timings.read_text())
        except ValueError:
            earlier = {}
    earlier = earlier or default_seconds()
    seconds = schedule(args.notebooks, job, max(1, args.jobs), earlier)
    if args.timings is not None:
        args.timings.write_text(json.dumps(seconds, indent=1))
    return 0


def default_seconds(bench=None) -> dict:
    """``{notebook file name: seconds}`` from the committed benchmark, for a clone without
    timings of its own.

    Parameters
    ----------
    bench : path, optional
        ``make bench``'s JSON (default ``results/bench.json`` of the checkout): its rows
        ``reproduce [<notebook stem>]``.

    Returns
    -------
    dict
        Empty when the file is missing or unreadable (then the given order holds).
    """
    bench = Path(paths.output_root() / "results" / "bench.json" if bench is None else bench)
    try:
        rows = json.loads(bench.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    out = {}
    for key, row in rows.items():
        if key.startswith("reproduce [") and key.endswith("]") and isinstance(row, dict):
            out[key[len("reproduce [") : -1] + ".ipynb"] = float(row.get("value", 0.0))
    return out


def schedule(notebooks, job, jobs, earlier=None) -> dict:
    """Run ``job(nb)`` for every notebook, ``jobs`` at a time; return ``{name: seconds}``.

    A notebook starts once every notebook it :func:`needs` (among those run) has
    finished. Of the ready ones, the longest in ``earlier`` (``{name: seconds}``
    of an earlier run, e.g. the ``--timings`` file) starts first, the others in
    the given order, so that a long notebook does not run alone at the end.
    The first failure is raised (after the running notebooks have finished).
    """
    earlier = earlier or {}
    stems = {nb.stem for nb in notebooks}
    waiting = list(notebooks)
    finished, seconds, running = set(), {}, {}

    def ready():
        out = [nb for nb in waiting if all(n in finished or n not in stems for n in needs(nb))]
        return sorted(out, key=lambda nb: -earlier.get(nb.name, 0.0))  # stable: given order

    # processes, not threads: papermill changes the working directory of its process
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        while waiting or running:
            for nb in ready()[: jobs - len(running)]:
                waiting.remove(nb)
                running[pool.submit(job, nb)] = nb
            if not running:
                raise ValueError(f"notebooks wait on each other: {[nb.name for nb in waiting]}")
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                nb = running.pop(future)
                seconds[nb.name] = future.result()  # re-raises a failure
                finished.add(nb.stem)
    return {nb.name: seconds[nb.name] for nb in notebooks}


if __name__ == "__main__":
    sys.exit(main())
