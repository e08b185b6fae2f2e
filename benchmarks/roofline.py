"""The learner against the machine: dense float32 matmul rate (the roofline) and the module's own rate.

``python -m benchmarks train`` says how long the learner takes; this says how far that is from what the
cores can do. :func:`matmul_gflops` times square ``torch.mm`` (the best dense rate torch reaches) and
:func:`skinny_gflops` the GNN layers' own ``(nodes, K F) x (K F, M)`` product out of cache;
:func:`module_step` times one SGD step of the RLModule on a synthetic minibatch shaped like training's,
its matmul work counted by ``torch.utils.flop_counter.FlopCounterMode``; :func:`learner_update` times
RLlib's PPO learner update. Each is timed in one thread's CPU time (``*_1thread_cpu``, robust on a shared
machine) and in wall time on ``threads`` threads (the learner's setting,
:func:`rlpomcp.rl.modules.gnn.prepare_gnn_learner` for a GNN); medians of ``repeats`` runs. What each
figure means: docs/design/training-speed.md ("Benchmark figures")."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np


def _timed(fn: Any, repeats: int, cpu: bool, prepare: Any = None, clock: Any = None) -> float:
    """Median seconds of ``fn()`` after one warm-up call; ``prepare()`` (untimed) runs before each. The
    clock: ``clock`` if given, else the calling thread's CPU time (``cpu``) or wall time."""
    clock = clock or (time.thread_time if cpu else time.perf_counter)
    fn()
    out = []
    for _ in range(repeats):
        if prepare is not None:
            prepare()
        t0 = clock()
        fn()
        out.append(clock() - t0)
    return float(np.median(out))


def _one_and_many(
    fn: Any, threads: int, repeats: int, prepare: Any = None, layers: bool = False
) -> tuple[float, float]:
    """:func:`_timed` seconds of ``fn`` on one thread in CPU time and on ``threads`` in wall time (torch's
    and the GMMConv layers' thread counts restored after). ``layers``: the ``threads`` run the GMMConv
    layers and torch keeps one, as a GNN learner does (:func:`rlpomcp.rl.modules.gnn.prepare_gnn_learner`);
    otherwise they are torch's."""
    import torch

    from rlpomcp.rl.modules.parallel import using_layer_threads

    before = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        with using_layer_threads(1):
            one = _timed(fn, repeats, cpu=True, prepare=prepare)
        if layers:
            with using_layer_threads(threads):
                many = _timed(fn, repeats, cpu=False, prepare=prepare)
        else:
            torch.set_num_threads(threads)
            with using_layer_threads(1):
                many = _timed(fn, repeats, cpu=False, prepare=prepare)
    finally:
        torch.set_num_threads(before)
    return one, many


def matmul_gflops(threads: int, size: int = 1024, repeats: int = 10) -> dict[str, float]:
    """Dense float32 matmul GFLOP/s: one thread in CPU time, ``threads`` threads in wall time."""
    import torch

    a = torch.randn(size, size)
    b = torch.randn(size, size)
    one, many = _one_and_many(lambda: a @ b, threads, repeats)
    flops = 2.0 * size**3
    return {
        "matmul_gflops_1thread_cpu": round(flops / one / 1e9, 1),
        f"matmul_gflops_{threads}threads_wall": round(flops / many / 1e9, 1),
    }


def skinny_gflops(
    threads: int, shape: tuple[int, int, int] = (16384, 192, 64), repeats: int = 10
) -> dict[str, float]:
    """GFLOP/s of ``(m, k) x (k, n)`` float32 with a 64 MiB write between runs (operands out of cache)."""
    import torch

    m, k, n = shape
    a, b = torch.randn(m, k), torch.randn(k, n)
    flush = torch.empty(16 * 2**20)
    flops = 2.0 * m * k * n

    def prepare() -> None:
        flush.fill_(1.0)
        a.add_(0.0)  # a was written just now, as a layer's input is

    one, many = _one_and_many(lambda: a @ b, threads, repeats, prepare)
    return {
        "skinny_gflops_1thread_cpu": round(flops / one / 1e9, 1),
        f"skinny_gflops_{threads}threads_wall": round(flops / many / 1e9, 1),
    }


