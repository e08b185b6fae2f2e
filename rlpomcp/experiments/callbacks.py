"""RLlib callbacks: per-episode planner metrics and the ``train/…``, ``planner/…`` metric groups.

On the env runners, each finished episode logs the mean planner parameters chosen (ParameterSelection
only), the generator calls and plans used, and the raw environment return (the objective summed over the
episode, before normalisation). After each update the headline numbers are copied into ``result["train"]``
and ``result["planner"]`` so that MLflow shows them as ``train/…`` and ``planner/…``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from ray.rllib.callbacks.callbacks import RLlibCallback

_PARAMS = ("rollouts", "gamma", "ttest_p", "max_depth")


def _infos(episode: Any, chunks: list[Any] | None) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    for part in [*(chunks or []), episode]:
        out.extend(i for i in part.get_infos() if isinstance(i, dict))
    return out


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
        result["planner"] = {k.split("/", 1)[1]: v for k, v in env.items() if str(k).startswith("planner/")}
