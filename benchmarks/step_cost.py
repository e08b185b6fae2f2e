"""An env step's cost broken down: planning, the GP's update and refit, the rest of executing the moves,
encoding the observation, the module's forward pass, the environment's own bookkeeping, and RLlib's
env-runner loop around them (``python -m benchmarks train``'s ``step_cost``).

One env runner of the experiment's own config (RLlib's ``SingleAgentEnvRunner``, built in this process
with the trained module's current weights) samples ``steps`` env steps after a short warm-up. Timers wrap,
on that runner's own objects, the planner's ``plan``, each episode's ``execute`` and its belief's ``add``
and ``maybe_refit`` (the GP update and refit, part of ``execute``), the encoder's ``encode``, the
environment's ``step`` and ``reset``, and the module's forward passes; RLlib's part is what is left of
``sample()``. All in process CPU time (every thread of the process; robust when the machine is shared), on
one torch thread, one GMMConv layer thread and one BLAS thread, as an env runner has. A belief
that factorises lazily counts that work where it is triggered (planning or scoring), not under
``gp_update``.
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

#: Keys of :func:`env_step_cost`'s per-step figures, in the order they add up to ``cpu_ms_per_step``.
PARTS = ("plan", "gp_update", "execute_other", "encode", "env_other", "module_forward", "rllib")


class _Timers:
    """Process CPU seconds accumulated per key by wrapped callables."""

    def __init__(self) -> None:
        self.cpu: defaultdict[str, float] = defaultdict(float)

    def wrap(self, obj: Any, name: str, key: str) -> None:
        """Replace ``obj.name`` (on this object only) by a timed call of it."""
        fn: Callable[..., Any] = getattr(obj, name)
        cpu = self.cpu

        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                cpu[key] += time.process_time() - t0

        setattr(obj, name, timed)


def _instrument(env: Any, timers: _Timers) -> None:
    """Time ``env``'s planner, encoder, step and reset, and every episode it starts from now on."""
    if hasattr(env, "planner"):
        timers.wrap(env.planner, "plan", "plan")
    timers.wrap(env.encoder, "encode", "encode")
    timers.wrap(env, "step", "env_step")
    timers.wrap(env, "reset", "env_reset")
    new_episode = env._new_episode

    def timed_episode(episode: Any) -> Any:
        timers.wrap(episode, "execute", "execute")
        timers.wrap(episode.belief, "add", "gp_update")
        timers.wrap(episode.belief, "maybe_refit", "gp_update")
        return episode

    env._new_episode = lambda options: timed_episode(new_episode(options))
    if env.episode is not None:
        timed_episode(env.episode)


def env_step_cost(algo: Any, steps: int = 100, warmup: int = 5) -> dict[str, Any]:
    """CPU milliseconds per env step of each part (:data:`PARTS`), their sum, and the planning and
    non-planning shares of it, from ``steps`` steps sampled by an in-process env runner of ``algo``'s config.
    """
    from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner
    from threadpoolctl import threadpool_limits

    from rlpomcp.rl.modules.parallel import using_layer_threads

    # An env runner's threads: one GMMConv layer thread (a local GNN learner set the driver's to its own) and
    # one BLAS thread (Ray starts each worker with OMP_NUM_THREADS=1; the driver's BLAS has a thread per core,
    # which would count the GP's spinning second thread as its cost).
    with using_layer_threads(1), threadpool_limits(1):
        return _sample_cost(SingleAgentEnvRunner(config=algo.config), algo, steps, warmup)


def _sample_cost(runner: Any, algo: Any, steps: int, warmup: int) -> dict[str, Any]:
    """:func:`env_step_cost` on ``runner`` (stopped after)."""
    import torch

    torch.set_num_threads(1)
    try:
        source = algo.get_module()
        if source is not None:
            runner.module.set_state(source.get_state())
        runner.sample(num_timesteps=warmup, explore=True)
        timers = _Timers()
        for env in runner.env.unwrapped.envs:
            _instrument(env.unwrapped, timers)
        module = runner.module
        timers.wrap(module, "forward_exploration", "module_forward")
        timers.wrap(module, "forward_inference", "module_forward")
        t0 = time.process_time()
        runner.sample(num_timesteps=steps, explore=True)
        total = time.process_time() - t0
    finally:
        runner.stop()
    c = timers.cpu
    parts = {
        "plan": c["plan"],
        "gp_update": c["gp_update"],
        "execute_other": c["execute"] - c["gp_update"],
        "encode": c["encode"],
        "env_other": c["env_step"] + c["env_reset"] - c["plan"] - c["execute"] - c["encode"],
        "module_forward": c["module_forward"],
        "rllib": total - c["env_step"] - c["env_reset"] - c["module_forward"],
    }
    out: dict[str, Any] = {"steps": steps}
    out |= {f"{k}_ms": round(1000.0 * v / steps, 3) for k, v in parts.items()}
    out["cpu_ms_per_step"] = round(1000.0 * total / steps, 3)
    out["planning_share"] = round(c["plan"] / total, 4) if total > 0 else 0.0
    out["non_planning_share"] = round(1.0 - out["planning_share"], 4)
    return out
