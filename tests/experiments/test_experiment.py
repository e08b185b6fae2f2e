"""A tiny real experiment: Tune trial, checkpoint, evaluation table, MLflow run (SQLite and a live server)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from servers import free_port, wait_until_healthy

from experiments.tiny import TINY_ENV, TINY_SCALE


def test_experiment_leaves_a_checkpoint_and_a_table(smoke_run):
    report, root = smoke_run
    assert [t.error for t in report.trials] == [None]
    ckpt = report.trials[0].checkpoint
    assert ckpt is not None and (ckpt / "learner_group" / "learner" / "rl_module" / "default_policy").exists()
    assert "naive-pomcp" in report.table and "gnn-rl-pomcp" in report.table and "[" in report.table
    assert (report.experiment_dir / "eval" / "report.md").exists()
    assert (report.experiment_dir / "eval" / "episodes.parquet").exists()
    assert report.experiment_dir.parent == (root / "runs").resolve()


def test_checkpoint_carries_the_run_settings_and_evaluation_uses_them(smoke_run):
    from rlpomcp.methods import MethodOptions, make_policy
    from rlpomcp.rl.settings import read_settings

    report, _ = smoke_run
    ckpt = report.trials[0].checkpoint
    settings = read_settings(ckpt)
    assert settings.method == "gnn-rl-pomcp" and settings.experiment == {"name": "smoke", "seed": 0}
    assert settings.episode == {"steps": 10, "seed_samples": 4, "rollout_budget": 1200, "zscore": "paper"}
    assert settings.planner["exploration"] == 0.7 and settings.commit
    policy = make_policy("gnn-rl-pomcp", MethodOptions(checkpoint=ckpt))
    assert policy.planner.config.exploration == 0.7
    rows = report.evaluation.rows
    assert {r.method for r in rows} == {"random", "naive-pomcp", "gnn-rl-pomcp"}
    assert {r.rollout_budget for r in rows} == {1200}  # every method ran the trained episode settings
    learned = [r for r in rows if r.method == "gnn-rl-pomcp"]
    assert learned and all(r.rollouts_used <= 1200 and len(r.rollouts) == r.plans for r in learned)


def test_a_checkpoint_refuses_worlds_from_its_training_deployments(smoke_run):
    from rlpomcp.errors import UsageError
    from rlpomcp.rl.settings import read_settings
    from rlpomcp.scenarios import make_world

    report, _ = smoke_run
    settings = read_settings(report.trials[0].checkpoint)
    assert settings.split["record"]["fingerprint"]
    settings.check_world(make_world("ocean-ctd", 0, "test"))  # held out: fine
    with pytest.raises(UsageError, match="which the policy was trained on"):
        settings.check_world(make_world("ocean-ctd", 0, "train"))


def _client(uri: str):
    from mlflow.tracking import MlflowClient

    return MlflowClient(tracking_uri=uri)


def _check_run(client) -> None:
    exp = client.get_experiment_by_name("rlpomcp/smoke")
    assert exp is not None and exp.tags.get("mlflow.experimentKind") == "custom_model_development"
    runs = client.search_runs([exp.experiment_id])
    trials = [r for r in runs if "method" in r.data.tags]
    evaluations = [r for r in runs if r.data.tags.get("rlpomcp.kind") == "evaluation"]
    assert len(trials) == 1 and len(evaluations) == 1
    run = trials[0]
    assert run.data.tags["method"] == "gnn-rl-pomcp" and Path(run.data.tags["checkpoint"]).exists()
    history = client.get_metric_history(run.info.run_id, "train/episode_return_mean")
    assert len(history) == 2
    assert "eval/ocean-ctd/ei/mean_reward" in run.data.metrics
    assert "eval/ocean-ctd/ei/change_pct_vs_naive" in run.data.metrics
    assert any(k.startswith("planner/") for k in run.data.metrics)
    # the experiment's own settings, and the trial's resolved AlgorithmConfig under RLlib's names
    params = run.data.params
    assert params["env.rollout_budget"] == "1200" and params["scale.num_epochs"] == "1"
    assert params["lr"] == "5e-05" and params["gamma"] == "0.99" and params["lambda"] == "1.0"
    assert params["clip_param"] == "0.3" and params["vf_clip_param"] == "10.0"
    assert params["entropy_coeff"] == "0.0" and params["num_epochs"] == "1"
    assert params["minibatch_size"] == "10" and params["train_batch_size_per_learner"] == "20"
    assert params["module_class"] == "rlpomcp.rl.modules.gnn.GNNModule"
    assert params["model_config/k"] == "6" and params["model_config/conv_layers"] == "3"
    assert params["env_config/steps"] == "10" and params["env_config/rollout_budget"] == "1200"
    assert params["env_config/planner/exploration"] == "0.7" and params["seed"] == "0"
    assert not any(k.startswith("model/") for k in params)  # the old API stack's ModelV2 settings
    # the learning curve, one point per update, and only curves as metrics
    steps = client.get_metric_history(run.info.run_id, "train/env_steps")
    assert [(m.step, m.value) for m in steps] == [(1, 20.0), (2, 40.0)]
    assert len(run.data.metrics) < 60, sorted(run.data.metrics)
    assert "eval/change_pct_vs_naive" in run.data.metrics  # the trial's mean change % over the cells
    checkpoint = {a.path for a in client.list_artifacts(run.info.run_id, "checkpoint")}
    assert "checkpoint/rlpomcp_settings.json" in checkpoint, checkpoint
    assert exp.tags["mlflow.note.content"].startswith("tiny run for tests")
    view = json.loads(exp.tags["mlflow.sharedViewState.rlpomcp-runs"])
    assert view["selectedColumns"][:3] == [
        "params.`method`",
        "params.`seed`",
        "metrics.`eval/change_pct_vs_naive`",
    ]
    evaluation = evaluations[0]
    assert evaluation.info.status == "FINISHED"
    artifacts = {a.path for a in client.list_artifacts(evaluation.info.run_id, "evaluation")}
    assert "evaluation/report.md" in artifacts and "evaluation/episodes.parquet" in artifacts


def test_mlflow_sqlite_store_has_the_run(smoke_run):
    report, _ = smoke_run
    assert report.tracking_uri.startswith("sqlite:///")
    _check_run(_client(report.tracking_uri))


def test_mlflow_server_serves_the_run(smoke_run):
    report, root = smoke_run
    port = free_port()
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
        wait_until_healthy(port, proc, 120, "mlflow server")
        _check_run(_client(f"http://127.0.0.1:{port}"))
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:  # a loaded machine: gunicorn's graceful stop can take longer
            proc.kill()
            proc.wait(timeout=30)


def test_simulate_runs_the_checkpoint_without_ray(smoke_run):
    report, root = smoke_run
    ckpt = os.path.relpath(report.trials[0].checkpoint, root)  # as a user types it, relative to the project
    code = (
        "import sys; from rlpomcp.cli import main; "
        f"rc = main(['simulate', '--checkpoint', {str(ckpt)!r}, '--scenario', "
        "'ocean-ctd', '--objective', 'ei', '--steps', '50', '--seed', '0', '--json']); "
        "import ray; assert not ray.is_initialized(); sys.exit(rc)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=root)
    assert proc.returncode == 0, proc.stderr
    trace = json.loads(proc.stdout)
    assert (
        trace["method"] == "gnn-rl-pomcp" and trace["steps"] == 50 and len(trace["params"]) == trace["plans"]
    )
    # the method and the episode settings come from the checkpoint's run settings
    assert trace["rollout_budget"] == 1200 and trace["zscore"] == "paper"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--method", "naive-pomcp"], "was trained as 'gnn-rl-pomcp', not 'naive-pomcp'"),
        (["--rollout-budget", "5000"], "trained with rollout_budget=1200"),
        (["--zscore", "textbook"], "trained with zscore=paper"),
    ],
)
def test_simulate_refuses_settings_that_contradict_the_checkpoint(smoke_run, capsys, extra, message):
    from rlpomcp.cli import main

    report, _ = smoke_run
    argv = [
        "simulate",
        "--checkpoint",
        str(report.trials[0].checkpoint),
        "--scenario",
        "ocean-ctd",
        "--steps",
        "3",
    ]
    assert main(argv + extra) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rlpomcp: error:") and message in err[0]


def test_evaluate_command_runs_a_checkpoint_beside_classical_methods(smoke_run, tmp_path, capsys):
    import pandas as pd

    from rlpomcp.cli import main

    report, _ = smoke_run
    argv = [
        "evaluate", "--checkpoint", str(report.trials[0].checkpoint), "--methods", "random,greedy",
        "--environments", "ocean-ctd", "--worlds", "1", "--objectives", "ei", "--steps", "4",
        "--workers", "1", "--out", str(tmp_path / "eval"), "--no-mlflow", "--quiet",
    ]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "gnn-rl-pomcp" in out and "report:" in out
    table = pd.read_parquet(tmp_path / "eval" / "episodes.parquet")
    assert sorted(table["method"]) == ["gnn-rl-pomcp", "greedy", "random"]
    assert set(table["rollout_budget"]) == {1200} and set(table["steps"]) == {4}
    assert (tmp_path / "eval" / "report.md").read_text().count("![") >= 3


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
            "env": TINY_ENV,
            "model": {"lstm-rl": {"max_seq_len": 5}},
            "scale": TINY_SCALE | {"max_concurrent_trials": 2},
            "run": {"iterations": 1, "checkpoint_every": 0, "max_failures": 0},
            "evaluation": {"enabled": False},
        },
        "grid",
    )
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    report = run_experiment(exp, tmp_path, tracking_uri=uri, progress=False)
    got = sorted((t.method, t.seed, t.error is None, t.checkpoint is not None) for t in report.trials)
    assert got == [(m, s, True, True) for m in ("lstm-rl", "metadata-rl-pomcp") for s in (0, 1)]
