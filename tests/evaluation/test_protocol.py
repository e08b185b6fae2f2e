"""The evaluation protocol: paired episode lists, sizes, settings validation, and resuming a killed run."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from rlpomcp.errors import UsageError
from rlpomcp.evaluation.protocol import SIZES, EvalConfig, episode_keys, method_entries
from rlpomcp.evaluation.run import ROWS_FILE, TIMING_FIELDS, read_rows, run_evaluation


def test_paper_size_is_the_papers_design():
    cfg = EvalConfig(size="paper")
    sizes = {e.spec: (e.worlds, e.seeds) for e in cfg.environment_sizes()}
    assert sizes["ocean-ctd"] == (30, 1) and sizes["lake-chlorophyll"] == (5, 3)
    assert sizes["bay-camera:srtm"] == (2, 3) and sizes["bay-camera:topobathy"] == (2, 3)
    assert cfg.move_budget == 50
    keys = episode_keys(cfg)
    assert len(keys) == len(set(keys)) == 3 * (30 + 15 + 6 + 6 + 3)
    # the episode seed is separate from the world: three seeds on each lake world
    lake = {(k.world, k.seed) for k in keys if k.env == "lake-chlorophyll"}
    assert lake == {(w, 1000 * w + s) for w in range(5) for s in range(3)}


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"size": "huge"}, "unknown size 'huge'"),
        ({"environments": ("moon",)}, "'moon' is not an environment"),
        ({"objectives": ("variance",)}, "unknown objective 'variance'"),
        ({"methods": ("nobody",)}, "unknown method 'nobody'"),
        ({"worlds": -1}, "evaluation.worlds=-1"),
    ],
)
def test_bad_protocol_settings_are_one_line_errors(kwargs, message):
    with pytest.raises(UsageError, match=message):
        EvalConfig(**kwargs)
    assert set(SIZES) == {"quick", "paper"}


_SIZE = ["--environments", "light-field", "--objectives", "ei,pi", "--seeds", "3", "--steps", "8"]


def _cli(out: Path, *extra: str) -> list[str]:
    return [
        sys.executable, "-m", "rlpomcp.cli", "evaluate", "--methods", "random,greedy,naive-pomcp",
        *_SIZE, "--workers", "2", "--out", str(out), "--no-mlflow", "--quiet", *extra,
    ]  # fmt: skip


def _rows_without_timing(path: Path) -> list[dict]:
    rows = [r._asdict() for r in read_rows(path / ROWS_FILE)]
    for r in rows:
        for key in TIMING_FIELDS:
            r.pop(key)
    return sorted(
        rows, key=lambda r: json.dumps([r["method"], r["env"], r["world_index"], r["objective"], r["seed"]])
    )


def test_a_killed_evaluation_resumed_gives_the_rows_of_an_uninterrupted_one(tmp_path):
    env = os.environ | {"RLPOMCP_STORE": os.environ["RLPOMCP_STORE"]}
    whole = subprocess.run(_cli(tmp_path / "whole"), capture_output=True, text=True, timeout=600, env=env)
    assert whole.returncode == 0, whole.stderr
    killed = tmp_path / "killed"
    proc = subprocess.Popen(_cli(killed), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        rows = killed / ROWS_FILE
        if rows.exists() and len(rows.read_text().splitlines()) >= 4:
            break
        time.sleep(0.05)
    workers = psutil.Process(proc.pid).children(recursive=True)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    gone, alive = psutil.wait_procs(workers, timeout=15)
    assert workers and not alive, f"episode workers outlived the killed evaluation: {alive}"
    done_before = len(read_rows(killed / ROWS_FILE))
    assert 4 <= done_before < 18, "the kill should land mid-evaluation"
    resumed = subprocess.run(_cli(killed), capture_output=True, text=True, timeout=600, env=env)
    assert resumed.returncode == 0, resumed.stderr
    got, want = _rows_without_timing(killed), _rows_without_timing(tmp_path / "whole")
    assert len(got) == len(want) == 3 * 2 * 3  # methods x objectives x seeds, none counted twice
    assert got == want


def test_resuming_into_a_folder_of_another_evaluation_is_refused(tmp_path):
    cfg = EvalConfig(environments=("light-field",), objectives=("ei",), seeds=1, steps=3, workers=1)
    run_evaluation(cfg, method_entries(("random",), []), tmp_path, progress=False)
    other = EvalConfig(environments=("light-field",), objectives=("pi",), seeds=1, steps=3, workers=1)
    with pytest.raises(UsageError, match="holds an evaluation with other settings"):
        run_evaluation(other, method_entries(("random",), []), tmp_path, progress=False)
    rows = run_evaluation(other, method_entries(("random",), []), tmp_path, fresh=True, progress=False)
    assert [r.objective for r in rows] == ["pi"]


def test_every_method_runs_the_same_episodes(tmp_path):
    cfg = EvalConfig(environments=("light-field",), objectives=("ei", "entropy"), seeds=2, steps=3, workers=1)
    rows = run_evaluation(cfg, method_entries(("random", "lawnmower"), []), tmp_path, progress=False)
    by = {
        m: [(r.env, r.world_index, r.objective, r.seed, r.start_pose) for r in rows if r.method == m]
        for m in ("random", "lawnmower")
    }
    assert by["random"] == by["lawnmower"] and len(by["random"]) == 4
