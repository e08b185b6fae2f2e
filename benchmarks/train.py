"""``python -m benchmarks train``: PPO training throughput with 2 env runners, and the paper run projected
from it.

One warm-up update, then ``iterations`` measured updates of the experiment's settings (``--config``,
``--method``) with exactly 2 env runners, sampling overlapped or not (``--overlap`` / ``--no-overlap``,
default the experiment's ``scale.overlap_sampling``). It prints throughput (``env_steps_per_s``,
``wall_s_per_update``), the paper's 400,000 planning steps projected from it (``projected_paper_h_here``),
the learner's time per sample and epoch, the roofline (:mod:`benchmarks.roofline`), CPU-time figures that
hold on a shared machine, and an env step's cost broken down (:mod:`benchmarks.step_cost`). RLlib's timers
are moving averages seeded by the warm-up update (whose sampling includes numba's compilation), so they are
dropped before every measured update. Every figure's definition: docs/design/training-speed.md ("Benchmark
figures")."""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from rlpomcp import argtypes, cliflags

#: Planning steps of the paper's training run: 32 workers x 50 steps x 250 updates.
PAPER_STEPS = 400_000
#: The RLlib timers the bench reads (PPO's sampling and learner update of one training iteration).
_TIMERS = ("env_runner_sampling_timer", "learner_update_timer")


def _timer(result: dict[str, Any], *names: str) -> float | None:
    timers = result.get("timers", {}) or {}
    for name in names:
        value = timers.get(name)
        if isinstance(value, (int, float)):
            return float(value)
    return None


def _rounded(value: float | None, digits: int) -> float | None:
    return None if value is None else round(value, digits)


