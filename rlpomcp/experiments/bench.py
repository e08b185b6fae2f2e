"""``rlpomcp bench train``: PPO training throughput with 2 env runners, and the paper run projected from it.

One warm-up update, then ``iterations`` measured updates of the experiment's settings with exactly 2 env
runners. Figures:

* ``env_steps_per_s``: env (planning) steps per second of wall time, sampling and learning included;
* ``sample_steps_per_s_per_runner``: env steps per second of one runner while sampling;
* ``learn_s_per_1k_steps``: learner time per 1,000 env steps of batch;
* ``projected_paper_h_here``: the paper's 400,000 planning steps at ``env_steps_per_s``;
* ``projected_paper_h_32_workers``: 32 runners sampling in parallel (one core each) plus the measured
  learning time scaled to the paper's batches (250 updates of 1,600 steps, same epochs and minibatch).
"""

from __future__ import annotations

import os
import time
from dataclasses import replace
from typing import Any

#: Planning steps of the paper's training run: 32 workers x 50 steps x 250 updates.
PAPER_STEPS = 400_000


def _timer(result: dict[str, Any], *names: str) -> float | None:
    timers = result.get("timers", {}) or {}
    for name in names:
        value = timers.get(name)
        if isinstance(value, (int, float)):
            return float(value)
    return None


def bench_train(
    config: str = "quickstart", method: str = "gnn-rl-pomcp", iterations: int = 3
) -> dict[str, Any]:
    """Measure and project; starts and stops its own Ray session."""
    import ray

    from rlpomcp.experiments.config import load_experiment
    from rlpomcp.experiments.runner import init_ray
    from rlpomcp.experiments.train import ppo_config
    from rlpomcp.rl.envs import register_envs

    exp = load_experiment(config)
    exp = replace(exp, scale=replace(exp.scale, num_env_runners=2))
    started = init_ray()
    try:
        register_envs()
        algo = ppo_config(exp, method, 0).build_algo()
        algo.train()
        steps0 = algo.metrics.peek(("env_runners", "num_env_steps_sampled_lifetime"), default=0)
        t0 = time.monotonic()
        sample_s = learn_s = 0.0
        results = []
        for _ in range(max(iterations, 1)):
            result = algo.train()
            results.append(result)
            sample_s += _timer(result, "env_runner_sampling_timer") or 0.0
            learn_s += _timer(result, "learner_update_timer") or 0.0
        wall = time.monotonic() - t0
        steps = float(results[-1].get("num_env_steps_sampled_lifetime", 0)) - float(steps0 or 0)
        algo.stop()
    finally:
        if started:
            ray.shutdown()
    steps = max(steps, 1.0)
    rate = steps / wall
    per_runner = steps / 2 / sample_s if sample_s > 0 else rate / 2
    learn_per_k = 1000.0 * learn_s / steps if learn_s > 0 else 0.0
    s = exp.scale
    paper_learn_s = learn_per_k * PAPER_STEPS / 1000.0
    paper_32 = PAPER_STEPS / (32 * per_runner) + paper_learn_s
    return {
        "config": config,
        "method": method,
        "env_runners": 2,
        "cpu_count": os.cpu_count(),
        "measured_updates": max(iterations, 1),
        "train_batch_size": s.train_batch_size,
        "num_epochs": s.num_epochs,
        "minibatch_size": s.minibatch_size,
        "env_steps_measured": int(steps),
        "wall_s": round(wall, 2),
        "env_steps_per_s": round(rate, 2),
        "sample_steps_per_s_per_runner": round(per_runner, 2),
        "learn_s_per_1k_steps": round(learn_per_k, 3),
        "paper_planning_steps": PAPER_STEPS,
        "projected_paper_h_here": round(PAPER_STEPS / rate / 3600.0, 2),
        "projected_paper_h_32_workers": round(paper_32 / 3600.0, 2),
        "note": "learning time is scaled linearly in env steps at the measured epochs and minibatch size",
    }
