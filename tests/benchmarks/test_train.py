"""``python -m benchmarks train`` measures with 2 real env runners and projects the paper's run from the
figures."""

from __future__ import annotations

import pytest


def test_bench_train_on_the_smoke_settings(ray_session):
    from benchmarks.step_cost import PARTS
    from benchmarks.train import PAPER_STEPS, bench_train

    figures = bench_train("smoke", "metadata-rl-pomcp", iterations=1, step_cost_steps=12)
    assert figures["env_runners"] == 2 and figures["env_steps_measured"] > 0
    assert figures["env_steps_per_s"] > 0 and figures["sample_steps_per_s_per_runner"] > 0
    assert figures["paper_planning_steps"] == PAPER_STEPS
    assert figures["projected_paper_h_32_workers"] <= figures["projected_paper_h_sample_plus_learn"]
    assert figures["matmul_gflops_1thread_cpu"] > 0 and figures["mflop_per_sample_epoch"] > 0
    assert 0 < figures["roofline_fraction_1thread_cpu"] < 1.5
    assert figures["skinny_gflops_1thread_cpu"] > 0
    assert figures["overlap_sampling"] is False and figures["wall_s_per_update"] > 0
    # Synchronous: the wall time of an update holds its sampling and its learning.
    per_update = figures["train_batch_size"] * figures["num_epochs"]
    learn_s = figures["learn_ms_per_sample_epoch"] / 1000.0 * per_update
    assert figures["sample_wait_s_per_update"] + learn_s <= figures["wall_s_per_update"] * 1.01
    # CPU-time figures and the env step's breakdown: its parts add up to the step, planning is most of it.
    assert figures["learn_cpu_ms_per_sample_epoch"] > 0 and figures["roofline_fraction_cpu"] > 0
    cost = figures["step_cost"]
    assert cost["steps"] == 12 and cost["plan_ms"] > 0 and cost["module_forward_ms"] > 0
    parts = sum(cost[f"{part}_ms"] for part in PARTS)
    assert parts == pytest.approx(cost["cpu_ms_per_step"], abs=0.01)
    assert cost["planning_share"] + cost["non_planning_share"] == pytest.approx(1.0)
    assert figures["projected_paper_h_cpu_bound"] > 0
    # The learner alone: its time at the paper's epochs, and its fraction of one thread's matmul rate.
    learner_ms = figures["learner_update_ms_per_sample_epoch_1thread_cpu"]
    assert learner_ms > 0
    assert figures["learner_roofline_fraction_1thread_cpu"] == pytest.approx(
        figures["mflop_per_sample_epoch"] / learner_ms / figures["matmul_gflops_1thread_cpu"], rel=0.02
    )


def test_bench_train_overlapped_projects_from_the_wall_time_per_update(ray_session):
    from benchmarks.train import PAPER_STEPS, bench_train

    figures = bench_train("smoke", "metadata-rl-pomcp", iterations=2, overlap=True, step_cost_steps=0)
    assert figures["overlap_sampling"] is True and figures["env_steps_measured"] == 2 * 20
    assert figures["projected_paper_h_here"] == pytest.approx(
        PAPER_STEPS / 20 * figures["wall_s_per_update"] / 3600.0, rel=0.02, abs=0.01
    )
    assert figures["learn_ms_per_sample_epoch"] > 0
    # The sampling timer is only the wait for the batch when overlapped: no per-runner rate from it.
    assert figures["sample_steps_per_s_per_runner"] is None
    assert figures["projected_paper_h_32_workers"] is None
    assert figures["step_cost"] is None and figures["projected_paper_h_cpu_bound"] is None


def test_roofline_counts_the_gnn_step_and_the_matmul_rate():
    import gymnasium as gym
    import numpy as np

    from benchmarks.roofline import roofline
    from rlpomcp.rl.encoders import GraphEncoder
    from rlpomcp.rl.modules import GNNModule

    box = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    module = GNNModule(observation_space=GraphEncoder(64).space(), action_space=box, model_config={})
    out = roofline(module, threads=1, size=8)
    assert out["matmul_gflops_1thread_cpu"] > 0 and out["step_gflop"] > 0
    # Counted matmul work per sample grows with the graph: 8 graphs of 5-61 points, 64-channel layers.
    assert 0.5 < out["mflop_per_sample_epoch"] < 50
    assert out["roofline_fraction_1thread_cpu"] == pytest.approx(
        out["step_gflops_1thread_cpu"] / out["matmul_gflops_1thread_cpu"], rel=1e-2
    )


