"""MLflow for experiments: the experiment itself (artifact location, runs-table view) and the Tune logger.

Tune's :class:`~ray.air.integrations.mlflow.MLflowLoggerCallback` logs a trial's whole RLlib config as
parameters and every number of every result as a metric (~320 of them, mostly config constants). The
:class:`ExperimentMLflowCallback` here logs instead the experiment's own YAML settings (plus the trial's
method and seed) as parameters and only the training curves as metrics: ``train/…``, ``planner/…``, the
episode return and length, the learner's losses, env steps, restarts and time.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ray.air.integrations.mlflow import MLflowLoggerCallback

from rlpomcp.tracking import EXPERIMENT_KIND_TAG, ensure_experiment

__all__ = ["CURVE_KEYS", "EXPERIMENT_KIND_TAG", "ExperimentMLflowCallback", "ensure_experiment", "flatten"]

#: Flattened result keys logged as metrics besides ``train/…`` and ``planner/…``.
CURVE_KEYS = (
    "env_runners/episode_return_mean",
    "env_runners/episode_len_mean",
    "env_runners/num_episodes",
    "num_env_steps_sampled_lifetime",
    "learners/default_policy/policy_loss",
    "learners/default_policy/vf_loss",
    "learners/default_policy/entropy",
    "learners/default_policy/mean_kl_loss",
    "learners/default_policy/curr_lr",
    "num_remote_worker_restarts",
    "env_runners/num_remote_worker_restarts",
    "time_this_iter_s",
    "time_total_s",
    "training_iteration",
)
_GROUPS = ("train/", "planner/", "eval/")


def flatten(tree: Mapping[str, Any], prefix: str = "", sep: str = "/") -> dict[str, Any]:
    """``{"a": {"b": 1}} -> {"a/b": 1}`` (``sep`` between the levels)."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, f"{name}{sep}", sep))
        else:
            out[name] = value
    return out


def curve_metrics(result: Mapping[str, Any]) -> dict[str, float]:
    """The training-curve numbers of an RLlib result (what MLflow gets as metrics)."""
    flat = flatten(result)
    return {
        k: float(v)
        for k, v in flat.items()
        if (k.startswith(_GROUPS) or k in CURVE_KEYS)
        and isinstance(v, (int, float))
        and not isinstance(v, bool)
    }


class ExperimentMLflowCallback(MLflowLoggerCallback):
    """Tune's MLflow logger with the experiment's settings as parameters and only training curves as metrics.

    Args:
        params: the experiment's settings, flattened (``scale.num_env_runners`` ...), logged on every run.
    """

    def __init__(self, *args: Any, params: Mapping[str, Any] | None = None, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.experiment_params = {k: str(v)[:6000] for k, v in (params or {}).items()}

    def log_trial_start(self, trial: Any) -> None:
        """Open (or reopen) the trial's run and log the experiment's settings plus the trial's own."""
        if trial not in self._trial_runs:
            tags = dict(self.tags or {}) | {"trial_name": str(trial)}
            run = self.mlflow_util.start_run(tags=tags, run_name=str(trial))
            self._trial_runs[trial] = run.info.run_id
        run_id = self._trial_runs[trial]
        own = {
            "method": trial.config.get("env_config", {}).get("method", ""),
            "seed": trial.config.get("seed"),
        }
        self.mlflow_util.log_params(run_id=run_id, params_to_log=self.experiment_params | own)

    def log_trial_result(self, iteration: int, trial: Any, result: dict) -> None:
        """Log the training curves of one update."""
        step = result.get("training_iteration") or iteration
        self.mlflow_util.log_metrics(
            run_id=self._trial_runs[trial], metrics_to_log=curve_metrics(result), step=step
        )

    def log_trial_end(self, trial: Any, failed: bool = False) -> None:
        """Close the run (no config dump)."""
        self.mlflow_util.end_run(run_id=self._trial_runs[trial], status="FAILED" if failed else "FINISHED")
