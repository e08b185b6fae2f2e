"""PPO on the new API stack, run by Ray Tune over a grid of methods x seeds, logged to MLflow.

One Tune grid covers the whole experiment: the grid value is each trial's ``env_config`` (which names
its Table I method); the env name and the RLModule spec are derived from it with ``tune.sample_from``,
so methods with different environments and modules share one Tuner, one experiment directory and one
MLflow experiment. Checkpoints every ``run.checkpoint_every`` updates and at the end; ``resume=True``
continues an interrupted experiment from its directory; failed env runners are restarted by RLlib and a
failed trial is retried ``run.max_failures`` times by Tune.

Learner threads: torch's intra-op threads in a trial's learner are the CPUs the trial reserves for its main
process (``num_cpus_for_main_process``, what Ray's ``OMP_NUM_THREADS`` says too); the environment variable
``RLPOMCP_LEARNER_THREADS`` overrides it (``0``: keep Ray's setting). The learner used to borrow the env
runners' CPUs as well (they sit idle while it updates), but with the GNN's numba kernels that is slower:
torch's OpenMP workers keep spinning on the borrowed cores while the kernels run (``rlpomcp bench train``,
quickstart settings on this project's 2-core machine: 0.70 ms per sample-epoch on one thread, 0.80 on two).
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any, NamedTuple

import torch
from ray.rllib.algorithms.ppo import PPO
from ray.rllib.algorithms.ppo.torch.ppo_torch_learner import PPOTorchLearner

from rlpomcp.errors import RlpomcpError
from rlpomcp.experiments.config import ExperimentConfig, ScaleConfig
from rlpomcp.methods import METHODS as LEARNING_METHODS
from rlpomcp.methods import MethodSpec as LearningMethod
from rlpomcp.methods import module_class

logger = logging.getLogger(__name__)

#: Environment variable overriding the learner's torch threads (``0``: keep what Ray set).
LEARNER_THREADS_ENV = "RLPOMCP_LEARNER_THREADS"


def learner_threads(scale: ScaleConfig) -> int:
    """Torch threads for a trial's learner: ``RLPOMCP_LEARNER_THREADS`` if set, else the CPUs the trial
    reserves for its main process (module docstring)."""
    raw = os.environ.get(LEARNER_THREADS_ENV)
    if raw is not None and raw.strip():
        return max(int(raw), 0)
    return max(int(scale.num_cpus_for_main_process), 1)


class ThreadedPPOTorchLearner(PPOTorchLearner):
    """PPO's torch learner with ``learner_config_dict["torch_threads"]`` intra-op threads (0: unchanged),
    capped at the CPUs of its machine, and the GNN's k-NN graph computed once per train batch
    (:class:`rlpomcp.rl.modules.gnn.KNNColumn`)."""

    def build(self) -> None:
        """Set the threads, build as PPO does, then add the GNN's once-per-batch k-NN column."""
        from rlpomcp.rl.modules.gnn import add_knn_column

        threads = int(self.config.learner_config_dict.get("torch_threads", 0))
        if threads > 0:
            torch.set_num_threads(min(threads, os.cpu_count() or threads))
        super().build()
        add_knn_column(self)


class SettingsPPO(PPO):
    """PPO whose every checkpoint carries the run settings (:mod:`rlpomcp.rl.settings`), so that
    evaluation, inference and deployment rebuild the episodes and the planner it was trained with."""

    def save_checkpoint(self, checkpoint_dir: str) -> None:
        """Save as PPO does, then write ``rlpomcp_settings.json`` beside the algorithm state."""
        from rlpomcp.rl.settings import RunSettings, write_settings

        super().save_checkpoint(checkpoint_dir)
        storage = getattr(self, "_storage", None)
        name = str(getattr(storage, "experiment_dir_name", "") or "")
        settings = RunSettings.from_env_config(dict(self.config.env_config), name, int(self.config.seed or 0))
        write_settings(checkpoint_dir, settings)


