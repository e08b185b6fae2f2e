"""``rlpomcp report ablations`` with no trained trial: it evaluates the shipped policies without training,
says so in one printed line and in the report's header, and writes Table I with the shipped GNN RL-POMCP
row filled and the methods without a policy ``not trained`` (the smallest size: one world, one objective,
four moves)."""

from __future__ import annotations

import csv
import json

from rlpomcp.cli import main
from rlpomcp.rl.policies import shipped_methods


def test_report_without_trained_trials_writes_table_one_from_the_shipped_policies(tmp_path, capsys):
    assert {"gnn-rl-pomcp", "gnn-rl"} <= set(shipped_methods())
    args = ["report", "ablations", "--root", str(tmp_path), "--size", "quick", "--environments", "ocean-ctd"]
    args += [
        "--worlds",
        "1",
        "--objectives",
        "ei",
        "--steps",
        "4",
        "--workers",
        "1",
        "--quiet",
        "--no-mlflow",
    ]
    assert main(args) == 0
    said = [line for line in capsys.readouterr().err.splitlines() if "no trained trial" in line]
    assert len(said) == 1 and "shipped policies of gnn-rl-pomcp, gnn-rl" in said[0], said
    assert "not trained: lstm-rl-pomcp, metadata-rl-pomcp, fixed-length-rl-pomcp, lstm-rl" in said[0]
    out = tmp_path / "runs" / "ablations" / "report-quick"
    assert not list((tmp_path / "runs" / "ablations").glob("*/checkpoint_*")), "nothing is trained"
    text = (out / "report.md").read_text()
    header = text.split("## Headline aggregates")[0]
    assert "**Policies:** experiment ablations has no trained trial" in header
    assert "(rlpomcp/assets/policies/) are evaluated, without training" in header
    section = text.split("## Table I")[1].split("\n## ")[0].split("| aggregate |")[0]
    rows = {line.split(" | ")[1]: line for line in section.splitlines() if line.startswith("| ")}
    assert "shipped (gnn-rl-pomcp)" in rows["gnn-rl-pomcp"] and "<br>" in rows["gnn-rl-pomcp"]
    for method in ("lstm-rl-pomcp", "metadata-rl-pomcp", "fixed-length-rl-pomcp", "lstm-rl"):
        assert rows[method].endswith("| not trained | not trained |"), rows[method]
    assert "(baseline)" in rows["naive-pomcp"]
    with (out / "table1.csv").open() as f:
        cells = {r["method"]: r for r in csv.DictReader(f)}
    assert cells["gnn-rl-pomcp"]["status"] == "evaluated" and float(cells["gnn-rl-pomcp"]["reward"]) != 0
    assert cells["gnn-rl-pomcp"]["change_pct"] != "" and cells["lstm-rl-pomcp"]["status"] == "not trained"
    doc = json.loads((out / "table1.json").read_text())
    assert doc["policies"].startswith("experiment ablations has no trained trial")
    assert [a["paper_pct"] for a in doc["aggregates"]] == [9.53, 3.82, 0.3]
    assert (out / "parameters_gnn-rl-pomcp.png").is_file() and "parameters_gnn-rl-pomcp.png" in text


def test_report_with_a_trained_trial_evaluates_it_and_lists_the_other_methods_as_not_trained(
    tmp_path, capsys
):
    import shutil

    from rlpomcp.evaluation.cli import report_policies
    from rlpomcp.rl.policies import shipped_policy

    trial = tmp_path / "runs" / "ablations" / "gnn-rl-pomcp-seed0"
    for name in ("checkpoint_000001", "checkpoint_000002"):
        shutil.copytree(shipped_policy("gnn-rl-pomcp"), trial / name)
    got = report_policies("ablations", tmp_path)
    assert got.checkpoints == [trial / "checkpoint_000002"]  # the newest: no validation point recorded
    assert got.untrained == [
        "lstm-rl-pomcp",
        "metadata-rl-pomcp",
        "fixed-length-rl-pomcp",
        "gnn-rl",
        "lstm-rl",
    ]
    assert got.source.startswith("trained trials of experiment ablations (1 trial(s) in ")
    assert capsys.readouterr().err == "", "nothing to say: the trained trials are what the report evaluates"


def test_report_with_neither_a_trained_trial_nor_a_shipped_policy_is_one_line(tmp_path, capsys):
    config = tmp_path / "lstm-only.yaml"
    config.write_text(
        "name: lstm-only\nmethods: [lstm-rl-pomcp]\nseeds: [0]\n"
        "scale: {num_env_runners: 0, train_batch_size: 20, minibatch_size: 10, rollout_fragment_length: 20}\n"
    )
    assert main(["report", str(config), "--root", str(tmp_path), "--no-mlflow", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds no trained trial and none of lstm-rl-pomcp has a shipped policy" in err[0]
    assert "run `rlpomcp experiment lstm-only` first" in err[0]
    assert not (tmp_path / "runs" / "lstm-only").exists()
