"""PPO on the new API stack, run by Ray Tune over a grid of methods x seeds, logged to MLflow.

One Tune grid covers the experiment: the grid value is each trial's ``env_config`` (naming its Table I
method), from which ``tune.sample_from`` derives the env name and the RLModule spec, so methods with
different environments and modules share one Tuner, experiment folder and MLflow experiment. Checkpoints
every ``run.checkpoint_every`` updates and at the end; ``resume=True`` continues an interrupted experiment;
RLlib restarts failed env runners and Tune retries a failed trial ``run.max_failures`` times. The learner's
torch threads and overlapped sampling (:class:`SettingsPPO`, ``scale.overlap_sampling``;
``RLPOMCP_LEARNER_THREADS`` overrides the thread count): docs/design/training-speed.md."""

from __future__ import annotations

import logging
import math
import os
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any, NamedTuple

import torch
from ray.rllib.algorithms.algorithm_config import NotProvided
from ray.rllib.algorithms.ppo import PPO, PPOConfig
from ray.rllib.algorithms.ppo.torch.ppo_torch_learner import PPOTorchLearner
from ray.rllib.core import COMPONENT_LEARNER, COMPONENT_RL_MODULE, DEFAULT_MODULE_ID
from ray.rllib.env.env_runner import EnvRunner
from ray.rllib.env.env_runner_group import EnvRunnerGroup
from ray.rllib.execution.rollout_ops import synchronous_parallel_sample
from ray.rllib.utils.metrics import (
    ALL_MODULES,
    ENV_RUNNER_RESULTS,
    ENV_RUNNER_SAMPLING_TIMER,
    LEARNER_RESULTS,
    LEARNER_UPDATE_TIMER,
    NUM_ENV_STEPS_SAMPLED,
    NUM_ENV_STEPS_SAMPLED_LIFETIME,
    NUM_MODULE_STEPS_TRAINED_LIFETIME,
    SYNCH_WORKER_WEIGHTS_TIMER,
    TIMERS,
)

from rlpomcp.errors import RlpomcpError, UsageError
from rlpomcp.experiments.config import ExperimentConfig, ScaleConfig
from rlpomcp.methods import METHODS, MethodSpec, module_class
from rlpomcp.rl.envs import EnvConfig

logger = logging.getLogger(__name__)

#: Environment variable overriding the learner's torch threads (``0``: keep what Ray set).
LEARNER_THREADS_ENV = "RLPOMCP_LEARNER_THREADS"


def learner_threads(scale: ScaleConfig) -> int:
    """Torch threads for a trial's learner: ``RLPOMCP_LEARNER_THREADS`` if set, else the CPUs the trial
    reserves for its main process, plus its env runners' unless they sample while it learns (module
    docstring)."""
    raw = os.environ.get(LEARNER_THREADS_ENV)
    if raw is not None and raw.strip():
        return max(int(raw), 0)
    cpus = scale.num_cpus_for_main_process
    if not scale.overlap_sampling:
        cpus += scale.num_env_runners * scale.num_cpus_per_env_runner
    return max(int(cpus), 1)


class ThreadedPPOTorchLearner(PPOTorchLearner):
    """PPO's torch learner with ``learner_config_dict["torch_threads"]`` intra-op threads (0: unchanged),
    capped at the CPUs of its machine, and for the GNN its k-NN graph computed once per train batch and its
    GMMConv layers on those threads (:func:`rlpomcp.rl.modules.gnn.prepare_gnn_learner`)."""

    def build(self) -> None:
        """Set the threads, build as PPO does, then add the GNN's once-per-batch k-NN column."""
        from rlpomcp.rl.modules.gnn import prepare_gnn_learner

        threads = int(self.config.learner_config_dict.get("torch_threads", 0))
        if threads > 0:
            torch.set_num_threads(min(threads, os.cpu_count() or threads))
        super().build()
        prepare_gnn_learner(self)


#: Tag of the overlapped mode's train-batch request to the env runners (RLlib's async request bookkeeping).
OVERLAP_TAG = "rlpomcp_overlap_sample"


def _sample_train_batch(runner: EnvRunner, rounds: int) -> tuple[list[Any], dict[str, Any], dict[str, Any]]:
    """On an env runner: ``rounds`` of ``sample()`` (what PPO's synchronous loop asks of each runner for one
    train batch), then its connector states and metrics, in one remote call (as RLlib's
    ``EnvRunner.sample_get_state_and_metrics`` does for one round)."""
    episodes = [episode for _ in range(rounds) for episode in runner.sample()]
    return episodes, runner.get_state(not_components=COMPONENT_RL_MODULE), runner.get_metrics()