class TrialOutcome(NamedTuple):
    """What one finished trial left behind.

    Attributes:
        method: Table I method.
        seed: training seed.
        trial: Tune's trial name (also the MLflow run name).
        checkpoint: the last checkpoint as a local directory (for a remote storage root, a copy under
            ``<root>/runs/.cache``; None if the trial failed before one).
        metrics: the last reported result's headline metrics.
        error: the error text if the trial failed.
        checkpoint_uri: the durable location of that checkpoint in the storage root (a path or URI; what
            MLflow's ``checkpoint`` tag records).
    """

    method: str
    seed: int
    trial: str
    checkpoint: Path | None
    metrics: dict[str, float]
    error: str | None = None
    checkpoint_uri: str | None = None


def default_tracking_uri(root: Path) -> str:
    """``MLFLOW_TRACKING_URI`` if set, else a SQLite store at ``<root>/mlruns/mlflow.db``."""
    if os.environ.get("MLFLOW_TRACKING_URI"):
        return os.environ["MLFLOW_TRACKING_URI"]
    (root / "mlruns").mkdir(parents=True, exist_ok=True)
    return f"sqlite:///{(root / 'mlruns' / 'mlflow.db').resolve()}"


def artifact_root(uri: str, root: Path) -> Path | None:
    """Where a SQLite store's artifacts go: ``artifacts/`` beside its file (``<root>/mlruns/artifacts`` for
    the default store; MLflow would otherwise put them under the current directory, which under ``ray job
    submit`` is a temporary copy of the working dir); a tracking server keeps its own."""
    if uri.startswith("sqlite:///"):
        return (Path(uri.removeprefix("sqlite:///")).parent / "artifacts").resolve()
    return (root / "mlruns" / "artifacts") if uri.startswith("sqlite:") else None


def ensure_mlflow_experiment(uri: str, name: str, root: Path) -> None:
    """Create the MLflow experiment (artifacts as :func:`artifact_root`), opening on the runs table."""
    from mlflow.tracking import MlflowClient

    from rlpomcp.experiments.tracking import ensure_experiment

    ensure_experiment(MlflowClient(tracking_uri=uri), name, artifact_root(uri, root))


def env_config_for(exp: ExperimentConfig, method: LearningMethod) -> dict[str, Any]:
    """The trial's ``env_config``: the experiment's env overrides plus the method's encoder."""
    from rlpomcp.rl.envs import EnvConfig

    return EnvConfig.from_dict(dict(exp.env) | {"encoder": method.encoder, "method": method.name}).to_dict()


def module_spec_for(exp: ExperimentConfig, method: LearningMethod):
    """The method's RLModuleSpec with the experiment's model overrides."""
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    model_config = dict(method.model_config) | dict(exp.model.get(method.name, {}))
    return RLModuleSpec(module_class=module_class(method), model_config=model_config)


def ppo_config(exp: ExperimentConfig, method_name: str, seed: int = 0):
    """The PPOConfig of one (method, seed) trial (used directly by tests and the benchmark)."""
    from ray.rllib.algorithms.ppo import PPOConfig

    from rlpomcp.experiments.callbacks import RLPOMCPCallbacks

    method = LEARNING_METHODS.get(method_name)
    s, r = exp.scale, exp.run
    config = (
        PPOConfig()
        .environment(method.env, env_config=env_config_for(exp, method))
        .env_runners(
            num_env_runners=s.num_env_runners,
            num_envs_per_env_runner=s.num_envs_per_env_runner,
            num_cpus_per_env_runner=s.num_cpus_per_env_runner,
            rollout_fragment_length=s.rollout_fragment_length,
            custom_resources_per_env_runner=dict(s.custom_resources_per_env_runner),
        )
        .resources(
            num_cpus_for_main_process=s.num_cpus_for_main_process,
            custom_resources_for_main_process=dict(s.custom_resources_for_main_process),
        )
        .learners(
            num_learners=s.num_learners,
            num_gpus_per_learner=s.num_gpus_per_learner,
            # The local learner lives in the trial's own process: reserve num_cpus_for_main_process
            # for both (RLlib's "auto" would reserve at least 1 CPU however small the main process is).
            num_cpus_per_learner=s.num_cpus_for_main_process if s.num_learners == 0 else "auto",
            learner_class=ThreadedPPOTorchLearner,
            learner_config_dict={"torch_threads": learner_threads(s)},
        )
        .training(
            train_batch_size_per_learner=s.train_batch_size,
            minibatch_size=s.minibatch_size,
            num_epochs=s.num_epochs,
            **dict(exp.ppo),
        )
        .rl_module(rl_module_spec=module_spec_for(exp, method))
        .fault_tolerance(
            restart_failed_env_runners=r.restart_failed_env_runners,
            max_num_env_runner_restarts=r.max_num_env_runner_restarts,
        )
        .callbacks(RLPOMCPCallbacks)
        .debugging(seed=seed)
    )
    return config


