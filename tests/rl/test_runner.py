"""One way to run a method: simulate, evaluate and deploy resolve (method, checkpoint, overrides) alike."""

from __future__ import annotations

import shutil
from dataclasses import replace

import pytest

from rlpomcp.deploy.robot import Deployment, deployment_runner
from rlpomcp.errors import UsageError
from rlpomcp.evaluation.protocol import EnvironmentSize, EpisodeKey, EvalConfig, MethodEntry, method_entries
from rlpomcp.evaluation.run import entry_runner, episode_base, run_evaluation, run_one
from rlpomcp.ipp import run_episode
from rlpomcp.methods import METHODS, REFERENCE_METHOD, MethodOptions, fixed_params
from rlpomcp.rl.policies import shipped_policy
from rlpomcp.rl.runner import MethodRunner
from rlpomcp.rl.settings import read_settings, write_settings
from rlpomcp.scenarios import make_world
from rlpomcp.simulate import parse_params, simulate

SHIPPED = "gnn-rl-pomcp"
#: A held-out deployment of the corpus's ocean-ctd split.
HELD_OUT = "sg005_isr_2008"
STEPS = 3


def _actions(trace) -> list:
    return [trace.poses, [dict(p) for p in trace.params], trace.rewards]


def test_simulate_evaluate_and_deploy_give_the_shipped_policy_the_same_settings_and_actions():
    checkpoint = shipped_policy(SHIPPED)
    trained = read_settings(checkpoint).episode
    sim, world = simulate("ocean-ctd", SHIPPED, "ei", steps=STEPS, seed=0)

    entry = method_entries((SHIPPED,), [])[0]
    assert entry == MethodEntry(SHIPPED, SHIPPED, checkpoint)
    base = episode_base([entry])
    row = run_one(entry, EpisodeKey("ocean-ctd", 0, "ei", 0), STEPS, base, EnvironmentSize("ocean-ctd", 1, 1))
    spec = Deployment(area=(0.0, 0.0, 7.0, 7.0), spacing=0.5, measurements=STEPS, objective="ei")
    runners = {
        "simulate": MethodRunner.resolve(SHIPPED, None, {"steps": STEPS}),
        "evaluate": entry_runner(entry, STEPS, base),
        "deploy": deployment_runner(spec, None, MethodOptions(checkpoint=checkpoint)),
    }

    configs = {path: r.episode_config("ei") for path, r in runners.items()}
    assert len(set(configs.values())) == 1, configs
    config = configs["simulate"]
    assert config.steps == STEPS and config.objective == "ei"
    assert {k: getattr(config, k) for k in trained if k != "steps"} == {
        k: v for k, v in trained.items() if k != "steps"
    }
    assert {r.method for r in runners.values()} == {SHIPPED}
    assert {r.checkpoint for r in runners.values()} == {checkpoint}
    for path, runner in runners.items():
        again = run_episode(make_world("ocean-ctd", 0, "test"), runner.policy(), config, 0)
        assert _actions(again) == _actions(sim), path
    assert row.poses == sim.poses and row.rewards == list(sim.rewards)
    assert row.rollouts == [p["rollouts"] for p in sim.params] and row.rollouts, "the planner was asked"
    assert world.info["window_id"] == make_world("ocean-ctd", 0, "test").info["window_id"]


@pytest.fixture
def trained_on_held_out(tmp_path):
    """The shipped policy with a split record that puts :data:`HELD_OUT` on its training side (a policy
    trained on another split of the corpus)."""
    folder = tmp_path / "policy"
    shutil.copytree(shipped_policy(SHIPPED), folder)
    settings = read_settings(folder)
    record = settings.split["record"]
    scenarios = {
        name: {
            variable: {**sides, "train": [*sides["train"], HELD_OUT]} for variable, sides in per_var.items()
        }
        for name, per_var in record["scenarios"].items()
    }
    write_settings(
        folder, replace(settings, split={**settings.split, "record": {**record, "scenarios": scenarios}})
    )
    return folder


def test_a_window_the_policy_was_trained_on_is_refused_with_one_line_through_each_path(
    trained_on_held_out, tmp_path
):
    world = make_world("ocean-ctd", 0, "test", dataset=HELD_OUT)
    messages = {}
    with pytest.raises(UsageError) as err:
        simulate("ocean-ctd", None, "ei", steps=1, checkpoint=trained_on_held_out, dataset=HELD_OUT)
    messages["simulate"] = str(err.value)
    cfg = EvalConfig(methods=(), objectives=("ei",), steps=1, worlds=1, seeds=1, workers=1, dataset=HELD_OUT)
    with pytest.raises(UsageError) as err:
        run_evaluation(cfg, method_entries((), [trained_on_held_out]), tmp_path / "eval", progress=False)
    messages["evaluate"] = str(err.value)
    spec = Deployment(area=(0.0, 0.0, 7.0, 7.0), spacing=0.5, measurements=1)
    with pytest.raises(UsageError) as err:
        deployment_runner(spec, None, MethodOptions(checkpoint=trained_on_held_out)).check_world(world)
    messages["deploy"] = str(err.value)

    assert len(set(messages.values())) == 1, messages
    message = messages["simulate"]
    assert "\n" not in message
    assert message.startswith(f"window {world.info['window_id']} comes from {HELD_OUT}, which the policy was")
    assert not (tmp_path / "eval" / "episodes.jsonl").exists(), "refused before any episode ran"
    MethodRunner.resolve(SHIPPED).check_world(world)  # the shipped policy's own split holds it out


def test_an_override_against_the_trained_settings_is_refused_and_the_move_budget_is_not():
    budget = read_settings(shipped_policy(SHIPPED)).episode["rollout_budget"]
    with pytest.raises(UsageError, match=f"trained with rollout_budget={budget}, but this run uses"):
        MethodRunner.resolve(SHIPPED, None, {"rollout_budget": budget + 1})
    assert (
        MethodRunner.resolve(SHIPPED, None, {"steps": 7, "rollout_budget": budget}).episode_config().steps
        == 7
    )
    plain = MethodRunner.resolve("greedy", None, {"rollout_budget": budget + 1, "zscore": None})
    assert plain.checkpoint is None and plain.episode_config("pi").rollout_budget == budget + 1


def test_the_method_comes_from_the_checkpoint_the_caller_default_or_is_asked_for():
    checkpoint = shipped_policy(SHIPPED)
    assert MethodRunner.resolve(None, checkpoint).method == SHIPPED
    spec = Deployment(area=(0.0, 0.0, 7.0, 7.0), spacing=0.5)
    assert deployment_runner(spec, None).method == REFERENCE_METHOD
    with pytest.raises(UsageError, match=r"^give --method \(or a --checkpoint"):
        MethodRunner.resolve(None)
    with pytest.raises(UsageError, match=f"was trained as '{SHIPPED}', not 'greedy'"):
        MethodRunner.resolve("greedy", checkpoint)
    with pytest.raises(UsageError, match="--params-file applies to searched-pomcp, not 'greedy'"):
        MethodRunner.resolve("greedy", params_file="x.json")


def test_fixed_parameters_come_from_the_registry():
    takers = [n for n in METHODS.names() if METHODS.get(n).params is not None]
    assert takers == [REFERENCE_METHOD, "tuned-pomcp"]
    edited = parse_params("gamma=0.5", "tuned-pomcp")
    assert edited == replace(fixed_params("tuned-pomcp"), gamma=0.5)
    with pytest.raises(UsageError, match="^--params applies to naive-pomcp and tuned-pomcp, not 'greedy'$"):
        parse_params("gamma=0.5", "greedy")
