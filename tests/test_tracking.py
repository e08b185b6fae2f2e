"""The MLflow set-up module against real SQLite stores: experiments open on the runs table with a description,
a copied store serves its artifacts from its new place, Tune's logger logs into an opened experiment and
creates none, nothing else sets up a store, and a trial's AlgorithmConfig becomes parameters."""

from __future__ import annotations

import ast
import json
import shutil
from pathlib import Path

import pytest

import rlpomcp
from rlpomcp.cli import main
from rlpomcp.tracking import (
    ARTIFACT_DIR_TAG,
    DESCRIPTION_TAG,
    VIEW_KEY,
    VIEW_TAG_PREFIX,
    artifact_root,
    ensure_experiment,
    experiment_url,
    open_experiment,
    relocate_artifacts,
)

REPO = Path(rlpomcp.__file__).resolve().parents[1]
#: MLflow calls that set up a store or an experiment; only :mod:`rlpomcp.tracking` makes them (Tune's
#: ``MLflowLoggerCallback`` makes them in its set-up, so it is built only through the experiments' subclass).
SET_UP_CALLS = frozenset(
    {"set_tracking_uri", "create_experiment", "set_experiment", "setup_mlflow", "MLflowLoggerCallback"}
)


def _client(uri: str):
    from mlflow.tracking import MlflowClient

    return MlflowClient(tracking_uri=uri)


def _store(root: Path) -> str:
    (root / "mlruns").mkdir(parents=True)
    return f"sqlite:///{root / 'mlruns' / 'mlflow.db'}"


def _run_with_artifact(uri: str, root: Path) -> tuple[str, str]:
    client = _client(uri)
    experiment_id = ensure_experiment(client, "rlpomcp/tiny", artifact_root(uri, root), description="tiny")
    run = client.create_run(experiment_id, run_name="trial")
    client.log_text(run.info.run_id, "the report", "evaluation/report.md")
    client.set_terminated(run.info.run_id)
    return experiment_id, run.info.run_id


def test_an_experiment_opens_on_the_runs_table_with_its_description(tmp_path):
    uri = _store(tmp_path)
    experiment_id, _ = _run_with_artifact(uri, tmp_path)
    tags = _client(uri).get_experiment(experiment_id).tags
    assert tags[DESCRIPTION_TAG] == "tiny"
    assert tags["mlflow.experimentKind"] == "custom_model_development"
    assert tags[ARTIFACT_DIR_TAG] == "artifacts"
    view = json.loads(tags[VIEW_TAG_PREFIX + VIEW_KEY])
    assert view["selectedColumns"][0] == "params.`method`"
    assert experiment_url(experiment_id) == (
        f"http://127.0.0.1:5000/#/experiments/{experiment_id}/runs"
        f"?viewStateShareKey={VIEW_KEY}&workflowType=machine_learning"
    )


def test_a_copied_store_serves_its_artifacts_from_its_new_place(tmp_path):
    old, new = tmp_path / "old", tmp_path / "new"
    uri = _store(old)
    experiment_id, run_id = _run_with_artifact(uri, old)
    shutil.copytree(old, new)
    shutil.rmtree(old)
    moved_uri = f"sqlite:///{new / 'mlruns' / 'mlflow.db'}"
    moved = relocate_artifacts(moved_uri)
    assert [(m.experiment_id, m.runs) for m in moved] == [(experiment_id, 1)]
    client = _client(moved_uri)
    run = client.get_run(run_id)
    assert run.info.artifact_uri.startswith((new / "mlruns" / "artifacts").as_uri())
    local = client.download_artifacts(run_id, "evaluation/report.md", str(tmp_path / "out"))
    assert Path(local).read_text() == "the report"
    assert relocate_artifacts(moved_uri) == []  # in place: nothing to move
    ensure_experiment(client, "rlpomcp/tiny")  # opening it again keeps the new place
    assert client.get_experiment(experiment_id).artifact_location == (new / "mlruns" / "artifacts").as_uri()


def test_mlflow_ui_lists_each_experiment_with_its_runs_table_address(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)  # MLflow's set_tracking_uri leaves it set
    uri = _store(tmp_path)
    experiment_id, _ = _run_with_artifact(uri, tmp_path)
    capsys.readouterr()
    assert main(["mlflow-ui", "--root", str(tmp_path), "--dry-run", "--port", "5055"]) == 0
    out = capsys.readouterr().out
    assert out.strip() == f"rlpomcp/tiny: {experiment_url(experiment_id, 'http://127.0.0.1:5055')}"


