"""``rlpomcp experiment NAME``: train the Tune grid, evaluate against the baseline, log it all to MLflow.

Run with ``make experiment NAME=quickstart`` or ``rlpomcp experiment quickstart`` (``--resume`` continues an
interrupted run, ``--summary`` prints the reward-vs-env-steps table of the trained trials). Outputs, under
the project root (``--root``): ``runs/<name>/`` (the Tune experiment, one folder per trial with its RLlib
checkpoints), ``runs/<name>/eval/`` (the evaluation of this run's checkpoints: ``episodes.parquet``,
``report.md`` and figures; replaced, saying so, when the experiment runs again:
:func:`replace_stale_evaluation`) and the MLflow store (:mod:`rlpomcp.tracking`: experiment
``rlpomcp/<name>``, one run per trial plus one evaluation run). What ``quickstart`` shows, and the layout in
full: README ("What to expect") and docs/design/experiments.md ("Outputs")."""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

from rlpomcp.experiments.config import ExperimentConfig
from rlpomcp.experiments.session import init_ray
from rlpomcp.experiments.storage import eval_uri, upload_dir
from rlpomcp.experiments.train import TrialOutcome, train
from rlpomcp.methods import REFERENCE_METHOD
from rlpomcp.progress import note
from rlpomcp.roots import project_root
from rlpomcp.tracking import PRIMARY_METRIC, artifact_root, default_tracking_uri

if TYPE_CHECKING:
    from rlpomcp.evaluation.pipeline import EvaluationResult
    from rlpomcp.evaluation.protocol import MethodEntry

#: Where a trial's run keeps its last checkpoint among its MLflow artifacts.
CHECKPOINT_ARTIFACT = "checkpoint"

logger = logging.getLogger(__name__)


class ExperimentReport(NamedTuple):
    """What ``rlpomcp experiment`` produced.

    Attributes:
        name: experiment name.
        trials: one outcome per trial.
        evaluation: the evaluation's result (None when evaluation is off).
        table: the evaluation's short table as text.
        experiment_dir: the Tune experiment directory.
        tracking_uri: the MLflow tracking URI.
        mlflow_experiment: the MLflow experiment name.
        wall_s: seconds the whole command took.
        mlflow_experiment_id: its id ("" when it could not be found).
    """

    name: str
    trials: list[TrialOutcome]
    evaluation: EvaluationResult | None
    table: str
    experiment_dir: Path
    tracking_uri: str
    mlflow_experiment: str
    wall_s: float
    mlflow_experiment_id: str = ""


def run_experiment(
    exp: ExperimentConfig,
    root: Path | None = None,
    *,
    resume: bool = False,
    tracking_uri: str | None = None,
    progress: bool = True,
    storage: str | None = None,
) -> ExperimentReport:
    """Train every (method, seed) of ``exp``, then evaluate and log; Ray is shut down if started here.

    ``storage`` (``--storage``) picks the storage root (see :mod:`rlpomcp.experiments.storage`).
    """
    import ray

    start = time.monotonic()
    root = project_root(root)
    uri = tracking_uri or default_tracking_uri(root)
    started = init_ray()
    try:
        outcomes, exp_dir = train(
            exp, root, resume=resume, tracking_uri=uri, progress=progress, storage=storage
        )
    finally:
        if started:
            ray.shutdown()
    curves = {f"{o.method} seed {o.seed}": list(o.validation) for o in outcomes}
    if any(curves.values()):
        from rlpomcp.experiments.validation import validation_figure

        validation_figure(curves, exp_dir / "validation.png")
    result = None
    if exp.evaluation.enabled:
        from rlpomcp.evaluation.pipeline import evaluate
        from rlpomcp.evaluation.protocol import method_entries

        checkpoints = [o.checkpoint for o in outcomes if o.checkpoint is not None]
        entries = method_entries(exp.evaluation.methods, checkpoints)
        result = evaluate(
            exp.evaluation,
            entries,
            exp_dir / "eval",
            title=f"rlpomcp experiment {exp.name}",
            tracking_uri=uri,
            mlflow_experiment=f"rlpomcp/{exp.name}",
            artifact_root=artifact_root(uri, root),
            fresh=replace_stale_evaluation(exp_dir / "eval", entries),
            progress=progress,
        )
        upload_dir(exp_dir / "eval", eval_uri(exp, root, storage))
    table = result.table if result is not None else "(evaluation disabled)"
    experiment_id = log_to_mlflow(uri, f"rlpomcp/{exp.name}", outcomes, exp, result)
    return ExperimentReport(
        exp.name,
        outcomes,
        result,
        table,
        exp_dir,
        uri,
        f"rlpomcp/{exp.name}",
        time.monotonic() - start,
        experiment_id,
    )


