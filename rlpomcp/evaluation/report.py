"""The evaluation report: tables a paper could print, ``report.md``, and one MLflow evaluation run.

``report.md`` holds what was run (methods, environments, sizes, seeds, episode settings, commit, wall time),
per environment the table of mean cumulative reward with its 95 % CI and the paired comparisons against
``naive-pomcp`` and ``tuned-pomcp``, the paper's headline aggregates measured the documented way
(:mod:`rlpomcp.evaluation.stats`), and the figures.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rlpomcp.evaluation.protocol import BASELINES
from rlpomcp.evaluation.stats import Headline, Interval, MethodSummary, PairedSummary

REPORT_FILE = "report.md"


def _num(x: float, digits: int = 4) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.{digits}g}"


def _ci(i: Interval, digits: int = 4) -> str:
    if not math.isfinite(i.low):
        return f"{_num(i.value, digits)} [n/a]"
    return f"{_num(i.value, digits)} [{_num(i.low, digits)}, {_num(i.high, digits)}]"


def _pct(i: Interval) -> str:
    if not math.isfinite(i.value):
        return "n/a"
    if not math.isfinite(i.low):
        return f"{i.value:+.1f} [n/a]"
    return f"{i.value:+.1f} [{i.low:+.1f}, {i.high:+.1f}]"


def method_table(summary: Sequence[MethodSummary], env: str, methods: Sequence[str]) -> str:
    """Markdown: method x objective mean cumulative reward [95 % CI], with RMSE and generator calls."""
    cells = [s for s in summary if s.env == env]
    objectives = list(dict.fromkeys(s.objective for s in cells))
    by = {(s.method, s.objective): s for s in cells}
    head = (
        "| method | "
        + " | ".join(f"{o} reward [95 % CI] | {o} RMSE" for o in objectives)
        + " | generator calls |"
    )
    lines = [head, "|" + "---|" * (2 * len(objectives) + 2)]
    for m in methods:
        if not any((m, o) in by for o in objectives):
            continue
        parts = []
        for o in objectives:
            s = by.get((m, o))
            parts += [_ci(s.reward), _num(s.rmse, 3)] if s else ["", ""]
        calls = [by[(m, o)].generator_calls for o in objectives if (m, o) in by]
        lines.append(f"| {m} | " + " | ".join(parts) + f" | {sum(calls) / len(calls):.0f} |")
    return "\n".join(lines)


def paired_markdown(pairs: Sequence[PairedSummary], env: str, baseline: str, methods: Sequence[str]) -> str:
    """Markdown: each method minus ``baseline`` [95 % CI], Wilcoxon p, win rate and the normalised change."""
    cells = [p for p in pairs if p.env == env and p.baseline == baseline]
    if not cells:
        return ""
    lines = [
        f"| method vs {baseline} | objective | episodes | difference [95 % CI] | Wilcoxon p | win rate "
        "| change % [95 % CI] |",
        "|---|---|---|---|---|---|---|",
    ]
    for m in methods:
        for p in (c for c in cells if c.method == m):
            lines.append(
                f"| {m} | {p.objective} | {p.episodes} | {_ci(p.difference)} | {_num(p.wilcoxon_p, 2)} | "
                f"{p.win_rate:.2f} | {_pct(p.change_pct)} |"
            )
    return "\n".join(lines)


def headline_markdown(heads: Sequence[Headline]) -> str:
    """Markdown of the paper's aggregates."""
    if not heads:
        return "(none: the methods they compare were not all evaluated)"
    lines = ["| comparison | cells | mean change % (this run) | paper |", "|---|---|---|---|"]
    for h in heads:
        paper = "" if h.paper_pct is None else f"{h.paper_pct:+.2f}"
        lines.append(f"| {h.name} ({h.method} vs {h.baseline}) | {h.cells} | {h.change_pct:+.2f} | {paper} |")
    return "\n".join(lines)


