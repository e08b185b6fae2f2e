"""``rlpomcp experiment NAME``: train the Tune grid, evaluate against the baseline, log it all to MLflow.

How to run: ``make experiment NAME=quickstart`` (or ``rlpomcp experiment quickstart``; ``--resume``
continues an interrupted run). Results to expect for ``quickstart`` on a 2-core machine: 10 PPO updates of
200 env steps (one line each on stderr), then a 6-row table (naive-pomcp and gnn-rl-pomcp on entropy, EI
and PI over 3 held-out Ocean-CTD windows), in about 8 to 10 minutes. So few updates do not make a good
policy: the table shows the pipeline works, not the paper's result (that is ``tune_configs/paper.yaml``).

Outputs, under the project root (the current directory by default):

* ``runs/<name>/`` -- the Tune experiment: one directory per trial with ``checkpoint_000000`` ... (each an
  RLlib algorithm checkpoint; the policy's module is ``learner_group/learner/rl_module/default_policy``);
* ``runs/<name>/eval/`` -- ``eval_episodes.csv``, ``eval_summary.json``, ``eval_rewards.png``;
* ``mlruns/mlflow.db`` -- the MLflow SQLite store (or ``MLFLOW_TRACKING_URI``): experiment
  ``rlpomcp/<name>``, one run per trial with its parameters, per-iteration metrics, the checkpoint path
  (tag ``checkpoint``), ``eval/…`` metrics and the evaluation files as artifacts.
"""

from __future__ import annotations

import logging
import os
import time
from pathlib import Path
from typing import NamedTuple

from rlpomcp.experiments.config import ExperimentConfig
from rlpomcp.experiments.evaluate import (
    EvalRow,
    SummaryRow,
    format_table,
    run_method,
    summarise,
    write_outputs,
)
from rlpomcp.experiments.train import TrialOutcome, default_tracking_uri, train

logger = logging.getLogger(__name__)


class ExperimentReport(NamedTuple):
    """What ``rlpomcp experiment`` produced.

    Attributes:
        name: experiment name.
        trials: one outcome per trial.
        summary: the evaluation table (empty when evaluation is off).
        table: the table as text.
        experiment_dir: the Tune experiment directory.
        tracking_uri: the MLflow tracking URI.
        mlflow_experiment: the MLflow experiment name.
        wall_s: seconds the whole command took.
    """

    name: str
    trials: list[TrialOutcome]
    summary: list[SummaryRow]
    table: str
    experiment_dir: Path
    tracking_uri: str
    mlflow_experiment: str
    wall_s: float


def init_ray() -> bool:
    """Start a local Ray session unless one is running; returns whether this call started it."""
    import ray

    if ray.is_initialized():
        return False
    if not os.environ.get("RAY_ADDRESS"):
        # A session of our own on this machine: no token to share. On a cluster (RAY_ADDRESS set, e.g.
        # under `ray job submit`) the cluster's own authentication mode applies.
        os.environ.setdefault("RAY_AUTH_MODE", "disabled")
    num_cpus = os.environ.get("RLPOMCP_NUM_CPUS")
    ray.init(
        num_cpus=int(num_cpus) if num_cpus else None,
        include_dashboard=False,
        logging_level=logging.WARNING,
        log_to_driver=False,
    )
    from rlpomcp.experiments.reaper import start_reaper

    start_reaper()  # stops this session's Ray processes if the driver dies without ray.shutdown()
    return True


def run_experiment(
    exp: ExperimentConfig,
    root: Path | None = None,
    *,
    resume: bool = False,
    tracking_uri: str | None = None,
    progress: bool = True,
) -> ExperimentReport:
    """Train every (method, seed) of ``exp``, then evaluate and log; Ray is shut down if started here."""
    import ray

    start = time.monotonic()
    root = Path(root or Path.cwd()).resolve()
    uri = tracking_uri or default_tracking_uri(root)
    started = init_ray()
    try:
        outcomes, exp_dir = train(exp, root, resume=resume, tracking_uri=uri, progress=progress)
    finally:
        if started:
            ray.shutdown()
    summary: list[SummaryRow] = []
    files: list[Path] = []
    rows: list[EvalRow] = []
    if exp.evaluation.enabled:
        rows = run_method(exp.evaluation.baseline, None, -1, exp.evaluation, progress)
        for outcome in outcomes:
            if outcome.checkpoint is not None:
                rows += run_method(outcome.method, outcome.checkpoint, outcome.seed, exp.evaluation, progress)
        summary = summarise(rows, exp.evaluation.baseline)
        files = write_outputs(rows, summary, exp_dir / "eval")
    table = format_table(summary, exp.evaluation.baseline) if summary else "(evaluation disabled)"
    log_to_mlflow(uri, f"rlpomcp/{exp.name}", outcomes, rows, summary, files, exp)
    return ExperimentReport(
        exp.name, outcomes, summary, table, exp_dir, uri, f"rlpomcp/{exp.name}", time.monotonic() - start
    )


def log_to_mlflow(
    uri: str,
    experiment: str,
    outcomes: list[TrialOutcome],
    rows: list[EvalRow],
    summary: list[SummaryRow],
    files: list[Path],
    exp: ExperimentConfig,
) -> None:
    """Add the checkpoint path, ``eval/…`` metrics and evaluation artifacts to each trial's MLflow run."""
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=uri)
    found = client.get_experiment_by_name(experiment)
    if found is None:
        logger.warning("MLflow experiment %s not found at %s; nothing logged", experiment, uri)
        return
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
            client.set_tag(run_id, "checkpoint", str(outcome.checkpoint))
        mine = [r for r in rows if r.method == outcome.method and r.seed == outcome.seed]
        for s in summary:
            if s.method == outcome.method and mine:
                client.log_metric(run_id, f"eval/{s.objective}/mean_reward", s.mean_reward)
                client.log_metric(run_id, f"eval/{s.objective}/baseline_reward", s.baseline_reward)
                client.log_metric(run_id, f"eval/{s.objective}/change_pct", s.change_pct)
        for path in files:
            client.log_artifact(run_id, str(path), artifact_path="eval")
