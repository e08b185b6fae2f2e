"""``rlpomcp experiment NAME --check``: build every real object a trial would build, without starting Ray.

:func:`parse_experiment` checks the YAML's shape; this goes on to what Ray would otherwise find out inside a
trial, minutes later and as a long traceback: the PPO config (unknown ``ppo:`` keys rejected by name, then
RLlib's own ``validate``), each method's environment (scenario, variant, split, objectives, planner
overrides: it is built and reset once), its RLModule (unknown ``model:`` keys) and the evaluation settings.
Every mistake is one :class:`~rlpomcp.errors.UsageError` naming the key (exit 2).
"""

from __future__ import annotations

import contextlib
import inspect
import logging
import math
from collections.abc import Iterator
from typing import Any

from rlpomcp.errors import RlpomcpError, UsageError
from rlpomcp.experiments.config import ExperimentConfig

#: ``PPOConfig.training`` arguments the ``scale:`` section sets; a ``ppo:`` key may not set them again.
SCALE_OWNED = {
    "train_batch_size_per_learner": "scale.train_batch_size",
    "train_batch_size": "scale.train_batch_size",
    "minibatch_size": "scale.minibatch_size",
    "num_epochs": "scale.num_epochs",
    "num_sgd_iter": "scale.num_epochs",
    "learner_class": "(set by rlpomcp)",
    "learner_config_dict": "(set by rlpomcp)",
}


#: Ranges of common PPO settings RLlib itself accepts unchecked: ``key: (low, high, low_open)``.
PPO_RANGES: dict[str, tuple[float, float, bool]] = {
    "lr": (0.0, 1.0, True),
    "gamma": (0.0, 1.0, True),
    "lambda_": (0.0, 1.0, False),
    "clip_param": (0.0, math.inf, True),
    "vf_clip_param": (0.0, math.inf, True),
    "entropy_coeff": (0.0, math.inf, False),
    "vf_loss_coeff": (0.0, math.inf, False),
    "kl_coeff": (0.0, math.inf, False),
    "kl_target": (0.0, math.inf, True),
    "grad_clip": (0.0, math.inf, True),
}


def ppo_training_keys() -> list[str]:
    """Keyword arguments ``PPOConfig.training`` accepts (PPO's own and ``AlgorithmConfig``'s)."""
    from ray.rllib.algorithms.algorithm_config import AlgorithmConfig
    from ray.rllib.algorithms.ppo import PPOConfig

    keys: set[str] = set()
    for fn in (PPOConfig.training, AlgorithmConfig.training):
        keys |= {
            name
            for name, p in inspect.signature(fn).parameters.items()
            if name != "self" and p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL)
        }
    return sorted(keys)


def check_ppo(exp: ExperimentConfig) -> None:
    """Unknown or scale-owned ``ppo:`` keys, then the PPOConfig of every method built and validated."""
    from rlpomcp.experiments.train import ppo_config

    known = ppo_training_keys()
    for key in exp.ppo:
        if key in SCALE_OWNED:
            raise UsageError(f"ppo.{key}: set by {SCALE_OWNED[key]}; remove it from ppo:")
        if key not in known:
            raise UsageError(f"unknown key ppo.{key}; PPO training settings: {', '.join(known)}")
        if key in PPO_RANGES and exp.ppo[key] is not None:
            _check_range(f"ppo.{key}", exp.ppo[key], *PPO_RANGES[key])
    for method in exp.methods:
        try:
            config = ppo_config(exp, method, exp.seeds[0])
            config.validate()
        except RlpomcpError:
            raise
        except Exception as err:  # RLlib raises ValueError/TypeError for values it cannot use
            raise UsageError(f"ppo/scale settings rejected by RLlib for {method}: {_one_line(err)}") from None


def check_env_and_module(exp: ExperimentConfig) -> None:
    """Build each method's environment (reset once) and its RLModule from the experiment's overrides."""
    from rlpomcp.experiments.train import env_config_for, module_spec_for
    from rlpomcp.methods import METHODS
    from rlpomcp.rl.envs import ENVS

    for name in exp.methods:
        method = METHODS.get(name)
        config = env_config_for(exp, method)
        reward = config["reward"]
        if reward["control"] and not reward["scales"]:
            # the scales are measured on the whole training pool before training; checking the settings
            # plays one control episode (the reset below), not the pool
            config["reward"] = reward | {"scales": dict.fromkeys(config["objectives"], 1.0)}
        try:
            env = ENVS[str(method.env)](config)
            env.reset(seed=0)
        except RlpomcpError as err:
            raise UsageError(f"env ({name}): {err}") from None
        except (TypeError, ValueError, KeyError) as err:
            raise UsageError(f"env ({name}): {_one_line(err)}") from None
        spec = module_spec_for(exp, method)
        spec.observation_space, spec.action_space = env.observation_space, env.action_space
        try:
            spec.build()
        except RlpomcpError as err:
            raise UsageError(f"model.{name}: {err}") from None
        except (TypeError, ValueError, KeyError) as err:
            raise UsageError(f"model.{name}: {_one_line(err)}") from None


def check_evaluation(exp: ExperimentConfig) -> None:
    """The evaluation settings beyond what :class:`~rlpomcp.evaluation.protocol.EvalConfig` checks itself:
    each objective with the move budget makes an episode config. (The one place to extend as the
    evaluation section grows.)
    """
    from rlpomcp.ipp import EpisodeConfig

    ev = exp.evaluation
    if not ev.enabled:
        return
    try:
        for objective in ev.objectives:
            EpisodeConfig(steps=ev.move_budget, objective=objective)
    except RlpomcpError as err:
        raise UsageError(f"evaluation: {err}") from None


def check_experiment(exp: ExperimentConfig) -> None:
    """Every check above, in the order a run would meet them; raises the first mistake as a UsageError."""
    with _quiet_rllib():
        check_ppo(exp)
        check_env_and_module(exp)
        check_evaluation(exp)


@contextlib.contextmanager
def _quiet_rllib() -> Iterator[None]:
    """RLlib's notices about its own API (new stack, deprecated RLModuleConfig) say nothing about the
    user's file; keep them off the one-line answer of ``--check``."""
    names = ("ray", "ray.rllib", "ray._common.deprecation", "ray.rllib.algorithms.algorithm_config")
    loggers = [logging.getLogger(n) for n in names]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.ERROR)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


def _check_range(where: str, value: Any, low: float, high: float, low_open: bool) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise UsageError(f"{where}={value!r} must be a finite number")
    if value < low or value > high or (low_open and value == low):
        bracket = "(" if low_open else "["
        raise UsageError(f"{where}={value} is out of range {bracket}{low:g}, {high:g}]")


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text[:400]}"


def summary(exp: ExperimentConfig) -> dict[str, Any]:
    """What ``--check`` prints after the checks pass: the validated config."""
    return exp.to_dict()
