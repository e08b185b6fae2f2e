"""MLflow for experiments: the Tune logger of training runs, and what it logs.

Each trial's MLflow run gets as parameters the experiment's own YAML settings (``scale.num_epochs`` ...,
plus the trial's method and seed) and the trial's full resolved ``AlgorithmConfig`` under RLlib's own names
(``lr``, ``gamma``, ``lambda``, ``clip_param``, ``vf_clip_param``, ``entropy_coeff``, ``num_epochs``,
``minibatch_size``, ``train_batch_size_per_learner`` ...), with the environment's episode settings as
``env_config/…`` and the RLModule's as ``model_config/…`` and ``module_class`` (what Tune's
:class:`~ray.air.integrations.mlflow.MLflowLoggerCallback` would log). As metrics it gets only the training
curves, one point per update: ``train/…``, ``planner/…``, the episode return and length, the learner's
losses, env steps, restarts and time (Tune's logger would log every number of every result, ~320 of them,
mostly config constants). Where the store is and how its experiments open: :mod:`rlpomcp.tracking`;
the Tune loggers here (:class:`TuneMLflowLogger` and the experiment's) log into an experiment it opened and
never create one.
"""

from __future__ import annotations

import inspect
import json
from collections.abc import Mapping
from typing import Any

from ray.air.integrations.mlflow import MLflowLoggerCallback

__all__ = [
    "CURVE_KEYS",
    "ExperimentMLflowCallback",
    "TuneMLflowLogger",
    "algorithm_params",
    "experiment_description",
    "flatten",
    "log_params",
]

#: MLflow's longest parameter value, and how many parameters one ``log_batch`` call takes.
MAX_PARAM_VALUE = 6000
PARAMS_PER_BATCH = 100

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


def _param_value(value: Any) -> str:
    """A config value as MLflow parameter text: classes and functions by their dotted name, lists as JSON."""
    if inspect.isclass(value) or inspect.isfunction(value):
        return f"{value.__module__}.{value.__qualname__}"
    if isinstance(value, (list, tuple)):
        try:
            return json.dumps(list(value), default=str)[:MAX_PARAM_VALUE]
        except (TypeError, ValueError):
            return str(value)[:MAX_PARAM_VALUE]
    return str(value)[:MAX_PARAM_VALUE]


def resolved_model_config(module_class: Any, model_config: Mapping[str, Any] | None) -> dict[str, Any]:
    """The settings an RLModule builds its network from: its typed config (``<Name>Config`` beside
    ``<Name>Module``, defaults filled in) read from ``model_config``, or ``model_config`` itself when the
    module has none."""
    import sys
    from dataclasses import asdict, is_dataclass

    from rlpomcp.rl.modules.common import config_from_model_config

    name = getattr(module_class, "__name__", "")
    home = sys.modules.get(getattr(module_class, "__module__", ""))
    typed = getattr(home, name.removesuffix("Module") + "Config", None) if name.endswith("Module") else None
    if typed is None or not is_dataclass(typed):
        return dict(model_config or {})
    return asdict(config_from_model_config(typed, dict(model_config or {})))


#: Keys of RLlib's old API stack (``ModelV2`` settings) that the new stack's RLModules never read.
OLD_STACK_KEYS = ("model",)


def algorithm_params(config: Mapping[str, Any]) -> dict[str, str]:
    """The parameters of a trial's resolved ``AlgorithmConfig`` dict (Tune's ``trial.config``): every key
    under RLlib's own name (a private ``_x`` backing a property as ``x``), nested dicts flattened with ``/``
    (``env_config/steps``), and the RLModule spec as ``module_class`` plus its resolved ``model_config/…``.
    The old API stack's ``model`` dict is left out: the new stack's RLModules do not read it."""
    plain: dict[str, Any] = {}
    for key, value in config.items():
        if key == "_rl_module_spec" or key in OLD_STACK_KEYS:
            continue
        public = key[1:] if key.startswith("_") and key[1:] not in config else key
        plain[public] = value
    spec = config.get("_rl_module_spec")
    module_class = getattr(spec, "module_class", None) if spec is not None else None
    if module_class is not None:
        plain["model_config"] = resolved_model_config(module_class, getattr(spec, "model_config", None))
    out = {k: _param_value(v) for k, v in flatten(plain).items()}
    if module_class is not None:
        out["module_class"] = _param_value(module_class)
    return out


