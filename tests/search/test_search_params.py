"""``rlpomcp search-params``: a real 3-trial Tune search on a tiny world, logged to a real MLflow store."""

from __future__ import annotations

import io
from pathlib import Path

import pytest

from rlpomcp.cli import main
from rlpomcp.planner.params import PARAM_RANGES
from rlpomcp.search.episodes import EpisodeSet, gain_over_greedy
from rlpomcp.search.paramfile import read_params

#: A tiny world: 2 Light-Field rooms, 1 seed, 4 moves, 60 rollouts, all three objectives.
TINY = {"windows": 2, "seeds": 1, "steps": 4, "rollout_budget": 60}


@pytest.fixture(scope="module")
def search(ray_session, tmp_path_factory):
    """A 3-trial Optuna search pooled over objectives, in a temporary root with its own SQLite store."""
    from rlpomcp.search.tune_search import SearchSpec, run_search

    root: Path = tmp_path_factory.mktemp("search")
    uri = f"sqlite:///{root / 'mlflow.db'}"
    episodes = EpisodeSet.build(
        "light-field", "all", TINY["windows"], TINY["seeds"], steps=4, rollout_budget=60
    )
    stream = io.StringIO()
    result = run_search(
        SearchSpec(episodes, "optuna", 3, 0), root / "out", root, tracking_uri=uri, stream=stream
    )
    return result, episodes, stream.getvalue()


def test_search_writes_the_best_trials_parameters_with_its_record(search):
    result, episodes, _ = search
    assert result.path.name == "light-field.all.json"
    params, record = read_params(result.path)
    assert params == result.params
    assert record["trials"] == 3 and record["algorithm"] == "optuna" and record["budget"] == 3
    assert record["best_score"] == max(t["score"] for t in result.trials)
    assert record["episodes"]["worlds"] == ["light-field/two-lights/s0", "light-field/two-lights/s1"]
    assert record["commit"] and record["wall_s"] > 0
    for name, (lo, hi) in PARAM_RANGES.items():
        assert lo <= getattr(params, name) <= hi


def test_every_trial_is_scored_on_the_same_episodes(search):
    result, episodes, _ = search
    assert len(result.trials) == 3
    assert {t["episodes"] for t in result.trials} == {episodes.digest()}
    assert len({tuple(sorted(t["config"].items())) for t in result.trials}) == 3


def test_search_logs_one_parent_run_with_three_nested_trial_runs(search):
    from mlflow.tracking import MlflowClient

    result, _, _ = search
    client = MlflowClient(tracking_uri=result.tracking_uri)
    parent = client.get_run(result.parent_run_id)
    assert parent.info.status == "FINISHED"
    assert parent.data.params["best_rollouts"] == str(result.params.rollouts)
    assert parent.data.metrics["best_score"] == pytest.approx(result.score)
    runs = client.search_runs([parent.info.experiment_id])
    children = [r for r in runs if r.data.tags.get("mlflow.parentRunId") == result.parent_run_id]
    assert len(children) == 3
    assert all("score" in r.data.metrics and "rollouts" in r.data.params for r in children)
    artifacts = [a.path for a in client.list_artifacts(result.parent_run_id, "params")]
    assert artifacts == ["params/light-field.all.json"]


def test_search_prints_one_line_per_trial(search):
    _, _, text = search
    assert sum(line.startswith("[") and "score=" in line for line in text.splitlines()) == 3


def test_gain_over_greedy_ignores_an_additive_constant_and_the_scale():
    r, g, u = [3.0, 1.0, 2.5], [2.0, 1.5, 2.0], [1.0, 0.5, 1.0]
    base = gain_over_greedy(r, g, u)
    assert gain_over_greedy(
        [x - 700 for x in r], [x - 700 for x in g], [x - 700 for x in u]
    ) == pytest.approx(base)
    assert gain_over_greedy(
        [x * 1e-3 for x in r], [x * 1e-3 for x in g], [x * 1e-3 for x in u]
    ) == pytest.approx(base)
    assert gain_over_greedy(g, g, u) == 0.0
    assert gain_over_greedy(u, g, u) == pytest.approx(-1.0)


def test_grid_has_the_largest_full_grid_within_the_budget_inside_the_ranges():
    from rlpomcp.search.tune_search import grid_levels, grid_values

    assert [grid_levels(b) for b in (1, 15, 16, 80, 81)] == [1, 1, 2, 2, 3]
    for name, (lo, hi) in PARAM_RANGES.items():
        values = grid_values(name, 3)
        assert values == sorted(values) and lo <= values[0] and values[-1] <= hi


@pytest.mark.parametrize(
    "extra",
    [["--algo", "bayes"], ["--windows", "0"], ["--objective", "variance"], ["--scenario", "nowhere"]],
)
def test_bad_search_arguments_are_one_line_usage_errors(extra, tmp_path, capsys):
    argv = ["search-params", "--scenario", "light-field", "--objective", "ei", "--out", str(tmp_path / "o")]
    argv += ["--root", str(tmp_path)]
    for i in range(0, len(extra), 2):
        if extra[i] in argv:
            argv[argv.index(extra[i]) + 1] = extra[i + 1]
        else:
            argv += extra[i : i + 2]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rlpomcp: error:")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("algorithm,budget,trials", [("grid", 1, 1), ("hyperopt", 2, 2)])
def test_grid_and_hyperopt_searches_run_through_tune(algorithm, budget, trials, ray_session, tmp_path):
    from rlpomcp.search.tune_search import SearchSpec, run_search

    if algorithm == "hyperopt":
        pytest.importorskip("hyperopt", reason="the optional hyperopt package (rlpomcp[hyperopt])")
    episodes = EpisodeSet.build("light-field", "ei", 1, 1, steps=3, rollout_budget=30)
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    spec = SearchSpec(episodes, algorithm, budget, 0)
    result = run_search(spec, tmp_path / "out", tmp_path, tracking_uri=uri, progress=False)
    assert len(result.trials) == trials and result.record["algorithm"] == algorithm
    assert read_params(tmp_path / "out" / "light-field.ei.json")[0] == result.params
