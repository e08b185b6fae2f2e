"""The evaluation report: tables a paper could print, ``report.md``, and one MLflow evaluation run.

``report.md`` opens with the headline aggregates (mean ``change %`` over cells with the 95 % CI of the
bootstrap by deployment and its half-width: the smallest effect the evaluation could tell from zero), then
the paper's Table I (:mod:`rlpomcp.evaluation.table`: every method x environment x objective, and the
paper's three aggregates beside its values), then per environment the deployments and worlds it rests
on, the table of mean cumulative reward with its CI, the paired comparisons against each baseline (with
the same CIs and half-widths) and the figures; then the state dependence of the learned RL-POMCP methods;
the settings of the run come last.

The MLflow run holds the same numbers as metrics (``eval/headline/...`` and ``eval/<env>/<objective>/...``)
and as one logged table (``eval/paired.json``) the UI sorts.
"""

from __future__ import annotations

import json
import math
import re
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rlpomcp.evaluation.protocol import BASELINES
from rlpomcp.evaluation.stats import MIN_UNITS, RANDOM, Headline, Interval, MethodSummary, PairedSummary
from rlpomcp.evaluation.table import CSV_FILE, JSON_FILE, LATEX_FILE, TableOne, reading_note, table_markdown
from rlpomcp.methods import REFERENCE_METHOD

REPORT_FILE = "report.md"
#: The artifact (in the MLflow run) of the sortable table of paired comparisons.
PAIRED_TABLE = "eval/paired.json"
_NOTE_RANDOM = (
    f"`{RANDOM}` is left out of the change-% columns: it is the zero of that scale, so it reads about "
    "-100 % by construction."
)


def _num(x: float | None, digits: int = 4) -> str:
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


