"""molding as a library outside this checkout: the wheel, installed into a throw-away
environment in a temporary folder, runs the README's API example and ``python -m molding
identify`` there, reads its bundled (calibrated) press, and writes nothing into its
site-packages.

Nothing is downloaded: the wheel is built with ``.venv``'s setuptools (``--no-build-isolation
--no-index``), installed without dependencies, and the environment finds numpy, numba and the
rest in ``.venv``'s site-packages through a ``.pth`` line (which does not run ``.venv``'s own
``.pth`` files, so the editable install of the checkout cannot shadow the wheel).
"""

import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from molding.utils import paths

ROOT = paths.ROOT
SOURCES = ("molding", "data", "pyproject.toml", "README.md")


def readme_example():
    """The Python block after ``<!-- api-example -->`` in the README."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    m = re.search(r"<!-- api-example -->\n```python\n(.*?)```", text, re.S)
    assert m, "README.md: no API example block"
    return m.group(1)


def testbed_example():
    """The Python block after ``<!-- testbed-example -->`` in ``docs/testbed.md``."""
    text = (ROOT / "docs" / "testbed.md").read_text(encoding="utf-8")
    m = re.search(r"<!-- testbed-example -->\n```python\n(.*?)```", text, re.S)
    assert m, "docs/testbed.md: no example block"
    return m.group(1)


def _run(args, **kw):
    out = subprocess.run(args, capture_output=True, text=True, **kw)
    assert out.returncode == 0, f"{args}\n{out.stdout}\n{out.stderr}"
    return out.stdout


def _snapshot(folder):
    return {
        str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns)
        for p in sorted(folder.rglob("*"))
        if p.is_file() or p.is_symlink()
    }


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    base = tmp_path_factory.mktemp("install")
    assert ROOT not in base.parents
    src = base / "src"
    src.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "build")
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name, symlinks=True, ignore=ignore)
        else:
            shutil.copy2(ROOT / name, src / name)
    wheels = base / "wheels"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input"]
    _run([*pip, "wheel", "--quiet", "--no-build-isolation", "--no-deps", "--no-index",
          "-w", str(wheels), str(src)])  # fmt: skip
    (wheel,) = wheels.glob("molding-*.whl")
    venv = base / "env"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)])
    python = venv / "bin" / "python"
    _run([*pip, "--python", str(python), "install", "--quiet", "--no-deps", "--no-index",
          str(wheel)])  # fmt: skip
    site = Path(
        _run(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]
        ).strip()
    )
    (site / "zz-molding-test-deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    home = base / "home"
    work = base / "work"
    home.mkdir()
    work.mkdir()
    keep = {k: os.environ[k] for k in ("PATH", "LANG", "LC_ALL", "TMPDIR") if k in os.environ}
    environ = {**keep, "HOME": str(home), "XDG_CACHE_HOME": str(home / "cache"),
               "MPLBACKEND": "Agg", "MPLCONFIGDIR": str(home / "mpl")}  # fmt: skip
    before = _snapshot(site)
    return {"python": python, "site": site, "work": work, "home": home, "environ": environ,
            "before": before, "wheel": wheel}  # fmt: skip


def _python(env, code):
    return _run([str(env["python"]), "-c", code], cwd=env["work"], env=env["environ"])


def test_the_wheel_carries_the_data_and_one_version(env):
    import zipfile

    names = zipfile.ZipFile(env["wheel"]).namelist()
    data = sorted(n for n in names if n.startswith("molding/data/"))
    committed = sorted(
        "molding/" + str(p.relative_to(ROOT)) for p in (ROOT / "data").rglob("*") if p.is_file()
    )
    assert data == committed
    import molding

    assert env["wheel"].name.startswith(f"molding-{molding.__version__}-")


def test_installed_package_runs_the_readme_example_and_writes_nothing_into_itself(env):
    code = readme_example()
    out = _python(env, code)
    assert "filling RMS error" in out and "(compiled engine)" in out
    assert (env["work"] / "cp2.svg").stat().st_size > 10_000
    info = json.loads(_python(env, (
        "import json, molding\n"
        "from molding.utils import jit, paths\n"
        "p = molding.load_machine_params()\n"
        "print(json.dumps({'file': molding.__file__, 'root': str(paths.ROOT), 'data': str(paths.DATA),"
        " 'results': str(paths.results()), 'cache': str(jit.CACHE_DIR),"
        " 'params': p.to_json(), 'version': molding.__version__}))\n"
    )))  # fmt: skip
    site = env["site"]
    assert Path(info["file"]).is_relative_to(site), info["file"]  # not the editable checkout
    assert info["root"] == "None" and Path(info["data"]).is_relative_to(site)
    assert Path(info["results"]) == env["work"] / "results"
    assert Path(info["cache"]).is_relative_to(env["home"] / "cache" / "molding")
    assert list(Path(info["cache"]).rglob("*.nbi")), "no numba cache in the user cache folder"
    from molding import __version__, load_machine_params

    assert info["version"] == __version__
    assert info["params"] == load_machine_params().to_json()  # the calibrated press
    assert _snapshot(site) == env["before"], "the example wrote into site-packages"


def test_installed_identify_command_on_the_example_record(env):
    record = env["work"] / "table1_cycle.csv"
    shutil.copy2(ROOT / "data" / "examples" / "table1_cycle.csv", record)
    out = _run([str(env["python"]), "-m", "molding", "identify", record.name], cwd=env["work"],
               env=env["environ"])  # fmt: skip
    assert "Table 4 (eq 35" in out and "STR design (eq 26)" in out
    report = json.loads((env["work"] / "table1_cycle-identify" / "identify.json").read_text())
    from molding.experiments import records

    here = records.identify_record(records.read_record(records.EXAMPLE))
    assert report["design"]["g0_percent_per_MPa"] == pytest.approx(
        here["design"]["g0_percent_per_MPa"], rel=5e-6
    )
    assert _snapshot(env["site"]) == env["before"], "identify wrote into site-packages"


def test_installed_testbed_runs_its_example_and_every_route(env):
    out = _python(env, testbed_example())
    lines = [line for line in out.splitlines() if " RMS " in line]
    assert len(lines) == 13 and lines[0].startswith("reference")
    out = _python(env, (
        "import gymnasium as gym, numpy as np, control as ct, molding\n"
        "import molding.testbed  # registers the id\n"
        "env = gym.make('molding/CavityPressure-v0', press='s01')\n"
        "obs, info = env.reset(seed=1)\n"
        "n = sum(1 for _ in iter(lambda: env.step(np.array([30.0]))[2], True)) + 1\n"
        "loop = molding.press_feedback(ct.tf([2.4, -2.0], [1.0, -1.0], 0.02))\n"
        "r = ct.input_output_response(loop, np.arange(250) * 0.02, U=np.zeros((0, 250)), X0=loop.x0)\n"
        "print(info['press'], n, r.outputs.shape)\n"
    ))  # fmt: skip
    assert out.split() == ["s01", "250", "(10,", "250)"]
    assert _snapshot(env["site"]) == env["before"], "the testbed wrote into site-packages"