def test_roofline_runs_the_gnn_on_its_layer_threads_and_the_lstm_on_whole_sequences():
    import gymnasium as gym
    import numpy as np

    from benchmarks.roofline import module_step, synthetic_batch
    from rlpomcp.rl.encoders import GraphEncoder, LastSampleEncoder
    from rlpomcp.rl.modules import GNNModule, LSTMModule
    from rlpomcp.rl.modules.parallel import layer_threads

    box = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    gnn = GNNModule(observation_space=GraphEncoder(64).space(), action_space=box, model_config={})
    one = module_step(gnn, threads=1, size=6, repeats=1)
    two = module_step(gnn, threads=2, size=6, repeats=1)
    assert one["step_gflop"] == two["step_gflop"] > 0 and two["step_ms_per_sample_2threads_wall"] > 0
    assert layer_threads() == 1
    lstm = LSTMModule(
        observation_space=LastSampleEncoder().space(),
        action_space=box,
        model_config={"cell_size": 8, "dense": [8], "max_seq_len": 5},
    )
    batch = synthetic_batch(lstm, 12)
    assert batch["obs"]["last"].shape == (3, 5, 4) and batch["state_in"]["h"].shape == (3, 8)
    figures = module_step(lstm, threads=1, size=12, repeats=1)
    assert figures["mflop_per_sample_epoch"] > 0


def test_learner_update_runs_rllibs_ppo_update_on_synthetic_episodes_on_one_thread():
    """The learner's own figure: a whole PPO update (connector, GAE, minibatch loop) of episode chunks an
    env runner would hand over, on one thread, the thread counts restored after; none for the LSTM."""
    import gymnasium as gym
    import numpy as np
    import torch

    from benchmarks.roofline import learner_update, synthetic_episodes
    from rlpomcp.experiments.config import load_experiment
    from rlpomcp.experiments.train import ppo_config
    from rlpomcp.rl.encoders import GraphEncoder, LastSampleEncoder
    from rlpomcp.rl.modules import GNNModule, LSTMModule
    from rlpomcp.rl.modules.parallel import layer_threads

    box = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    gnn = GNNModule(observation_space=GraphEncoder(64).space(), action_space=box, model_config={})
    chunks = synthetic_episodes(gnn, 120)
    assert [len(c) for c in chunks] == [50, 50, 20]
    assert all(c.is_numpy and c.get_observations(-1)["points"].shape == (64, 4) for c in chunks)
    assert all(np.isfinite(c.get_extra_model_outputs("action_logp")).all() for c in chunks)
    threads = torch.get_num_threads()
    config = ppo_config(load_experiment("smoke"), "gnn-rl-pomcp", 0)
    figures = learner_update(config, gnn, size=20, epochs=2, minibatch=10)
    assert figures["learner_update_ms_per_sample_epoch_1thread_cpu"] > 0
    assert torch.get_num_threads() == threads and layer_threads() == 1
    lstm = LSTMModule(observation_space=LastSampleEncoder().space(), action_space=box, model_config={})
    assert learner_update(config, lstm, size=20, epochs=2, minibatch=10) == {}


def test_a_dropped_rllib_timer_reports_the_next_update_alone():
    """What ``python -m benchmarks train`` relies on: RLlib's timers are moving averages (a 30 s warm-up
    would weigh on every later figure); deleting one before an update makes the next reading that update's
    own time."""
    from ray.rllib.utils.metrics.metrics_logger import MetricsLogger

    logger = MetricsLogger()
    logger.log_value(("timers", "t"), 30.0)
    logger.log_value(("timers", "t"), 1.0)
    assert logger.peek(("timers", "t")) > 29.0
    logger.delete("timers", "t", key_error=False)
    logger.log_value(("timers", "t"), 1.0)
    assert logger.peek(("timers", "t")) == pytest.approx(1.0)
