"""One project root for everything a command writes: every command takes ``--root``, the command line hands
it to what it starts (``$RLPOMCP_ROOT``), and the corpus store lives under it unless ``$RLPOMCP_STORE`` moves
it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from rlpomcp.cli import _leaf_parsers, build_parser, main
from rlpomcp.roots import ROOT_ENV, STORE_ENV, project_root, store_path


def test_every_command_takes_root_once():
    commands = list(_leaf_parsers(build_parser()))
    assert len(commands) > 20
    for command in commands:
        roots = [a for a in command._actions if "--root" in a.option_strings]
        assert len(roots) == 1 and roots[0].dest == "root", command.prog


def test_the_root_is_the_flag_then_the_environment_then_the_current_directory(tmp_path, monkeypatch):
    monkeypatch.delenv(ROOT_ENV, raising=False)
    monkeypatch.chdir(tmp_path)
    assert project_root() == tmp_path.resolve()
    monkeypatch.setenv(ROOT_ENV, str(tmp_path / "env"))
    assert project_root() == tmp_path.resolve() / "env"
    assert project_root(tmp_path / "flag") == tmp_path.resolve() / "flag"


def test_the_store_follows_the_root_unless_rlpomcp_store_moves_it(tmp_path, monkeypatch):
    monkeypatch.setenv(ROOT_ENV, str(tmp_path / "project"))
    monkeypatch.delenv(STORE_ENV, raising=False)
    assert store_path() == tmp_path.resolve() / "project" / "corpus"
    monkeypatch.setenv(STORE_ENV, str(tmp_path / "shared"))
    assert store_path() == tmp_path.resolve() / "shared"


def test_a_command_hands_its_root_to_what_it_starts(tmp_path):
    report = "import json, os; print(json.dumps({'type': 'done', 'root': os.environ['RLPOMCP_ROOT']}))"
    argv = [sys.executable, "-m", "rlpomcp", "sim-robot", "--root", str(tmp_path / "here")]
    env = {k: v for k, v in os.environ.items() if k != ROOT_ENV}
    command = [*argv, "--", sys.executable, "-c", report]
    proc = subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.splitlines()[-1])["root"] == str((tmp_path / "here").resolve())


def test_one_process_running_several_commands_gives_each_its_own_root(tmp_path, monkeypatch):
    monkeypatch.delenv(ROOT_ENV, raising=False)
    main(["mlflow-ui", "--dry-run", "--root", str(tmp_path / "here")])
    assert ROOT_ENV not in os.environ


def test_a_root_without_a_store_is_named_in_the_error(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    assert main(["mlflow-ui", "--dry-run", "--root", str(tmp_path / "here")]) == 2
    assert str(Path(tmp_path / "here" / "mlruns" / "mlflow.db")) in capsys.readouterr().err


def test_a_root_that_is_a_file_is_one_line(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    assert main(["mlflow-ui", "--dry-run", "--root", str(tmp_path / "file")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "is a file" in err
