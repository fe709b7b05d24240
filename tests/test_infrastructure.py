import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from molding.paper import tables as paper
from molding.reporting.run_notebooks import KERNEL_DISPLAY_NAME, join_streams, strip_volatile
from molding.utils import paths


def test_strip_volatile_removes_run_dependent_metadata(tmp_path):
    nb = {
        "cells": [
            {
                "cell_type": "code",
                "metadata": {
                    "execution": {"iopub.execute_input": "2026-01-01T00:00:00Z"},
                    "papermill": {"duration": 1.0, "start_time": "x", "status": "completed"},
                    "tags": ["parameters"],
                },
                "source": "x = 1",
            }
        ],
        "metadata": {"papermill": {"duration": 3.0, "start_time": "x", "parameters": {"a": 1}}},
    }
    path = tmp_path / "n.ipynb"
    path.write_text(json.dumps(nb))
    strip_volatile(path)
    out = json.loads(path.read_text())
    assert out["cells"][0]["metadata"] == {"tags": ["parameters"]}
    assert out["metadata"]["papermill"] == {"parameters": {"a": 1}}
    first = path.read_bytes()
    strip_volatile(path)
    assert path.read_bytes() == first


def test_printing_flushed_in_pieces_is_written_as_one_output():
    def stream(name, *lines):
        return {"name": name, "output_type": "stream", "text": list(lines)}

    image = {"output_type": "display_data", "data": {"image/png": "x"}, "metadata": {}}
    pieces = [
        stream("stdout", "a\n", "b"),  # a print cut mid-line by a flush
        stream("stdout", "c\n", "d\n"),
        stream("stderr", "warning\n"),
        stream("stdout", "e\n"),
        image,
        stream("stdout", "f\n"),
        stream("stdout", "g\n"),
    ]
    assert join_streams(pieces) == [
        stream("stdout", "a\n", "bc\n", "d\n"),
        stream("stderr", "warning\n"),
        stream("stdout", "e\n"),
        image,
        stream("stdout", "f\n", "g\n"),
    ]
    whole = [stream("stdout", "a\n", "bc\n", "d\n")]
    assert join_streams([dict(o) for o in whole]) == whole  # one piece stays as it is


def test_paper_loader_names_missing_and_bad_columns(tmp_path, monkeypatch):
    (tmp_path / "table4_prediction_errors.csv").write_text(
        "model_order,equation,forgetting,vn,fpe_MPa2\n1,12,0.75,0.147,0.153\n"
    )
    monkeypatch.setattr(paper, "PAPER", tmp_path)
    with pytest.raises(ValueError, match="vn_MPa2"):
        paper.table4()
    (tmp_path / "table4_prediction_errors.csv").write_text(
        "model_order,equation,forgetting,vn_MPa2,fpe_MPa2\n1,12,abc,0.147,0.153\n"
    )
    with pytest.raises(ValueError, match="forgetting"):
        paper.table4()


