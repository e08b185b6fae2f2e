"""Evaluate, summarise, draw, report and log: the one sequence behind ``rlpomcp evaluate``, ``rlpomcp report``
and the evaluation at the end of ``rlpomcp experiment``.

After the episodes, each learned RL-POMCP method's state dependence is measured
(:mod:`rlpomcp.evaluation.dependence`) on the decisions the evaluation recorded on its first few
(world, seed) pairs of ocean-ctd (:func:`rlpomcp.evaluation.run.dependence_keys`), and written to
``dependence_<method>.json``.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Sequence
from dataclasses import asdict
from functools import partial
from pathlib import Path
from typing import Any, NamedTuple

from rlpomcp.errors import UsageError
from rlpomcp.evaluation.protocol import BASELINES, EpisodeKey, EvalConfig, MethodEntry, episode_keys
from rlpomcp.methods import REFERENCE_METHOD
from rlpomcp.records import EvalEpisode


class EvaluationResult(NamedTuple):
    """What an evaluation produced.

    Attributes:
        rows: every episode row, in protocol order.
        summary: per (env, objective, method) means with CIs.
        pairs: paired comparisons against the baselines.
        headlines: the paper's aggregates, measured the documented way.
        table: the short text table (what the terminal shows).
        out_dir: the folder holding ``report.md``, ``episodes.parquet`` and the figures.
        files: the files written.
        wall_s: seconds the evaluation took (this call, resumed work excluded).
        mlflow_run: the MLflow evaluation run id ("" when not logged).
    """

    rows: list[EvalEpisode]
    summary: list
    pairs: list
    headlines: list
    table: str
    out_dir: Path
    files: list[Path]
    wall_s: float
    mlflow_run: str


def trial_checkpoints(exp_dir: Path) -> list[Path]:
    """The chosen checkpoint (with run settings) of every trial directory of a Tune experiment: the one of
    its best validation point, else its newest (:func:`rlpomcp.rl.checkpoint.chosen_checkpoint`); empty
    when ``exp_dir`` is missing or holds no such checkpoint."""
    from rlpomcp.rl.checkpoint import chosen_checkpoint
    from rlpomcp.rl.settings import SETTINGS_FILE

    exp_dir = Path(exp_dir)
    if not exp_dir.is_dir():
        return []
    found = []
    for trial in sorted(p for p in exp_dir.iterdir() if p.is_dir()):
        checkpoints = sorted(c for c in trial.glob("checkpoint_*") if (c / SETTINGS_FILE).is_file())
        if checkpoints:
            found.append(chosen_checkpoint(checkpoints))
    return found


def experiment_checkpoints(exp_dir: Path) -> list[Path]:
    """:func:`trial_checkpoints`, a one-line UsageError when there is none."""
    exp_dir = Path(exp_dir)
    if not exp_dir.is_dir():
        raise UsageError(f"no trained experiment at {exp_dir}; run `rlpomcp experiment NAME` first")
    found = trial_checkpoints(exp_dir)
    if not found:
        raise UsageError(f"{exp_dir} holds no checkpoint with run settings; train it with this rlpomcp")
    return found


def evaluate(
    cfg: EvalConfig,
    entries: Sequence[MethodEntry],
    out_dir: Path,
    *,
    title: str,
    tracking_uri: str | None = None,
    mlflow_experiment: str = "rlpomcp/evaluate",
    artifact_root: Path | None = None,
    fresh: bool = False,
    progress: bool = True,
    untrained: Sequence[str] = (),
    policies: str = "",
) -> EvaluationResult:
    """Run the protocol for ``entries``, then write the rows, the figures, the paper's Table I
    (:mod:`rlpomcp.evaluation.table`) and ``report.md`` into ``out_dir`` and (with a ``tracking_uri``) log
    them as one MLflow run.

    ``untrained`` are trainable methods with no policy to evaluate (Table I keeps their rows, saying
    ``not trained``); ``policies`` is one sentence on where the learned policies came from (the report's
    header says it).
    """
    from rlpomcp.evaluation import stats, table
    from rlpomcp.evaluation.dependence import dependence_markdown, move_index_r2
    from rlpomcp.evaluation.figures import all_figures
    from rlpomcp.evaluation.report import log_evaluation_run, short_table, write_report
    from rlpomcp.evaluation.run import (
        ROWS_FILE,
        SETTINGS_FILE,
        TABLE_FILE,
        _world,
        run_evaluation,
        selects_parameters,
    )
    from rlpomcp.rl.settings import git_commit

    start = time.monotonic()
    out_dir = Path(out_dir)
    rows = run_evaluation(cfg, list(entries), out_dir, fresh=fresh, progress=progress)
    sizes = cfg.environment_sizes()
    labels = [e.label for e in entries]
    learned = [e.label for e in entries if e.checkpoint is not None]
    summary = stats.summarise_methods(rows)
    pairs = stats.paired_table(rows, BASELINES)
    heads = stats.headlines(rows, _label_headlines(entries))
    keys = episode_keys(cfg, sizes)
    measured = [measure_dependence(e, keys, out_dir) for e in entries if selects_parameters(e)]
    dependence = [d for d in measured if d is not None]
    everyone = {d.method: move_index_r2(rows, d.method) for d in dependence}
    worlds = {e.label: partial(_world, e) for e in sizes}
    figures = all_figures(rows, summary, labels, learned, out_dir, worlds, progress=progress)
    table_one = table.build_table(
        rows,
        summary=summary,
        pairs=pairs,
        policies=policy_sources(entries),
        untrained=untrained,
        note=policies,
    )
    table_files = table.write_table(table_one, out_dir)
    wall = time.monotonic() - start
    info: dict[str, Any] = {
        "title": title,
        "policies": policies,
        "size": cfg.size,
        "environments": [e._asdict() for e in sizes],
        "objectives": list(cfg.objectives),
        "steps": cfg.move_budget,
        "methods": [[e.label, e.method, str(e.checkpoint or "")] for e in entries],
        "episodes_per_method": len(rows) // max(len(entries), 1),
        "episodes": len(rows),
        "episode_seeds": "seed s of world w is 1000 * w + s",
        "commit": git_commit(),
        "wall_s_this_call": round(wall, 1),
    }
    report = write_report(
        out_dir,
        summary=summary,
        pairs=pairs,
        heads=heads,
        figures=figures,
        methods=labels,
        run_info=info,
        deployments=deployments_by_env(rows),
        dependence=dependence_markdown(dependence, everyone),
        table=table_one,
    )
    files = [report, out_dir / TABLE_FILE, out_dir / ROWS_FILE, out_dir / SETTINGS_FILE, *table_files]
    files += figures
    files += [dependence_file(out_dir, d.method) for d in dependence]
    run_id = ""
    if tracking_uri:
        params = {f"evaluation.{k}": v for k, v in asdict(cfg).items()} | {
            "methods": ",".join(labels),
            "commit": info["commit"],
        }
        run_id = log_evaluation_run(
            tracking_uri,
            mlflow_experiment,
            f"evaluation-{cfg.size}",
            params,
            summary,
            pairs,
            files,
            artifact_root,
            heads,
        )
    table = short_table(summary, pairs, labels)
    return EvaluationResult(rows, summary, pairs, heads, table, out_dir, files, wall, run_id)


def policy_sources(entries: Sequence[MethodEntry]) -> dict[str, str]:
    """Per learned entry's label, where its policy came from: ``shipped`` (the package's) or the trial and
    checkpoint folders it was read from."""
    from rlpomcp.rl.policies import SHIPPED_DIR

    out = {}
    for e in entries:
        if e.checkpoint is None:
            continue
        path = Path(e.checkpoint).resolve()
        if path.is_relative_to(SHIPPED_DIR.resolve()):
            out[e.label] = f"shipped ({path.parent.name})"
        else:
            out[e.label] = f"{path.parent.name}/{path.name}"
    return out


def _label_headlines(entries: Sequence[MethodEntry]) -> list[tuple[str, str, str, float | None]]:
    """Headlines for learned entries whose labels are not the plain method names (``method@trial``)."""
    extra: list[tuple[str, str, str, float | None]] = []
    for e in entries:
        if e.checkpoint is not None and e.label != e.method and e.method.endswith("-rl-pomcp"):
            extra.append((f"{e.label} vs naive POMCP", e.label, REFERENCE_METHOD, None))
    return extra


def deployments_by_env(rows: Sequence[EvalEpisode]) -> dict[str, list[str]]:
    """Per environment, the deployments (clusters) its rows come from, sorted."""
    from rlpomcp.evaluation.stats import cluster_of

    out: dict[str, set[str]] = {}
    for r in rows:
        out.setdefault(r.env, set()).add(cluster_of(r))
    return {env: sorted(names) for env, names in out.items()}


def dependence_file(out_dir: Path, label: str) -> Path:
    """Where the state dependence of method ``label`` is written."""
    return Path(out_dir) / f"dependence_{re.sub(r'[^A-Za-z0-9.-]+', '-', label).strip('-')}.json"


def measure_dependence(entry: MethodEntry, keys: Sequence[EpisodeKey], out_dir: Path):  # noqa: ANN201
    """The state dependence (a :class:`~rlpomcp.evaluation.dependence.StateDependence`) of ``entry`` from
    the decisions the evaluation recorded on the episodes of ``dependence_keys(keys)``; written to
    :func:`dependence_file`. None when no decision was recorded (a folder from an older evaluation)."""
    from rlpomcp.evaluation.dependence import measure
    from rlpomcp.evaluation.run import _policy, decisions_file, dependence_keys, read_decisions

    decisions = []
    for key in dependence_keys(list(keys)):
        path = decisions_file(out_dir, entry.label, key)
        if path.is_file():
            decisions += read_decisions(path)
    if not decisions:
        return None
    actor = _policy(entry.method, str(entry.checkpoint)).parameter_policy.actor
    result = measure(decisions, actor, entry.label)
    out = result._asdict() | {"parameters": [p._asdict() for p in result.parameters]}
    dependence_file(out_dir, entry.label).write_text(json.dumps(out, indent=2, default=float) + "\n")
    return result