def replace_stale_evaluation(out_dir: Path, entries: Sequence[MethodEntry]) -> bool:
    """Whether the evaluation in ``out_dir`` evaluated other methods or checkpoints than ``entries`` (an
    earlier run of the experiment trained other trials) and is to be replaced; says so on stderr.

    Returns False when the folder holds no evaluation or one of these same entries (which then resumes).
    """
    from rlpomcp.evaluation.run import SETTINGS_FILE

    recorded = Path(out_dir) / SETTINGS_FILE
    if not recorded.is_file():
        return False
    try:
        old = [list(m) for m in json.loads(recorded.read_text()).get("methods", [])]
    except (json.JSONDecodeError, AttributeError, TypeError):
        old = []
    new = [[e.label, e.method, str(e.checkpoint or "")] for e in entries]
    if old == new:
        return False
    before = sorted({Path(m[2]).parent.name for m in old if len(m) > 2 and m[2]})
    note(
        f"{out_dir} held the evaluation of other checkpoints ({', '.join(before) or 'none'}: an earlier "
        "run of this experiment); replacing it with this run's (the earlier one stays in MLflow)",
        always=True,
    )
    return True


def log_to_mlflow(
    uri: str,
    experiment: str,
    outcomes: list[TrialOutcome],
    exp: ExperimentConfig,
    result: EvaluationResult | None,
) -> str:
    """Tag each trial's MLflow run with its method, seed and durable checkpoint, log that checkpoint as the
    run's ``checkpoint/`` artifact, and its ``eval/…`` metrics: per cell, and ``eval/change_pct_vs_naive``,
    the mean over cells of its ``change %`` against naive-pomcp (the evaluation's own run holds the report
    and figures). Returns the experiment id ("" when the experiment is missing)."""
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=uri)
    found = client.get_experiment_by_name(experiment)
    if found is None:
        logger.warning("MLflow experiment %s not found at %s; nothing logged", experiment, uri)
        return ""
    runs = client.search_runs([found.experiment_id], max_results=1000)
    for outcome in outcomes:
        run = next((r for r in runs if str(r.data.tags.get("trial_name", "")).endswith(outcome.trial)), None)
        if run is None:
            logger.warning("no MLflow run for trial %s", outcome.trial)
            continue
        run_id = run.info.run_id
        client.set_tag(run_id, "method", outcome.method)
        client.set_tag(run_id, "seed", str(outcome.seed))
        client.set_tag(run_id, "experiment_config", exp.name)
        if outcome.checkpoint is not None:
            client.set_tag(run_id, "checkpoint", outcome.checkpoint_uri or str(outcome.checkpoint))
            client.log_artifacts(run_id, str(outcome.checkpoint), artifact_path=CHECKPOINT_ARTIFACT)
        if result is None or outcome.checkpoint is None:
            continue
        if result.mlflow_run:
            client.set_tag(run_id, "evaluation_run", result.mlflow_run)
        label = next(
            (r.method for r in result.rows if r.checkpoint == str(outcome.checkpoint)), outcome.method
        )
        for s in result.summary:
            if s.method == label:
                client.log_metric(run_id, f"eval/{s.env}/{s.objective}/mean_reward", s.reward.value)
        changes = []
        for p in result.pairs:
            if p.method == label and p.baseline == REFERENCE_METHOD and math.isfinite(p.change_pct.value):
                client.log_metric(
                    run_id, f"eval/{p.env}/{p.objective}/change_pct_vs_naive", p.change_pct.value
                )
                changes.append(p.change_pct.value)
        if changes:
            client.log_metric(run_id, PRIMARY_METRIC, sum(changes) / len(changes))
    return str(found.experiment_id)
