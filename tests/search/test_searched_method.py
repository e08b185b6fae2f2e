"""``searched-pomcp`` reads the parameters file of the episode's objective, else the pooled one."""

from __future__ import annotations

import pytest

from rlpomcp.errors import DataError
from rlpomcp.ipp import EpisodeConfig, run_episode
from rlpomcp.methods import METHODS
from rlpomcp.planner.params import PlannerParams
from rlpomcp.planner.policies import PlannerPolicy
from rlpomcp.planner.pomcp import POMCPPlanner
from rlpomcp.scenarios import make_world
from rlpomcp.search.method import SearchedParameters
from rlpomcp.search.paramfile import SHIPPED_DIR, file_name, load_for_objective, read_params, write_params
from rlpomcp.simulate import simulate

POOLED = PlannerParams(rollouts=12, gamma=0.5, ttest_p=0.2, max_depth=3)
EI = PlannerParams(rollouts=17, gamma=0.95, ttest_p=0.01, max_depth=4)


def test_searched_pomcp_is_a_registered_method():
    assert "searched-pomcp" in METHODS.names()


def test_searched_pomcp_runs_via_simulate_with_the_shipped_parameters():
    trace, _ = simulate("light-field", "searched-pomcp", "pi", steps=3, seed=1, rollout_budget=100)
    shipped, path = load_for_objective("pi")
    assert path.parent == SHIPPED_DIR
    assert trace.method == "searched-pomcp" and trace.steps == 3
    assert trace.params and all(p == shipped.as_dict() for p in trace.params)


def test_the_objectives_own_file_wins_over_the_pooled_one(tmp_path):
    write_params(tmp_path / file_name("ocean-ctd", "all"), POOLED, {"budget": 1})
    write_params(tmp_path / file_name("ocean-ctd", "ei"), EI, {"budget": 1})
    world = make_world("light-field", 0, "train")
    for objective, expected in (("ei", EI), ("pi", POOLED), ("entropy", POOLED)):
        chooser = SearchedParameters(directory=tmp_path)
        policy = PlannerPolicy(POMCPPlanner(), chooser, "searched-pomcp")
        trace = run_episode(world, policy, EpisodeConfig(steps=2, objective=objective, rollout_budget=50), 0)
        assert all(p == expected.as_dict() for p in trace.params)
        assert chooser.source is not None and chooser.source.parent == tmp_path


def test_a_missing_parameters_file_says_how_to_make_one(tmp_path):
    with pytest.raises(DataError, match="rlpomcp search-params --scenario ocean-ctd"):
        load_for_objective("ei", tmp_path)


def test_a_file_of_another_format_is_refused(tmp_path):
    path = tmp_path / "x.json"
    path.write_text('{"params": {"rollouts": 10}}')
    with pytest.raises(DataError, match="not a searched-parameters file"):
        read_params(path)