class SettingsPPOConfig(PPOConfig):
    """PPO's config plus ``overlap_sampling`` (:class:`SettingsPPO`), set by ``.training(overlap_sampling=)``.

    An :class:`~ray.rllib.algorithms.algorithm_config.AlgorithmConfig` subclass is how RLlib gives an
    algorithm settings of its own (every RLlib algorithm's config is one): the attribute is in ``to_dict()``
    (which copies ``vars(self)``), so Tune's param space carries it; Tune builds the trial's config as
    ``SettingsPPO.get_default_config().update_from_dict(...)``, which sets it back; and a checkpoint's
    config state records the class and every attribute (``AlgorithmConfig.get_state``), so a restored trial
    keeps its mode. ``learner_config_dict`` is the learners' (this is the algorithm's loop), and an
    unknown top-level key would be set silently but never validated.
    """

    def __init__(self, algo_class: type | None = None) -> None:
        super().__init__(algo_class=algo_class or SettingsPPO)
        self.overlap_sampling = False
        self.validation: dict[str, Any] = {}

    def training(
        self,
        *,
        overlap_sampling: bool = NotProvided,
        validation: dict[str, Any] = NotProvided,
        **kwargs: Any,
    ) -> SettingsPPOConfig:
        """PPO's ``training`` plus ``overlap_sampling`` (sample the next batch while learning on this one)
        and ``validation`` (the validation curve's settings,
        :class:`~rlpomcp.experiments.validation.ValidationConfig` as a dict)."""
        super().training(**kwargs)
        if overlap_sampling is not NotProvided:
            self.overlap_sampling = bool(overlap_sampling)
        if validation is not NotProvided:
            self.validation = dict(validation)
        return self

    def validate(self) -> None:
        """PPO's checks; overlap needs remote env runners, and syncs their states itself (as IMPALA does)."""
        super().validate()
        if self.overlap_sampling and not self.in_evaluation:  # (the evaluation copy has its own runners)
            if self.num_env_runners == 0:
                raise UsageError(
                    "overlap_sampling needs num_env_runners >= 1 (the trial's own process cannot sample "
                    "while it learns)"
                )
            # Algorithm.step's own connector-state sync would block on runners busy with the next batch;
            # SettingsPPO.training_step merges the states the batch brought and broadcasts them instead.
            self._dont_auto_sync_env_runner_states = True


