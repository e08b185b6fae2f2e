"""Training callbacks: RLlib's (planner metrics, metric groups) and Tune's (the progress display).

:class:`RLPOMCPCallbacks` runs in RLlib. On the env runners, each finished episode logs the mean planner
parameters chosen (ParameterSelection only), the generator calls and plans used, and the raw environment
return (the objective summed over the episode, before normalisation). After each update the headline
numbers are copied into ``result["train"]`` and ``result["planner"]``
so that MLflow shows them as ``train/…`` and ``planner/…``; every ``validation.every`` updates the
deterministic policy plays the validation episodes (:mod:`rlpomcp.experiments.validation`) and the point
goes to ``result["validation"]`` (``validation/…``).

:class:`ProgressCallback` runs in Tune's driver and prints one line per trial update.
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

import numpy as np
from ray.rllib.callbacks.callbacks import RLlibCallback
from ray.tune import Callback

_PARAMS = ("rollouts", "gamma", "ttest_p", "max_depth")


def _infos(episode: Any, chunks: list[Any] | None) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    for part in [*(chunks or []), episode]:
        out.extend(i for i in part.get_infos() if isinstance(i, dict))
    return out


def env_runner_restarts(algorithm: Any, result: dict) -> int:
    """Env runners restored after a failure in this trial so far.

    RLlib's ``fault_tolerance/num_remote_worker_restarts`` stays 0 on the new API stack (Ray core restarts
    the actor; the manager only counts the other path), while ``Algorithm.restore_env_runners`` counts every
    restored runner in its ``total_num_restored_workers`` counter: take the larger.
    """
    counters = getattr(algorithm, "_counters", None) or {}
    restored = int(counters.get("total_num_restored_workers", 0) or 0)
    reported = int((result.get("fault_tolerance", {}) or {}).get("num_remote_worker_restarts", 0) or 0)
    return max(restored, reported)


class RLPOMCPCallbacks(RLlibCallback):
    """Episode metrics of the IPP environments and the grouped result keys."""

    def on_episode_end(self, *, episode, prev_episode_chunks=None, metrics_logger=None, **kwargs) -> None:
        if metrics_logger is None:
            return
        infos = _infos(episode, prev_episode_chunks)
        steps = [i for i in infos if "env_reward" in i]
        if not steps:
            return
        metrics_logger.log_value("planner/env_return", float(sum(i["env_reward"] for i in steps)))
        metrics_logger.log_value("planner/plans", float(len(steps)))
        calls = [i.get("generator_calls", 0) for i in steps]
        metrics_logger.log_value("planner/generator_calls", float(sum(calls)))
        bound = [i["action_at_bound"] for i in steps if "action_at_bound" in i]
        if bound:
            metrics_logger.log_value("planner/action_at_bound", float(np.mean(bound)))
        paired = [i["paired_change"] for i in steps if "paired_change" in i]
        if paired:
            metrics_logger.log_value("planner/paired_change", float(paired[-1]))
        for name in _PARAMS:
            values = [i[f"param_{name}"] for i in steps if f"param_{name}" in i]
            if values:
                metrics_logger.log_value(f"planner/{name}_mean", float(np.mean(values)))

    def on_train_result(self, *, algorithm=None, metrics_logger=None, result: dict, **kwargs) -> None:
        env = result.get("env_runners", {}) or {}
        learner = (result.get("learners", {}) or {}).get("default_policy", {}) or {}
        result["train"] = {
            "episode_return_mean": env.get("episode_return_mean"),
            "episode_len_mean": env.get("episode_len_mean"),
            "env_steps": result.get("num_env_steps_sampled_lifetime"),
            "policy_loss": learner.get("policy_loss"),
            "vf_loss": learner.get("vf_loss"),
            "entropy": learner.get("entropy"),
        }
        result["train"] = {k: v for k, v in result["train"].items() if v is not None}
        result["train"]["env_runner_restarts"] = env_runner_restarts(algorithm, result)
        result["planner"] = {k.split("/", 1)[1]: v for k, v in env.items() if str(k).startswith("planner/")}
        point = self._validate(algorithm, int(result.get("training_iteration") or 0))
        if point is not None:
            result["validation"] = point.metrics()
        # what SettingsPPO.save_checkpoint records beside a checkpoint of this update
        algorithm.rlpomcp_last_validation = (result.get("training_iteration"), result.get("validation"))

    def _validate(self, algorithm: Any, iteration: int):
        """The validation point of this update, or None when validation is off or not due."""
        from rlpomcp.experiments.validation import ValidationConfig

        raw = getattr(getattr(algorithm, "config", None), "validation", None) or {}
        cfg = ValidationConfig(**raw)
        if not cfg.every or iteration % cfg.every:
            return None
        if getattr(self, "_validation", None) is None:
            self._validation = _ValidationRun(algorithm, cfg)
        return self._validation.play(algorithm)


class _ValidationRun:
    """A trial's validation episodes, control cache and scales (built at the first validation)."""

    def __init__(self, algorithm: Any, cfg: Any):
        from rlpomcp.experiments.validation import validation_env_config, validation_keys, validation_scales
        from rlpomcp.rl.control import ControlCache

        self.env = validation_env_config(dict(algorithm.config.env_config), cfg)
        self.keys = validation_keys(self.env, cfg)
        self.cache = ControlCache(self.env.control_spec(), self.env.reward.cache or None)
        self.scales = validation_scales(self.env, self.keys, self.cache)
        self.method = self.env.method

    def play(self, algorithm: Any):
        import torch
        from ray.rllib.core import DEFAULT_MODULE_ID

        from rlpomcp.experiments.validation import play_validation
        from rlpomcp.planner.pomcp import POMCPConfig
        from rlpomcp.rl.inference import module_policy

        learner = getattr(getattr(algorithm, "learner_group", None), "_learner", None)
        module = learner.module[DEFAULT_MODULE_ID] if learner is not None else algorithm.get_module()
        policy = module_policy(module, self.method, POMCPConfig(**self.env.planner))
        with torch.no_grad():
            return play_validation(policy, self.env, self.keys, self.cache, self.scales)