def stop_criteria(exp: ExperimentConfig) -> dict[str, float]:
    """Tune's ``stop``: the iteration count, and the training-time guard when one is set."""
    stop: dict[str, float] = {"training_iteration": exp.run.iterations}
    if exp.run.time_budget_s > 0:
        stop["time_total_s"] = exp.run.time_budget_s
    return stop


def _param_space(exp: ExperimentConfig) -> dict[str, Any]:
    """Tune's search space: a grid over the methods' env configs and the seeds."""
    from ray import tune

    base = ppo_config(exp, exp.methods[0], exp.seeds[0]).to_dict()
    env_configs = [env_config_for(exp, LEARNING_METHODS.get(m)) for m in exp.methods]
    specs = {m: module_spec_for(exp, LEARNING_METHODS.get(m)) for m in exp.methods}
    envs = {m: LEARNING_METHODS.get(m).env for m in exp.methods}
    base["env_config"] = tune.grid_search(env_configs)
    base["seed"] = tune.grid_search(list(exp.seeds))
    base["env"] = tune.sample_from(lambda config: envs[config["env_config"]["method"]])
    base["_rl_module_spec"] = tune.sample_from(lambda config: specs[config["env_config"]["method"]])
    return base


def trial_name(trial: Any) -> str:
    """``<method>-seed<seed>-<trial id>``: the Tune trial's name, directory and MLflow run name."""
    method = trial.config.get("env_config", {}).get("method", "trial")
    return f"{method}-seed{trial.config.get('seed')}-{trial.trial_id}"


