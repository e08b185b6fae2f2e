"""Pieces shared by the RLModules: typed model configs, the policy-head size, action masking, flattening,
and the policy/value heads over an embedding (:class:`EmbeddingHeadsModule`)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, TypeVar

import gymnasium as gym
import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.apis.value_function_api import ValueFunctionAPI
from ray.rllib.core.rl_module.torch import TorchRLModule
from ray.rllib.utils.annotations import override

from rlpomcp.errors import UsageError
from rlpomcp.registry import load_dataclass

#: Added to the logits of masked (illegal) moves: their probability is below 1e-13 yet never exactly 0,
#: so that PPO's KL term stays finite.
MASKED_LOGIT = -30.0
#: Observation keys that are not model inputs.
NON_INPUT_KEYS = frozenset({"action_mask", "mask", "points"})

C = TypeVar("C")


@dataclass(frozen=True)
class PolicyHeadConfig:
    """What every module's config shares: the policy's action distribution.

    Attributes:
        action_dist: for a Box action (the planner's parameters): ``gaussian`` (RLlib's diagonal Gaussian,
            whose samples outside ``[-1, 1]`` the environment clips to the range end) or ``beta`` (a Beta on
            the box, :class:`rlpomcp.rl.distributions.TorchBeta`). Discrete actions are always categorical.
    """

    action_dist: str = "gaussian"


def set_action_dist(module: TorchRLModule, name: str) -> None:
    """Give ``module`` the action distribution ``name`` (a Box policy; a Discrete one stays categorical)."""
    from rlpomcp.registry import choose
    from rlpomcp.rl.distributions import ACTION_DISTRIBUTIONS

    choose("model_config action_dist", name, tuple(ACTION_DISTRIBUTIONS))
    if isinstance(module.action_space, gym.spaces.Box):
        module.action_dist_cls = ACTION_DISTRIBUTIONS[name]
    elif name != "gaussian":
        raise UsageError(
            f"model_config action_dist={name!r} applies to Box actions only (the planner's parameters)"
        )


def config_from_model_config(cls: type[C], model_config: dict[str, Any] | None) -> C:
    """Turn an RLModule's ``model_config`` dict into its typed config; unknown keys raise a UsageError.

    Keys RLlib itself adds (the fields of its ``DefaultModelConfig``, ``max_seq_len``) are ignored unless
    the typed config declares them.
    """
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    rllib_keys = {f.name for f in fields(DefaultModelConfig)} | {"max_seq_len"}
    return load_dataclass(cls, dict(model_config or {}), f"model_config of {cls.__name__}", ignore=rllib_keys)


def policy_output_dim(action_space: gym.Space) -> int:
    """Size of ``ACTION_DIST_INPUTS``: mean and log-std for a Box, logits for a Discrete."""
    if isinstance(action_space, gym.spaces.Box):
        return 2 * int(action_space.shape[0])
    if isinstance(action_space, gym.spaces.Discrete):
        return int(action_space.n)
    raise UsageError(f"action space {action_space} is not supported (Box or Discrete)")


def mask_logits(logits: torch.Tensor, obs: dict[str, torch.Tensor]) -> torch.Tensor:
    """Push the logits of illegal moves to :data:`MASKED_LOGIT` when the observation has an ``action_mask``.

    Shapes: ``logits`` ``(..., A)``, ``obs["action_mask"]`` ``(..., A)``.
    """
    if "action_mask" not in obs:
        return logits
    return torch.where(obs["action_mask"] > 0.5, logits, torch.full_like(logits, MASKED_LOGIT))


def flat_inputs(obs: dict[str, torch.Tensor], lead: int = 1) -> torch.Tensor:
    """Concatenate a Dict observation's model-input entries (sorted by key), flattened after ``lead`` dims.

    Shapes: each entry ``(*L, ...)`` with ``len(L) == lead`` -> ``(*L, F)``.
    """
    parts = [obs[k].reshape(*obs[k].shape[:lead], -1) for k in sorted(obs) if k not in NON_INPUT_KEYS]
    return torch.cat(parts, dim=-1).float()


def input_dim(space: gym.spaces.Dict) -> int:
    """Feature count :func:`flat_inputs` produces for one observation of ``space``."""
    total = 0
    for key, sub in space.spaces.items():
        if key not in NON_INPUT_KEYS:
            n = 1
            for s in sub.shape:
                n *= int(s)
            total += n
    return total


class EmbeddingHeadsModule(TorchRLModule, ValueFunctionAPI):
    """A stateless module whose subclass builds ``_embed``, ``_pi`` and ``_vf``; the heads live here.

    The training pass returns its embeddings so that ``compute_values`` reuses them (message passing runs
    once per training batch, not twice).

    Shapes: ``_embed(batch)`` ``(B, E)`` -> ``ACTION_DIST_INPUTS`` ``(B, A)``, values ``(B,)``.
    """

    #: Upper bound of a Box policy's log-std (None: unbounded, RLlib's and the paper's default).
    _log_std_max: float | None = None

    def _embed(self, batch: dict[str, Any]) -> torch.Tensor:
        raise NotImplementedError

    def _policy_inputs(self, emb: torch.Tensor, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """The policy head's output: masked logits, or a Box's mean and log-std (clamped when bounded;
        a Beta's two logits per coordinate are never clamped)."""
        out = self._pi(emb)
        gaussian = (
            getattr(self, "action_dist_cls", None) is None or self.action_dist_cls.__name__ != "TorchBeta"
        )
        if self._log_std_max is not None and gaussian and isinstance(self.action_space, gym.spaces.Box):
            mean, log_std = out.chunk(2, dim=-1)
            out = torch.cat([mean, log_std.clamp(max=self._log_std_max)], dim=-1)
        return mask_logits(out, obs)

    @override(TorchRLModule)
    def _forward(self, batch: dict[str, Any], **kwargs) -> dict[str, Any]:
        emb = self._embed(batch)
        return {Columns.ACTION_DIST_INPUTS: self._policy_inputs(emb, batch[Columns.OBS])}

    @override(TorchRLModule)
    def _forward_train(self, batch: dict[str, Any], **kwargs) -> dict[str, Any]:
        emb = self._embed(batch)
        return {
            Columns.ACTION_DIST_INPUTS: self._policy_inputs(emb, batch[Columns.OBS]),
            Columns.EMBEDDINGS: emb,
        }

    @override(ValueFunctionAPI)
    def compute_values(self, batch: dict[str, Any], embeddings: torch.Tensor | None = None) -> torch.Tensor:
        if embeddings is None:
            embeddings = self._embed(batch)
        return self._vf(embeddings).squeeze(-1)
