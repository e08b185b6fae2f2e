"""The report and the MLflow evaluation run: headline first with CIs and half-widths, settings last, figures
that travel with the report, metrics and a sortable table in a real SQLite MLflow store; and
``rlpomcp evaluate`` on a user's ingested deployment and raster."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rlpomcp.errors import UsageError
from rlpomcp.evaluation import stats
from rlpomcp.evaluation.report import (
    PAIRED_TABLE,
    copy_report,
    headline_line,
    linked_figures,
    log_evaluation_run,
    write_report,
)
from rlpomcp.records import EvalEpisode

SG542 = Path(__file__).resolve().parents[1] / "data" / "real" / "sg542"


def _row(method: str, world: int, reward: float, objective: str, deployment: str) -> EvalEpisode:
    return EvalEpisode(
        method=method, env="ocean-ctd", world_index=world, world=f"w{world}", objective=objective, seed=world,
        steps=1, cumulative_reward=reward, rewards=[reward], rmse=0.1, max_found=0.5, world_max=1.0,
        generator_calls=10, rollouts_used=0, rollout_budget=0, plans=1, plan_wall_s=0.0, rollouts=[],
        gamma=[], ttest_p=[], max_depth=[], plan_steps=[], poses=[1], start_pose=0, deployment=deployment,
    )  # fmt: skip


@pytest.fixture(scope="module")
def rows() -> list[EvalEpisode]:
    """Eight worlds from two deployments, two objectives, four methods."""
    rng = np.random.default_rng(0)
    out = []
    for objective in ("ei", "pi"):
        for w in range(8):
            dep = "A" if w < 4 else "B"
            naive = 5.0 + rng.normal()
            out += [
                _row("random", w, naive - 3.0, objective, dep),
                _row("naive-pomcp", w, naive, objective, dep),
                _row("tuned-pomcp", w, naive + 0.1 * rng.normal(), objective, dep),
                _row("gnn-rl-pomcp", w, naive + 0.3 + 0.2 * rng.normal(), objective, dep),
            ]
    return out


def _report(rows: list[EvalEpisode], out: Path, figures: list[Path] = ()) -> Path:
    summary = stats.summarise_methods(rows)
    pairs = stats.paired_table(rows, ["naive-pomcp", "tuned-pomcp"])
    heads = stats.headlines(rows)
    info = {"title": "t", "steps": 50, "size": "full", "episodes": len(rows), "episodes_per_method": 16}
    methods = ["random", "naive-pomcp", "tuned-pomcp", "gnn-rl-pomcp"]
    return write_report(
        out, summary=summary, pairs=pairs, heads=heads, figures=figures, methods=methods, run_info=info,
        deployments={"ocean-ctd": ["A", "B"]},
    )  # fmt: skip


def test_the_report_opens_with_the_headline_table_and_ends_with_the_settings(rows, tmp_path):
    text = _report(rows, tmp_path).read_text()
    sections = [line for line in text.splitlines() if line.startswith("## ")]
    assert sections[0].startswith("## Headline aggregates") and "50 moves" in sections[0]
    assert sections[-1] == "## Settings (what was run)" and text.rstrip().endswith("```")
    head = text.split("## ocean-ctd")[0]
    (learned,) = [
        line for line in head.splitlines() if line.startswith("| learned parameter selection vs naive")
    ]
    h = {x.method + x.baseline: x for x in stats.headlines(rows)}["gnn-rl-pomcpnaive-pomcp"]
    assert f"{h.ci.low:+.1f}, {h.ci.high:+.1f}]" in learned and f"±{h.ci.half_width:.1f}" in learned
    assert "| 2 | 2 | 8 |" in learned  # cells, deployments, worlds
    assert "None" not in text and "Rests on 2 deployment(s) (A, B), 8 worlds" in text
    paired_rows = [line for line in text.splitlines() if line.startswith("| random |")]
    assert len(paired_rows) == 1, "random appears in the reward table only, not in the change-% tables"


def test_a_headline_line_names_the_ci_and_never_prints_a_missing_paper_figure(rows):
    lines = {h.method + h.baseline: headline_line(h) for h in stats.headlines(rows)}
    assert (
        "paper +3.82 %" in lines["gnn-rl-pomcpnaive-pomcp"]
        and "half-width" in lines["gnn-rl-pomcpnaive-pomcp"]
    )
    assert (
        "paper" not in lines["gnn-rl-pomcpsearched-pomcp"] if "gnn-rl-pomcpsearched-pomcp" in lines else True
    )
    assert all("None" not in line for line in lines.values())


def test_a_report_is_copied_with_every_figure_it_links(rows, tmp_path):
    src = tmp_path / "eval"
    src.mkdir()
    figure = src / "rewards_ocean-ctd.png"
    figure.write_bytes(b"\x89PNG\r\n\x1a\n")
    report = _report(rows, src, [figure])
    assert linked_figures(report) == ["rewards_ocean-ctd.png"]
    written = copy_report(src, tmp_path / "shipped")
    assert sorted(p.name for p in written) == ["report.md", "rewards_ocean-ctd.png"]
    figure.unlink()
    with pytest.raises(UsageError, match="links figures that are not there: rewards_ocean-ctd.png"):
        copy_report(src, tmp_path / "again")
    assert not (tmp_path / "again").exists()


def test_the_evaluation_run_holds_headline_and_cell_cis_as_metrics_and_a_sortable_table(rows, tmp_path):
    from mlflow.tracking import MlflowClient

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    summary = stats.summarise_methods(rows)
    pairs = stats.paired_table(rows, ["naive-pomcp"])
    heads = stats.headlines(rows)
    run_id = log_evaluation_run(
        uri,
        "rlpomcp/test",
        "evaluation-full",
        {"evaluation.size": "full"},
        summary,
        pairs,
        [],
        tmp_path,
        heads,
    )
    client = MlflowClient(tracking_uri=uri)
    metrics = client.get_run(run_id).data.metrics
    h = {x.method + x.baseline: x for x in heads}["gnn-rl-pomcpnaive-pomcp"]
    assert metrics["eval/headline/gnn-rl-pomcp_vs_naive-pomcp/change_pct"] == pytest.approx(h.change_pct)
    assert metrics["eval/headline/gnn-rl-pomcp_vs_naive-pomcp/half_width"] == pytest.approx(h.ci.half_width)
    (cell,) = [p for p in pairs if (p.method, p.objective) == ("gnn-rl-pomcp", "ei")]
    base = "eval/ocean-ctd/ei/gnn-rl-pomcp_vs_naive-pomcp"
    assert metrics[f"{base}/change_pct_low"] == pytest.approx(cell.change_pct.low)
    assert metrics[f"{base}/change_pct_high"] == pytest.approx(cell.change_pct.high)
    assert metrics[f"{base}/wilcoxon_p"] == pytest.approx(cell.wilcoxon_p)
    assert metrics[f"{base}/deployments"] == 2 and metrics["eval/ocean-ctd/ei/gnn-rl-pomcp/mean_reward"]
    table = json.loads(Path(client.download_artifacts(run_id, PAIRED_TABLE, str(tmp_path))).read_text())
    assert {"change_pct", "change_pct_low", "half_width", "deployments", "wilcoxon_p"} <= set(
        table["columns"]
    )
    assert len(table["data"]) == len(pairs) + len(heads)


def _evaluate(store: Path, *args: str) -> subprocess.CompletedProcess:
    env = os.environ | {"RLPOMCP_STORE": str(store)}
    cmd = [sys.executable, "-m", "rlpomcp", "evaluate", "--no-mlflow", "--quiet", "--workers", "1", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=900, env=env)


def test_evaluate_dataset_runs_the_protocol_on_an_ingested_deployment(tmp_path):
    from rlpomcp.cli import main

    store = tmp_path / "corpus"
    # all but the first dive: the whole deployment is shipped (as SG542), and the store refuses a copy
    dives = sorted(str(p) for p in SG542.glob("*.nc"))[1:]
    assert main(["data", "ingest", *dives, "--as", "my-glider", "--store", str(store)]) == 0
    out = tmp_path / "eval"
    args = ["--dataset", "my-glider", "--size", "quick", "--methods", "random,greedy", "--objectives", "ei"]
    done = _evaluate(store, *args, "--out", str(out))
    assert done.returncode == 0, done.stderr
    text = (out / "report.md").read_text()
    assert "## ocean-ctd[my-glider]" in text and "## lake-chlorophyll[my-glider]" in text
    assert "50 moves" in text
    from rlpomcp.evaluation.run import ROWS_FILE, read_rows

    got = read_rows(out / ROWS_FILE)
    assert {r.deployment for r in got} == {"my-glider"} and {r.steps for r in got} == {50}
    assert {r.env for r in got} == {"ocean-ctd[my-glider]", "lake-chlorophyll[my-glider]"}
    for figure in linked_figures(out / "report.md"):
        assert (out / figure).is_file()


def test_evaluate_world_runs_the_protocol_on_a_users_raster(tmp_path, capsys):
    from rlpomcp.cli import main
    from rlpomcp.scenarios.bay import load_topobathy

    raster = tmp_path / "bay.npy"
    np.save(raster, load_topobathy().T[::-1])  # north-up rows, as a user's file
    out = tmp_path / "eval"
    args = ["evaluate", "--world", str(raster), "--mask", "land:>0", "--methods", "random,greedy"]
    size = ["--objectives", "ei", "--worlds", "1", "--seeds", "1", "--steps", "4", "--workers", "1"]
    assert main([*args, *size, "--out", str(out), "--no-mlflow", "--quiet"]) == 0
    assert "## raster[bay.npy]" in (out / "report.md").read_text()
    capsys.readouterr()
    bad = ["evaluate", "--world", str(raster), "--out", str(tmp_path / "bad"), "--no-mlflow"]
    assert main(bad) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "rlpomcp: error: --world needs --mask, e.g. --mask 'land:>0' (values above 0 are masked)"
    ]
    assert not (tmp_path / "bad").exists()
