"""An MLP RLModule over flat inputs: Metadata RL-POMCP and Fixed-Length RL-POMCP."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.torch import TorchRLModule
from ray.rllib.utils.annotations import override
from torch import nn

from rlpomcp.rl.modules.common import (
    EmbeddingHeadsModule,
    PolicyHeadConfig,
    config_from_model_config,
    flat_inputs,
    input_dim,
    policy_output_dim,
    set_action_dist,
)


@dataclass(frozen=True)
class MLPConfig(PolicyHeadConfig):
    """MLP sizes.

    Attributes:
        hiddens: widths of the dense ReLU layers shared by the policy and value heads.
    """

    hiddens: tuple[int, ...] = (256, 256)


class MLPModule(EmbeddingHeadsModule):
    """Dense layers over the concatenated observation entries, then policy and value heads.

    Shapes: observation entries ``(B, ...)`` -> ``ACTION_DIST_INPUTS`` ``(B, A)``, values ``(B,)``.
    """

    @override(TorchRLModule)
    def setup(self) -> None:
        cfg = config_from_model_config(MLPConfig, self.model_config)
        set_action_dist(self, cfg.action_dist)
        layers: list[nn.Module] = []
        width = input_dim(self.observation_space)
        for out in cfg.hiddens:
            layers += [nn.Linear(width, out), nn.ReLU()]
            width = out
        self._trunk = nn.Sequential(*layers)
        self._pi = nn.Linear(width, policy_output_dim(self.action_space))
        self._vf = nn.Linear(width, 1)

    def _embed(self, batch: dict[str, Any]) -> torch.Tensor:
        return self._trunk(flat_inputs(batch[Columns.OBS]))