def experiment_description(exp: Any) -> str:
    """The MLflow experiment's description (``mlflow.note.content``) of an
    :class:`~rlpomcp.experiments.config.ExperimentConfig`: its own line, what it trains and how it is
    evaluated."""
    lines = [exp.description.strip() or f"rlpomcp experiment {exp.name}", ""]
    lines.append(
        f"Trains {', '.join(exp.methods)} x seeds {', '.join(map(str, exp.seeds))} with PPO "
        f"({exp.run.iterations} updates of {exp.scale.train_batch_size} env steps), then evaluates "
        f"on held-out worlds ({exp.evaluation.size} protocol) against {', '.join(exp.evaluation.methods)}."
    )
    lines.append(
        "Runs: one per trial (its PPO, RLModule and episode settings as parameters, the learning curve as "
        "train/... metrics, the last checkpoint as artifact `checkpoint/`, and eval/change_pct_vs_naive: "
        "its mean change % against naive-pomcp over the held-out cells), plus one evaluation run holding "
        "report.md. Config: tune_configs/" + exp.name + ".yaml."
    )
    return "\n".join(lines)


def log_params(client: Any, run_id: str, params: Mapping[str, Any]) -> None:
    """Log ``params`` on run ``run_id`` in batches (MLflow takes 100 per call)."""
    from mlflow.entities import Param

    items = [Param(str(k)[:250], str(v)[:MAX_PARAM_VALUE]) for k, v in params.items()]
    for start in range(0, len(items), PARAMS_PER_BATCH):
        client.log_batch(run_id, params=items[start : start + PARAMS_PER_BATCH])


class TuneMLflowLogger(MLflowLoggerCallback):
    """Tune's MLflow logger on an experiment that :func:`rlpomcp.tracking.open_experiment` set up: one run
    per trial in it, no experiment created (Tune's own set-up would make a missing one by name).

    Args:
        tracking_uri: the store's URI.
        experiment_id: the experiment's id in that store.
        **kwargs: ``MLflowLoggerCallback``'s other arguments (``tags``, ``save_artifact`` ...).
    """

    def __init__(self, tracking_uri: str, experiment_id: str, **kwargs: Any):
        super().__init__(tracking_uri, **kwargs)
        self.experiment_id = experiment_id

    def setup(self, *args: Any, **kwargs: Any) -> None:
        """Point the logging utility at the experiment (what ``MLflowLoggerCallback.setup`` does, by id)."""
        from rlpomcp.tracking import attach_tune_logger

        attach_tune_logger(self.mlflow_util, self.tracking_uri, self.experiment_id)
        self.tags = dict(self.tags or {})
        self._trial_runs = {}


class ExperimentMLflowCallback(TuneMLflowLogger):
    """Tune's MLflow logger with the experiment's settings and the trial's resolved ``AlgorithmConfig`` as
    parameters and only training curves as metrics (module docstring).

    Args:
        params: the experiment's settings, flattened (``scale.num_env_runners`` ...), logged on every run.
    """

    def __init__(self, *args: Any, params: Mapping[str, Any] | None = None, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.experiment_params = {k: str(v)[:MAX_PARAM_VALUE] for k, v in (params or {}).items()}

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
        params = algorithm_params(trial.config) | self.experiment_params | own
        log_params(self._client(), run_id, params)

    def _client(self) -> Any:
        from mlflow.tracking import MlflowClient

        return MlflowClient(tracking_uri=self.tracking_uri)

    def log_trial_result(self, iteration: int, trial: Any, result: dict) -> None:
        """Log the training curves of one update."""
        step = result.get("training_iteration") or iteration
        self.mlflow_util.log_metrics(
            run_id=self._trial_runs[trial], metrics_to_log=curve_metrics(result), step=step
        )

    def log_trial_end(self, trial: Any, failed: bool = False) -> None:
        """Close the run (no config dump)."""
        self.mlflow_util.end_run(run_id=self._trial_runs[trial], status="FAILED" if failed else "FINISHED")
