"""``ray job submit`` as the README writes it, against a Ray head on loopback with token auth: results land
in the configured storage, not in the job's temporary working dir, and MLflow has the finished run."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from rlpomcp.experiments import storage
from tests.cluster.conftest import job_client, submit_cli, wait_job


def _runs(tracking_uri: str, name: str):
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=tracking_uri)
    exp = client.get_experiment_by_name(f"rlpomcp/{name}")
    assert exp is not None, f"no MLflow experiment rlpomcp/{name} at {tracking_uri}"
    return client.search_runs([exp.experiment_id])


@pytest.mark.slow
def test_readme_submit_puts_checkpoints_eval_rows_and_mlflow_in_storage(head, tmp_path: Path):
    root = tmp_path / "shared"
    store_uri = (root / "storage").as_uri()  # file:///...: a pyarrow.fs URI, as s3:// or gs:// would be
    tracking = f"sqlite:///{root / 'mlflow' / 'mlflow.db'}"
    (root / "mlflow").mkdir(parents=True)
    start = time.monotonic()
    out = submit_cli(
        head, "python", "-m", "rlpomcp", "experiment", "smoke", "--storage", store_uri,
        "--tracking-uri", tracking,
    )  # fmt: skip
    wall = time.monotonic() - start
    print(f"submit wall time: {wall:.1f} s")
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-4000:]
    assert "succeeded" in out.stdout + out.stderr

    exp_uri = storage.join(store_uri, "smoke")
    files = storage.list_files(exp_uri)
    assert any("/checkpoint_000001/" in f for f in files), files
    rows = [
        json.loads(x)
        for x in storage.read_bytes(storage.join(exp_uri, "eval", "episodes.jsonl")).splitlines()
    ]
    assert {"random", "naive-pomcp", "gnn-rl-pomcp"} <= {r["method"] for r in rows}
    learned = {r["checkpoint"] for r in rows if r["method"] == "gnn-rl-pomcp"}
    assert learned and all(c.startswith(str(root / "storage" / "smoke")) for c in learned), learned
    assert storage.exists(storage.join(exp_uri, "eval", "report.md"))

    (run,) = [r for r in _runs(tracking, "smoke") if r.data.tags.get("trial_name")]
    assert run.info.status == "FINISHED"
    checkpoint = run.data.tags["checkpoint"]
    assert checkpoint.startswith(str(root / "storage" / "smoke")), checkpoint
    assert storage.exists(storage.join(checkpoint, "learner_group"))
    # the bug this replaces: runs/ inside the job's temporary copy of the working dir
    assert not list(head.temp_dir.glob("**/runs/smoke")), "results were written into the job's working dir"


@pytest.mark.slow
def test_killed_job_resumes_from_its_checkpoint(head, tmp_path: Path):
    store = tmp_path / "storage"
    tracking = f"sqlite:///{tmp_path / 'mlflow.db'}"
    entry = (
        f"python -m rlpomcp experiment tests/cluster/resume.yaml --storage {store} "
        f"--tracking-uri {tracking} --quiet"
    )
    client = job_client(head)
    # Tune saves its experiment state (what --resume restores) at most every ~10 s by default; this job's
    # updates take ~1 s, so without a shorter period it could finish before a state newer than its first
    # checkpoint was saved, and there would be nothing to kill mid-run.
    runtime_env = _readme_runtime_env()
    runtime_env["env_vars"] = {**runtime_env.get("env_vars", {}), "TUNE_GLOBAL_CHECKPOINT_S": "1"}
    t0 = time.monotonic()
    start = time.time()
    job = client.submit_job(entrypoint=entry, runtime_env=runtime_env)
    exp_dir = store / "resume"
    deadline = time.monotonic() + 300
    while not list(exp_dir.glob("*/checkpoint_000001/.is_checkpoint")) and not list(
        exp_dir.glob("*/checkpoint_000001/learner_group")
    ):
        assert time.monotonic() < deadline, client.get_job_logs(job)[-3000:]
        assert str(client.get_job_status(job).value) in {"PENDING", "RUNNING"}, client.get_job_logs(job)
        time.sleep(1)
    _wait_state_saved(exp_dir, deadline)
    client.stop_job(job)
    assert wait_job(client, job, {"STOPPED", "FAILED"}) in {"STOPPED", "FAILED"}
    killed_at = time.time()
    (trial,) = [p for p in exp_dir.iterdir() if p.is_dir() and p.name.startswith("gnn-rl-pomcp")]
    assert not (trial / "checkpoint_000005").exists(), "the job finished before it was killed"

    again = client.submit_job(entrypoint=entry + " --resume", runtime_env=runtime_env)
    assert wait_job(client, again, {"SUCCEEDED"}) == "SUCCEEDED"
    trials = [p for p in exp_dir.iterdir() if p.is_dir() and p.name.startswith("gnn-rl-pomcp")]
    assert trials == [trial], "resume started a new trial instead of continuing the killed one"
    assert (trial / "checkpoint_000000").stat().st_mtime < killed_at  # kept, not rewritten
    assert (trial / "checkpoint_000005").exists()  # the run went on to iteration 6
    # MLflow's Tune logger opens a new run for the restored trial; the killed job's run stays as it was
    runs = [r for r in _runs(tracking, "resume") if r.data.tags.get("trial_name")]
    assert runs[0].info.status == "FINISHED"  # newest first
    assert {r.data.tags.get("trial_name") for r in runs} == {trial.name}
    print(f"resume test: killed at {killed_at - start:.0f} s, done at {time.monotonic() - t0:.0f} s")


def _readme_runtime_env() -> dict:
    """``--runtime-env cluster/runtime_env.yaml`` as ``ray job submit`` reads it (from the checkout)."""
    import os

    from ray.dashboard.modules.dashboard_sdk import parse_runtime_env_args

    from tests.cluster.conftest import REPO

    here = os.getcwd()
    os.chdir(REPO)
    try:
        env = parse_runtime_env_args(runtime_env="cluster/runtime_env.yaml")
        env["working_dir"] = str(REPO)
        return env
    finally:
        os.chdir(here)


def _wait_state_saved(exp_dir: Path, deadline: float) -> None:
    """Wait until Tune's experiment state is newer than checkpoint_000001 (what ``--resume`` restores)."""
    (ckpt,) = exp_dir.glob("*/checkpoint_000001")
    while True:
        states = list(exp_dir.glob("experiment_state-*.json"))
        if states and max(s.stat().st_mtime for s in states) > ckpt.stat().st_mtime:
            return
        assert time.monotonic() < deadline, "Tune never saved its experiment state"
        time.sleep(0.5)
