"""Table I: known means and CIs give known cells; the paper's aggregates on episodes whose paired
differences are constant (so every bootstrap resample, and the CI, equals the point); untrained methods
keep their rows; the CSV, JSON and LaTeX files; the parameter values in force at each move behind the
per-method parameter figure."""

from __future__ import annotations

import csv
import json
import math

import pytest

from rlpomcp.evaluation import table
from rlpomcp.evaluation.figures import all_figures, parameter_bands, parameters_in_force
from rlpomcp.evaluation.stats import Interval, MethodSummary, PairedSummary
from rlpomcp.records import EvalEpisode

NAN = float("nan")


def _summary(method: str, objective: str, reward: Interval) -> MethodSummary:
    return MethodSummary("ocean-ctd", objective, method, 10, 5, reward, 0.1, 0.5, 100.0, 0.0, 2)


def _pair(method: str, objective: str, change: Interval) -> PairedSummary:
    return PairedSummary(
        "ocean-ctd", objective, method, "naive-pomcp", 10, Interval(1, 0, 2), 0.5, 0.6, change, 5, 2
    )


def _row(method: str, world: int, reward: float, objective: str = "ei", **extra) -> EvalEpisode:
    fields = dict(
        method=method, env="ocean-ctd", world_index=world, world=f"w{world}", objective=objective,
        seed=world, steps=1, cumulative_reward=reward, rewards=[reward], rmse=0.1, max_found=0.5,
        world_max=1.0, generator_calls=10, rollouts_used=0, rollout_budget=0, plans=1, plan_wall_s=0.0,
        rollouts=[], gamma=[], ttest_p=[], max_depth=[], plan_steps=[], poses=[1], start_pose=0,
        deployment=f"d{world}",
    )  # fmt: skip
    return EvalEpisode(**(fields | extra))


#: Reward of each method on world w is w + offset: every paired difference is the same on every world.
OFFSETS = {
    "random": -5.0,
    "naive-pomcp": 0.0,
    "tuned-pomcp": 0.5,
    "gnn-rl": -1.0,
    "lstm-rl": -1.0,
    "gnn-rl-pomcp": 1.0,
    "lstm-rl-pomcp": 3.0,
}


def _constant_rows(methods) -> list[EvalEpisode]:
    return [_row(m, w, w + OFFSETS[m], o) for o in ("ei", "pi") for w in range(5) for m in methods]


def test_known_means_and_changes_give_known_cells():
    summary = [
        _summary("naive-pomcp", "ei", Interval(2.0, 1.0, 3.0)),
        _summary("gnn-rl-pomcp", "ei", Interval(1.5, 1.0, 2.0)),
        _summary("random", "ei", Interval(-1.0, -2.0, 0.0)),
        _summary("gnn-rl-pomcp", "pi", Interval(7.0, NAN, NAN)),
    ]
    pairs = [
        _pair("gnn-rl-pomcp", "ei", Interval(12.5, 2.0, 20.0)),
        _pair("gnn-rl-pomcp", "pi", Interval(-3.25, NAN, NAN)),
        _pair("random", "ei", Interval(-100.0, -110.0, -90.0)),
    ]
    t = table.build_table(
        [], summary=summary, pairs=pairs, policies={"gnn-rl-pomcp": "shipped (gnn-rl-pomcp)"}
    )
    assert t.columns == [("ocean-ctd", "ei"), ("ocean-ctd", "pi")]
    assert [r.method for r in t.rows] == ["naive-pomcp", "random", "gnn-rl-pomcp"]  # the paper's order
    lines = table.table_markdown(t).splitlines()
    assert lines[0] == "| group | method | learned input | policy | ocean-ctd<br>ei | ocean-ctd<br>pi |"
    assert lines[2] == "| classical | naive-pomcp |  |  | 2 [1, 3]<br>(baseline) |  |"
    assert lines[3] == "| no planner | random |  |  | -1 [-2, 0]<br>(zero of the scale) |  |"
    assert lines[4] == (
        "| proposed | gnn-rl-pomcp | k-NN graph | shipped (gnn-rl-pomcp) "
        "| 1.5 [1, 2]<br>+12.5 [+2.0, +20.0] % | 7 [n/a]<br>-3.2 [n/a] % |"
    )