def _half(i: Interval) -> str:
    """The CI's half-width in change-% points (``n/a`` without a CI)."""
    return f"±{i.half_width:.1f}" if math.isfinite(i.half_width) else "n/a"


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
    """Markdown: each method minus ``baseline`` [95 % CI], Wilcoxon p, win rate and the normalised change
    with its CI's half-width, and the deployments and worlds each cell rests on."""
    cells = [p for p in pairs if p.env == env and p.baseline == baseline and p.method != RANDOM]
    if not cells:
        return ""
    lines = [
        f"| method vs {baseline} | objective | deployments | worlds | episodes | difference [95 % CI] "
        "| Wilcoxon p | win rate | change % [95 % CI] | half-width |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for m in methods:
        for p in (c for c in cells if c.method == m):
            lines.append(
                f"| {m} | {p.objective} | {p.deployments} | {p.units} | {p.episodes} | {_ci(p.difference)} "
                f"| {_num(p.wilcoxon_p, 2)} | {p.win_rate:.2f} | {_pct(p.change_pct)} "
                f"| {_half(p.change_pct)} |"
            )
    return "\n".join(lines)


def headline_markdown(heads: Sequence[Headline]) -> str:
    """Markdown of the paper's aggregates with their CIs and half-widths."""
    if not heads:
        return "(none: the methods they compare were not all evaluated)"
    lines = [
        "| comparison | cells | deployments | worlds | mean change % [95 % CI] | half-width | paper |",
        "|---|---|---|---|---|---|---|",
    ]
    for h in heads:
        paper = "" if h.paper_pct is None else f"{h.paper_pct:+.2f}"
        lines.append(
            f"| {h.name} ({h.method} vs {h.baseline}) | {h.cells} | {h.deployments} | {h.units} "
            f"| {_pct(h.ci)} | {_half(h.ci)} | {paper} |"
        )
    return "\n".join(lines)


def headline_line(h: Headline) -> str:
    """One line for a terminal: the aggregate, its CI and half-width, what it rests on, the paper's."""
    ci = ""
    if math.isfinite(h.ci.low):
        ci = f" [{h.ci.low:+.2f}, {h.ci.high:+.2f}], half-width {h.ci.half_width:.2f}"
    paper = f"; paper {h.paper_pct:+.2f} %" if h.paper_pct is not None else ""
    return (
        f"{h.name}: {h.change_pct:+.2f} %{ci} over {h.cells} cells, {h.deployments} deployment(s), "
        f"{h.units} worlds{paper}"
    )


def short_table(
    summary: Sequence[MethodSummary], pairs: Sequence[PairedSummary], methods: Sequence[str]
) -> str:
    """Plain text for a terminal: per (env, objective, method) the mean [CI] and change % vs naive-pomcp
    [CI] with its half-width."""
    change = {(p.env, p.objective, p.method): p.change_pct for p in pairs if p.baseline == REFERENCE_METHOD}
    head = (
        f"{'environment':<22}{'objective':<10}{'method':<24}{'n':>4}  "
        f"{'mean reward [95% CI]':<36}{'vs naive % [95% CI]':>24}{'half-width':>12}"
    )
    lines = [head, "-" * len(head)]
    order = {m: i for i, m in enumerate(methods)}
    for s in sorted(summary, key=lambda s: (s.env, s.objective, order.get(s.method, 99))):
        c = change.get((s.env, s.objective, s.method))
        shown = c is not None and s.method != RANDOM
        lines.append(
            f"{s.env:<22}{s.objective:<10}{s.method:<24}{s.episodes:>4}  {_ci(s.reward):<36}"
            f"{_pct(c) if shown else '':>24}{_half(c) if shown else '':>12}"
        )
    return "\n".join(lines)


def _reading_note(steps: Any) -> str:
    return (
        f"Every method ran the same (world, objective, seed) episodes of {steps} moves, so all comparisons "
        "are paired. `change %` is `100 * mean(method - baseline) / mean(best - random)` over the same "
        "episodes, where `best` is the best cumulative reward any evaluated method reached on that episode: "
        "it does not move when a constant is added to an objective (cumulative entropy carries one). "
        "CIs are 95 % percentile bootstraps by deployment: deployments (glider deployments; the raster of a "
        "camera world; the room of a light-field world) are resampled, then worlds within them, so the "
        "`deployments` column says how many independent places a CI stands on. The half-width is about the "
        f"smallest effect that evaluation could tell from zero. Cells with fewer than {MIN_UNITS} worlds "
        "(episodes, for one world) print `n/a` for CIs. Headline CIs resample deployments jointly across "
        "the cells that share them. Wilcoxon p: two-sided signed-rank over the worlds. " + _NOTE_RANDOM
    )


def _env_line(summary: Sequence[MethodSummary], env: str, deployments: dict[str, list[str]]) -> str:
    cells = [s for s in summary if s.env == env]
    worlds = max((s.units for s in cells), default=0)
    episodes = max((s.episodes for s in cells), default=0)
    names = deployments.get(env, [])
    shown = ", ".join(names[:8]) + (f" and {len(names) - 8} more" if len(names) > 8 else "")
    return (
        f"Rests on {len(names)} deployment(s) ({shown}), {worlds} worlds (units), "
        f"{episodes} episodes per method and objective."
    )


def write_report(
    out_dir: Path,
    *,
    summary: Sequence[MethodSummary],
    pairs: Sequence[PairedSummary],
    heads: Sequence[Headline],
    figures: Sequence[Path],
    methods: Sequence[str],
    run_info: dict[str, Any],
    deployments: dict[str, list[str]] | None = None,
    dependence: str = "",
    table: TableOne | None = None,
) -> Path:
    """Write ``report.md`` into ``out_dir`` and return its path.

    ``deployments`` lists, per environment, the deployments its worlds come from; ``dependence`` is the
    markdown of the state-dependence check (:mod:`rlpomcp.evaluation.dependence`); ``table`` the paper's
    Table I (its CSV, JSON and LaTeX files are written beside the report by
    :func:`rlpomcp.evaluation.table.write_table`). ``run_info["policies"]``, when given, says in the
    header where the learned policies came from.
    """
    envs = list(dict.fromkeys(s.env for s in summary))
    steps = run_info.get("steps", "?")
    lines = [
        f"# Evaluation report: {run_info.get('title', 'rlpomcp evaluate')}",
        "",
        f"{run_info.get('episodes', '?')} episodes ({run_info.get('episodes_per_method', '?')} per method), "
        f"{steps} moves each, size `{run_info.get('size', '?')}`, commit `{run_info.get('commit', '?')}`.",
        "",
    ]
    if run_info.get("policies"):
        lines += [f"**Policies:** {run_info['policies']}", ""]
    lines += [
        f"## Headline aggregates (mean change % over environment x objective cells, {steps} moves)",
        "",
        headline_markdown(heads),
        "",
        _reading_note(steps),
        "",
    ]
    if table is not None:
        lines += [
            f"## Table I: every method x environment x objective (change % vs {table.baseline})",
            "",
            reading_note(table),
            f"The same table: `{CSV_FILE}` (one line per method and cell), `{JSON_FILE}`, `{LATEX_FILE}`.",
            "",
            table_markdown(table),
            "",
        ]
    for env in envs:
        lines += [f"## {env}", "", _env_line(summary, env, deployments or {}), ""]
        lines += [method_table(summary, env, methods), ""]
        for baseline in BASELINES:
            table = paired_markdown(pairs, env, baseline, methods)
            if table:
                lines += [table, ""]
        for fig in figures:
            if _figure_env(fig) == _slug(env):
                lines += [f"![{fig.stem}]({fig.name})", ""]
    if dependence:
        lines += ["## Does the learned policy use what it measured? (state dependence)", "", dependence, ""]
    rest = [f for f in figures if _figure_env(f) not in {_slug(e) for e in envs}]
    if rest:
        lines += ["## Planner parameters chosen by the learned methods", ""]
        lines += [f"![{f.stem}]({f.name})" for f in rest] + [""]
    lines += [
        "## Settings (what was run)",
        "",
        "```json",
        json.dumps(run_info, indent=2, default=str),
        "```",
        "",
    ]
    path = out_dir / REPORT_FILE
    path.write_text("\n".join(lines))
    return path


def _slug(env: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", env.lower()).strip("-")


def _figure_env(fig: Path) -> str:
    """The environment slug of a figure named ``<kind>_<env slug>.png`` ("" for others)."""
    stem = fig.stem
    return stem.split("_", 1)[1] if "_" in stem else ""


def linked_figures(report: Path) -> list[str]:
    """The image files ``report`` links (relative names, in order)."""
    return re.findall(r"!\[[^\]]*\]\(([^)\s]+)\)", Path(report).read_text())


def copy_report(eval_dir: Path, dest: Path) -> list[Path]:
    """Copy ``eval_dir``'s ``report.md`` and every figure it links into ``dest`` (created); returns the
    files written. UsageError (nothing copied) if a linked figure is missing."""
    from rlpomcp.errors import UsageError

    eval_dir, dest = Path(eval_dir), Path(dest)
    report = eval_dir / REPORT_FILE
    if not report.is_file():
        raise UsageError(f"{eval_dir} has no {REPORT_FILE}: run the evaluation first")
    figures = linked_figures(report)
    missing = [f for f in figures if not (eval_dir / f).is_file()]
    if missing:
        raise UsageError(f"{report} links figures that are not there: {', '.join(missing)}")
    dest.mkdir(parents=True, exist_ok=True)
    written = []
    for name in (REPORT_FILE, *figures):
        written.append(Path(shutil.copy2(eval_dir / name, dest / name)))
    return written


def metric_name(*parts: str) -> str:
    """An MLflow metric name from ``parts`` joined by ``/``: characters MLflow refuses in a name (the ``@``
    of ``searched-pomcp@FILE`` or ``method@trial`` labels, the brackets of ``ocean-ctd[ID]``) become ``_``."""
    return re.sub(r"[^A-Za-z0-9_\-. :/]", "_", "/".join(parts))


def evaluation_metrics(
    summary: Sequence[MethodSummary], pairs: Sequence[PairedSummary], heads: Sequence[Headline]
) -> dict[str, float]:
    """The evaluation's metrics by name (finite values only).

    ``eval/headline/<method>_vs_<baseline>/{change_pct, ci_low, ci_high, half_width}``;
    ``eval/<env>/<objective>/<method>/mean_reward``; and per paired cell
    ``eval/<env>/<objective>/<method>_vs_<baseline>/{change_pct, change_pct_low, change_pct_high,
    half_width, difference, difference_low, difference_high, wilcoxon_p, win_rate, deployments, worlds}``.
    """
    out: dict[str, float] = {}
    for h in heads:
        base = ("eval", "headline", f"{h.method}_vs_{h.baseline}")
        out[metric_name(*base, "change_pct")] = h.change_pct
        out[metric_name(*base, "ci_low")] = h.ci.low
        out[metric_name(*base, "ci_high")] = h.ci.high
        out[metric_name(*base, "half_width")] = h.ci.half_width
    for s in summary:
        out[metric_name("eval", s.env, s.objective, s.method, "mean_reward")] = s.reward.value
    for p in pairs:
        base = ("eval", p.env, p.objective, f"{p.method}_vs_{p.baseline}")
        values = {
            "change_pct": p.change_pct.value,
            "change_pct_low": p.change_pct.low,
            "change_pct_high": p.change_pct.high,
            "half_width": p.change_pct.half_width,
            "difference": p.difference.value,
            "difference_low": p.difference.low,
            "difference_high": p.difference.high,
            "wilcoxon_p": p.wilcoxon_p,
            "win_rate": p.win_rate,
            "deployments": float(p.deployments),
            "worlds": float(p.units),
        }
        out.update({metric_name(*base, k): v for k, v in values.items()})
    return {k: float(v) for k, v in out.items() if v is not None and math.isfinite(v)}


def paired_frame(pairs: Sequence[PairedSummary], heads: Sequence[Headline]):
    """One row per paired cell and per headline aggregate (``objective`` = ``(headline)``), the columns a
    reader sorts by: the table logged with the run."""
    import pandas as pd

    rows = [
        {
            "env": "(all cells)",
            "objective": "(headline)",
            "method": h.method,
            "baseline": h.baseline,
            "deployments": h.deployments,
            "worlds": h.units,
            "episodes": None,
            "change_pct": h.change_pct,
            "change_pct_low": h.ci.low,
            "change_pct_high": h.ci.high,
            "half_width": h.ci.half_width,
            "difference": None,
            "difference_low": None,
            "difference_high": None,
            "wilcoxon_p": None,
            "win_rate": None,
        }
        for h in heads
    ]
    rows += [
        {
            "env": p.env,
            "objective": p.objective,
            "method": p.method,
            "baseline": p.baseline,
            "deployments": p.deployments,
            "worlds": p.units,
            "episodes": p.episodes,
            "change_pct": p.change_pct.value,
            "change_pct_low": p.change_pct.low,
            "change_pct_high": p.change_pct.high,
            "half_width": p.change_pct.half_width,
            "difference": p.difference.value,
            "difference_low": p.difference.low,
            "difference_high": p.difference.high,
            "wilcoxon_p": p.wilcoxon_p,
            "win_rate": p.win_rate,
        }
        for p in pairs
    ]
    frame = pd.DataFrame(rows)
    return frame.astype(object).where(frame.notna(), None)


def log_evaluation_run(
    tracking_uri: str,
    experiment: str,
    run_name: str,
    params: dict[str, Any],
    summary: Sequence[MethodSummary],
    pairs: Sequence[PairedSummary],
    files: Sequence[Path],
    artifact_root: Path | None = None,
    heads: Sequence[Headline] = (),
) -> str:
    """One MLflow run holding the evaluation: parameters, ``eval/…`` metrics (:func:`evaluation_metrics`),
    the sortable table :data:`PAIRED_TABLE` and every file as an artifact.

    Returns the run id.
    """
    import time

    from mlflow.entities import Metric
    from mlflow.tracking import MlflowClient

    from rlpomcp.tracking import ensure_experiment

    client = MlflowClient(tracking_uri=tracking_uri)
    experiment_id = ensure_experiment(client, experiment, artifact_root)
    run = client.create_run(experiment_id, run_name=run_name, tags={"rlpomcp.kind": "evaluation"})
    run_id = run.info.run_id
    for key, value in params.items():
        client.log_param(run_id, key, str(value)[:6000])
    now = int(time.time() * 1000)
    metrics = [Metric(k, v, now, 0) for k, v in evaluation_metrics(summary, pairs, heads).items()]
    for i in range(0, len(metrics), 1000):
        client.log_batch(run_id, metrics=metrics[i : i + 1000])
    client.log_table(run_id, data=paired_frame(pairs, heads), artifact_file=PAIRED_TABLE)
    for f in files:
        client.log_artifact(run_id, str(f), artifact_path="evaluation")
    client.set_terminated(run_id, "FINISHED")
    return run_id