def bench_train(
    config: str = "quickstart",
    method: str = "gnn-rl-pomcp",
    iterations: int = 3,
    overlap: bool | None = None,
    step_cost_steps: int = 100,
) -> dict[str, Any]:
    """Measure and project; starts and stops its own Ray session. ``overlap``: sample the next batch while
    learning (None: the experiment's ``scale.overlap_sampling``); ``step_cost_steps``: env steps of the
    step-cost breakdown (0: none)."""
    import ray
    import torch

    from benchmarks.roofline import learner_update, roofline
    from benchmarks.step_cost import env_step_cost
    from rlpomcp.experiments.config import load_experiment
    from rlpomcp.experiments.session import init_ray
    from rlpomcp.experiments.train import ppo_config, prepare_control
    from rlpomcp.rl.envs import register_envs
    from rlpomcp.rl.modules.parallel import layer_threads

    exp = load_experiment(config)
    fragment = exp.scale.rollout_fragment_length
    if exp.scale.train_batch_size % (2 * fragment):
        fragment = max(exp.scale.train_batch_size // 2, 1)
    overlapped = exp.scale.overlap_sampling if overlap is None else bool(overlap)
    exp = replace(
        exp,
        scale=replace(
            exp.scale, num_env_runners=2, rollout_fragment_length=fragment, overlap_sampling=overlapped
        ),
    )
    started = init_ray()
    cache = tempfile.TemporaryDirectory(prefix="rlpomcp-bench-control-")
    algo = None
    try:
        # as training does: the control episodes and the reward's scales once, here, not per env runner
        exp = prepare_control(replace(exp, methods=[method]), Path(cache.name), progress=False)
        register_envs()
        algo = ppo_config(exp, method, 0).build_algo()
        # The learner's threads: torch's, or a GNN's GMMConv layers' with torch on one.
        threads = max(torch.get_num_threads(), layer_threads())
        algo.train()
        steps0 = algo.metrics.peek(("env_runners", "num_env_steps_sampled_lifetime"), default=0)
        t0, cpu0 = time.monotonic(), time.process_time()
        sample_s = learn_s = 0.0
        results = []
        for _ in range(max(iterations, 1)):
            # RLlib's timers are exponential moving averages (coefficient 0.01) seeded by the warm-up
            # update, whose sampling includes numba's compilation: dropped before every measured update,
            # each result's timers are that update's own seconds.
            for name in _TIMERS:
                algo.metrics.delete("timers", name, key_error=False)
            result = algo.train()
            results.append(result)
            sample_s += _timer(result, _TIMERS[0]) or 0.0
            learn_s += _timer(result, _TIMERS[1]) or 0.0
        wall, driver_cpu = time.monotonic() - t0, time.process_time() - cpu0
        steps = float(results[-1].get("num_env_steps_sampled_lifetime", 0)) - float(steps0 or 0)
        step_cost = env_step_cost(algo, step_cost_steps) if step_cost_steps > 0 else None
        # A full (not inference-only) copy of the trained architecture, for the roofline's SGD step.
        runner_module = algo.get_module()
        module = (
            None
            if runner_module is None
            else type(runner_module)(
                observation_space=runner_module.observation_space,
                action_space=runner_module.action_space,
                model_config=runner_module.model_config,
            )
        )
    finally:
        if algo is not None:  # its env runners hold CPUs of a Ray session that outlives this call
            algo.stop()
        if started:
            ray.shutdown()
        cache.cleanup()
    steps = max(steps, 1.0)
    updates = max(iterations, 1)
    rate = steps / wall
    wall_per_update = wall / updates
    s = exp.scale
    learn_ms = 1000.0 * learn_s / (steps * s.num_epochs) if learn_s > 0 else 0.0
    paper = load_experiment("paper")
    learn_h = PAPER_STEPS * paper.scale.num_epochs * learn_ms / 1000.0 / 3600.0
    wall_h = PAPER_STEPS / (steps / updates) * wall_per_update / 3600.0
    # The runners' sampling time is the sampling timer only when nothing overlaps it.
    per_runner = None if overlapped else (steps / 2 / sample_s if sample_s > 0 else rate / 2)
    sample_h = None if per_runner is None else PAPER_STEPS / (2 * per_runner) / 3600.0
    workers_h = None if per_runner is None else PAPER_STEPS / (32 * per_runner) / 3600.0 + learn_h
    roof = roofline(module, threads, min(s.minibatch_size, 128)) if module is not None else {}
    matmul = roof.get(f"matmul_gflops_{threads}threads_wall", 0.0)
    matmul_cpu = roof.get("matmul_gflops_1thread_cpu", 0.0)
    flops = roof.get("mflop_per_sample_epoch", 0.0) * 1e6
    learner_gflops = flops / (learn_ms / 1000.0) / 1e9 if learn_ms > 0 else 0.0
    floor_h = PAPER_STEPS * paper.scale.num_epochs * flops / (matmul * 1e9) / 3600.0 if matmul > 0 else 0.0
    # CPU-time figures (robust when the machine is shared): the trial process's CPU per sample-epoch is
    # the learner's (its threads, and RLlib's loop around it; the process only waits while runners sample).
    cpu_ms = 1000.0 * driver_cpu / (steps * s.num_epochs)
    cpu_gflops = flops / (cpu_ms / 1000.0) / 1e9 if cpu_ms > 0 else 0.0
    learner: dict[str, float] = {}
    if module is not None:
        ps = paper.scale
        learner = learner_update(
            ppo_config(exp, method, 0), module, 2 * ps.minibatch_size, ps.num_epochs, ps.minibatch_size
        )
    learner_ms = learner.get("learner_update_ms_per_sample_epoch_1thread_cpu")
    if learner_ms:
        learner["learner_roofline_fraction_1thread_cpu"] = (
            round(flops / (learner_ms / 1000.0) / 1e9 / matmul_cpu, 4) if matmul_cpu > 0 else 0.0
        )
    cores = os.cpu_count() or 1
    cpu_bound_h = None
    if step_cost is not None:
        learn_ms_cpu = learner_ms or cpu_ms
        cpu_s = PAPER_STEPS * (step_cost["cpu_ms_per_step"] + paper.scale.num_epochs * learn_ms_cpu) / 1000.0
        cpu_bound_h = cpu_s / cores / 3600.0
    return {
        "config": config,
        "method": method,
        "env_runners": 2,
        "cpu_count": os.cpu_count(),
        "measured_updates": updates,
        "overlap_sampling": overlapped,
        "train_batch_size": s.train_batch_size,
        "num_epochs": s.num_epochs,
        "minibatch_size": s.minibatch_size,
        "env_steps_measured": int(steps),
        "wall_s": round(wall, 2),
        "wall_s_per_update": round(wall_per_update, 3),
        "env_steps_per_s": round(rate, 2),
        "sample_wait_s_per_update": round(sample_s / updates, 3),
        "sample_steps_per_s_per_runner": _rounded(per_runner, 2),
        "learn_ms_per_sample_epoch": round(learn_ms, 3),
        "learner_threads": threads,
        "paper_planning_steps": PAPER_STEPS,
        "paper_num_epochs": paper.scale.num_epochs,
        "projected_paper_h_here": round(wall_h, 2),
        "projected_paper_sample_h_here": _rounded(sample_h, 2),
        "projected_paper_learn_h": round(learn_h, 2),
        "projected_paper_h_sample_plus_learn": _rounded(None if sample_h is None else sample_h + learn_h, 2),
        "projected_paper_h_32_workers": _rounded(workers_h, 2),
        "learner_gflops": round(learner_gflops, 2),
        "roofline_fraction": round(learner_gflops / matmul, 4) if matmul > 0 else 0.0,
        "projected_paper_learn_h_at_roofline": round(floor_h, 3),
        "driver_cpu_s_per_update": round(driver_cpu / updates, 3),
        "learn_cpu_ms_per_sample_epoch": round(cpu_ms, 3),
        "learner_gflops_per_cpu_s": round(cpu_gflops, 2),
        "roofline_fraction_cpu": round(cpu_gflops / matmul_cpu, 4) if matmul_cpu > 0 else 0.0,
        **learner,
        "projected_paper_h_cpu_bound": _rounded(cpu_bound_h, 2),
        "step_cost": step_cost,
        **roof,
    }


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``train``."""
    p = sub.add_parser(
        "train", help="env steps/s with 2 env runners on quickstart settings, projected wall time"
    )
    p.add_argument("--config", default="quickstart", help="experiment whose settings are measured")
    cliflags.method(p, default="gnn-rl-pomcp", help="method to measure")
    p.add_argument(
        "--iterations",
        type=argtypes.bounded_int(1, 1000),
        default=3,
        help="measured PPO updates after one warm-up, 1 to 1,000 (default 3)",
    )
    p.add_argument(
        "--overlap",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="sample the next batch while learning (scale.overlap_sampling; default: the experiment's)",
    )
    p.add_argument(
        "--step-cost-steps",
        type=argtypes.bounded_int(0, 100_000),
        default=100,
        help="env steps of the step-cost breakdown (plan, GP update, encoder, module, RLlib), 0: none "
        "(default 100)",
    )
    cliflags.json_output(p)
    p.set_defaults(func=cmd_train)


def cmd_train(args: argparse.Namespace) -> int:
    """Measure training throughput and project the paper's run."""
    from rlpomcp.errors import UsageError
    from rlpomcp.experiments.config import load_experiment
    from rlpomcp.methods import METHODS

    load_experiment(args.config)
    if args.method not in METHODS or not METHODS.get(args.method).trainable:
        trainable = [m for m in METHODS.names() if METHODS.get(m).trainable]
        raise UsageError(f"unknown trainable method {args.method!r}; choose one of: {', '.join(trainable)}")
    figures = bench_train(
        args.config, args.method, args.iterations, overlap=args.overlap, step_cost_steps=args.step_cost_steps
    )
    if args.json:
        json.dump(figures, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        for key, value in figures.items():
            print(f"{key:<36} {value}")
    return 0
