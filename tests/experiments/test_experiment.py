"""A tiny real experiment: Tune trial, checkpoint, evaluation table, MLflow run (SQLite and a live server)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest


def test_experiment_leaves_a_checkpoint_and_a_table(smoke_run):
    report, root = smoke_run
    assert [t.error for t in report.trials] == [None]
    ckpt = report.trials[0].checkpoint
    assert ckpt is not None and (ckpt / "learner_group" / "learner" / "rl_module" / "default_policy").exists()
    assert "naive-pomcp" in report.table and "gnn-rl-pomcp" in report.table
    assert (report.experiment_dir / "eval" / "eval_summary.json").exists()
    assert report.experiment_dir.parent == (root / "runs").resolve()


def _client(uri: str):
    from mlflow.tracking import MlflowClient

    return MlflowClient(tracking_uri=uri)


def _check_run(client) -> None:
    exp = client.get_experiment_by_name("rlpomcp/smoke")
    assert exp is not None
    runs = client.search_runs([exp.experiment_id])
    assert len(runs) == 1
    run = runs[0]
    assert run.data.tags["method"] == "gnn-rl-pomcp" and Path(run.data.tags["checkpoint"]).exists()
    history = client.get_metric_history(run.info.run_id, "train/episode_return_mean")
    assert len(history) == 2
    assert "eval/ei/mean_reward" in run.data.metrics and "eval/ei/change_pct" in run.data.metrics
    assert any(k.startswith("planner/") for k in run.data.metrics)


def test_mlflow_sqlite_store_has_the_run(smoke_run):
    report, _ = smoke_run
    assert report.tracking_uri.startswith("sqlite:///")
    _check_run(_client(report.tracking_uri))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_mlflow_server_serves_the_run(smoke_run):
    import httpx

    report, root = smoke_run
    port = _free_port()
    mlflow = Path(sys.executable).parent / "mlflow"
    proc = subprocess.Popen(
        [
            str(mlflow),
            "server",
            "--backend-store-uri",
            report.tracking_uri,
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--workers",
            "1",
            "--default-artifact-root",
            str(root / "mlartifacts"),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                if httpx.get(f"http://127.0.0.1:{port}/health", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline or proc.poll() is not None:
                pytest.fail("mlflow server did not come up")
            time.sleep(1)
        _check_run(_client(f"http://127.0.0.1:{port}"))
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_simulate_runs_the_checkpoint_without_ray(smoke_run):
    report, root = smoke_run
    ckpt = os.path.relpath(report.trials[0].checkpoint, root)  # as a user types it, relative to the project
    code = (
        "import sys; from rlpomcp.cli import main; "
        f"rc = main(['simulate', '--method', 'gnn-rl-pomcp', '--checkpoint', {str(ckpt)!r}, '--scenario', "
        "'ocean-ctd', '--objective', 'ei', '--steps', '50', '--seed', '0', '--json']); "
        "import ray; assert not ray.is_initialized(); sys.exit(rc)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=root)
    assert proc.returncode == 0, proc.stderr
    trace = json.loads(proc.stdout)
    assert (
        trace["method"] == "gnn-rl-pomcp" and trace["steps"] == 50 and len(trace["params"]) == trace["plans"]
    )


def test_resume_restores_the_finished_experiment(smoke_run):
    from dataclasses import replace

    from rlpomcp.experiments.config import load_experiment
    from rlpomcp.experiments.runner import run_experiment

    report, root = smoke_run
    exp = load_experiment("smoke")
    exp = replace(exp, evaluation=replace(exp.evaluation, enabled=False))
    again = run_experiment(exp, root, resume=True, tracking_uri=report.tracking_uri, progress=False)
    assert [t.checkpoint for t in again.trials] == [t.checkpoint for t in report.trials]
    assert again.trials[0].metrics["iterations"] == 2


def test_one_tune_grid_over_methods_and_seeds(ray_session, tmp_path):
    from rlpomcp.experiments.config import parse_experiment
    from rlpomcp.experiments.runner import run_experiment

    exp = parse_experiment(
        {
            "methods": ["metadata-rl-pomcp", "lstm-rl"],
            "seeds": [0, 1],
            "env": {"world_pool": 1, "steps": 5},
            "model": {"lstm-rl": {"max_seq_len": 5}},
            "scale": {
                "num_env_runners": 0,
                "rollout_fragment_length": 5,
                "train_batch_size": 10,
                "minibatch_size": 10,
                "num_epochs": 1,
                "max_concurrent_trials": 2,
            },
            "run": {"iterations": 1, "checkpoint_every": 0, "max_failures": 0},
            "evaluation": {"enabled": False},
        },
        "grid",
    )
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    report = run_experiment(exp, tmp_path, tracking_uri=uri, progress=False)
    got = sorted((t.method, t.seed, t.error is None, t.checkpoint is not None) for t in report.trials)
    assert got == [(m, s, True, True) for m in ("lstm-rl", "metadata-rl-pomcp") for s in (0, 1)]