def train(
    exp: ExperimentConfig,
    root: Path,
    *,
    resume: bool = False,
    tracking_uri: str | None = None,
    progress: bool = True,
    storage: str | None = None,
) -> tuple[list[TrialOutcome], Path]:
    """Run the experiment's Tune grid; returns the trials' outcomes and the experiment directory (local;
    for a remote storage root, a local folder ``<root>/runs/<name>`` for files to upload to it).

    Ray must already be initialised (:func:`rlpomcp.experiments.runner.run_experiment` does it).
    ``storage`` (``--storage``) picks the storage root (see :mod:`rlpomcp.experiments.storage`).
    """
    from ray import tune

    from rlpomcp.experiments import storage as store
    from rlpomcp.experiments.callbacks import ProgressCallback
    from rlpomcp.experiments.resume import (
        LineageCSVLoggerCallback,
        LineageJsonLoggerCallback,
        ResumableMLflowLoggerCallback,
        close_stale_runs,
        end_open_runs,
    )
    from rlpomcp.experiments.tracking import flatten
    from rlpomcp.rl.envs import register_envs

    register_envs()
    storage_path = store.storage_root(exp.run.storage, root, storage)
    exp_uri = store.join(storage_path, exp.name)
    exp_dir = store.local_path(exp_uri) or (root / "runs" / exp.name).resolve()
    uri = tracking_uri or default_tracking_uri(root)
    ensure_mlflow_experiment(uri, f"rlpomcp/{exp.name}", root)
    mlflow_cb = ResumableMLflowLoggerCallback(
        tracking_uri=uri, experiment_name=f"rlpomcp/{exp.name}", params=flatten(exp.to_dict(), sep=".")
    )
    callbacks: list[Any] = [mlflow_cb, LineageCSVLoggerCallback(), LineageJsonLoggerCallback()]
    if progress:
        callbacks.append(ProgressCallback(exp.run.iterations))
    run_config = tune.RunConfig(
        name=exp.name,
        storage_path=storage_path,
        stop=stop_criteria(exp),
        checkpoint_config=tune.CheckpointConfig(
            checkpoint_frequency=exp.run.checkpoint_every, checkpoint_at_end=True, num_to_keep=None
        ),
        failure_config=tune.FailureConfig(max_failures=exp.run.max_failures),
        callbacks=callbacks,
        verbose=0,
    )
    if resume and tune.Tuner.can_restore(exp_uri):
        logger.info("resuming %s", exp_uri)
        close_stale_runs(uri, f"rlpomcp/{exp.name}")
        tuner = tune.Tuner.restore(
            exp_uri, trainable=SettingsPPO, resume_errored=True, param_space=_param_space(exp)
        )
        # Tuner.restore brings back the callbacks pickled by the killed driver (a progress clock started
        # then, loggers of older code); Tune has no public way to pass new ones, so swap them in.
        tuner._local_tuner.get_run_config().callbacks = callbacks
    else:
        if resume:
            logger.warning("nothing to resume at %s; starting afresh", exp_uri)
        tuner = tune.Tuner(
            SettingsPPO,
            param_space=_param_space(exp),
            tune_config=tune.TuneConfig(
                max_concurrent_trials=exp.scale.max_concurrent_trials or None,
                trial_name_creator=trial_name,
                trial_dirname_creator=trial_name,
            ),
            run_config=run_config,
        )
    quiet = _DropTrialTraceback()
    tune_logs = [logging.getLogger(name) for name in _TUNE_FAILURE_LOGGERS]
    for log in tune_logs:
        log.addFilter(quiet)
    try:
        results = tuner.fit()
    except BaseException:
        end_open_runs(mlflow_cb, "KILLED")
        raise
    finally:
        for log in tune_logs:
            log.removeFilter(quiet)
    outcomes = []
    for result in results:
        cfg = result.config or {}
        method = str(cfg.get("env_config", {}).get("method", "?"))
        metrics = result.metrics or {}
        ckpt_uri = ckpt = None
        if result.checkpoint is not None:
            ckpt_uri = store.to_uri(result.checkpoint.filesystem, result.checkpoint.path)
            ckpt = store.local_copy(ckpt_uri, root / "runs" / ".cache")
        outcomes.append(
            TrialOutcome(
                method=method,
                seed=int(cfg.get("seed") or 0),
                trial=str(metrics.get("trial_id", Path(result.path).name)),
                checkpoint=ckpt,
                metrics=headline(metrics),
                error=trial_error_line(result.error, result.path) if result.error is not None else None,
                checkpoint_uri=ckpt_uri,
            )
        )
    return outcomes, exp_dir


#: Tune's loggers that repeat a trial failure (with Ray's traceback) which the outcome reports in one line.
_TUNE_FAILURE_LOGGERS = (
    "ray.tune.execution.tune_controller",
    "ray.tune.tune",
    "ray.tune.analysis.experiment_analysis",
)


class _DropTrialTraceback(logging.Filter):
    """Tune logs every failed trial with Ray's full traceback, then a summary; the outcome reports it in one
    line instead, with the trial's ``error.txt`` (which keeps the traceback)."""

    PREFIXES = ("Trial task failed", "Trials did not complete", "Failed to fetch metrics")

    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.msg).startswith(self.PREFIXES)


def trial_error_line(error: BaseException, trial_path: str | Path | None) -> str:
    """One line for a failed trial: the original error (not Ray's wrapper and traceback) and its log file.

    Shapes: none. A ``RayTaskError`` carries the trial's own exception as ``cause``; Tune writes the full
    traceback to ``<trial dir>/error.txt``.
    """
    cause = getattr(error, "cause", None) or error
    text = " ".join(str(cause).strip().splitlines()[-1:] or [""]) if isinstance(cause, Exception) else ""
    if not isinstance(cause, RlpomcpError):
        text = f"{type(cause).__name__}: {text}" if text else type(cause).__name__
    log = Path(trial_path) / "error.txt" if trial_path else None
    return f"{text} (full log: {log})" if log is not None else text


def headline(result: dict[str, Any]) -> dict[str, float]:
    """The few numbers worth printing from an RLlib result dict."""
    env = result.get("env_runners", {}) or {}
    out = {
        "iterations": result.get("training_iteration"),
        "env_steps": result.get("num_env_steps_sampled_lifetime"),
        "episode_return_mean": env.get("episode_return_mean"),
        "time_total_s": result.get("time_total_s"),
    }
    return {k: float(v) for k, v in out.items() if isinstance(v, (int, float))}