class ProgressCallback(Callback):
    """Prints ``[trial] iter i/n  env steps  return  objective  trained  elapsed`` after every iteration.

    ``trained`` is the trial's own training time, carried over a resume; ``elapsed`` is this driver's wall
    time; ``env-runner restarts N`` appears once an env runner was restored.
    """

    def __init__(self, iterations: int, stream: TextIO | None = None):
        self.iterations = iterations
        self.stream = stream or sys.stderr
        self.start = time.monotonic()

    def _line(self, text: str) -> None:
        self.stream.write(text + "\n")
        self.stream.flush()

    def on_trial_start(self, iteration: int, trials: list, trial: Any, **info) -> None:
        method = trial.config.get("env_config", {}).get("method", "?")
        self._line(f"[{trial}] started: {method} seed={trial.config.get('seed')}")

    def on_trial_result(self, iteration: int, trials: list, trial: Any, result: dict, **info) -> None:
        train = result.get("train", {}) or {}
        planner = result.get("planner", {}) or {}
        ret = train.get("episode_return_mean")
        env_ret = planner.get("env_return")
        restarts = int(train.get("env_runner_restarts") or 0)
        self._line(
            f"[{trial}] iter {result.get('training_iteration')}/{self.iterations}  "
            f"env steps {int(train.get('env_steps') or 0)}  "
            f"return {ret if ret is None else round(float(ret), 3)}  "
            f"objective {env_ret if env_ret is None else round(float(env_ret), 3)}  "
            f"trained {float(result.get('time_total_s') or 0.0):.0f}s  "
            f"elapsed {time.monotonic() - self.start:.0f}s"
            + (f"  env-runner restarts {restarts}" if restarts else "")
        )

    def on_trial_complete(self, iteration: int, trials: list, trial: Any, **info) -> None:
        self._line(f"[{trial}] done")

    def on_trial_error(self, iteration: int, trials: list, trial: Any, **info) -> None:
        self._line(f"[{trial}] failed (Tune retries it up to the configured max_failures)")
