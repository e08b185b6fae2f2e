"""Shipped and user policies: the shipped files are the evaluated ones, and a learned method needs no
``--checkpoint`` when its policy ships."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest

from rlpomcp.errors import UsageError
from rlpomcp.methods import trainable_methods
from rlpomcp.rl import policies
from rlpomcp.rl.policies import (
    MODULE_DIRNAME,
    SHIPPED_DIR,
    checkpoint_for,
    list_policies,
    shipped_methods,
    shipped_policy,
    verify_manifest,
    write_manifest,
)
from rlpomcp.rl.settings import SETTINGS_FILE, read_settings

SHIPPED = "gnn-rl-pomcp"


@pytest.mark.parametrize("method", trainable_methods())
def test_every_trainable_method_ships_with_settings_record_and_report(method):
    assert method in shipped_methods()
    folder = SHIPPED_DIR / method
    assert (folder / MODULE_DIRNAME / SETTINGS_FILE).is_file()
    record = json.loads((folder / "record.json").read_text())
    assert record["method"] == method and record["training"]["updates"] >= 1
    assert record["evaluation"]["paired"], "the record carries the paired evaluation rows"
    assert (folder / "evaluation" / "report.md").is_file()
    assert read_settings(folder / MODULE_DIRNAME).method == method


@pytest.mark.parametrize("method", shipped_methods() or [SHIPPED])
def test_shipped_policy_files_match_their_recorded_sha256(method):
    assert verify_manifest(SHIPPED_DIR / method) == []


@pytest.mark.parametrize("method", shipped_methods() or [SHIPPED])
def test_every_figure_a_shipped_report_links_ships_with_it(method):
    from rlpomcp.evaluation.report import linked_figures

    folder = SHIPPED_DIR / method / "evaluation"
    missing = [f for f in linked_figures(folder / "report.md") if not (folder / f).is_file()]
    assert missing == [], f"{method}'s report links figures that do not ship: {missing}"
    listed = (SHIPPED_DIR / method / "SHA256SUMS").read_text()
    assert all(f"evaluation/{f}" in listed for f in linked_figures(folder / "report.md"))


@pytest.mark.parametrize("method", shipped_methods() or [SHIPPED])
def test_shipped_policy_is_small_enough_for_the_repository(method):
    size = sum(p.stat().st_size for p in (SHIPPED_DIR / method).rglob("*") if p.is_file())
    assert size < 5 * 2**20


def test_manifest_names_changed_missing_and_unlisted_files(tmp_path):
    (tmp_path / "a").write_text("one")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "b").write_text("two")
    write_manifest(tmp_path)
    assert verify_manifest(tmp_path) == []
    (tmp_path / "a").write_text("changed")
    (tmp_path / "sub" / "b").unlink()
    (tmp_path / "c").write_text("new")
    assert verify_manifest(tmp_path) == ["a: sha256 differs", "sub/b: missing", "c: not in SHA256SUMS"]


def test_learned_method_without_checkpoint_runs_the_shipped_policy():
    assert checkpoint_for(SHIPPED, None) == shipped_policy(SHIPPED)


def test_explicit_checkpoint_wins_and_classical_methods_need_none(tmp_path):
    assert checkpoint_for(SHIPPED, tmp_path) == tmp_path
    assert checkpoint_for("naive-pomcp", None) is None
    assert checkpoint_for(None, None) is None


def test_learned_method_with_no_shipped_policy_says_how_to_get_one(monkeypatch, tmp_path):
    monkeypatch.setattr(policies, "SHIPPED_DIR", tmp_path)
    with pytest.raises(UsageError, match="no policy of it ships.*--checkpoint.*rlpomcp policies"):
        checkpoint_for("gnn-rl-pomcp", None)


def test_policies_lists_the_shipped_one_and_the_newest_checkpoint_of_each_trial(tmp_path):
    module = SHIPPED_DIR / SHIPPED / MODULE_DIRNAME
    for name in ("checkpoint_000000", "checkpoint_000001"):
        shutil.copytree(module, tmp_path / "exp" / "trial_0" / name)
    rows = list_policies(tmp_path)
    shipped = [r.method for r in rows if r.source == "shipped"]
    assert SHIPPED in shipped and rows[: len(shipped)] == [r for r in rows if r.source == "shipped"]
    mine = [r for r in rows if r.source == "runs"]
    assert len(mine) == 1 and mine[0].path.name == "checkpoint_000001"
    assert mine[0].scenario.startswith("ocean-ctd train")


def test_policies_command_prints_json_and_a_table(tmp_path):
    cmd = [sys.executable, "-m", "rlpomcp", "policies", "--runs", str(tmp_path)]
    out = subprocess.run([*cmd, "--json"], capture_output=True, text=True, timeout=120, check=True).stdout
    rows = json.loads(out)
    assert any(r["method"] == SHIPPED and r["source"] == "shipped" for r in rows)
    table = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=True).stdout
    assert table.splitlines()[0].split()[:2] == ["method", "source"]
    assert "(none needed)" in table


def test_evaluation_runs_the_shipped_policy_for_a_learned_method_named_without_checkpoint(tmp_path):
    from rlpomcp.evaluation.protocol import method_entries

    entries = method_entries(("naive-pomcp", SHIPPED), [])
    assert [(e.label, e.method) for e in entries] == [("naive-pomcp", "naive-pomcp"), (SHIPPED, SHIPPED)]
    assert entries[1].checkpoint == shipped_policy(SHIPPED)
    mine = tmp_path / "trial" / "checkpoint_000003"
    shutil.copytree(SHIPPED_DIR / SHIPPED / MODULE_DIRNAME, mine)
    entries = method_entries(("naive-pomcp", SHIPPED), [mine])
    assert [e.checkpoint for e in entries if e.method == SHIPPED] == [mine]


@pytest.mark.parametrize("method", trainable_methods())
def test_each_shipped_policy_plans_a_held_out_episode_the_same_way_for_the_same_seed(method):
    from rlpomcp.simulate import simulate

    runs = [simulate("ocean-ctd", method, "ei", steps=4, seed=7, split="test")[0].to_dict() for _ in range(2)]
    assert runs[0]["method"] == method and len(runs[0]["rewards"]) == 4
    assert runs[0] == runs[1]
