"""The package works installed, not only from a checkout: a wheel built from this tree and installed into a
fresh virtual environment finds its packaged experiment files from any directory, and writes what it makes
under the current directory or the configured locations, never into site-packages."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def _files(root: Path) -> set[str]:
    return {p.relative_to(root).as_posix() for p in root.rglob("*") if "__pycache__" not in p.parts}


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_an_installed_wheel_finds_its_configs_and_writes_outside_site_packages(tmp_path):
    source = tmp_path / "source"  # built from a copy, so the build leaves nothing in the checkout
    skip = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for name in ("rlpomcp", "tune_configs"):
        shutil.copytree(REPO / name, source / name, symlinks=True, ignore=skip)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / name, source / name)
    wheels = tmp_path / "wheels"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            wheels,
            source,
        ],
        check=True,
        cwd=tmp_path,
    )
    (wheel,) = wheels.glob("rlpomcp-*.whl")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", venv], check=True)
    python = venv / "bin" / "python"
    site = Path(
        subprocess.run(
            [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            check=True,
            capture_output=True,
            text=True,
        ).stdout.strip()
    )
    # the dependencies (torch, Ray ...) from this interpreter's site-packages, without its editable rlpomcp
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run(
        [sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "-q", wheel], check=True
    )
    assert (site / "rlpomcp" / "tune_configs" / "quickstart.yaml").is_file()
    before = _files(site)

    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "RLPOMCP_STORE")}
    env |= {"XDG_DATA_HOME": str(tmp_path / "xdg"), "RAY_AUTH_MODE": "disabled"}
    rlpomcp = venv / "bin" / "rlpomcp"

    def run(*args: str) -> str:
        done = subprocess.run(args, cwd=work, env=env, capture_output=True, text=True, timeout=900)
        assert done.returncode == 0, done.stderr[-2000:]
        return done.stdout

    where = run(str(python), "-c", "import rlpomcp; print(rlpomcp.__file__)")
    assert Path(where.strip()).is_relative_to(site)
    assert "experiment" in run(str(rlpomcp), "experiment", "quickstart", "--help")
    found = run(
        str(python),
        "-c",
        "from rlpomcp.experiments.config import config_dirs, load_experiment; "
        "print(load_experiment('quickstart').name); print(config_dirs()[-1])",
    ).split()
    assert found[0] == "quickstart" and Path(found[1]).is_relative_to(site)
    run(str(rlpomcp), "rl", "reward-stats", "--scenario", "light-field", "--windows", "1", "--steps", "2")
    assert (work / "reward_stats.json").is_file()
    assert "window_id" in run(str(rlpomcp), "windows", "--scenario", "ocean-ctd")  # builds the corpus store
    assert (tmp_path / "xdg" / "rlpomcp" / "corpus" / "manifest.json").is_file()  # in the user data dir
    assert _files(site) == before  # nothing was written into the installed package