def test_mlflow_ui_without_a_store_says_where_it_looked(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    assert main(["mlflow-ui", "--root", str(tmp_path / "empty"), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no MLflow store at" in err and "empty" in err
    assert not (tmp_path / "empty").exists()  # nothing left behind


def test_open_experiment_sets_up_the_default_store_under_the_root(tmp_path, monkeypatch):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    opened = open_experiment(tmp_path, "rlpomcp/tiny", description="tiny")
    assert opened.uri == f"sqlite:///{(tmp_path / 'mlruns' / 'mlflow.db').resolve()}"
    experiment = opened.client.get_experiment(opened.experiment_id)
    assert experiment.name == "rlpomcp/tiny" and experiment.tags[DESCRIPTION_TAG] == "tiny"
    assert experiment.artifact_location == (tmp_path / "mlruns" / "artifacts").resolve().as_uri()
    again = open_experiment(tmp_path, "rlpomcp/tiny", opened.uri)
    assert again.experiment_id == opened.experiment_id and again.uri == opened.uri


def test_tunes_logger_logs_into_the_opened_experiment_and_creates_none(tmp_path, monkeypatch):
    pytest.importorskip("ray.air")
    from rlpomcp.experiments.tracking import TuneMLflowLogger

    for name in ("MLFLOW_TRACKING_URI", "MLFLOW_EXPERIMENT_NAME", "MLFLOW_EXPERIMENT_ID"):
        monkeypatch.delenv(name, raising=False)  # MLflow's set_tracking_uri leaves the first set
    opened = open_experiment(tmp_path, "rlpomcp/tiny")
    before = sorted(e.name for e in opened.client.search_experiments())
    logger = TuneMLflowLogger(tracking_uri=opened.uri, experiment_id=opened.experiment_id, tags={"kind": "t"})
    logger.setup()
    run = logger.mlflow_util.start_run(run_name="trial", tags=logger.tags)
    logger.mlflow_util.log_metrics(run_id=run.info.run_id, metrics_to_log={"score": 1.5}, step=1)
    logger.mlflow_util.end_run(run_id=run.info.run_id, status="FINISHED")
    logged = opened.client.get_run(run.info.run_id)
    assert logged.info.experiment_id == opened.experiment_id and logged.data.metrics == {"score": 1.5}
    assert logged.data.tags["kind"] == "t"
    with pytest.raises(ValueError, match="does not exist"):
        TuneMLflowLogger(tracking_uri=opened.uri, experiment_id="424242").setup()
    assert sorted(e.name for e in opened.client.search_experiments()) == before


def set_up_calls(source: str) -> list[tuple[int, str]]:
    """``(line, name)`` of every call in ``source`` of a name in :data:`SET_UP_CALLS`."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if name in SET_UP_CALLS:
                found.append((node.lineno, name))
    return sorted(found)


def test_only_the_tracking_module_sets_up_a_store_or_an_experiment():
    planted = (
        'import mlflow\nmlflow.set_tracking_uri("x")\nclient.create_experiment("y")\nMLflowLoggerCallback()\n'
    )
    assert set_up_calls(planted) == [
        (2, "set_tracking_uri"),
        (3, "create_experiment"),
        (4, "MLflowLoggerCallback"),
    ]
    sources = sorted([*(REPO / "rlpomcp").rglob("*.py"), *(REPO / "benchmarks").rglob("*.py")])
    found = [
        f"{path.relative_to(REPO)}:{line} {name}"
        for path in sources
        if path != REPO / "rlpomcp" / "tracking.py"
        for line, name in set_up_calls(path.read_text())
    ]
    assert found == []


def test_a_trials_algorithm_config_becomes_parameters_under_rllibs_names():
    pytest.importorskip("ray.rllib")
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    from rlpomcp.experiments.callbacks import RLPOMCPCallbacks
    from rlpomcp.experiments.tracking import algorithm_params
    from rlpomcp.rl.modules.mlp import MLPModule

    config = {
        "lr": 0.001,
        "gamma": 0.9,
        "lambda": 0.95,
        "_train_batch_size_per_learner": 20,
        "model": {"fcnet_hiddens": [256, 256]},  # RLlib's old API stack: not read by an RLModule
        "env_config": {"steps": 5, "planner": {"exploration": 0.7}},
        "callbacks": RLPOMCPCallbacks,
        "policies": ["default_policy"],
        "_rl_module_spec": RLModuleSpec(module_class=MLPModule, model_config={"hiddens": [32]}),
    }
    assert algorithm_params(config) == {
        "lr": "0.001",
        "gamma": "0.9",
        "lambda": "0.95",
        "train_batch_size_per_learner": "20",
        "env_config/steps": "5",
        "env_config/planner/exploration": "0.7",
        "callbacks": "rlpomcp.experiments.callbacks.RLPOMCPCallbacks",
        "policies": '["default_policy"]',
        "module_class": "rlpomcp.rl.modules.mlp.MLPModule",
        "model_config/hiddens": "[32]",  # the module's typed config, defaults filled in
        "model_config/action_dist": "gaussian",
    }