NOTEBOOKS = sorted((paths.ROOT / "notebooks").glob("[0-9][0-9]-*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name[:2])
def test_committed_notebooks_are_what_a_person_runs(path):
    """No injected parameters cell (it would override the interactive defaults), and the
    kernelspec as JupyterLab writes it (opening and saving changes nothing)."""
    nb = json.loads(path.read_text(encoding="utf-8"))
    tags = [t for c in nb["cells"] for t in c["metadata"].get("tags", [])]
    assert "injected-parameters" not in tags
    assert tags.count("parameters") == 1
    assert nb["metadata"]["kernelspec"] == {
        "display_name": KERNEL_DISPLAY_NAME,
        "language": "python",
        "name": "python3",
    }
    params = next(c for c in nb["cells"] if "parameters" in c["metadata"].get("tags", []))
    src = "".join(params["source"])
    for name in ("progress", "interactive"):
        if f"{name} = " in src:
            assert f"{name} = True" in src  # the person's default; headless runs turn it off
            setup = "".join("".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code")
            assert f"{name} = {name} and not paths.headless()" in setup


def test_kernel_display_name_is_ipykernels():
    from jupyter_client.kernelspec import KernelSpecManager

    spec = KernelSpecManager().get_kernel_spec("python3")
    assert spec.display_name == KERNEL_DISPLAY_NAME


def test_headless_follows_the_environment(monkeypatch):
    monkeypatch.delenv(paths.HEADLESS_ENV, raising=False)
    assert not paths.headless()
    monkeypatch.setenv(paths.HEADLESS_ENV, "0")
    assert not paths.headless()
    monkeypatch.setenv(paths.HEADLESS_ENV, "1")
    assert paths.headless()


def test_a_headless_kernel_sees_the_flag(tmp_path, monkeypatch):
    """run_notebooks sets the flag in its own environment, which papermill's kernels inherit:
    a notebook run through it reports headless and gets no injected cell."""
    import nbformat

    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {
        "display_name": "Python 3",
        "language": "python",
        "name": "python3",
    }
    nb.cells = [
        nbformat.v4.new_code_cell("interactive = True", metadata={"tags": ["parameters"]}),
        nbformat.v4.new_code_cell(
            "from molding.utils import paths\ninteractive = interactive and not paths.headless()\n"
            "print('interactive', interactive)"
        ),
    ]
    path = tmp_path / "01-probe.ipynb"
    nbformat.write(nb, path)
    from molding.reporting import run_notebooks

    monkeypatch.delenv(paths.HEADLESS_ENV, raising=False)  # restored after the test
    timings = tmp_path / "timings.json"
    assert run_notebooks.main(["--jobs", "1", "--timings", str(timings), str(path)]) == 0
    seconds = json.loads(timings.read_text())
    assert list(seconds) == ["01-probe.ipynb"] and 0 < seconds["01-probe.ipynb"] < 600
    out = json.loads(path.read_text(encoding="utf-8"))
    assert "injected-parameters" not in [
        t for c in out["cells"] for t in c["metadata"].get("tags", [])
    ]
    assert "interactive False" in "".join(out["cells"][1]["outputs"][0]["text"])
    assert out["metadata"]["kernelspec"]["display_name"] == KERNEL_DISPLAY_NAME


def _started_at(nb):
    """A stand-in notebook run for the scheduler test: when it started (s since the epoch)."""
    import time

    start = time.time()
    time.sleep(0.05)
    return start


def test_schedule_starts_the_longest_first_and_a_dependent_once_its_needs_are_done(tmp_path):
    from molding.reporting import run_notebooks

    def notebook(name, needs=()):
        path = tmp_path / f"{name}.ipynb"
        meta = {"molding": {"needs": list(needs)}} if needs else {}
        path.write_text(json.dumps({"cells": [], "metadata": meta}))
        return path

    nbs = [notebook("01-a", needs=["02-b"]), notebook("02-b"), notebook("03-c"), notebook("04-d")]
    started = run_notebooks.schedule(nbs, _started_at, 1, {"04-d.ipynb": 10.0})
    assert list(started) == [nb.name for nb in nbs]  # reported in the given order
    order = sorted(started, key=started.get)
    assert order == ["04-d.ipynb", "02-b.ipynb", "01-a.ipynb", "03-c.ipynb"]
    loop = [notebook("05-e", needs=["06-f"]), notebook("06-f", needs=["05-e"])]
    with pytest.raises(ValueError, match="wait on each other"):
        run_notebooks.schedule(loop, _started_at, 2)


def test_notebook_kernels_run_on_unix_sockets():
    """papermill's and nbval's kernels use IPC, not TCP ports two kernels could race for."""
    import nbval.kernel

    from molding.reporting import run_notebooks

    assert nbval.kernel.KernelManager is run_notebooks.IPCSyncKernelManager
    for cls in (run_notebooks.IPCKernelManager, run_notebooks.IPCSyncKernelManager):
        km = cls(kernel_name="python3")
        assert km.transport == "ipc" and km.ip.endswith("-ipc")
        assert "molding-kernel-" in km.ip and km.ip != cls(kernel_name="python3").ip


def test_top_level_exports_are_the_subpackages_public_names():
    """Every name of a subpackage's ``__all__`` is a name of ``molding`` (three renamed), the
    subpackage's own object; no two subpackages export one name."""
    import importlib

    import molding

    seen = []
    for pkg in molding.SUBPACKAGES:
        sub = importlib.import_module(f"molding.{pkg}")
        renamed = {there: top for top, (p, there) in molding.RENAMED.items() if p == pkg}
        for name in getattr(sub, "__all__", ()):
            top = renamed.get(name, name)
            assert getattr(molding, top) is getattr(sub, name), (pkg, name)
            seen.append(top)
    assert len(set(seen)) == len(seen)  # no name exported twice
    assert molding.__all__ == [*molding.SUBPACKAGES, *seen]
    assert set(molding.SUBPACKAGES) == {
        p.parent.name for p in Path(molding.__file__).parent.glob("*/__init__.py")
    }
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        molding.not_a_name  # noqa: B018


def test_import_molding_is_light():
    """``import molding`` loads no subpackage (PEP 562): neither numba, numpy nor Dask."""
    code = (
        "import sys, molding; heavy = {'numpy', 'numba', 'matplotlib', 'distributed', 'scipy'};"
        "print(sorted(heavy & set(sys.modules)), [m for m in sys.modules if m.startswith('molding.')])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[] []"


def test_api_table_names_are_importable_from_molding():
    """Every function, class and constant the API table of the architecture page names
    (outside the parentheses that list methods and arguments) is a name of ``molding``."""
    import molding

    text = (paths.ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    table = text.split("## API overview", 1)[1].split("\n\n", 2)[1]
    names = set()
    for row in table.splitlines()[2:]:
        cell = row.split("|")[2]
        while re.search(r"\([^()]*\)", cell):  # drop (args) and (`method`, ...) lists
            cell = re.sub(r"\([^()]*\)", "", cell)
        names |= set(re.findall(r"`(?!python )([A-Za-z_]\w*)", cell))
    assert len(names) > 80
    assert sorted(n for n in names if not hasattr(molding, n)) == []


@pytest.mark.parametrize("command", ["molding.calibration", "molding.ensemble"])
def test_the_commands_the_provenance_names_still_run(command):
    """``data/machine_params.json`` and ``data/presses/*.json`` name these commands."""
    out = subprocess.run(
        [sys.executable, "-m", command, "--help"], capture_output=True, text=True, check=True
    )
    assert out.stdout.startswith(f"usage: python -m {command}")
