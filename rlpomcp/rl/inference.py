"""Trained policies without Ray: load an RLModule from a checkpoint and act deterministically (mean action).

Checkpoints are read by :func:`rlpomcp.rl.checkpoint.load_module`, which never unpickles anything.

:class:`LearnedParameterPolicy` is a :class:`~rlpomcp.planner.params.ParameterPolicy` (the planner's seam);
:class:`LearnedMovePolicy` is a :class:`~rlpomcp.ipp.MovePolicy` for the end-to-end methods. The
``make_*`` factories are what :data:`rlpomcp.methods.METHODS` registers.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from rlpomcp.base import MethodOptions, legal_or_first
from rlpomcp.errors import UsageError
from rlpomcp.ipp import Episode
from rlpomcp.methods import METHODS, MethodSpec
from rlpomcp.planner.params import PlannerParams
from rlpomcp.records import Decision
from rlpomcp.rl.actions import action_to_params
from rlpomcp.rl.checkpoint import MODULE_SUBDIR, load_module
from rlpomcp.rl.encoders import GRAPH_MAX_POINTS, make_encoder
from rlpomcp.rl.envs import MAX_MOVES
from rlpomcp.rl.runner import MethodRunner

__all__ = [
    "MODULE_SUBDIR",
    "LearnedMovePolicy",
    "LearnedParameterPolicy",
    "ModuleActor",
    "load_module",
    "make_learned",
]


class ModuleActor:
    """Feeds one episode's observations to a module and returns deterministic actions, carrying LSTM state."""

    def __init__(self, module: Any, method: MethodSpec):
        self.module = module
        self.method = method
        space = module.observation_space
        max_points = int(space["points"].shape[0]) if "points" in space.spaces else GRAPH_MAX_POINTS
        self.encoder = make_encoder(str(method.encoder), max_points)
        expected = set(self.encoder.space().spaces) | ({"action_mask"} if method.env == "EndToEnd" else set())
        if set(space.spaces) != expected:
            raise UsageError(
                f"checkpoint observations {sorted(space.spaces)} do not match method {method.name!r} "
                f"({sorted(expected)}): pass the --method the checkpoint was trained as"
            )
        self.state: dict[str, torch.Tensor] | None = None
        self.reset()

    def reset(self) -> None:
        """Start a new episode: the recurrent state back to its initial value."""
        init = self.module.get_initial_state() if self.module.is_stateful() else {}
        self.state = {k: torch.as_tensor(v)[None] for k, v in init.items()} or None

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """Deterministic action for one observation. Shapes: returns ``(4,)`` or a scalar move index."""
        from ray.rllib.core.columns import Columns

        lead = (1, 1) if self.state is not None else (1,)
        batch: dict[str, Any] = {
            Columns.OBS: {
                k: torch.as_tensor(np.asarray(v, np.float32)).reshape(*lead, *np.shape(v))
                for k, v in obs.items()
            }
        }
        if self.state is not None:
            batch[Columns.STATE_IN] = self.state
        with torch.no_grad():
            out = self.module.forward_inference(batch)
        if self.state is not None:
            self.state = out[Columns.STATE_OUT]
        inputs = out[Columns.ACTION_DIST_INPUTS].reshape(1, -1)
        dist = self.module.get_inference_action_dist_cls().from_logits(inputs)
        return dist.to_deterministic().sample()[0].numpy()


class LearnedParameterPolicy:
    """The planner's parameters from a trained RL-POMCP module, at every planning step."""

    def __init__(self, module: Any, method: MethodSpec):
        self.actor = ModuleActor(module, method)

    def reset(self, episode: Episode) -> None:
        self.actor.reset()

    def params(self, episode: Episode) -> PlannerParams:
        return action_to_params(self.actor.act(self.actor.encoder.encode(episode)))


class LearnedMovePolicy:
    """The moves themselves from a trained end-to-end module (illegal moves masked)."""

    def __init__(self, module: Any, method: MethodSpec):
        self.actor = ModuleActor(module, method)
        self.name = method.name

    def reset(self, episode: Episode) -> None:
        self.actor.reset()

    def act(self, episode: Episode) -> Decision:
        mask = np.zeros(MAX_MOVES, dtype=np.float32)
        legal = episode.legal_moves()
        mask[legal] = 1.0
        move, _ = legal_or_first(
            int(self.actor.act(self.actor.encoder.encode(episode) | {"action_mask": mask})), legal
        )
        return Decision((move,))


def make_learned(name: str, options: MethodOptions):
    """The move policy of learned method ``name`` from ``options.checkpoint`` (else its shipped policy),
    with the planner settings the checkpoint was trained with (resolved by
    :class:`~rlpomcp.rl.runner.MethodRunner`: a checkpoint of another method is a UsageError)."""
    runner = MethodRunner.resolve(name, options.checkpoint)
    assert runner.checkpoint is not None and runner.settings is not None, f"{name} is not a learned method"
    return module_policy(load_module(runner.checkpoint), name, runner.settings.planner_config())


def module_policy(module: Any, name: str, planner_config: Any):
    """The deterministic move policy of learned method ``name`` around ``module`` (a loaded or a training
    RLModule): the moves themselves (end-to-end), or POMCP with ``planner_config`` and the module's
    parameters."""
    method = METHODS.get(name)
    if method.env == "EndToEnd":
        return LearnedMovePolicy(module, method)
    from rlpomcp.planner.policies import PlannerPolicy
    from rlpomcp.planner.pomcp import POMCPPlanner

    return PlannerPolicy(POMCPPlanner(planner_config), LearnedParameterPolicy(module, method), name)