class SettingsPPO(PPO):
    """PPO whose every checkpoint carries the run settings (:mod:`rlpomcp.rl.settings`), so that
    evaluation, inference and deployment rebuild the episodes and the planner it was trained with; and,
    with ``config.overlap_sampling``, sampling overlapped with learning.

    Overlapped sampling: each ``training_step`` takes the batch requested in the previous one (the first
    step, and the first after a restore or an env runner restart, sample synchronously), sends the
    learner's weights and connector states to the env runners, requests the next batch asynchronously and
    only then updates, at the price of a one-update policy lag. Metrics keep PPO's keys and timers. With the
    flag off, ``training_step`` is PPO's own. How the lag is bounded: docs/design/training-speed.md.
    """

    _overlap_pending: bool = False

    @classmethod
    def get_default_config(cls) -> SettingsPPOConfig:
        """:class:`SettingsPPOConfig` (Tune builds each trial's config from it)."""
        return SettingsPPOConfig()

    def save_checkpoint(self, checkpoint_dir: str) -> None:
        """Save as PPO does, then write ``rlpomcp_settings.json`` and the policy as data (the module's
        ``model_config`` and ``safetensors`` weights, :mod:`rlpomcp.rl.checkpoint`) beside the algorithm
        state: what inference, evaluation and deployment load, so they never unpickle a checkpoint."""
        from rlpomcp.rl.checkpoint import write_checkpoint_record, write_safe_module
        from rlpomcp.rl.settings import RunSettings, write_settings

        super().save_checkpoint(checkpoint_dir)
        storage = getattr(self, "_storage", None)
        name = str(getattr(storage, "experiment_dir_name", "") or "")
        settings = RunSettings.from_env_config(dict(self.config.env_config), name, int(self.config.seed or 0))
        write_settings(checkpoint_dir, settings)
        component = f"{COMPONENT_LEARNER}/{COMPONENT_RL_MODULE}/{DEFAULT_MODULE_ID}"
        state = self.learner_group.get_state(components=component)[COMPONENT_LEARNER][COMPONENT_RL_MODULE]
        model_config = self.config.model_config | dict(self.config.rl_module_spec.model_config or {})
        write_safe_module(checkpoint_dir, settings.method, model_config, state[DEFAULT_MODULE_ID])
        validated, point = getattr(self, "rlpomcp_last_validation", (None, None))
        steps = self.metrics.peek(("env_runners", "num_env_steps_sampled_lifetime"), default=0)
        write_checkpoint_record(
            checkpoint_dir, self.iteration, int(steps or 0), point if validated == self.iteration else None
        )

    def step(self) -> dict[str, Any]:
        """One update as PPO runs it, then :func:`rlpomcp.experiments.health.check_update`: an update that
        sampled no env step (sample timeout, dead env runners) fails the trial with the cause."""
        from rlpomcp.experiments.health import check_update, sampled_env_steps

        before = sampled_env_steps(self)
        result = super().step()
        check_update(self, before)
        return result

    def training_step(self) -> None:
        """PPO's step, or with ``overlap_sampling`` take the requested batch, request the next, learn."""
        # getattr: a checkpoint from before the flag restores a plain PPOConfig.
        if not getattr(self.config, "overlap_sampling", False):
            return super().training_step()
        with self.metrics.log_time((TIMERS, ENV_RUNNER_SAMPLING_TIMER)):
            episodes, connector_states, env_runner_results = self._take_batch()
            if not episodes:
                return None
            self.metrics.aggregate(env_runner_results, key=ENV_RUNNER_RESULTS)
        with self.metrics.log_time((TIMERS, SYNCH_WORKER_WEIGHTS_TIMER)):
            self._sync_and_request(connector_states)
        with self.metrics.log_time((TIMERS, LEARNER_UPDATE_TIMER)):
            learner_results = self.learner_group.update(
                episodes=episodes,
                timesteps={
                    NUM_ENV_STEPS_SAMPLED_LIFETIME: self.metrics.peek(
                        (ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME)
                    ),
                    NUM_MODULE_STEPS_TRAINED_LIFETIME: self.metrics.peek(
                        (LEARNER_RESULTS, ALL_MODULES, NUM_MODULE_STEPS_TRAINED_LIFETIME), default=0
                    ),
                },
                num_epochs=self.config.num_epochs,
                minibatch_size=self.config.minibatch_size,
                shuffle_batch_per_epoch=self.config.shuffle_batch_per_epoch,
            )
            self.metrics.aggregate(learner_results, key=LEARNER_RESULTS)
        return None

    def _take_batch(self) -> tuple[list[Any], list[dict[str, Any]] | None, list[dict[str, Any]]]:
        """The requested batch (waiting for it), topped up synchronously to ``train_batch_size`` env steps
        when there is none (first step, after a restore or restart) or a runner failed to deliver.

        Returns the episodes, the runners' connector states (None if any part was sampled synchronously:
        the state sync then asks the runners, idle at that point, as PPO's does) and their metrics.
        """
        episodes: list[Any] = []
        states: list[dict[str, Any]] | None = []
        results: list[dict[str, Any]] = []
        if self._overlap_pending:
            for batch, state, metrics in self._collect(wait=True):
                episodes.extend(batch)
                states.append(state)
                results.append(metrics)
        steps = sum(int(r.get(NUM_ENV_STEPS_SAMPLED, 0)) for r in results)
        wanted = self.config.total_train_batch_size
        if steps < wanted:
            # The learner's weights first, waiting for earlier state syncs: RLlib drops a fire-and-forget
            # sync to a runner with two still in flight, which after Algorithm.from_checkpoint leaves the
            # runners with their initial weights for PPO's first batch (rlpomcp's probe, RLlib 2.60).
            self.env_runner_group.sync_weights(
                from_worker_or_learner_group=self.learner_group,
                inference_only=True,
                timeout_seconds=self.config.sample_timeout_s,
            )
            more, more_results = synchronous_parallel_sample(
                worker_set=self.env_runner_group,
                max_env_steps=wanted - steps,
                sample_timeout_s=self.config.sample_timeout_s,
                _uses_new_env_runners=True,
                _return_metrics=True,
            )
            episodes.extend(more)
            results.extend(more_results)
            states = None
        return episodes, states, results

    def _sync_and_request(self, connector_states: list[dict[str, Any]] | None) -> None:
        """Send the learner's weights and the merged connector states to the runners, then request the next
        train batch from every healthy runner (queued behind the state, so sampled with these weights)."""
        rl_module_state = self.learner_group.get_state(
            components=COMPONENT_LEARNER + "/" + COMPONENT_RL_MODULE, inference_only=True
        )[COMPONENT_LEARNER]
        self.env_runner_group.sync_env_runner_states(
            config=self.config,
            connector_states=connector_states,
            rl_module_state=rl_module_state,
            env_steps_sampled=self.metrics.peek(
                (ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME), default=0
            ),
            env_to_module=self.env_to_module_connector,
            module_to_env=self.module_to_env_connector,
        )
        runners = self.env_runner_group.num_healthy_remote_env_runners()
        if runners <= 0:
            self._overlap_pending = False
            return
        per_round = self.config.get_rollout_fragment_length() * self.config.num_envs_per_env_runner * runners
        rounds = max(math.ceil(self.config.total_train_batch_size / per_round), 1)
        sent = self.env_runner_group.foreach_env_runner_async(
            _sample_train_batch, tag=OVERLAP_TAG, kwargs={"rounds": rounds}
        )
        self._overlap_pending = sent > 0

    def _collect(self, wait: bool) -> list[tuple[list[Any], dict[str, Any], dict[str, Any]]]:
        """Results of the pending request. ``wait``: until every runner has answered or failed (a failed one
        is marked unhealthy by RLlib, which drops its request), warning every ``sample_timeout_s`` as PPO's
        loop does; otherwise one wait of at most ``sample_timeout_s`` (at shutdown)."""
        group = self.env_runner_group
        timeout = self.config.sample_timeout_s
        out: list[tuple[list[Any], dict[str, Any], dict[str, Any]]] = []
        while group is not None and group.num_in_flight_async_reqs(OVERLAP_TAG) > 0:
            ready = group.fetch_ready_async_reqs(tags=OVERLAP_TAG, timeout_seconds=timeout)
            out.extend(result for _, result in ready)
            if not wait:
                break
            if not ready:
                logger.warning("no overlapped train batch from the env runners in %s s; waiting on", timeout)
        self._overlap_pending = False
        return out

    def _drop_pending(self, wait: bool = True) -> None:
        """Discard a pending request (its episodes were sampled for state the algorithm no longer has)."""
        if self._overlap_pending:
            self._collect(wait=wait)

    def restore_env_runners(self, env_runner_group: EnvRunnerGroup) -> list[int]:
        """RLlib's restart of failed runners; a restart drops the pending batch (the next step samples
        synchronously, as PPO does)."""
        restored = super().restore_env_runners(env_runner_group)
        if restored and env_runner_group is self.env_runner_group:
            self._drop_pending()
        return restored

    def set_state(self, state: dict[str, Any]) -> None:
        """Drop a pending batch (sampled with weights about to be replaced), then set state as PPO does."""
        self._drop_pending()
        super().set_state(state)

    def restore_from_path(self, path: Any, *args: Any, **kwargs: Any) -> None:
        """Drop a pending batch, restore as PPO does (``load_checkpoint`` and Tune's restore), then send the
        restored weights to the env runners and wait for them: RLlib 2.60's own sync after a restore is
        fire-and-forget and is dropped for a runner with two syncs still in flight, which left the runners
        sampling the first batch after a resume with their initial weights."""
        self._drop_pending()
        super().restore_from_path(path, *args, **kwargs)
        if self.env_runner_group is not None:
            self.env_runner_group.sync_weights(
                from_worker_or_learner_group=self.learner_group,
                inference_only=True,
                timeout_seconds=self.config.sample_timeout_s,
            )

    def cleanup(self) -> None:
        """Collect a pending request (at most ``sample_timeout_s``) before RLlib stops the runners."""
        self._drop_pending(wait=False)
        super().cleanup()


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
        validation: the trial's validation curve, ``(iteration, env steps, point)`` per validation
            (:mod:`rlpomcp.experiments.validation`); with a curve, ``checkpoint`` is its best point's.
    """

    method: str
    seed: int
    trial: str
    checkpoint: Path | None
    metrics: dict[str, float]
    error: str | None = None
    checkpoint_uri: str | None = None
    validation: tuple = ()


def trial_env(exp: ExperimentConfig, method: MethodSpec) -> EnvConfig:
    """A trial's environment settings: the experiment's, with the method's name and encoder."""
    return replace(exp.env, encoder=method.encoder, method=method.name)