def test_the_paper_aggregates_average_each_side_per_episode_and_name_its_methods():
    rows = _constant_rows(OFFSETS)
    aggs = {a.name: a for a in table.build_table(rows).aggregates}
    # best - random = 3 - (-5) = 8 on every episode
    e2e = aggs["learned parameter selection vs end-to-end RL"]
    assert e2e.members == ("gnn-rl-pomcp", "lstm-rl-pomcp") and e2e.baselines == ("gnn-rl", "lstm-rl")
    assert e2e.headline.change_pct == pytest.approx(100 * ((1 + 3) / 2 - (-1)) / 8)  # 37.5
    assert e2e.headline.ci.low == pytest.approx(37.5) and e2e.headline.ci.high == pytest.approx(37.5)
    assert (e2e.headline.cells, e2e.headline.units, e2e.headline.deployments) == (2, 5, 5)
    assert aggs["learned parameter selection vs naive POMCP"].headline.change_pct == pytest.approx(25.0)
    tuned = aggs["empirically tuned vs naive POMCP"]
    assert tuned.headline.change_pct == pytest.approx(6.25) and tuned.paper_pct == 0.3
    assert all(a.missing == () for a in aggs.values())
    text = table.table_markdown(table.build_table(rows))
    assert (
        "| learned parameter selection vs end-to-end RL | gnn-rl-pomcp, lstm-rl-pomcp | gnn-rl, lstm-rl "
        in text
    )
    assert "| 2 | 5 | 5 | +37.50 [+37.50, +37.50] | ±0.00 | +9.53 |" in text


def test_an_untrained_method_keeps_its_row_and_is_named_where_an_aggregate_misses_it():
    rows = _constant_rows([m for m in OFFSETS if m not in ("lstm-rl-pomcp", "lstm-rl")])
    t = table.build_table(rows, untrained=["lstm-rl-pomcp", "lstm-rl"])
    order = [(r.method, r.status) for r in t.rows]
    assert order == [
        ("naive-pomcp", "evaluated"), ("tuned-pomcp", "evaluated"), ("random", "evaluated"),
        ("gnn-rl", "evaluated"), ("lstm-rl", "not trained"), ("gnn-rl-pomcp", "evaluated"),
        ("lstm-rl-pomcp", "not trained"),
    ]  # fmt: skip
    lines = table.table_markdown(t).splitlines()
    assert "| proposed | lstm-rl-pomcp | previous sample | not trained | not trained | not trained |" in lines
    e2e = t.aggregates[0]
    assert e2e.members == ("gnn-rl-pomcp",) and e2e.missing == ("lstm-rl-pomcp", "lstm-rl")
    # best - random = 1 - (-5) = 6; gnn-rl-pomcp - gnn-rl = 2
    assert e2e.headline.change_pct == pytest.approx(100 * 2 / 6)
    assert (
        "vs end-to-end RL (not trained or not evaluated: lstm-rl-pomcp, lstm-rl) | gnn-rl-pomcp | gnn-rl |"
        in ("\n".join(lines))
    )


def test_an_aggregate_without_one_side_is_not_measured_and_says_so():
    rows = _constant_rows(["random", "naive-pomcp", "gnn-rl-pomcp"])
    aggs = {a.name: a for a in table.build_table(rows).aggregates}
    e2e = aggs["learned parameter selection vs end-to-end RL"]
    assert (
        e2e.headline is None and e2e.baselines == () and e2e.missing == ("lstm-rl-pomcp", "gnn-rl", "lstm-rl")
    )
    assert aggs["empirically tuned vs naive POMCP"].headline is None
    assert "| not measured | n/a | +9.53 |" in table.table_markdown(table.build_table(rows))


