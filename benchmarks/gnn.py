"""``python -m benchmarks gnn``: the GNN learner's cost per sample-epoch against the graph cap and the belief
size.

What the graph cap costs: one forward + backward pass of :class:`~rlpomcp.rl.modules.gnn.GNNModule` on a
minibatch of graph observations padded to ``max_points`` with ``samples`` real points each, in CPU seconds
(``time.process_time``, so another job on the machine inflates it less than wall time) on one torch thread,
per sample. Cases: caps 256 and 1,280 on an Ocean-CTD-sized belief (205 samples: padding is cut, so the
cap should cost nothing), and a Bay-Camera srtm belief (1,255 samples) cut to 256 vs whole.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from rlpomcp import cliflags

#: (label, max_points, real samples per observation).
CASES = (
    ("ocean cap 256", 256, 205),
    ("ocean cap 1280", 1280, 205),
    ("bay-srtm cut to 256", 256, 256),
    ("bay-srtm whole (cap 1280)", 1280, 1255),
)


def _batch(max_points: int, samples: int, batch: int, seed: int) -> dict[str, Any]:
    """A minibatch of padded graph observations with ``samples`` real points on a 3-D lattice."""
    import torch
    from ray.rllib.core.columns import Columns

    rng = np.random.default_rng(seed)
    points = np.zeros((batch, max_points, 4), np.float32)
    points[:, :samples, :3] = rng.integers(0, 40, (batch, samples, 3)) / 10.0
    points[:, :samples, 3] = rng.random((batch, samples))
    mask = np.zeros((batch, max_points), np.float32)
    mask[:, :samples] = 1.0
    meta = rng.random((batch, 7)).astype(np.float32)
    obs = {"points": torch.from_numpy(points), "mask": torch.from_numpy(mask), "meta": torch.from_numpy(meta)}
    return {Columns.OBS: obs}


def bench_gnn(batch: int = 128, repeats: int = 3, seed: int = 0) -> dict[str, Any]:
    """CPU ms per sample-epoch (forward + backward) of every case in :data:`CASES`."""
    import gymnasium as gym
    import torch
    from ray.rllib.core.columns import Columns

    from rlpomcp.rl.encoders import GraphEncoder
    from rlpomcp.rl.modules.gnn import GNNModule

    torch.set_num_threads(1)
    torch.manual_seed(seed)
    action = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    rows = []
    for label, cap, samples in CASES:
        module = GNNModule(observation_space=GraphEncoder(cap).space(), action_space=action, model_config={})
        data = _batch(cap, samples, batch, seed)
        times = []
        for _ in range(repeats + 1):
            start = time.process_time()
            out = module.forward_train(data)
            (out[Columns.ACTION_DIST_INPUTS].sum() + out[Columns.EMBEDDINGS].sum()).backward()
            times.append(time.process_time() - start)
        per_sample_ms = 1000.0 * float(np.median(times[1:])) / batch
        rows.append(
            {"case": label, "max_points": cap, "samples": samples, "cpu_ms_per_sample_epoch": per_sample_ms}
        )
    return {"batch": batch, "repeats": repeats, "torch_threads": 1, "cases": rows}


def _cmd(args: argparse.Namespace) -> int:
    result = bench_gnn(args.batch, args.repeats)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for row in result["cases"]:
            print(f"{row['case']:<28} {row['cpu_ms_per_sample_epoch']:8.3f} CPU ms per sample-epoch")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``gnn``."""
    from rlpomcp import argtypes

    p = sub.add_parser("gnn", help="GNN learner cost per sample-epoch vs the graph cap and belief size")
    p.add_argument("--batch", type=argtypes.bounded_int(1, 4096), default=128, help="minibatch (default 128)")
    p.add_argument("--repeats", type=argtypes.bounded_int(1, 100), default=3, help="timed passes (default 3)")
    cliflags.json_output(p)
    p.set_defaults(func=_cmd)