def _sequence_length(module: Any) -> int:
    """Training sequence length of a stateful module (0: stateless)."""
    if not module.get_initial_state():
        return 0
    return int((module.model_config or {}).get("max_seq_len", 50))


def synthetic_batch(module: Any, size: int, steps: int = 50, seed: int = 0) -> dict[str, Any]:
    """A minibatch of ``size`` observations of ``module.observation_space`` (module docstring); for a
    stateful module (the LSTM) ``ceil(size / T)`` sequences of its training length ``T`` with zero initial
    states, the shape RLlib trains it on.

    Shapes: each observation entry ``(size, ...)``, or ``(ceil(size / T), T, ...)`` when stateful.
    """
    import torch
    from ray.rllib.core.columns import Columns

    rng = np.random.default_rng(seed)
    space = module.observation_space
    T = _sequence_length(module)
    lead = (size,) if not T else (-(-size // T), T)
    obs: dict[str, torch.Tensor] = {}
    for key, sub in space.spaces.items():
        obs[key] = torch.tensor(rng.random((*lead, *sub.shape)).astype(np.float32))
    if T:
        state = {k: torch.zeros((lead[0], *np.shape(v))) for k, v in module.get_initial_state().items()}
        return {Columns.OBS: obs, Columns.STATE_IN: state}
    if "points" in obs and "mask" in obs:
        n_max = int(space["points"].shape[0])
        points = np.zeros((size, n_max, 4), np.float32)
        mask = np.zeros((size, n_max), np.float32)
        for b in range(size):
            n = min(5 + 4 * int(rng.integers(0, steps)), n_max)
            points[b, :n, :3] = np.cumsum(rng.integers(-1, 2, (n, 3)), 0) / 10.0
            points[b, :n, 3] = rng.random(n)
            mask[b, :n] = 1.0
        obs["points"], obs["mask"] = torch.tensor(points), torch.tensor(mask)
    if "action_mask" in obs:
        obs["action_mask"] = torch.ones_like(obs["action_mask"])
    return {Columns.OBS: obs}


def sgd_step(module: Any, size: int) -> Callable[[], None]:
    """One SGD step (forward, a loss on the policy and value outputs, backward, Adam) of ``module`` on a
    :func:`synthetic_batch` of ``size``, as a function to time or count; a GNN's batch carries its k-NN
    column, as the learner's connector adds it once per train batch."""
    import torch
    from ray.rllib.core.columns import Columns

    batch = synthetic_batch(module, size)
    if hasattr(module, "knn_column"):
        from rlpomcp.rl.modules.gnn import KNN_COLUMN

        batch[KNN_COLUMN] = module.knn_column(batch[Columns.OBS])
    opt = torch.optim.Adam([p for p in module.parameters() if p.requires_grad], lr=5e-5)

    def step() -> None:
        out = module.forward_train(batch)
        loss = out[Columns.ACTION_DIST_INPUTS].pow(2).mean()
        if hasattr(module, "compute_values"):
            loss = loss + module.compute_values(batch, out.get(Columns.EMBEDDINGS)).pow(2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()

    return step


def module_step(module: Any, threads: int, size: int = 128, repeats: int = 5) -> dict[str, float]:
    """One SGD step's counted GFLOP, ms per sample and GFLOP/s (1 thread CPU time, ``threads`` wall), per
    sample of a ``size`` minibatch (a stateful module's sequence padding counted as its samples' work)."""
    from torch.utils.flop_counter import FlopCounterMode

    from rlpomcp.rl.modules.parallel import using_layer_threads

    step = sgd_step(module, size)

    # The flop counter sees the calling thread's ops only: count on one layer thread (the same products).
    with using_layer_threads(1), FlopCounterMode(display=False) as counter:
        step()
    flops = float(counter.get_total_flops())
    one, many = _one_and_many(step, threads, repeats, layers=hasattr(module, "knn_column"))
    return {
        "step_gflop": round(flops / 1e9, 3),
        "mflop_per_sample_epoch": round(flops / size / 1e6, 4),
        "step_ms_per_sample_1thread_cpu": round(1000.0 * one / size, 4),
        f"step_ms_per_sample_{threads}threads_wall": round(1000.0 * many / size, 4),
        "step_gflops_1thread_cpu": round(flops / one / 1e9, 2),
        f"step_gflops_{threads}threads_wall": round(flops / many / 1e9, 2),
    }


def roofline(module: Any, threads: int, size: int = 128) -> dict[str, float]:
    """:func:`matmul_gflops` and :func:`module_step`, and the module's fraction of the matmul rate."""
    out: dict[str, float] = {
        **matmul_gflops(threads),
        **skinny_gflops(threads),
        **module_step(module, threads, size),
    }
    out["roofline_fraction_1thread_cpu"] = round(
        out["step_gflops_1thread_cpu"] / out["matmul_gflops_1thread_cpu"], 4
    )
    out[f"roofline_fraction_{threads}threads_wall"] = round(
        out[f"step_gflops_{threads}threads_wall"] / out[f"matmul_gflops_{threads}threads_wall"], 4
    )
    out[f"skinny_fraction_{threads}threads_wall"] = round(
        out[f"step_gflops_{threads}threads_wall"] / out[f"skinny_gflops_{threads}threads_wall"], 4
    )
    return out


def synthetic_episodes(module: Any, size: int, length: int = 50, seed: int = 0) -> list[Any]:
    """``ceil(size / length)`` finished env-runner episode chunks of ``length`` steps (``size`` steps in
    all) on :func:`synthetic_batch`'s observations, with the actions, log-probabilities and action
    distribution inputs ``module``'s exploration pass gives them, as an env runner hands them to the
    learner. Stateless modules only."""
    import torch
    from ray.rllib.core.columns import Columns
    from ray.rllib.env.single_agent_episode import SingleAgentEpisode

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    chunks = []
    for e, start in enumerate(range(0, size, length)):
        T = min(length, size - start)
        batch = synthetic_batch(module, T + 1, steps=length, seed=seed + e)
        with torch.no_grad():
            inputs = module.forward_exploration(batch)[Columns.ACTION_DIST_INPUTS]
            dist = module.get_exploration_action_dist_cls().from_logits(inputs)
            actions = dist.sample()
            logp = dist.logp(actions)
        obs = batch[Columns.OBS]
        observations = [{k: v[t].numpy() for k, v in obs.items()} for t in range(T + 1)]
        episode = SingleAgentEpisode(
            observations=observations,
            actions=list(actions[:T].numpy()),
            rewards=list(rng.normal(size=T).astype(np.float32)),
            extra_model_outputs={
                Columns.ACTION_LOGP: list(logp[:T].numpy()),
                Columns.ACTION_DIST_INPUTS: list(inputs[:T].numpy()),
            },
            truncated=True,
            observation_space=module.observation_space,
            action_space=module.action_space,
            len_lookback_buffer=0,
        )
        chunks.append(episode.to_numpy())
    return chunks


def learner_update(
    config: Any, module: Any, size: int, epochs: int, minibatch: int, repeats: int = 1
) -> dict[str, float]:
    """One PPO learner update -- RLlib's learner connector (GAE's value pass, a GNN's k-NN column), the
    minibatch loop and the loss, as training runs it -- on :func:`synthetic_episodes` of ``size`` steps,
    ``epochs`` epochs of ``minibatch``, on one thread in process CPU time: ms per sample-epoch (median of
    ``repeats`` updates after a warm-up one). Empty for a stateful module (its episodes carry states)."""
    import torch
    from ray.rllib.core import DEFAULT_MODULE_ID

    from rlpomcp.rl.modules.parallel import set_layer_threads, using_layer_threads

    if _sequence_length(module):
        return {}
    spaces = {DEFAULT_MODULE_ID: (module.observation_space, module.action_space)}
    # The learner's build sets its threads (a GNN's on its layers): one thread of each while measured,
    # both counts restored after.
    with using_layer_threads(1):
        learner = config.build_learner(spaces=spaces)
        set_layer_threads(1)
        torch.set_num_threads(1)
        episodes = synthetic_episodes(learner.module[DEFAULT_MODULE_ID], size)

        def update() -> None:
            learner.update(episodes=episodes, num_epochs=epochs, minibatch_size=minibatch)

        cpu = _timed(update, repeats, cpu=False, clock=time.process_time)
    return {"learner_update_ms_per_sample_epoch_1thread_cpu": round(1000.0 * cpu / (size * epochs), 4)}