def test_the_table_files_hold_every_cell_and_the_aggregates(tmp_path):
    rows = _constant_rows([m for m in OFFSETS if m != "lstm-rl-pomcp"])
    t = table.build_table(rows, untrained=["lstm-rl-pomcp"], note="shipped policies")
    written = table.write_table(t, tmp_path)
    assert [p.name for p in written] == ["table1.csv", "table1.json", "table1.tex"]
    with (tmp_path / "table1.csv").open() as f:
        lines = list(csv.DictReader(f))
    assert len(lines) == len(t.rows) * 2  # every method x (ocean-ctd ei, ocean-ctd pi)
    naive = [x for x in lines if x["method"] == "naive-pomcp" and x["objective"] == "ei"][0]
    assert float(naive["reward"]) == pytest.approx(2.0) and naive["change_pct"] == ""
    gnn = [x for x in lines if x["method"] == "gnn-rl-pomcp" and x["objective"] == "pi"][0]
    assert float(gnn["change_pct"]) == pytest.approx(100 * 1 / 6)  # best - random = 1 - (-5)
    untrained = [x for x in lines if x["method"] == "lstm-rl-pomcp"]
    assert {x["status"] for x in untrained} == {"not trained"} and {x["reward"] for x in untrained} == {""}
    assert {x["learned_input"] for x in untrained} == {"previous sample"}
    doc = json.loads((tmp_path / "table1.json").read_text())
    assert doc["policies"] == "shipped policies" and doc["baseline"] == "naive-pomcp"
    assert [a["paper_pct"] for a in doc["aggregates"]] == [9.53, 3.82, 0.3]
    assert doc["aggregates"][2]["change_pct"] == pytest.approx(100 * 0.5 / 6)
    tex = (tmp_path / "table1.tex").read_text()
    assert tex.startswith("\\begin{tabular}{ll|cc}") and tex.rstrip().endswith("\\end{tabular}")
    assert "proposed & lstm-rl-pomcp & not trained & not trained \\\\" in tex
    assert "classical & naive-pomcp & \\shortstack{2 [" in tex and " \\\\ (baseline)}" in tex


def test_a_parameter_is_in_force_from_its_plan_until_the_next():
    r = _row("gnn-rl-pomcp", 0, 1.0, steps=8, plan_steps=[0, 3, 5], rollouts=[10.0, 20.0, 30.0])
    assert parameters_in_force(r, "rollouts").tolist() == [10, 10, 10, 20, 20, 30, 30, 30]
    late = _row("gnn-rl-pomcp", 1, 1.0, steps=4, plan_steps=[2], rollouts=[50.0])
    got = parameters_in_force(late, "rollouts")
    assert math.isnan(got[0]) and math.isnan(got[1]) and got[2:].tolist() == [50, 50]
    moves, q = parameter_bands([r, late], "rollouts")
    assert moves.tolist() == list(range(8))
    assert q[0].tolist() == [10, 10, 10]  # only the first episode had planned by move 0
    assert q[2].tolist() == [20, 30, 40]  # 10 and 50: quartiles 20, 30, 40
    assert q[5].tolist() == [30, 30, 30]  # the shorter episode ended at move 4


def test_every_rl_pomcp_method_gets_its_own_parameter_figure(tmp_path):
    rows = []
    for method, rollouts in (("gnn-rl-pomcp", [40.0, 60.0]), ("metadata-rl-pomcp", [100.0, 20.0])):
        for w in range(3):
            rows.append(
                _row(method, w, 1.0, steps=4, plan_steps=[0, 2], rollouts=rollouts, gamma=[0.5, 0.9],
                     ttest_p=[0.05, 0.1], max_depth=[5.0, 9.0])
            )  # fmt: skip
    rows += [_row("gnn-rl", w, 0.5) for w in range(3)]  # end-to-end: no parameters, no figure
    learned = ["gnn-rl-pomcp", "metadata-rl-pomcp", "gnn-rl"]
    from rlpomcp.evaluation.stats import summarise_methods

    paths = all_figures(rows, summarise_methods(rows), learned, learned, tmp_path)
    names = sorted(p.name for p in paths if p.name.startswith("parameters"))
    assert names == ["parameters.png", "parameters_gnn-rl-pomcp.png", "parameters_metadata-rl-pomcp.png"]
    assert all((tmp_path / n).stat().st_size > 0 for n in names)
