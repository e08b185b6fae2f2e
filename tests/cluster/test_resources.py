"""What a trial asks Ray for, from the experiment YAML: the GPU learner of paper-gpu.yaml and the custom
resources that pin trials and env runners off the head (built on this CPU machine; nothing runs)."""

from __future__ import annotations

import pytest
from ray.rllib.algorithms.ppo import PPO

from rlpomcp.errors import UsageError
from rlpomcp.experiments.config import load_experiment, parse_experiment
from rlpomcp.experiments.train import ppo_config


def _bundles(name: str):
    exp = load_experiment(name)
    return PPO.default_resource_request(ppo_config(exp, exp.methods[0], exp.seeds[0]))


def test_paper_gpu_puts_one_gpu_on_the_trials_learner():
    pg = _bundles("paper-gpu")
    assert pg.bundles[0] == {"CPU": 1.0, "GPU": 1.0}  # the trial's process, which holds the learner
    assert pg.required_resources == {"CPU": 33.0, "GPU": 1.0}


def test_paper_asks_for_33_cpus_and_no_gpu():
    assert _bundles("paper").required_resources == {"CPU": 33.0}


def test_paper_gpu_differs_from_paper_only_in_the_learner():
    cpu, gpu = load_experiment("paper").to_dict(), load_experiment("paper-gpu").to_dict()
    assert gpu["scale"].pop("num_gpus_per_learner") == 1 and cpu["scale"].pop("num_gpus_per_learner") == 0
    for d in (cpu, gpu):
        d.pop("name"), d.pop("description")
    assert cpu == gpu


def test_custom_resources_reach_every_bundle():
    pg = _bundles("tests/cluster/multinode.yaml")
    assert pg.bundles == [{"CPU": 1.0, "worker_node": 0.01}, {"CPU": 0.5, "worker_node": 0.01}]


@pytest.mark.parametrize(
    ("raw", "message"),
    [
        ({"custom_resources_per_env_runner": {"worker_node": -1}}, "worker_node=-1 must be a number >= 0"),
        ({"custom_resources_for_main_process": {"GPU": 1}}, "GPU: CPUs and GPUs have their own"),
        ({"custom_resources_per_env_runner": 3}, "expected a mapping of resource name"),
    ],
)
def test_bad_custom_resources_name_the_key(raw, message):
    with pytest.raises(UsageError, match=message):
        parse_experiment({"name": "x", "scale": raw})
