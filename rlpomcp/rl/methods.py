"""The six trainable methods of the paper's Table I: environment, encoder and RLModule of each.

Registered in :data:`rlpomcp.methods.METHODS` through the ``rlpomcp.methods`` entry point; light to
import (the RLModules and :func:`rlpomcp.rl.inference.make_learned` are imported when used, so listing
methods imports no torch).
"""

from __future__ import annotations

from rlpomcp.methods import MethodSpec

_GNN = "rlpomcp.rl.modules.gnn:GNNModule"
_LSTM = "rlpomcp.rl.modules.lstm:LSTMModule"
_MLP = "rlpomcp.rl.modules.mlp:MLPModule"
_LEARNED = "rlpomcp.rl.inference:make_learned"
_SEQ = {"max_seq_len": 50}

METHOD_SPECS: tuple[MethodSpec, ...] = (
    MethodSpec(
        "gnn-rl",
        "GNN RL",
        "learned",
        _LEARNED,
        "GNN RL: a trained GNN picks the moves, no planner (the shipped policy, or --checkpoint)",
        "EndToEnd",
        "graph",
        _GNN,
    ),
    MethodSpec(
        "lstm-rl",
        "LSTM RL",
        "learned",
        _LEARNED,
        "LSTM RL: a trained LSTM picks the moves, no planner (the shipped policy, or --checkpoint)",
        "EndToEnd",
        "last-sample",
        _LSTM,
        _SEQ,
    ),
    MethodSpec(
        "metadata-rl-pomcp",
        "Metadata RL-POMCP",
        "learned",
        _LEARNED,
        "Metadata RL-POMCP: parameters from the metadata only (the shipped policy, or --checkpoint)",
        "ParameterSelection",
        "metadata",
        _MLP,
    ),
    MethodSpec(
        "fixed-length-rl-pomcp",
        "Fixed-Length RL-POMCP",
        "learned",
        _LEARNED,
        "Fixed-Length RL-POMCP: parameters from the last 10 samples (the shipped policy, or --checkpoint)",
        "ParameterSelection",
        "fixed-length",
        _MLP,
    ),
    MethodSpec(
        "gnn-rl-pomcp",
        "GNN RL-POMCP",
        "learned",
        _LEARNED,
        "GNN RL-POMCP: a trained GNN sets the planner's parameters (the shipped policy, or --checkpoint)",
        "ParameterSelection",
        "graph",
        _GNN,
    ),
    MethodSpec(
        "lstm-rl-pomcp",
        "LSTM RL-POMCP",
        "learned",
        _LEARNED,
        "LSTM RL-POMCP: a trained LSTM sets the planner's parameters (the shipped policy, or --checkpoint)",
        "ParameterSelection",
        "last-sample",
        _LSTM,
        _SEQ,
    ),
)
