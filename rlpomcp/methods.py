"""Registry of the methods a user can run: name -> factory of a :class:`~rlpomcp.ipp.MovePolicy`.

Factories take a :class:`MethodOptions` and are imported lazily, so listing methods imports no torch.
The paper's Table I methods map onto (env, encoder, module) triples in :mod:`rlpomcp.rl.methods`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from rlpomcp.ipp import MovePolicy
from rlpomcp.planner.params import PlannerParams
from rlpomcp.registry import Registry


@dataclass(frozen=True)
class MethodOptions:
    """Options a method may use.

    Attributes:
        checkpoint: a trained checkpoint (learned methods need one).
        params: fixed planner parameters overriding a planner method's defaults.
    """

    checkpoint: Path | None = None
    params: PlannerParams | None = None


def _learned(name: str) -> Callable[[MethodOptions], MovePolicy]:
    """Factory of a learned method: loads its checkpoint (importing torch only when it is called)."""

    def factory(options: MethodOptions) -> MovePolicy:
        from rlpomcp.rl.inference import make_learned

        return make_learned(name, options)

    factory.__name__ = f"make_{name.replace('-', '_')}"
    return factory


METHODS: Registry = Registry("method")
METHODS.register("lawnmower", "rlpomcp.baselines:make_lawnmower", "boustrophedon survey, as field teams run")
METHODS.register("random", "rlpomcp.baselines:make_random", "uniform random legal moves")
METHODS.register("greedy", "rlpomcp.baselines:make_greedy", "best one-step move by the objective")
METHODS.register(
    "naive-pomcp",
    "rlpomcp.planner.methods:make_naive_pomcp",
    "POMCP with fixed conservative parameters + t-test",
)
METHODS.register(
    "tuned-pomcp",
    "rlpomcp.planner.methods:make_tuned_pomcp",
    "POMCP with Beta(6,1) rollout allocation, t-test 0.05, best-arm early stop",
)
METHODS.register(
    "searched-pomcp",
    "rlpomcp.search.method:make_searched_pomcp",
    "POMCP with fixed parameters found by a Ray Tune search on Ocean-CTD training windows",
)
for _name, _help in (
    ("gnn-rl-pomcp", "GNN RL-POMCP: a trained GNN sets the planner's parameters (needs --checkpoint)"),
    ("lstm-rl-pomcp", "LSTM RL-POMCP: a trained LSTM sets the planner's parameters (needs --checkpoint)"),
    ("metadata-rl-pomcp", "Metadata RL-POMCP: parameters from the metadata only (needs --checkpoint)"),
    (
        "fixed-length-rl-pomcp",
        "Fixed-Length RL-POMCP: parameters from the last 10 samples (needs --checkpoint)",
    ),
    ("gnn-rl", "GNN RL: a trained GNN picks the moves, no planner (needs --checkpoint)"),
    ("lstm-rl", "LSTM RL: a trained LSTM picks the moves, no planner (needs --checkpoint)"),
):
    METHODS.register(_name, _learned(_name), _help)


def make_policy(name: str, options: MethodOptions | None = None) -> MovePolicy:
    """Build the move policy registered as ``name``."""
    return METHODS.get(name)(options or MethodOptions())
