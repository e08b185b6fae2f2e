"""The paper's LSTM RLModule (LSTM RL-POMCP and LSTM RL): two dense 256, LSTM 256, policy and value heads.

Input: the latest sample and the metadata (the ``last-sample`` encoder); the recurrent state carries the
rest of the episode. RLlib resets the state to :meth:`get_initial_state` at every episode start and cuts
training sequences at ``max_seq_len``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.apis.value_function_api import ValueFunctionAPI
from ray.rllib.core.rl_module.torch import TorchRLModule
from ray.rllib.utils.annotations import override
from torch import nn

from rlpomcp.rl.modules.common import (
    PolicyHeadConfig,
    config_from_model_config,
    flat_inputs,
    input_dim,
    mask_logits,
    policy_output_dim,
    set_action_dist,
)


@dataclass(frozen=True)
class LSTMConfig(PolicyHeadConfig):
    """LSTM sizes (the paper's by default).

    Attributes:
        dense: widths of the dense ReLU layers before the LSTM.
        cell_size: LSTM hidden size.
        max_seq_len: longest training sequence RLlib cuts episodes into.
    """

    dense: tuple[int, ...] = (256, 256)
    cell_size: int = 256
    max_seq_len: int = 50


class LSTMModule(TorchRLModule, ValueFunctionAPI):
    """Dense layers, an LSTM, then policy and value heads on the LSTM output.

    Shapes: observation entries ``(B, T, ...)``, ``STATE_IN`` ``{"h", "c"}`` each ``(B, cell)`` ->
    ``ACTION_DIST_INPUTS`` ``(B, T, A)``, ``STATE_OUT`` like ``STATE_IN``, values ``(B, T)``.
    """

    @override(TorchRLModule)
    def setup(self) -> None:
        cfg = config_from_model_config(LSTMConfig, self.model_config)
        set_action_dist(self, cfg.action_dist)
        self._cell = cfg.cell_size
        layers: list[nn.Module] = []
        width = input_dim(self.observation_space)
        for out in cfg.dense:
            layers += [nn.Linear(width, out), nn.ReLU()]
            width = out
        self._pre = nn.Sequential(*layers)
        self._lstm = nn.LSTM(width, cfg.cell_size, batch_first=True)
        self._pi = nn.Linear(cfg.cell_size, policy_output_dim(self.action_space))
        self._vf = nn.Linear(cfg.cell_size, 1)

    @override(TorchRLModule)
    def get_initial_state(self) -> dict[str, np.ndarray]:
        return {"h": np.zeros(self._cell, dtype=np.float32), "c": np.zeros(self._cell, dtype=np.float32)}

    def _embed(self, batch: dict[str, Any]) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        x = self._pre(flat_inputs(batch[Columns.OBS], lead=2))
        state = batch[Columns.STATE_IN]
        out, (h, c) = self._lstm(x, (state["h"].unsqueeze(0), state["c"].unsqueeze(0)))
        return out, {"h": h.squeeze(0), "c": c.squeeze(0)}

    @override(TorchRLModule)
    def _forward(self, batch: dict[str, Any], **kwargs) -> dict[str, Any]:
        emb, state = self._embed(batch)
        logits = mask_logits(self._pi(emb), batch[Columns.OBS])
        return {Columns.ACTION_DIST_INPUTS: logits, Columns.STATE_OUT: state}

    @override(TorchRLModule)
    def _forward_train(self, batch: dict[str, Any], **kwargs) -> dict[str, Any]:
        emb, state = self._embed(batch)
        logits = mask_logits(self._pi(emb), batch[Columns.OBS])
        return {Columns.ACTION_DIST_INPUTS: logits, Columns.STATE_OUT: state, Columns.EMBEDDINGS: emb}

    @override(ValueFunctionAPI)
    def compute_values(self, batch: dict[str, Any], embeddings: torch.Tensor | None = None) -> torch.Tensor:
        if embeddings is None:
            embeddings, _ = self._embed(batch)
        return self._vf(embeddings).squeeze(-1)