def env_config_for(exp: ExperimentConfig, method: MethodSpec) -> dict[str, Any]:
    """The trial's ``env_config``: :func:`trial_env` as the plain dict RLlib passes to the env runners."""
    return trial_env(exp, method).to_dict()


def module_spec_for(exp: ExperimentConfig, method: MethodSpec):
    """The method's RLModuleSpec with the experiment's model overrides."""
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    model_config = dict(method.model_config) | dict(exp.model.get(method.name, {}))
    return RLModuleSpec(module_class=module_class(method), model_config=model_config)


def ppo_config(exp: ExperimentConfig, method_name: str, seed: int = 0):
    """The config of one (method, seed) trial (used directly by tests and the benchmark); it builds
    :class:`SettingsPPO`."""
    from rlpomcp.experiments.callbacks import RLPOMCPCallbacks

    method = METHODS.get(method_name)
    s, r = exp.scale, exp.run
    config = (
        SettingsPPOConfig()
        .environment(method.env, env_config=env_config_for(exp, method))
        .env_runners(
            num_env_runners=s.num_env_runners,
            num_envs_per_env_runner=s.num_envs_per_env_runner,
            num_cpus_per_env_runner=s.num_cpus_per_env_runner,
            rollout_fragment_length=s.rollout_fragment_length,
            custom_resources_per_env_runner=dict(s.custom_resources_per_env_runner),
            sample_timeout_s=r.sample_timeout_s,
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
            overlap_sampling=s.overlap_sampling,
            validation=asdict(exp.validation),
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


#: Folder of the control-episode cache under the storage root (:mod:`rlpomcp.rl.control`).
CONTROL_CACHE = ".control-cache"


def prepare_control(exp: ExperimentConfig, cache_dir: Path, progress: bool = True) -> ExperimentConfig:
    """With ``env.reward.control``: play every control episode of the training pool (and of the
    validation episodes) once, on every core, into the cache at ``cache_dir``, and record the cache and
    the reward's per-objective scales in the env settings, so that no env runner plays or measures them
    again. Without a control, ``exp`` unchanged."""
    from rlpomcp.experiments.validation import validation_env_config, validation_keys
    from rlpomcp.rl.control import ControlCache

    env = trial_env(exp, METHODS.get(exp.methods[0]))
    if not env.reward.control and not exp.validation.every:
        return exp
    reward = exp.env.reward
    if env.reward.control:
        cache = ControlCache(env.control_spec(), cache_dir)
        keys = env.episode_keys()
        cache.fill(keys, progress=progress)
        reward = replace(reward, scales=dict(env.reward.scales) or cache.scales(keys))
    reward = replace(reward, cache=env.reward.cache or str(Path(cache_dir).resolve()))
    exp = replace(exp, env=replace(exp.env, reward=reward))
    if exp.validation.every:
        venv = validation_env_config(trial_env(exp, METHODS.get(exp.methods[0])), exp.validation)
        ControlCache(venv.control_spec(), venv.reward.cache or cache_dir).fill(
            validation_keys(venv, exp.validation), progress=progress
        )
    return exp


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
    env_configs = [env_config_for(exp, METHODS.get(m)) for m in exp.methods]
    specs = {m: module_spec_for(exp, METHODS.get(m)) for m in exp.methods}
    envs = {m: METHODS.get(m).env for m in exp.methods}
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
    from rlpomcp.experiments.tracking import experiment_description, flatten
    from rlpomcp.rl.envs import register_envs
    from rlpomcp.tracking import open_experiment

    register_envs()
    storage_path = store.storage_root(exp.run.storage, root, storage)
    exp_uri = store.join(storage_path, exp.name)
    exp_dir = store.local_path(exp_uri) or (root / "runs" / exp.name).resolve()
    exp = prepare_control(exp, (store.local_path(storage_path) or (root / "runs")) / CONTROL_CACHE, progress)
    opened = open_experiment(
        root, f"rlpomcp/{exp.name}", tracking_uri, description=experiment_description(exp)
    )
    uri = opened.uri
    mlflow_cb = ResumableMLflowLoggerCallback(
        tracking_uri=uri, experiment_id=opened.experiment_id, params=flatten(exp.to_dict(), sep=".")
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
        chosen = result.checkpoint
        if exp.validation.every:
            from rlpomcp.experiments.validation import best_checkpoint

            best = best_checkpoint(list(result.best_checkpoints or []))
            chosen = best[0] if best is not None else chosen
        if chosen is not None:
            ckpt_uri = store.to_uri(chosen.filesystem, chosen.path)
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
                validation=tuple(_curve(result)),
            )
        )
    return outcomes, exp_dir


def _curve(result: Any) -> list:
    """A Tune result's validation curve (empty without one)."""
    from rlpomcp.experiments.validation import validation_curve

    frame = getattr(result, "metrics_dataframe", None)
    return [] if frame is None else validation_curve(frame.to_dict("records"))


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
