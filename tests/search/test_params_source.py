"""``searched-pomcp@SOURCE`` and ``simulate --params-file``: another search's parameters, side by side."""

from __future__ import annotations

import json

import pytest
from mlflow.tracking import MlflowClient

from rlpomcp.cli import main
from rlpomcp.errors import DataError, UsageError
from rlpomcp.evaluation.pipeline import evaluate
from rlpomcp.evaluation.protocol import EvalConfig, method_entries
from rlpomcp.ipp import EpisodeConfig, run_episode
from rlpomcp.methods import MethodOptions, check_method, make_policy, split_method
from rlpomcp.planner.params import PlannerParams
from rlpomcp.scenarios import make_world
from rlpomcp.search.method import SearchedParameters
from rlpomcp.search.paramfile import file_name, load_for_objective, write_params

OWN = PlannerParams(rollouts=13, gamma=0.6, ttest_p=0.3, max_depth=4)
PI = PlannerParams(rollouts=21, gamma=0.9, ttest_p=0.02, max_depth=5)


@pytest.fixture
def params_file(tmp_path):
    return write_params(tmp_path / "light-field.all.json", OWN, {"budget": 1})


def test_a_method_name_splits_into_method_and_source():
    assert split_method("searched-pomcp") == ("searched-pomcp", None)
    assert split_method("searched-pomcp@a/b.json") == ("searched-pomcp", "a/b.json")
    assert split_method("searched-pomcp@bay-camera:srtm") == ("searched-pomcp", "bay-camera:srtm")


def test_a_file_source_gives_its_parameters_for_every_objective(params_file):
    world = make_world("light-field", 0, "train")
    policy = make_policy(f"searched-pomcp@{params_file}")
    assert policy.name == f"searched-pomcp@{params_file}"
    for objective in ("entropy", "ei", "pi"):
        config = EpisodeConfig(steps=2, objective=objective, rollout_budget=60)
        trace = run_episode(world, policy, config, 0)
        assert trace.params and all(p == OWN.as_dict() for p in trace.params)


def test_a_scenario_source_reads_that_scenarios_files_objective_first(tmp_path):
    write_params(tmp_path / file_name("bay-camera:srtm", "all"), OWN, {"budget": 1})
    write_params(tmp_path / file_name("bay-camera:srtm", "pi"), PI, {"budget": 1})
    chooser = SearchedParameters.from_source("bay-camera:srtm", directory=tmp_path)
    assert chooser.scenario == "bay-camera:srtm" and chooser.file is None
    assert load_for_objective("pi", tmp_path, "bay-camera:srtm")[0] == PI
    assert load_for_objective("ei", tmp_path, "bay-camera:srtm")[0] == OWN


def test_params_override_every_source(params_file):
    world = make_world("light-field", 0, "train")
    policy = make_policy(f"searched-pomcp@{params_file}", MethodOptions(params=PI))
    trace = run_episode(world, policy, EpisodeConfig(steps=2, rollout_budget=60), 0)
    assert trace.params and all(p == PI.as_dict() for p in trace.params)


def test_simulate_params_file_runs_searched_pomcp_with_the_file(capsys, params_file):
    argv = ["simulate", "--scenario", "light-field", "--method", "searched-pomcp", "--objective", "pi"]
    argv += ["--steps", "2", "--rollout-budget", "60", "--json", "--params-file", str(params_file)]
    assert main(argv) == 0
    trace = json.loads(capsys.readouterr().out)
    assert trace["method"] == f"searched-pomcp@{params_file}"
    assert trace["params"] and all(p == OWN.as_dict() for p in trace["params"])


@pytest.mark.parametrize(
    ("method", "extra", "message"),
    [
        ("searched-pomcp@{tmp}/missing.json", [], "does not exist"),
        ("searched-pomcp@{tmp}/bad.json", [], "not a searched-parameters file"),
        ("searched-pomcp@{tmp}/broken.json", [], "not readable JSON"),
        ("searched-pomcp", ["--params-file", "{tmp}/missing.json"], "does not exist"),
        ("searched-pomcp@nowhere", [], "known scenarios: ocean-ctd"),
        ("searched-pomcp@light-field", [], "run `rlpomcp search-params --scenario light-field"),
        ("searched-pomcp@", [], "give a parameters file or a scenario"),
        ("naive-pomcp@{tmp}/bad.json", [], "@SOURCE is taken only by searched-pomcp"),
        ("naive-pomcp", ["--params-file", "{tmp}/bad.json"], "--params-file applies to searched-pomcp"),
    ],
)
def test_a_bad_parameters_source_exits_2_with_one_line(capsys, tmp_path, monkeypatch, method, extra, message):
    (tmp_path / "bad.json").write_text('{"params": {"rollouts": 10}}')
    (tmp_path / "broken.json").write_text("{not json")
    empty = tmp_path / "shipped"
    empty.mkdir()
    monkeypatch.setattr("rlpomcp.search.method.SHIPPED_DIR", empty)
    argv = ["simulate", "--scenario", "light-field", "--method", method.format(tmp=tmp_path), "--steps", "2"]
    assert main(argv + [x.format(tmp=tmp_path) for x in extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("rlpomcp: error:") and message in err


def test_the_protocol_checks_a_source_before_running(tmp_path):
    with pytest.raises(DataError, match="evaluation.methods: searched-parameters file .* does not exist"):
        EvalConfig(methods=("naive-pomcp", f"searched-pomcp@{tmp_path}/missing.json"))
    with pytest.raises(UsageError, match="evaluation.methods: .*@SOURCE is taken only by"):
        EvalConfig(methods=("greedy@x",))
    assert check_method("searched-pomcp") == "searched-pomcp"


def test_an_evaluation_runs_two_searched_parameter_sets_paired_and_logs_them(tmp_path, params_file):
    cfg = EvalConfig(
        environments=("light-field",),
        objectives=("pi",),
        methods=("naive-pomcp", "searched-pomcp", f"searched-pomcp@{params_file}"),
        steps=2,
        workers=1,
    )
    entries = method_entries(cfg.methods, [])
    labels = [e.label for e in entries]
    assert labels == ["naive-pomcp", "searched-pomcp", "searched-pomcp@light-field.all.json"]
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    result = evaluate(cfg, entries, tmp_path / "eval", title="t", tracking_uri=uri, progress=False)
    own = [r for r in result.rows if r.method == labels[2]]
    ocean = [r for r in result.rows if r.method == "searched-pomcp"]
    assert own and len(own) == len(ocean)
    assert all(r.rollouts == [OWN.rollouts] * len(r.rollouts) for r in own)
    assert {(r.world_index, r.seed) for r in own} == {(r.world_index, r.seed) for r in ocean}
    pairs = {(p.method, p.baseline) for p in result.pairs}
    assert (labels[2], "searched-pomcp") in pairs and (labels[2], "naive-pomcp") in pairs
    assert labels[2] in (tmp_path / "eval" / "report.md").read_text()
    run = MlflowClient(tracking_uri=uri).get_run(result.mlflow_run)
    assert run.info.status == "FINISHED"
    assert "eval/light-field/pi/searched-pomcp_light-field.all.json/mean_reward" in run.data.metrics


def test_two_files_with_one_name_are_refused(tmp_path):
    a = write_params(tmp_path / "a" / "x.all.json", OWN, {})
    b = write_params(tmp_path / "b" / "x.all.json", PI, {})
    with pytest.raises(UsageError, match="would be labelled"):
        method_entries((f"searched-pomcp@{a}", f"searched-pomcp@{b}"), [])
