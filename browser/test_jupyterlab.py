"""The notebooks as a person meets them: JupyterLab in headless Chromium (``make test-browser``).

Starts JupyterLab from ``.venv`` on 127.0.0.1 (a free port, a random token, kernels on Unix
sockets, autosave off, every cell rendered) on the committed notebooks, drives Debian's
Chromium through Playwright, and stops the server and its kernels whatever happens. Checks:

* every notebook opens without console or page errors, shows as many images as its
  file holds, renders every formula (no raw ``$...$`` left), is not marked modified
  once its kernel is idle, and saved unchanged leaves ``git status`` clean;
* ``10-explore``: "Run All" on a fresh kernel shows six sliders, and moving one with
  the keyboard redraws the figure and changes the metrics line within a few seconds.

Screenshots go to ``.venv/browser/`` (ignored by git); the path is printed.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9][0-9]-*.ipynb"))
#: Lab settings: no autosave (a test run must never write a notebook) and every cell
#: rendered (JupyterLab 4 otherwise renders only the cells in view).
SETTINGS = {
    "@jupyterlab/docmanager-extension/plugin.jupyterlab-settings": {"autosave": False},
    "@jupyterlab/notebook-extension/tracker.jupyterlab-settings": {"windowingMode": "none"},
    "@jupyterlab/apputils-extension/notification.jupyterlab-settings": {
        "fetchNews": "false",
        "checkForUpdates": False,
    },
}


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="session")
def lab(tmp_path_factory):
    """A JupyterLab server on the notebooks; yields its base URL and token."""
    tmp = tmp_path_factory.mktemp("lab")
    for name, value in SETTINGS.items():
        path = tmp / "settings" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(value))
    port, token = free_port(), secrets.token_hex(16)
    env = {k: v for k, v in os.environ.items() if k not in ("MOLDING_HEADLESS", "MPLBACKEND")}
    cmd = [
        str(Path(sys.executable).parent / "jupyter"), "lab", "--no-browser",
        "--ip=127.0.0.1", f"--port={port}", f"--IdentityProvider.token={token}",
        f"--ServerApp.root_dir={ROOT / 'notebooks'}",
        f"--LabApp.user_settings_dir={tmp / 'settings'}",
        f"--LabApp.workspaces_dir={tmp / 'workspaces'}",
        # kernels on Unix sockets: with TCP, two servers starting kernels at once may pick the
        # same free port, and the kernel that loses the race dies ("Address already in use")
        "--KernelManager.transport=ipc",
    ]  # fmt: skip
    if os.geteuid() == 0:
        cmd.append("--allow-root")
    log = open(tmp / "lab.log", "w")  # noqa: SIM115 (closed below)
    proc = subprocess.Popen(
        cmd, stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True
    )
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.time() + 90
        while True:
            try:
                with urllib.request.urlopen(f"{base}/api/status?token={token}", timeout=2):
                    break
            except OSError:
                if proc.poll() is not None or time.time() > deadline:
                    log_text = (tmp / "lab.log").read_text()
                    raise RuntimeError(f"JupyterLab did not start: {log_text}") from None
                time.sleep(0.5)
        yield base, token
    finally:
        try:
            os.killpg(proc.pid, signal.SIGTERM)  # the server and the kernels it started
            proc.wait(timeout=20)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            os.killpg(proc.pid, signal.SIGKILL)
        log.close()


def open_notebook(page, lab, name):
    """Open ``name`` on a fresh workspace and wait until its kernel is connected and idle."""
    base, token = lab
    page.goto(f"{base}/lab/tree/{name}?token={token}&reset")  # no tabs from an earlier test
    page.wait_for_selector(".jp-NotebookPanel .jp-Cell", timeout=60_000)
    wait_for_kernel(page, lab, name)


INDICATOR = ".jp-NotebookPanel:visible .jp-Notebook-ExecutionIndicator"
IDLE = f"{INDICATOR}[data-status='idle']"
NOT_IDLE = f"{INDICATOR}:not([data-status='idle'])"
DIALOG = ".jp-Dialog .jp-mod-accept"
DIRTY = ".lm-TabBar-tab.jp-mod-current.jp-mod-dirty"


def wait_for_kernel(page, lab, name, timeout=90):
    """Wait until the kernel of notebook ``name`` is idle with the page connected to it,
    accepting JupyterLab's "Select Kernel" dialog (the notebook's own kernel) if it shows.

    The page alone is not enough: while the kernel starts, one of the panel's execution
    indicators already reads "idle", and a "Run All" sent then clears the outputs and runs
    nothing. The server's session list says when the kernel is up and the page connected.
    """
    deadline, accepted = time.time() + timeout, False
    while True:
        if not accepted and page.locator(DIALOG).count():
            page.locator(DIALOG).click()  # once: the dialog may take a moment to close
            accepted = True
        elif page.locator(IDLE).count() and not page.locator(NOT_IDLE).count():
            if kernel_connected(lab, name):
                return
        if time.time() > deadline:
            raise TimeoutError(f"the kernel of {name} was not idle and connected in {timeout} s")
        time.sleep(0.25)


def kernel_connected(lab, name):
    """Whether the server has an idle kernel for notebook ``name`` with a client connected."""
    base, token = lab
    with urllib.request.urlopen(f"{base}/api/sessions?token={token}", timeout=10) as r:
        sessions = json.load(r)
    return any(
        Path(s["path"]).name == name
        and s["kernel"]["execution_state"] == "idle"
        and s["kernel"]["connections"] > 0
        for s in sessions
    )


def images_in_file(path):
    nb = json.loads(path.read_text(encoding="utf-8"))
    return sum(
        "image/png" in out.get("data", {})
        for c in nb["cells"]
        if c["cell_type"] == "code"
        for out in c.get("outputs", [])
    )


RAW_MATH = re.compile(r"\$[^$\s][^$]*\$")


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name[:2])
def test_notebook_renders(page, lab, shots, path):
    open_notebook(page, lab, path.name)
    notebook = page.locator(".jp-NotebookPanel:visible").first
    want = images_in_file(path)
    deadline = time.time() + 30
    while True:
        n_img = notebook.locator(".jp-OutputArea-output img").count()
        raw = [
            t
            for t in notebook.locator(".jp-MarkdownOutput").all_inner_texts()
            if RAW_MATH.search(t)
        ]
        if (n_img == want and not raw) or time.time() > deadline:
            break
        time.sleep(0.5)
    page.screenshot(path=str(shots / f"{path.stem}.png"))
    assert n_img == want, f"{n_img} images shown, {want} in the file"
    assert not raw, f"formulas left unrendered: {[RAW_MATH.search(t).group(0) for t in raw][:3]}"
    time.sleep(1)  # the kernel is idle: give JupyterLab the time to mark the document modified
    assert page.locator(DIRTY).count() == 0
    assert not page.errors, page.errors
    # saved unchanged, the committed file stays as it is
    assert git_status(path) == "", f"{path.name} must be committed before this test"
    page.locator(".jp-NotebookPanel:visible .jp-Cell").first.click()
    with page.expect_response(
        lambda r: "/api/contents/" in r.url and r.request.method == "PUT", timeout=20_000
    ) as saved:
        page.keyboard.press("Control+s")
    assert saved.value.ok, f"saving {path.name} failed: HTTP {saved.value.status}"
    assert git_status(path) == "", f"saving {path.name} unchanged rewrote it:\n{git_status(path)}"


def git_status(path):
    out = subprocess.run(
        ["git", "status", "--porcelain", str(path)], cwd=ROOT, capture_output=True, text=True
    )
    return out.stdout.strip()


def test_explore_run_all_gives_working_sliders(page, lab, shots):
    open_notebook(page, lab, "10-explore.ipynb")
    page.locator(".lm-MenuBar-itemLabel", has_text=re.compile(r"^Run$")).click()
    page.locator(".lm-Menu-itemLabel", has_text=re.compile(r"^Run All Cells$")).click()
    sliders = page.locator(".jp-NotebookPanel:visible .widget-slider")
    sliders.nth(5).wait_for(timeout=120_000)
    assert sliders.count() == 6
    out = page.locator(".jp-NotebookPanel:visible .widget-output").last
    out.locator("img").first.wait_for(timeout=60_000)
    page.screenshot(path=str(shots / "10-explore-run-all.png"))
    src0 = out.locator("img").first.get_attribute("src")
    text0 = out.inner_text()
    assert "rms" in text0 and "peak" in text0
    handle = sliders.nth(2).locator(".noUi-handle")  # tau_o
    handle.focus()
    for _ in range(3):
        page.keyboard.press("ArrowRight")
    t0 = time.time()
    while time.time() - t0 < 15:
        img = out.locator("img")
        if img.count() and img.first.get_attribute("src") != src0 and out.inner_text() != text0:
            break
        time.sleep(0.25)
    time.sleep(1)  # let the new image finish drawing before the screenshot
    page.screenshot(path=str(shots / "10-explore-slider-moved.png"))
    assert out.locator("img").first.get_attribute("src") != src0, "the figure was not redrawn"
    assert out.inner_text() != text0, "the metrics line did not change"
    assert not [e for e in page.errors if "favicon" not in e], page.errors
