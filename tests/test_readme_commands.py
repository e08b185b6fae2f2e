"""Every command of the README's "Running things" and "The real robot" sections runs as written.

The commands are read from the README's code blocks (so an edit of the README is what gets tested) and run
in a fresh-clone stand-in: a temporary folder with the checkout's ``Makefile``, ``pyproject.toml``,
``tune_configs/``, ``tests/`` (the real files the README ingests) and ``.venv`` linked in, and nothing else,
so that ``runs/``, ``mlruns/`` and the corpus store ``corpus/`` land there (``RLPOMCP_STORE`` is unset for
them). ``PYTHONPATH`` names this checkout, so ``.venv/bin/rlpomcp`` runs the code under test even where
several checkouts share one virtual environment.

What the test adds to a command, each for a stated reason:

* ``make`` gets ``-o .venv/.installed``: the test never reinstalls the environment it runs in (``make test``
  installed it already);
* the inputs a user brings are put in the folder first: ``my_raster.npy`` (matplotlib's real topobathy
  sample) and ``my_glider.nc`` (the first 80 % of the real VOTO glider file of ``tests/data/real`` under
  the id ``my_glider``: the whole file is a shipped deployment, which the store refuses to take twice);
* ``data fetch --server ioos-gliders`` talks to the tests' loopback ERDDAP (real whoi_406 rows) instead of
  the preset's server: nothing downloads at test time;
* a ``deploy`` line gets a robot on its stdin and stdout: the simulated robot of ``sim-robot``;
* ``deploy`` lines get ``--measurements 6`` appended (argparse keeps the last): the same command, fewer moves;
* ``<trial>`` is the trial folder the README's own ``make experiment NAME=smoke`` line trained;
* ``make mlflow-ui`` gets ``ARGS=--port N`` with a free port (another dashboard may hold 5000 here).

The commands that train, benchmark or serve (``make experiment``, ``make bench``, ``make mlflow-ui``, the
``--summary`` and ``ResultGrid`` lines, the ``--checkpoint`` deploy line) run in the slow tests, in README
order; the dashboard's address is opened in headless Chromium, which must find the trial's run and the
runs-table columns there.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from servers import free_port, wait_until_healthy

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
SECTIONS = ("Running things", "The real robot")
#: What a command line starts with, when it runs only in the slow test.
SLOW_PREFIXES = ("make experiment", "make bench", "make mlflow-ui", ".venv/bin/rlpomcp experiment")
#: Moves of a deploy line in the test (appended; the README's own figure is the paper's 50).
DEPLOY_MEASUREMENTS = "6"


def readme_blocks(section: str) -> list[tuple[str, str]]:
    """``(language, text)`` of every fenced code block under the README heading ``## section``."""
    text = README.read_text()
    start = text.index(f"\n## {section}\n")
    end = text.find("\n## ", start + 1)
    body = text[start : end if end >= 0 else len(text)]
    return re.findall(r"```(\w+)\n(.*?)```", body, flags=re.S)


def readme_commands(section: str) -> list[str]:
    """The shell commands of a section's ``bash`` blocks, one per line, comments dropped."""
    commands = []
    for language, block in readme_blocks(section):
        if language != "bash":
            continue
        for line in block.splitlines():
            words = shlex.split(line, comments=True)
            if words:
                commands.append(shlex.join(words))
    return commands


def is_slow(command: str) -> bool:
    return command.startswith(SLOW_PREFIXES) or "--checkpoint" in command


def _load_fake_erddap():
    spec = importlib.util.spec_from_file_location(
        "erddap_server", REPO / "tests" / "data" / "erddap_server.py"
    )
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(module)
    return module.serve_fake_erddap


@pytest.fixture(scope="module")
def clone(tmp_path_factory):
    """The fresh-clone stand-in (module docstring) with the user's inputs and a loopback ERDDAP."""
    import xarray as xr
    from matplotlib import cbook

    folder = tmp_path_factory.mktemp("clone")
    for name in ("Makefile", "pyproject.toml", "tune_configs", ".venv", "tests"):
        (folder / name).symlink_to(REPO / name)
    with cbook.get_sample_data("topobathy.npz") as data:
        np.save(folder / "my_raster.npy", np.asarray(data["topo"], dtype=np.float64)[::-1])
    # the first 80 % of a shipped real deployment's rows, under an id the corpus lacks: whole, the store
    # would refuse it as a copy of the shipped one
    voto = xr.open_dataset(REPO / "tests" / "data" / "real" / "voto_nrt.nc")
    voto = voto.isel(time=slice(0, int(0.8 * voto.sizes["time"])))
    voto.attrs |= {"id": "my_glider", "title": "my_glider"}
    voto.to_netcdf(folder / "my_glider.nc")
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("RLPOMCP_STORE", "RLPOMCP_ROOT", "MLFLOW_TRACKING_URI")
    }
    env |= {"PYTHONPATH": str(REPO), "RAY_AUTH_MODE": "disabled", "MPLBACKEND": "Agg"}
    with _load_fake_erddap()(datasets=2, rows=1500) as (url, _):
        yield folder, env, url


def as_run(command: str, folder: Path, erddap: str) -> list[str]:
    """The argv the test runs for a README command (module docstring: what is added, and why)."""
    argv = shlex.split(command)
    if argv[0] == "make":
        argv += ["-o", ".venv/.installed"]
    if argv[:2] == ["make", "mlflow-ui"]:
        argv.append(f"ARGS=--port {free_port()}")
    if argv[1:3] == ["data", "fetch"]:
        argv[argv.index("--server") + 1] = erddap
    if "<trial>" in command:
        trials = sorted((folder / "runs" / "smoke").glob("*/checkpoint_000001"))
        assert trials, "the README's `make experiment NAME=smoke` line left no checkpoint"
        argv = [a.replace("runs/smoke/<trial>", str(trials[-1].parent.relative_to(folder))) for a in argv]
    if "deploy" in argv:
        argv += ["--measurements", DEPLOY_MEASUREMENTS]
    return argv


