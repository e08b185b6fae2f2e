"""A head plus two worker nodes on this machine (``ray.cluster_utils.Cluster``): trials and env runners are
pinned off the head by a custom resource, and what they write (checkpoints) and what the driver writes after
them (evaluation rows read from those checkpoints, MLflow records) all land in the configured storage."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from tests.cluster.conftest import REPO
from tests.cluster.head import Head, free_base_port, stop_head


@pytest.mark.slow
def test_trials_on_worker_nodes_write_to_storage(tmp_path: Path):
    from mlflow.tracking import MlflowClient

    store = tmp_path / "shared" / "storage"
    tracking = f"sqlite:///{tmp_path / 'shared' / 'mlflow.db'}"
    temp_dir = Path(tempfile.mkdtemp(prefix="rlp-ray-", dir="/tmp"))
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    env |= {"RAY_AUTH_MODE": "disabled", "RLPOMCP_STORAGE": str(store), "MLFLOW_TRACKING_URI": tracking}
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    cmd = [sys.executable, "-m", "tests.cluster.multinode_driver", str(temp_dir), str(free_base_port(1))]
    cmd += ["--", "experiment", "tests/cluster/multinode.yaml", "--quiet", "--root", str(tmp_path / "driver")]
    try:
        out = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=540)
    finally:
        stop_head(Head("", {}, temp_dir))  # anything the cluster left behind, and its temp dir
    line = next((x for x in out.stdout.splitlines() if x.startswith("MULTINODE ")), None)
    assert out.returncode == 0 and line, out.stdout[-3000:] + out.stderr[-3000:]
    report = json.loads(line.removeprefix("MULTINODE "))
    assert report["exit_code"] == 0

    assert "worker_node" not in report["head_resources"]
    classes = {p["class"] for p in report["placements"]}
    assert any("PPO" in c for c in classes) and any("EnvRunner" in c for c in classes), classes
    assert {p["node"] for p in report["placements"]} <= set(report["workers"]), report

    (trial,) = [p for p in (store / "multinode").iterdir() if p.name.startswith("gnn-rl-pomcp")]
    assert (trial / "checkpoint_000001" / "learner_group").is_dir()
    rows = [json.loads(x) for x in (store / "multinode" / "eval" / "episodes.jsonl").read_text().splitlines()]
    learned = {r["checkpoint"] for r in rows if r["method"] == "gnn-rl-pomcp"}
    assert learned == {str(trial / "checkpoint_000001")}, learned  # evaluated from the stored checkpoint
    assert (store / "multinode" / "eval" / "report.md").is_file()
    assert not (tmp_path / "driver" / "runs" / "multinode").exists()  # nothing on the driver's disk

    client = MlflowClient(tracking_uri=tracking)
    runs = client.search_runs([client.get_experiment_by_name("rlpomcp/multinode").experiment_id])
    (run,) = [r for r in runs if r.data.tags.get("trial_name")]
    assert run.info.status == "FINISHED"
    assert run.data.tags["checkpoint"] == str(trial / "checkpoint_000001")
    assert run.data.metrics["training_iteration"] == 2  # reported from the worker node's trial
