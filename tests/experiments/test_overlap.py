"""``scale.overlap_sampling``: the env runners sample the next batch while the learner learns (real RLlib).

Two remote env runners, 5-step fragments, 20 env steps per update (two ``sample()`` rounds per runner),
one epoch. RLlib's ``weights_seq_no`` is the learner's update count; each runner records the number of the
weights it sampled with (``env_runners/weights_seq_no``), which is what the one-update lag is checked on.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import pytest

from experiments.tiny import TINY_ENV, TINY_SCALE
from rlpomcp.errors import UsageError
from rlpomcp.experiments.config import parse_experiment

BATCH = 20
RAW = {
    "methods": ["metadata-rl-pomcp"],
    "env": TINY_ENV,
    "scale": TINY_SCALE
    | {"num_env_runners": 2, "train_batch_size": BATCH, "minibatch_size": 10, "overlap_sampling": True},
    "run": {"iterations": 3, "checkpoint_every": 0, "max_failures": 0},
    "evaluation": {"enabled": False},
}


def _build(overlap: bool = True):
    from rlpomcp.experiments.train import ppo_config

    exp = parse_experiment(RAW, "overlap")
    exp = replace(exp, scale=replace(exp.scale, overlap_sampling=overlap))
    return ppo_config(exp, "metadata-rl-pomcp", 0).build_algo()


def _lags(results: list[dict]) -> list[tuple[int, int]]:
    """(weights the batch was sampled with, learner's update count after it) per result."""
    return [
        (
            int(r["env_runners"]["weights_seq_no"]),
            int(r["learners"]["default_policy"]["weights_seq_no"]),
        )
        for r in results
    ]


@pytest.fixture(scope="module")
def overlapped(ray_session):
    """Three overlapped updates; the algorithm is stopped after, with a request still pending."""
    from rlpomcp.experiments.train import OVERLAP_TAG

    algo = _build()
    try:
        results = [algo.train() for _ in range(3)]
        in_flight = algo.env_runner_group.num_in_flight_async_reqs(OVERLAP_TAG)
    finally:
        started = time.monotonic()
        algo.stop()
        stop_s = time.monotonic() - started
    return results, in_flight, stop_s, algo


def test_overlap_trains_three_updates_of_train_batch_size_env_steps_with_finite_losses(overlapped):
    results, _, _, _ = overlapped
    assert [int(r["num_env_steps_sampled_lifetime"]) for r in results] == [BATCH, 2 * BATCH, 3 * BATCH]
    assert [int(r["env_runners"]["num_env_steps_sampled"]) for r in results] == [BATCH] * 3
    for r in results:
        learner = r["learners"]["default_policy"]
        assert all(math.isfinite(float(learner[k])) for k in ("total_loss", "policy_loss", "vf_loss"))
        assert r["timers"]["env_runner_sampling_timer"] >= 0 and r["timers"]["learner_update_timer"] > 0


def test_update_n_learns_on_episodes_sampled_with_the_weights_of_update_n_minus_2(overlapped):
    results, _, _, _ = overlapped
    # Update 1 samples synchronously with the initial weights (0); updates 2 and 3 take the batch
    # requested during the update before, sampled with that update's starting weights (0, then 1).
    assert _lags(results) == [(0, 1), (0, 2), (1, 3)]


def test_a_pending_request_is_collected_at_stop_without_hanging(overlapped):
    _, in_flight, stop_s, algo = overlapped
    assert in_flight == 2  # one request per runner, sampling while update 3 learned
    assert not algo._overlap_pending and stop_s < 60


def test_overlap_off_is_ppos_own_synchronous_step(ray_session):
    from ray.rllib.algorithms.ppo import PPO

    from rlpomcp.experiments.train import OVERLAP_TAG, SettingsPPO

    algo = _build(overlap=False)
    try:
        assert not algo.config.overlap_sampling and not algo.config._dont_auto_sync_env_runner_states
        assert SettingsPPO.training_step is not PPO.training_step
        results = [algo.train() for _ in range(2)]
        assert algo.env_runner_group.num_in_flight_async_reqs(OVERLAP_TAG) == 0
    finally:
        algo.stop()
    assert _lags(results) == [(0, 1), (1, 2)]  # sample with the latest weights, then learn
    assert [int(r["num_env_steps_sampled_lifetime"]) for r in results] == [BATCH, 2 * BATCH]


@pytest.mark.slow
def test_an_overlapped_checkpoint_restores_and_trains_on(ray_session, tmp_path):
    from ray.rllib.algorithms.algorithm import Algorithm

    from rlpomcp.experiments.train import OVERLAP_TAG

    algo = _build()
    try:
        for _ in range(2):
            algo.train()
        algo.save_to_path(str(tmp_path / "ckpt"))  # saved with a request pending
        algo.train()
        # Restoring in place drops the pending batch (sampled for the state being replaced): the next
        # update samples synchronously with the restored weights (2) and counts on from the checkpoint.
        algo.restore_from_path(str(tmp_path / "ckpt"))
        assert algo.env_runner_group.num_in_flight_async_reqs(OVERLAP_TAG) == 0
        in_place = algo.train()
    finally:
        algo.stop()
    assert _lags([in_place]) == [(2, 3)] and int(in_place["num_env_steps_sampled_lifetime"]) == 3 * BATCH
    restored = Algorithm.from_checkpoint(str(tmp_path / "ckpt"))
    try:
        assert type(restored).__name__ == "SettingsPPO" and restored.config.overlap_sampling
        results = [restored.train() for _ in range(2)]
    finally:
        restored.stop()
    assert _lags(results) == [(2, 3), (2, 4)]
    assert [int(r["num_env_steps_sampled_lifetime"]) for r in results] == [3 * BATCH, 4 * BATCH]


@pytest.mark.slow
def test_a_synchronous_restore_samples_its_first_batch_with_the_restored_weights(ray_session, tmp_path):
    from ray.rllib.algorithms.algorithm import Algorithm

    algo = _build(overlap=False)
    try:
        for _ in range(2):
            algo.train()
        algo.save_to_path(str(tmp_path / "ckpt"))
    finally:
        algo.stop()
    restored = Algorithm.from_checkpoint(str(tmp_path / "ckpt"))
    try:
        results = [restored.train() for _ in range(2)]
    finally:
        restored.stop()
    assert _lags(results) == [(2, 3), (3, 4)]


def test_overlap_survives_tunes_config_dict_round_trip():
    from rlpomcp.experiments.train import SettingsPPO, SettingsPPOConfig, ppo_config

    config = ppo_config(parse_experiment(RAW, "overlap"), "metadata-rl-pomcp", 0)
    assert isinstance(config, SettingsPPOConfig) and config.algo_class is SettingsPPO
    rebuilt = SettingsPPO.get_default_config().update_from_dict(config.to_dict())
    assert rebuilt.overlap_sampling is True


def test_overlap_with_no_env_runners_is_a_usage_error():
    from rlpomcp.experiments.train import SettingsPPOConfig

    raw = RAW | {"scale": RAW["scale"] | {"num_env_runners": 0}}
    with pytest.raises(UsageError, match=r"scale.overlap_sampling=true needs scale.num_env_runners >= 1"):
        parse_experiment(raw, "overlap")
    config = SettingsPPOConfig().env_runners(num_env_runners=0).training(overlap_sampling=True)
    with pytest.raises(UsageError, match="overlap_sampling needs num_env_runners >= 1"):
        config.validate()


@pytest.mark.slow
def test_an_overlapped_tune_trial_logs_every_update_to_mlflow_and_checkpoints(ray_session, tmp_path):
    from mlflow.tracking import MlflowClient

    from rlpomcp.experiments.runner import run_experiment
    from rlpomcp.rl.settings import read_settings

    exp = parse_experiment(RAW | {"run": RAW["run"] | {"checkpoint_every": 1}}, "overlap")
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    report = run_experiment(exp, tmp_path, tracking_uri=uri, progress=False)
    (trial,) = report.trials
    assert trial.error is None and trial.metrics["iterations"] == 3
    assert trial.metrics["env_steps"] == 3 * BATCH
    assert read_settings(trial.checkpoint).method == "metadata-rl-pomcp"
    client = MlflowClient(tracking_uri=uri)
    run = client.search_runs([client.get_experiment_by_name("rlpomcp/overlap").experiment_id])[0]
    assert run.data.params["scale.overlap_sampling"] == "True"
    steps = [m.step for m in client.get_metric_history(run.info.run_id, "train/episode_return_mean")]
    assert sorted(steps) == [1, 2, 3]


def test_the_learner_borrows_the_env_runners_cpus_only_when_they_sit_idle(monkeypatch):
    from rlpomcp.experiments.config import ScaleConfig
    from rlpomcp.experiments.train import LEARNER_THREADS_ENV, learner_threads

    monkeypatch.delenv(LEARNER_THREADS_ENV, raising=False)
    scale = ScaleConfig(num_env_runners=2, num_cpus_per_env_runner=0.5, num_cpus_for_main_process=1.0)
    assert learner_threads(scale) == 2
    assert learner_threads(replace(scale, overlap_sampling=True)) == 1
    monkeypatch.setenv(LEARNER_THREADS_ENV, "3")
    assert learner_threads(replace(scale, overlap_sampling=True)) == 3
