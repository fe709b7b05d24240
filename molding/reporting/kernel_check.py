"""Check that the notebooks' outputs do not depend on the BLAS kernel (``make check-kernels``).

Usage::

    python -m molding.reporting.kernel_check --output-dir DIR [--reuse] notebooks/*.ipynb

OpenBLAS (numpy's and scipy's) picks a kernel for the processor at run time, or the one
``OPENBLAS_CORETYPE`` forces, and kernels differ in the last bits of their sums. The
quick notebook runs (``make notebooks-test``: papermill with ``quick=True``, results and
figures written below ``DIR``) are run under OpenBLAS's default kernel (the variable
unset, whatever the machine set) and under its oldest x86-64 kernel
(``OPENBLAS_CORETYPE=Prescott``, one thread), and the sha256 of every file they wrote
(executed notebooks, results, figures) is compared: any difference fails the check,
listing the files. With ``--reuse``, the quick run already in ``DIR`` (``make test``'s own)
is the default-kernel run when this environment forces no kernel, so that only the
Prescott run is added. Both runs write to the same path, since the path is a notebook
parameter; the default run is kept beside it as ``DIR-default``. The check runs on x86-64 only (Prescott is an x86 kernel) and says so
elsewhere. The kernel each run detected is printed (threadpoolctl).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import shutil
import subprocess
import sys
from pathlib import Path

#: The variables that force OpenBLAS's kernel (and its cache size with it).
KERNEL_VARIABLES = ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")
#: OpenBLAS's oldest x86-64 kernel, and one thread (no thread-count effect either).
OLDEST = {"OPENBLAS_CORETYPE": "Prescott", "OPENBLAS_NUM_THREADS": "1"}
_DETECT = (
    "import json, numpy, scipy.linalg, threadpoolctl; "
    "print(json.dumps(sorted({(i['filepath'].rsplit('/', 1)[-1], i.get('architecture') or '?', i['num_threads'])"
    " for i in threadpoolctl.threadpool_info() if i['internal_api'] == 'openblas'})))"
)


def environment(kernel=None):
    """The process environment with the kernel variables removed, then ``kernel`` set.

    Parameters
    ----------
    kernel : dict, optional
        Variables to set (e.g. :data:`OLDEST`); None: OpenBLAS's default kernel.

    Returns
    -------
    dict
    """
    env = {k: val for k, val in os.environ.items() if k not in KERNEL_VARIABLES}
    env.update(kernel or {})
    return env


def detected(env):
    """``[(library, kernel, threads)]`` of every OpenBLAS that numpy and scipy load under ``env``."""
    out = subprocess.run(
        [sys.executable, "-c", _DETECT], env=env, capture_output=True, text=True, check=True
    )
    return [tuple(x) for x in json.loads(out.stdout)]


def hashes(folder):
    """``{relative path: sha256}`` of every file below ``folder``."""
    folder = Path(folder)
    return {
        str(f.relative_to(folder)): hashlib.sha256(f.read_bytes()).hexdigest()
        for f in sorted(folder.rglob("*"))
        if f.is_file()
    }


def quick_run(notebooks, output_dir, env):
    """Run the quick notebook runs into ``output_dir`` (emptied first) under ``env``."""
    shutil.rmtree(output_dir, ignore_errors=True)
    cmd = [sys.executable, "-m", "molding.reporting.run_notebooks", "--quick"]
    cmd += ["--output-dir", str(output_dir), *map(str, notebooks)]
    subprocess.run(cmd, env=dict(env, MPLBACKEND="Agg"), check=True)


def differences(first, second):
    """The files whose hashes differ, or that only one run wrote, sorted."""
    return sorted(k for k in first.keys() | second.keys() if first.get(k) != second.get(k))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("notebooks", nargs="+", type=Path)
    parser.add_argument("--output-dir", type=Path, required=True)
    parser.add_argument(
        "--reuse",
        action="store_true",
        help="take the quick run in --output-dir as the default run if no kernel is forced",
    )
    args = parser.parse_args(argv)
    if platform.machine().lower() not in ("x86_64", "amd64"):
        print(
            f"check-kernels: skipped on {platform.machine()}: OPENBLAS_CORETYPE=Prescott "
            "is an x86-64 kernel, so there is no oldest kernel to compare with here"
        )
        return 0
    runs = {}
    for name, kernel in (("default", None), ("Prescott", OLDEST)):
        env = environment(kernel)
        print(f"check-kernels: {name} run, OpenBLAS kernels detected: {detected(env)}", flush=True)
        reuse = args.reuse and not any(k in os.environ for k in KERNEL_VARIABLES)
        if name == "default" and reuse and args.output_dir.is_dir():
            print(f"check-kernels: the default run is the one in {args.output_dir}", flush=True)
        else:
            quick_run(args.notebooks, args.output_dir, env)
        runs[name] = hashes(args.output_dir)
        if name == "default":  # the second run writes to the same path (a notebook parameter)
            keep = args.output_dir.with_name(args.output_dir.name + "-default")
            shutil.rmtree(keep, ignore_errors=True)
            args.output_dir.rename(keep)
    diff = differences(runs["default"], runs["Prescott"])
    if diff:
        print(f"check-kernels: {len(diff)} of {len(runs['default'])} files differ between kernels:")
        print("\n".join(f"  {f}" for f in diff))
        return 1
    print(f"check-kernels: bit-identical under both kernels ({len(runs['default'])} files)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
