"""``rlpomcp report ablations`` with no trained trial: it evaluates the shipped policies without training,
says so in one printed line and in the report's header, and writes Table I with every shipped method's row
filled and a method without a policy ``not trained`` (the smallest size: one world, one objective, four
moves)."""

from __future__ import annotations

import csv
import json
import math

from rlpomcp.cli import main
from rlpomcp.rl.policies import shipped_methods

#: The six trainable methods of Table I, in ablations.yaml's order.
TABLE_METHODS = (
    "gnn-rl-pomcp",
    "lstm-rl-pomcp",
    "metadata-rl-pomcp",
    "fixed-length-rl-pomcp",
    "gnn-rl",
    "lstm-rl",
)

#: The smallest report: one held-out Ocean-CTD window, one objective, four moves (entropy: its change %
#: has a nonzero scale even then, where four moves may earn no expected improvement at all).
TINY = [
    "--size",
    "quick",
    "--environments",
    "ocean-ctd",
    "--worlds",
    "1",
    "--objectives",
    "entropy",
    "--steps",
    "4",
]
TINY += ["--workers", "1", "--quiet", "--no-mlflow"]


def _table_rows(text: str) -> dict[str, str]:
    section = text.split("## Table I")[1].split("\n## ")[0].split("| aggregate |")[0]
    return {line.split(" | ")[1]: line for line in section.splitlines() if line.startswith("| ")}


def test_report_without_trained_trials_writes_table_one_from_the_shipped_policies(tmp_path, capsys):
    assert set(TABLE_METHODS) <= set(shipped_methods()), "every Table I method ships a policy"
    assert main(["report", "ablations", "--root", str(tmp_path), *TINY]) == 0
    said = [line for line in capsys.readouterr().err.splitlines() if "no trained trial" in line]
    assert len(said) == 1 and f"shipped policies of {', '.join(TABLE_METHODS)}" in said[0], said
    assert said[0].endswith("not trained: none"), said
    out = tmp_path / "runs" / "ablations" / "report-quick"
    assert not list((tmp_path / "runs" / "ablations").glob("*/checkpoint_*")), "nothing is trained"
    text = (out / "report.md").read_text()
    header = text.split("## Headline aggregates")[0]
    assert "**Policies:** experiment ablations has no trained trial" in header
    assert "(rlpomcp/assets/policies/) are evaluated, without training" in header
    rows = _table_rows(text)
    for method in TABLE_METHODS:
        assert f"shipped ({method})" in rows[method] and "<br>" in rows[method], rows[method]
        assert "not trained" not in rows[method], rows[method]
    assert "(baseline)" in rows["naive-pomcp"]
    with (out / "table1.csv").open() as f:
        cells = {r["method"]: r for r in csv.DictReader(f)}
    for method in TABLE_METHODS:
        assert cells[method]["status"] == "evaluated" and math.isfinite(float(cells[method]["reward"])), (
            cells[method]
        )
        assert cells[method]["change_pct"] != "", cells[method]
    doc = json.loads((out / "table1.json").read_text())
    assert doc["policies"].startswith("experiment ablations has no trained trial")
    assert [a["paper_pct"] for a in doc["aggregates"]] == [9.53, 3.82, 0.3]
    for method in ("gnn-rl-pomcp", "lstm-rl-pomcp", "metadata-rl-pomcp", "fixed-length-rl-pomcp"):
        assert (out / f"parameters_{method}.png").is_file() and f"parameters_{method}.png" in text


def test_a_method_without_a_shipped_policy_keeps_a_not_trained_row(tmp_path, capsys, monkeypatch):
    import shutil

    from rlpomcp.rl import policies

    only = tmp_path / "shipped"
    shutil.copytree(policies.SHIPPED_DIR / "gnn-rl-pomcp", only / "gnn-rl-pomcp")
    monkeypatch.setattr(policies, "SHIPPED_DIR", only)
    assert main(["report", "ablations", "--root", str(tmp_path), *TINY]) == 0
    said = [line for line in capsys.readouterr().err.splitlines() if "no trained trial" in line]
    assert len(said) == 1 and "shipped policies of gnn-rl-pomcp (" in said[0], said
    assert said[0].endswith(f"not trained: {', '.join(TABLE_METHODS[1:])}"), said
    text = (tmp_path / "runs" / "ablations" / "report-quick" / "report.md").read_text()
    rows = _table_rows(text)
    assert "shipped (gnn-rl-pomcp)" in rows["gnn-rl-pomcp"]
    for method in TABLE_METHODS[1:]:
        assert rows[method].endswith("| not trained | not trained |"), rows[method]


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


def test_report_with_neither_a_trained_trial_nor_a_shipped_policy_is_one_line(tmp_path, capsys, monkeypatch):
    from rlpomcp.rl import policies

    monkeypatch.setattr(policies, "SHIPPED_DIR", tmp_path / "nothing-ships")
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
