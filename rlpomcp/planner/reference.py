"""The reference path: every generator call re-conditions a fresh GP from scratch.

This is what the predecessor's public code does (gpytorch ``set_train_data`` on the samples plus the
simulation's fantasised points at every call). It replays the simulations a plan recorded (same start
pose, same moves, same standard normals for sampled observations) with plain numpy GP algebra and the
:mod:`rlpomcp.objectives` functions, and returns the reward of every simulated move. The fast path must
agree with it to 1e-8; the benchmark times it for the ``speedup`` figure.
"""

from __future__ import annotations

import numpy as np

from rlpomcp.belief.gp import GPBelief
from rlpomcp.objectives import Objective
from rlpomcp.planner.pomcp import PlanTrace
from rlpomcp.world.base import World


def reference_call(
    belief: GPBelief,
    fantasy_X: np.ndarray,
    fantasy_y: np.ndarray,
    locations: np.ndarray,
    objective: Objective,
    best: float,
    noise: np.ndarray | None = None,
) -> tuple[float, np.ndarray]:
    """One generator call from scratch: a new GP on the samples and fantasies, predict, score.

    Returns the reward and the simulated observations (the posterior mean, plus
    ``chol(cov + noise I) @ noise`` when ``noise`` is given). Shapes: ``fantasy_X`` ``(m, d)``,
    ``fantasy_y`` ``(m,)``, ``locations`` ``(k, d)``, ``noise`` ``(k,)``; returns a float and ``(k,)``.
    """
    gp = GPBelief(belief.kernel, belief.dim, belief.prior_mean)
    gp.add(np.vstack([belief.X, fantasy_X]), np.concatenate([belief.y, fantasy_y]))
    mean, cov = gp.predict_joint(locations)
    var = np.maximum(np.diag(cov), 0.0)
    obs = mean
    if noise is not None:
        chol = np.linalg.cholesky(cov + belief.kernel.noise_var * np.eye(len(locations)))
        obs = mean + chol @ noise
    return objective.total(obs, var, best), obs


def replay(
    trace: PlanTrace,
    belief: GPBelief,
    world: World,
    objective: Objective,
    sampled: bool = False,
    simulations: int | None = None,
) -> np.ndarray:
    """Rewards of the recorded simulations, each call from scratch. Shape ``(S, depth)`` (0 past the end).

    ``simulations`` replays only the first few (the benchmark's time budget); ``sampled`` uses the
    recorded standard normals (``observations="sample"``).
    """
    count = trace.simulations if simulations is None else min(simulations, trace.simulations)
    out = np.zeros((count, trace.depth))
    d = belief.dim
    for s in range(count):
        pose = trace.root
        best = trace.best
        fx = np.zeros((0, d))
        fy = np.zeros(0)
        for t in range(int(trace.lengths[s])):
            move = int(trace.actions[s, t])
            locs = world.move_locations(pose, move)
            reward, obs = reference_call(
                belief, fx, fy, locs, objective, best, trace.noise[s, t] if sampled else None
            )
            out[s, t] = reward
            if objective.uses_best:
                best = max(best, float(np.max(obs)))
            fx = np.vstack([fx, locs])
            fy = np.concatenate([fy, obs])
            pose = world.lattice.step(pose, move)
    return out
