"""Evaluate, summarise, draw, report and log: the one sequence behind ``rlpomcp evaluate``, ``rlpomcp report``
and the evaluation at the end of ``rlpomcp experiment``.

After the episodes, each learned RL-POMCP method's state dependence is measured
(:mod:`rlpomcp.evaluation.dependence`) by replaying its first :data:`DEPENDENCE_WORLDS` (world, seed)
pairs of the first environment (ocean-ctd when evaluated) under every objective; the result is kept in
``dependence_<method>.json`` so a resumed evaluation does not replay them again.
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
from rlpomcp.evaluation.protocol import BASELINES, EnvironmentSize, EpisodeKey, EvalConfig, MethodEntry
from rlpomcp.records import EvalEpisode

#: (world, seed) pairs of one environment replayed for the state-dependence check.
DEPENDENCE_WORLDS = 4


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


def experiment_checkpoints(exp_dir: Path) -> list[Path]:
    """The newest checkpoint (with run settings) of every trial directory of a Tune experiment."""
    from rlpomcp.rl.settings import SETTINGS_FILE

    exp_dir = Path(exp_dir)
    if not exp_dir.is_dir():
        raise UsageError(f"no trained experiment at {exp_dir}; run `rlpomcp experiment NAME` first")
    found = []
    for trial in sorted(p for p in exp_dir.iterdir() if p.is_dir()):
        checkpoints = sorted(c for c in trial.glob("checkpoint_*") if (c / SETTINGS_FILE).is_file())
        if checkpoints:
            found.append(checkpoints[-1])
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
) -> EvaluationResult:
    """Run the protocol for ``entries``, then write the rows, the figures and ``report.md`` into
    ``out_dir`` and (with a ``tracking_uri``) log them as one MLflow run."""
    from rlpomcp.evaluation import stats
    from rlpomcp.evaluation.dependence import dependence_markdown, move_index_r2
    from rlpomcp.evaluation.figures import all_figures
    from rlpomcp.evaluation.report import log_evaluation_run, short_table, write_report
    from rlpomcp.evaluation.run import ROWS_FILE, SETTINGS_FILE, TABLE_FILE, _world, run_evaluation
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
    dependence = [
        measure_dependence(e, cfg, sizes, out_dir, progress) for e in entries if _selects_parameters(e)
    ]
    everyone = {d.method: move_index_r2(rows, d.method) for d in dependence}
    worlds = {e.label: partial(_world, e) for e in sizes}
    figures = all_figures(rows, summary, labels, learned, out_dir, worlds, progress=progress)
    wall = time.monotonic() - start
    info: dict[str, Any] = {
        "title": title,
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
    )
    files = [report, out_dir / TABLE_FILE, out_dir / ROWS_FILE, out_dir / SETTINGS_FILE, *figures]
    files += [dependence_file(out_dir, e.label) for e in entries if _selects_parameters(e)]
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


def _label_headlines(entries: Sequence[MethodEntry]) -> list[tuple[str, str, str, float | None]]:
    """Headlines for learned entries whose labels are not the plain method names (``method@trial``)."""
    extra: list[tuple[str, str, str, float | None]] = []
    for e in entries:
        if e.checkpoint is not None and e.label != e.method and e.method.endswith("-rl-pomcp"):
            extra.append((f"{e.label} vs naive POMCP", e.label, "naive-pomcp", None))
    return extra


def deployments_by_env(rows: Sequence[EvalEpisode]) -> dict[str, list[str]]:
    """Per environment, the deployments (clusters) its rows come from, sorted."""
    from rlpomcp.evaluation.stats import cluster_of

    out: dict[str, set[str]] = {}
    for r in rows:
        out.setdefault(r.env, set()).add(cluster_of(r))
    return {env: sorted(names) for env, names in out.items()}


def _selects_parameters(entry: MethodEntry) -> bool:
    """Whether ``entry`` is a trained policy that sets the planner's parameters (an RL-POMCP method)."""
    from rlpomcp.methods import METHODS

    if entry.checkpoint is None or entry.method not in METHODS:
        return False
    return METHODS.get(entry.method).env == "ParameterSelection"


def dependence_keys(sizes: Sequence[EnvironmentSize], objectives: Sequence[str]) -> list[EpisodeKey]:
    """The episodes the state-dependence check replays: the first :data:`DEPENDENCE_WORLDS` (world, seed)
    pairs of ocean-ctd (else of the first environment), under every objective."""
    from rlpomcp.evaluation.protocol import episode_keys

    if not sizes:
        return []
    env = next((e for e in sizes if e.spec == "ocean-ctd"), sizes[0])
    keys = episode_keys(EvalConfig(objectives=tuple(objectives)), (env,))
    pairs = list(dict.fromkeys((k.world, k.seed) for k in keys))[:DEPENDENCE_WORLDS]
    return [k for k in keys if (k.world, k.seed) in set(pairs)]


def dependence_file(out_dir: Path, label: str) -> Path:
    """Where the state dependence of method ``label`` is kept."""
    return Path(out_dir) / f"dependence_{re.sub(r'[^A-Za-z0-9.-]+', '-', label).strip('-')}.json"


def measure_dependence(
    entry: MethodEntry, cfg: EvalConfig, sizes: Sequence[EnvironmentSize], out_dir: Path, progress: bool
):  # noqa: ANN201 - StateDependence
    """The state dependence of ``entry`` on :func:`dependence_keys` (read back when already measured
    with the same episodes, checkpoint and episode settings)."""
    from rlpomcp.evaluation.dependence import ParameterDependence, StateDependence, state_dependence
    from rlpomcp.evaluation.run import _policy, _world, episode_base
    from rlpomcp.ipp import EpisodeConfig

    keys = dependence_keys(sizes, cfg.objectives)
    base = episode_base([entry])
    sources = {e.label: e for e in sizes}
    record = {
        "method": entry.label,
        "checkpoint": str(entry.checkpoint),
        "episode": base | {"steps": cfg.move_budget},
        "episodes": [list(k) for k in keys],
    }
    path = dependence_file(out_dir, entry.label)
    if path.is_file():
        old = json.loads(path.read_text())
        if {k: old.get(k) for k in record} == json.loads(json.dumps(record)):
            res = old["result"]
            params = tuple(ParameterDependence(**p) for p in res.pop("parameters"))
            return StateDependence(**res, parameters=params)
    episodes = [
        (
            _world(sources[k.env], k.world),
            EpisodeConfig(steps=cfg.move_budget, objective=k.objective, **base),
            k.seed,
        )
        for k in keys
    ]
    policy = _policy(entry.method, str(entry.checkpoint))
    title = f"state dependence ({entry.label})" if progress else ""
    result = state_dependence(policy, episodes, progress=title)
    result = result._replace(method=entry.label)
    out = record | {"result": result._asdict() | {"parameters": [p._asdict() for p in result.parameters]}}
    path.write_text(json.dumps(out, indent=2, default=float) + "\n")
    return result