def short_table(
    summary: Sequence[MethodSummary], pairs: Sequence[PairedSummary], methods: Sequence[str]
) -> str:
    """Plain text for a terminal: per (env, objective, method) the mean [CI] and change % vs naive-pomcp."""
    change = {(p.env, p.objective, p.method): p.change_pct for p in pairs if p.baseline == "naive-pomcp"}
    head = (
        f"{'environment':<22}{'objective':<10}{'method':<24}{'n':>4}  "
        f"{'mean reward [95% CI]':<36}{'vs naive %':>18}"
    )
    lines = [head, "-" * len(head)]
    order = {m: i for i, m in enumerate(methods)}
    for s in sorted(summary, key=lambda s: (s.env, s.objective, order.get(s.method, 99))):
        c = change.get((s.env, s.objective, s.method))
        lines.append(
            f"{s.env:<22}{s.objective:<10}{s.method:<24}{s.episodes:>4}  {_ci(s.reward):<36}"
            f"{_pct(c) if c is not None else '':>18}"
        )
    return "\n".join(lines)


def write_report(
    out_dir: Path,
    *,
    summary: Sequence[MethodSummary],
    pairs: Sequence[PairedSummary],
    heads: Sequence[Headline],
    figures: Sequence[Path],
    methods: Sequence[str],
    run_info: dict[str, Any],
) -> Path:
    """Write ``report.md`` into ``out_dir`` and return its path."""
    envs = list(dict.fromkeys(s.env for s in summary))
    lines = [
        f"# Evaluation report: {run_info.get('title', 'rlpomcp evaluate')}",
        "",
        "## What was run",
        "",
        "```json",
        json.dumps(run_info, indent=2, default=str),
        "```",
        "",
        "Every method ran the same (world, objective, seed) episodes, so all comparisons are paired. CIs are "
        "95 % percentile bootstraps over held-out worlds (over seeds where an environment has one world). "
        "`change %` is `100 * mean(method - baseline) / mean(best - random)` over the same episodes, where "
        "`best` is the best cumulative reward any evaluated method reached on that episode: it does not move "
        "when a constant is added to an objective (cumulative entropy carries one). Wilcoxon p: two-sided "
        "signed-rank over the same units.",
        "",
        "## Headline aggregates (mean change % over environment x objective cells)",
        "",
        headline_markdown(heads),
        "",
    ]
    for env in envs:
        lines += [f"## {env}", "", method_table(summary, env, methods), ""]
        for baseline in BASELINES:
            table = paired_markdown(pairs, env, baseline, methods)
            if table:
                lines += [table, ""]
        for fig in figures:
            if env.replace(":", "-") in fig.name:
                lines += [f"![{fig.stem}]({fig.name})", ""]
    rest = [f for f in figures if not any(e.replace(":", "-") in f.name for e in envs)]
    if rest:
        lines += ["## Planner parameters chosen by the learned methods", ""]
        lines += [f"![{f.stem}]({f.name})" for f in rest] + [""]
    path = out_dir / REPORT_FILE
    path.write_text("\n".join(lines))
    return path


def metric_name(*parts: str) -> str:
    """An MLflow metric name from ``parts`` joined by ``/``: characters MLflow refuses in a name (the ``@``
    of ``searched-pomcp@FILE`` or ``method@trial`` labels) become ``_``."""
    return re.sub(r"[^A-Za-z0-9_\-. :/]", "_", "/".join(parts))


def log_evaluation_run(
    tracking_uri: str,
    experiment: str,
    run_name: str,
    params: dict[str, Any],
    summary: Sequence[MethodSummary],
    pairs: Sequence[PairedSummary],
    files: Sequence[Path],
    artifact_root: Path | None = None,
) -> str:
    """One MLflow run holding the evaluation: parameters, ``eval/…`` metrics and every file as an artifact.

    Returns the run id.
    """
    from mlflow.tracking import MlflowClient

    from rlpomcp.tracking import ensure_experiment

    client = MlflowClient(tracking_uri=tracking_uri)
    experiment_id = ensure_experiment(client, experiment, artifact_root)
    run = client.create_run(experiment_id, run_name=run_name, tags={"rlpomcp.kind": "evaluation"})
    run_id = run.info.run_id
    for key, value in params.items():
        client.log_param(run_id, key, str(value)[:6000])
    for s in summary:
        if math.isfinite(s.reward.value):
            name = metric_name("eval", s.env, s.objective, s.method, "mean_reward")
            client.log_metric(run_id, name, s.reward.value)
    for p in pairs:
        if p.baseline == "naive-pomcp" and math.isfinite(p.change_pct.value):
            name = metric_name("eval", p.env, p.objective, p.method, "change_pct_vs_naive")
            client.log_metric(run_id, name, p.change_pct.value)
    for f in files:
        client.log_artifact(run_id, str(f), artifact_path="evaluation")
    client.set_terminated(run_id, "FINISHED")
    return run_id