def run_command(command: str, folder: Path, env: dict[str, str], erddap: str, timeout: float = 900) -> str:
    """Run a README command in the clone; fails with its output unless it exits 0. Returns its stdout."""
    argv = as_run(command, folder, erddap)
    if argv[1] == "deploy":  # a robot on the other end: sim-robot's own, answering from the light-field
        from rlpomcp.deploy.simrobot import _field, drive

        with open(os.devnull, "w") as quiet:
            code, last = drive(argv, _field("light-field", 0), log=quiet, cwd=folder, env=env)
        assert code == 0 and last.get("type") == "done", (command, last)
        return json.dumps(last)
    proc = subprocess.run(argv, cwd=folder, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, (
        f"{command}\n--- stdout\n{proc.stdout[-3000:]}\n--- stderr\n{proc.stderr[-3000:]}"
    )
    return proc.stdout


def test_the_readme_sections_hold_the_commands_this_test_runs():
    running, robot = (readme_commands(s) for s in SECTIONS)
    assert running[0] == "make setup" and len(running) > 10
    assert any("sim-robot -- rlpomcp deploy" in c for c in robot)
    convention = [c for c in running + robot if "rlpomcp" in c.split()[0]]
    assert all(c.startswith(".venv/bin/rlpomcp ") for c in convention), convention
    assert [lang for lang, _ in readme_blocks("Running things")].count("python") == 1


FAST = [c for s in SECTIONS for c in readme_commands(s) if not is_slow(c)]


@pytest.mark.parametrize("command", FAST, ids=[c.removeprefix(".venv/bin/rlpomcp ")[:70] for c in FAST])
def test_a_readme_command_runs_as_written(command, clone):
    folder, env, erddap = clone
    out = run_command(command, folder, env, erddap)
    if "--plot" in command:
        assert (folder / shlex.split(command)[-1]).stat().st_size > 0
    if command.endswith("data list"):
        assert "sg005_isr_2008" in out
    if "sim-robot" in command:
        assert json.loads(out.splitlines()[-1])["type"] == "done"


def _browse(url: str) -> str:
    """The page's DOM after its scripts ran, as headless Chromium renders it."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    assert chromium, "the dashboard check needs Chromium: apt-get install -y chromium (.ci/run does)"
    flags = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"]
    flags += ["--virtual-time-budget=60000", "--window-size=1600,1000", "--dump-dom"]
    proc = subprocess.run([chromium, *flags, url], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


def _serve_and_browse(command: str, folder: Path, env: dict[str, str], erddap: str) -> None:
    """Start ``make mlflow-ui``; the smoke experiment's printed address must open, in a browser, on the
    runs table of the classic view with the trial's run and the columns that answer who won; stop it."""

    argv = as_run(command, folder, erddap)
    port = argv[-1].rpartition(" ")[2]
    proc = subprocess.Popen(
        argv,
        cwd=folder,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        assert proc.stdout is not None
        seen = []
        for line in proc.stdout:
            seen.append(line)
            if line.startswith(f"rlpomcp/smoke: http://127.0.0.1:{port}/#/experiments/"):
                break
        url = seen[-1].partition(": ")[2].strip()
        assert "viewStateShareKey=rlpomcp-runs" in url and "workflowType=machine_learning" in url, "".join(
            seen
        )
        wait_until_healthy(port, proc, 300, "mlflow ui")
        page = _browse(url)
        assert "Model training" in page and "gnn-rl-pomcp-seed0" in page
        for column in ("eval/change_pct_vs_naive", "train/episode_return_mean", "train/env_steps"):
            assert column in page, column
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)


SLOW = [c for s in SECTIONS for c in readme_commands(s) if is_slow(c)]


@pytest.mark.slow
def test_the_readme_commands_that_train_and_serve_run_as_written(clone):
    folder, env, erddap = clone
    assert SLOW[0] == "make experiment NAME=smoke"
    python_blocks = [b for lang, b in readme_blocks("Running things") if lang == "python"]
    for command in SLOW:
        if command.startswith("make bench"):
            continue  # the next test
        if command.startswith("make mlflow-ui"):
            _serve_and_browse(command, folder, env, erddap)
            continue
        out = run_command(command, folder, env, erddap, timeout=3600)
        if command.startswith("make experiment"):
            assert "replacing" not in out
            for block in python_blocks:  # Tune's ResultGrid of the experiment just trained
                proc = subprocess.run(
                    [sys.executable, "-c", block],
                    cwd=folder,
                    env=env,
                    capture_output=True,
                    text=True,
                    timeout=600,
                )
                assert proc.returncode == 0 and "training_iteration" in proc.stdout, proc.stderr[-3000:]
        if command.endswith("--summary"):
            assert "env steps" in out and "gnn-rl-pomcp" in out


@pytest.mark.slow
def test_the_readme_bench_command_runs_as_written(clone):
    folder, env, erddap = clone
    (command,) = [c for c in SLOW if c.startswith("make bench")]
    out = run_command(command, folder, env, erddap, timeout=3600)
    assert '"gen_calls_per_s"' in out and '"env_steps_per_s"' in out  # the planner's and training's figures
