"""Kill the driver mid-run, ``--resume``: one MLflow run continued, each iteration once, no orphans.

Real parts only: the CLI in a subprocess with its own Ray session (``RAY_TMPDIR`` marks its processes),
SIGKILL, then ``rlpomcp experiment --resume`` and the SQLite MLflow store and Tune files it leaves.
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import tempfile
import time

import psutil
import pytest
import yaml

from experiments.tiny import TINY_ENV, TINY_SCALE

ITERATIONS = 6
CONFIG = {
    "name": "killed",
    "methods": ["metadata-rl-pomcp"],
    "seeds": [0],
    "env": TINY_ENV,
    "scale": TINY_SCALE,
    "run": {"iterations": ITERATIONS, "checkpoint_every": 2, "max_failures": 0},
    "evaluation": {"enabled": False},
}


def _marked(tmpdir: str) -> list[psutil.Process]:
    """Processes of the Ray session under ``tmpdir`` (they inherit ``RAY_TMPDIR``), reaper excluded."""
    found = []
    for proc in psutil.process_iter():
        try:
            mine = proc.environ().get("RAY_TMPDIR") == tmpdir
            if mine and "reaper" not in " ".join(proc.cmdline()) and proc.status() != psutil.STATUS_ZOMBIE:
                found.append(proc)
        except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
            continue
    return found


def _wait_gone(tmpdir: str, timeout: float) -> list[psutil.Process]:
    deadline = time.monotonic() + timeout
    left = _marked(tmpdir)
    while left and time.monotonic() < deadline:
        time.sleep(1)
        left = _marked(tmpdir)
    return left


#: The same with the env runners sampling the next batch while the learner learns (2 runners).
OVERLAPPED = CONFIG | {"scale": TINY_SCALE | {"num_env_runners": 2, "overlap_sampling": True}}


@pytest.mark.slow
@pytest.mark.parametrize("config", [CONFIG, OVERLAPPED], ids=["synchronous", "overlapped"])
def test_kill_then_resume_continues_one_mlflow_run_without_orphans(tmp_path, config):
    from mlflow.tracking import MlflowClient

    started = time.monotonic()
    cfg = tmp_path / "killed.yaml"
    cfg.write_text(yaml.safe_dump(config))
    ray_tmp = tempfile.mkdtemp(prefix="rlpk-", dir="/tmp")  # short: Ray's socket paths must fit 107 bytes
    env = os.environ | {"RAY_TMPDIR": ray_tmp, "RLPOMCP_NUM_CPUS": "2", "RAY_AUTH_MODE": "disabled"}
    env.pop("MLFLOW_TRACKING_URI", None)
    cmd = [sys.executable, "-m", "rlpomcp.cli", "experiment", str(cfg), "--root", str(tmp_path)]
    log = tmp_path / "first.err"
    with log.open("w") as err:
        driver = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, env=env, cwd=tmp_path)
    try:
        deadline = time.monotonic() + 400
        while f"iter 3/{ITERATIONS}" not in log.read_text():
            assert driver.poll() is None, log.read_text()[-3000:]
            assert time.monotonic() < deadline, "no 3rd iteration within 400 s"
            time.sleep(0.5)
        assert _marked(ray_tmp), "the Ray session is not marked as expected"
        driver.send_signal(signal.SIGKILL)
        driver.wait(timeout=30)
    finally:
        if driver.poll() is None:
            driver.kill()
    orphans = _wait_gone(ray_tmp, timeout=30)
    assert orphans == [], [p.cmdline()[:2] for p in orphans]

    uri = f"sqlite:///{tmp_path / 'mlruns' / 'mlflow.db'}"
    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name("rlpomcp/killed")
    before = client.search_runs([exp.experiment_id])
    assert len(before) == 1 and before[0].info.status == "RUNNING"

    resumed = subprocess.run(
        [*cmd, "--resume"], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600
    )
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert _wait_gone(ray_tmp, timeout=30) == []

    runs = client.search_runs([exp.experiment_id])
    assert len(runs) == 1, [(r.info.run_name, r.info.status) for r in runs]
    run = runs[0]
    assert run.info.run_id == before[0].info.run_id
    assert run.info.status == "FINISHED"
    assert run.data.tags["rlpomcp.resumes"] == "1"
    for metric in ("training_iteration", "train/episode_return_mean", "train/env_runner_restarts"):
        steps = [m.step for m in client.get_metric_history(run.info.run_id, metric)]
        assert sorted(steps) == list(range(1, ITERATIONS + 1)), (metric, steps)

    trial_dir = next(p for p in (tmp_path / "runs" / "killed").iterdir() if p.is_dir() and "seed0" in p.name)
    assert (trial_dir / "mlflow_run_id").read_text().strip() == run.info.run_id
    with (trial_dir / "progress.csv").open() as f:
        iterations = [int(float(r["training_iteration"])) for r in csv.DictReader(f)]
    assert iterations == list(range(1, ITERATIONS + 1))
    lines = [ln for ln in resumed.stderr.splitlines() if f"/{ITERATIONS}" in ln and "iter" in ln]
    assert lines and all("trained" in ln for ln in lines)
    print(f"kill-and-resume wall time {time.monotonic() - started:.0f} s")
