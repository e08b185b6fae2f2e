"""The eight methods of the paper's Table I, each mapped to (environment, encoder, RLModule) in one place.

The two classical methods use no learned model (``env`` is None): they are evaluated, never trained.
"""

from __future__ import annotations

from typing import NamedTuple

from rlpomcp.registry import Registry


class LearningMethod(NamedTuple):
    """One row of Table I.

    Attributes:
        name: the method name users type (also the name in :data:`rlpomcp.methods.METHODS`).
        title: the paper's name.
        env: ``ParameterSelection`` (the model sets the planner's parameters), ``EndToEnd`` (the model
            picks the moves) or None (classical, nothing to train).
        encoder: observation encoder name.
        module: ``module:Class`` path of the RLModule.
        model_config: defaults of the module's ``model_config``.
    """

    name: str
    title: str
    env: str | None
    encoder: str | None
    module: str | None
    model_config: dict

    @property
    def trainable(self) -> bool:
        """Whether the method has a model to train."""
        return self.env is not None

    @property
    def uses_planner(self) -> bool:
        """Whether POMCP plans the moves."""
        return self.env != "EndToEnd"


_GNN = "rlpomcp.rl.modules.gnn:GNNModule"
_LSTM = "rlpomcp.rl.modules.lstm:LSTMModule"
_MLP = "rlpomcp.rl.modules.mlp:MLPModule"

LEARNING_METHODS: Registry[LearningMethod] = Registry("method")
for _m in (
    LearningMethod("naive-pomcp", "Naive POMCP", None, None, None, {}),
    LearningMethod("tuned-pomcp", "Empirically Tuned POMCP", None, None, None, {}),
    LearningMethod("gnn-rl", "GNN RL", "EndToEnd", "graph", _GNN, {}),
    LearningMethod("lstm-rl", "LSTM RL", "EndToEnd", "last-sample", _LSTM, {"max_seq_len": 50}),
    LearningMethod("metadata-rl-pomcp", "Metadata RL-POMCP", "ParameterSelection", "metadata", _MLP, {}),
    LearningMethod(
        "fixed-length-rl-pomcp", "Fixed-Length RL-POMCP", "ParameterSelection", "fixed-length", _MLP, {}
    ),
    LearningMethod("gnn-rl-pomcp", "GNN RL-POMCP", "ParameterSelection", "graph", _GNN, {}),
    LearningMethod(
        "lstm-rl-pomcp", "LSTM RL-POMCP", "ParameterSelection", "last-sample", _LSTM, {"max_seq_len": 50}
    ),
):
    LEARNING_METHODS.register(_m.name, _m, _m.title)


def trainable_methods() -> list[str]:
    """Names of the six methods with a model to train."""
    return [n for n in LEARNING_METHODS.names() if LEARNING_METHODS.get(n).trainable]


def module_class(method: LearningMethod) -> type:
    """Import the method's RLModule class."""
    import importlib

    if method.module is None:
        raise ValueError(f"method {method.name!r} has no learned model")
    mod, _, attr = method.module.partition(":")
    return getattr(importlib.import_module(mod), attr)
