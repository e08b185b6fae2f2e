"""The learner's SGD step on one thread, measured in ways that hold on a shared machine.

``python -m benchmarks.learner_step --method gnn-rl-pomcp`` builds the method's RLModule at the paper's
architecture and prints, as JSON, :func:`benchmarks.roofline.module_step`'s counted work and one-thread CPU
time, the one-thread matmul rate (:func:`~benchmarks.roofline.matmul_gflops`), their ratio
``roofline_fraction_1thread_cpu``, and the same for the whole PPO learner update
(:func:`~benchmarks.roofline.learner_update`): ``python -m benchmarks train``'s figures of the same names,
without Ray, env runners or training. ``--instructions`` counts the instructions of ``--steps`` SGD steps
instead, under ``valgrind --tool=callgrind --instr-atstart=no`` (instrumentation switched on around the
measured steps only), a count independent of the machine's load. It measures the ``rlpomcp`` it imports:
put another checkout first on ``PYTHONPATH`` to measure that one."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from typing import Any

from rlpomcp import cliflags


def paper_module(method_name: str) -> Any:
    """The method's RLModule as the paper experiment builds it (full, not inference-only)."""
    import gymnasium as gym
    import numpy as np

    from rlpomcp.experiments.config import load_experiment
    from rlpomcp.experiments.train import module_spec_for
    from rlpomcp.methods import METHODS
    from rlpomcp.rl.encoders import make_encoder
    from rlpomcp.rl.envs import EnvConfig

    method = METHODS.get(method_name)
    spec = module_spec_for(load_experiment("paper"), method)
    space = make_encoder(method.encoder, EnvConfig().max_points).space()
    return spec.module_class(
        observation_space=space,
        action_space=gym.spaces.Box(-1.0, 1.0, (4,), np.float32),
        model_config=spec.model_config,
    )


def _callgrind(switch: str) -> None:
    subprocess.run(["callgrind_control", "-i", switch, str(os.getpid())], check=True, capture_output=True)


def count_instructions(module: Any, size: int, steps: int) -> dict[str, Any]:
    """Instructions of ``steps`` one-thread SGD steps on a ``size`` minibatch, counted by callgrind."""
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    from benchmarks.roofline import sgd_step

    torch.set_num_threads(1)
    step = sgd_step(module, size)

    with FlopCounterMode(display=False) as counter:
        step()  # also the warm-up (numba's compilation, allocator)
    flops = float(counter.get_total_flops())
    _callgrind("on")
    for _ in range(steps):
        step()
    _callgrind("off")
    return {"steps": steps, "size": size, "step_gflop": round(flops / 1e9, 4)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.learner_step", description=__doc__)
    cliflags.method(parser, default="gnn-rl-pomcp")
    parser.add_argument("--size", type=int, default=128, help="minibatch size (default 128)")
    parser.add_argument("--repeats", type=int, default=5, help="timed steps, median (default 5)")
    parser.add_argument(
        "--instructions", action="store_true", help="count instructions (run under callgrind, see above)"
    )
    parser.add_argument("--steps", type=int, default=2, help="steps counted by --instructions (default 2)")
    args = parser.parse_args(argv)
    import rlpomcp

    module = paper_module(args.method)
    out: dict[str, Any] = {"method": args.method, "rlpomcp": os.path.dirname(rlpomcp.__file__)}
    if args.instructions:
        out |= count_instructions(module, args.size, args.steps)
    else:
        from benchmarks.roofline import learner_update, matmul_gflops, module_step
        from rlpomcp.experiments.config import load_experiment
        from rlpomcp.experiments.train import ppo_config

        paper = load_experiment("paper")
        s = paper.scale
        out |= matmul_gflops(1) | module_step(module, 1, args.size, args.repeats)
        config = ppo_config(paper, args.method, 0)
        out |= learner_update(config, module, 2 * s.minibatch_size, s.num_epochs, s.minibatch_size)
        rate = out["matmul_gflops_1thread_cpu"]
        out["roofline_fraction_1thread_cpu"] = round(out["step_gflops_1thread_cpu"] / rate, 4)
        learner_ms = out.get("learner_update_ms_per_sample_epoch_1thread_cpu")
        if learner_ms:
            gflops = out["mflop_per_sample_epoch"] / learner_ms
            out["learner_roofline_fraction_1thread_cpu"] = round(gflops / rate, 4)
    json.dump(out, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
