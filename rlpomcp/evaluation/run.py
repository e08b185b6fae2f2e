"""Run the protocol's episodes for every method, on every core, resumably.

Each finished episode is appended (flushed and synced) as one JSON line to ``episodes.jsonl``, so a killed
evaluation resumed with the same settings runs only what is missing and never counts an episode twice; at
the end the rows go, in the protocol's order, to ``episodes.parquet``. The settings are kept in
``evaluation.json`` and resuming into another evaluation's folder is refused. Episodes run in a pool of
spawned processes (``workers``), one BLAS / torch thread each; ``workers=1`` runs in this process. Each row
also records its world's deployment (:func:`deployment_of`) and the map RMSE every :data:`RMSE_EVERY`
moves; ``maps/`` keeps the example episodes' final posteriors (:func:`example_keys`) and ``decisions/`` the
learned policies' decisions for :mod:`rlpomcp.evaluation.dependence` (:func:`dependence_keys`).
More: docs/design/evaluation.md."""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Iterable
from dataclasses import asdict
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rlpomcp.base import EPISODE_DEFAULTS
from rlpomcp.errors import UsageError
from rlpomcp.evaluation.protocol import (
    EnvironmentSize,
    EpisodeKey,
    EvalConfig,
    MethodEntry,
    build_world,
    episode_keys,
)
from rlpomcp.ipp import Episode
from rlpomcp.records import Decision, EvalEpisode

if TYPE_CHECKING:
    from rlpomcp.rl.runner import MethodRunner

ROWS_FILE = "episodes.jsonl"
TABLE_FILE = "episodes.parquet"
SETTINGS_FILE = "evaluation.json"
#: Folder (in the output folder) of the example episodes' final posterior maps.
MAPS_DIR = "maps"
#: Folder (in the output folder) of the recorded decisions of learned RL-POMCP methods.
DECISIONS_DIR = "decisions"
#: (world, seed) pairs of one environment whose decisions are recorded for the state-dependence check.
DEPENDENCE_WORLDS = 4
#: Row fields that measure time: they differ between runs of the same episode.
TIMING_FIELDS = ("plan_wall_s",)
#: Moves between two map-RMSE measurements of an episode.
RMSE_EVERY = 5
#: The objective an environment's example episode plays, when it is evaluated.
EXAMPLE_OBJECTIVE = "ei"


class _TimedPolicy:
    """Wraps a move policy: times each ``act`` and records the move index it was asked at."""

    def __init__(self, policy: Any):
        self.policy = policy
        self.name = policy.name
        self.wall = 0.0
        self.plan_steps: list[int] = []

    def reset(self, episode: Any) -> None:
        self.wall = 0.0
        self.plan_steps = []
        self.policy.reset(episode)

    def act(self, episode: Any) -> Decision:
        self.plan_steps.append(int(episode.step_index))
        start = time.perf_counter()
        decision = self.policy.act(episode)
        self.wall += time.perf_counter() - start
        return decision


def episode_base(entries: list[MethodEntry]) -> dict[str, Any]:
    """The episode settings every method runs with: those the checkpoints were trained with, if any.

    All checkpoints must agree on the rollout budget, seed samples and z-score (UsageError naming the two
    that differ); without checkpoints the :class:`~rlpomcp.ipp.EpisodeConfig` defaults.
    """
    from rlpomcp.rl.settings import FIXED_EPISODE_FIELDS

    base = {k: getattr(EPISODE_DEFAULTS, k) for k in FIXED_EPISODE_FIELDS}
    seen: tuple[str, dict[str, Any]] | None = None
    for entry in entries:
        if entry.checkpoint is None:
            continue
        fixed = entry_runner(entry).fixed_episode()
        if seen is not None and fixed != seen[1]:
            raise UsageError(
                f"{seen[0]} was trained with {seen[1]} but {entry.label} with {fixed}: "
                "evaluate them separately"
            )
        seen = (entry.label, fixed)
    return dict(seen[1]) if seen else base


def check_held_out(
    entries: list[MethodEntry], keys: list[EpisodeKey], sources: dict[str, EnvironmentSize]
) -> None:
    """UsageError (one line) if any evaluation world comes from a deployment a checkpoint was trained on."""
    worlds = list(dict.fromkeys((k.env, k.world) for k in keys))
    for entry in entries:
        if entry.checkpoint is not None:
            runner = entry_runner(entry)
            for env, world in worlds:
                runner.check_world(_world(sources[env], world))


@lru_cache(maxsize=16)
def _world(source: EnvironmentSize, world: int):
    return build_world(source, world)


def entry_runner(
    entry: MethodEntry, steps: int | None = None, base: dict[str, Any] | None = None
) -> MethodRunner:
    """The :class:`~rlpomcp.rl.runner.MethodRunner` of ``entry``'s episodes: move budget ``steps`` and
    the episode settings ``base`` (:func:`episode_base`) as overrides (one per process and settings)."""
    overrides = (base or {}) | ({} if steps is None else {"steps": steps})
    return _runner(entry.method, str(entry.checkpoint or ""), tuple(sorted(overrides.items())))


@lru_cache(maxsize=32)
def _runner(method: str, checkpoint: str, overrides: tuple[tuple[str, Any], ...]) -> MethodRunner:
    from rlpomcp.rl.runner import MethodRunner

    return MethodRunner.resolve(method, Path(checkpoint) if checkpoint else None, dict(overrides))


@lru_cache(maxsize=32)
def _policy(method: str, checkpoint: str):
    return _runner(method, checkpoint, ()).policy()


def deployment_of(world: Any) -> str:
    """The cluster of ``world``: what its episodes share beyond the world itself.

    A glider window's deployment (``info["source_id"]``); ``srtm:<tile>`` for every window of the SRTM
    tile (its windows overlap); ``topobathy`` for the one topobathy image; the file of a user raster;
    and for any other world (a light-field room, drawn independently) the world itself.
    """
    info = world.info
    if info.get("source_id"):
        return str(info["source_id"])
    variant = info.get("variant")
    if variant == "srtm":
        return f"srtm:{Path(str(info['source']).split()[0]).stem}"
    if variant == "topobathy":
        return "topobathy"
    if variant == "user-raster":
        return f"raster:{Path(str(info['source'])).name}"
    return str(world.name)


def example_keys(keys: list[EpisodeKey]) -> dict[str, EpisodeKey]:
    """Per environment, the episode its example-path figure shows: the first world and seed run there,
    with :data:`EXAMPLE_OBJECTIVE` when it was evaluated (else the first objective)."""
    out: dict[str, EpisodeKey] = {}
    for env in dict.fromkeys(k.env for k in keys):
        mine = [k for k in keys if k.env == env]
        first = min(mine, key=lambda k: (k.world, k.seed))
        objectives = [k.objective for k in mine]
        objective = EXAMPLE_OBJECTIVE if EXAMPLE_OBJECTIVE in objectives else objectives[0]
        out[env] = EpisodeKey(env, first.world, objective, first.seed)
    return out


def _slug(*parts: object) -> str:
    import re

    return "__".join(re.sub(r"[^A-Za-z0-9.-]+", "-", str(x)).strip("-") for x in parts)


def map_file(out_dir: Path, env: str, method: str) -> Path:
    """Where the final posterior map of ``method``'s example episode on ``env`` is kept."""
    return Path(out_dir) / MAPS_DIR / f"{_slug(env, method)}.npz"


def dependence_keys(keys: list[EpisodeKey]) -> list[EpisodeKey]:
    """The episodes whose decisions the state-dependence check reads: the first :data:`DEPENDENCE_WORLDS`
    (world, seed) pairs of ocean-ctd (else of the first environment), under every objective."""
    if not keys:
        return []
    envs = list(dict.fromkeys(k.env for k in keys))
    env = "ocean-ctd" if "ocean-ctd" in envs else envs[0]
    pairs = set(list(dict.fromkeys((k.world, k.seed) for k in keys if k.env == env))[:DEPENDENCE_WORLDS])
    return [k for k in keys if k.env == env and (k.world, k.seed) in pairs]


def decisions_file(out_dir: Path, method: str, key: EpisodeKey) -> Path:
    """Where ``method``'s recorded decisions of episode ``key`` are kept."""
    return Path(out_dir) / DECISIONS_DIR / _slug(method) / f"{_slug(*key)}.pkl"


def selects_parameters(entry: MethodEntry) -> bool:
    """Whether ``entry`` is a trained policy that sets the planner's parameters (an RL-POMCP method)."""
    from rlpomcp.methods import METHODS

    if entry.checkpoint is None or entry.method not in METHODS:
        return False
    return METHODS.get(entry.method).env == "ParameterSelection"


class _ProbedEpisode(Episode):
    """The episode loop's :class:`~rlpomcp.ipp.Episode`, measuring the map RMSE every :data:`RMSE_EVERY`
    moves as the belief stands before the next move (after the previous decision's refit, if any).

    ``score`` is called once per executed move, before that move's samples join the belief, so it sees
    the belief after every earlier move; the probe only reads the belief.
    """

    def __init__(self, world: Any, config: Any, seed: int):
        super().__init__(world, config, seed)
        self.rmse_moves: list[int] = []
        self.rmse_curve: list[float] = []

    def measure(self) -> None:
        """Record the map RMSE after the moves made so far (once per move index)."""
        if not self.world.has_truth or (self.rmse_moves and self.rmse_moves[-1] == self.step_index):
            return
        points, truth = self.world.evaluation_points()
        mean = self.belief.predict_mean(points)
        self.rmse_moves.append(self.step_index)
        self.rmse_curve.append(round(float(np.sqrt(np.mean((mean - truth) ** 2))), 10))

    def score(self, locations: np.ndarray, values: np.ndarray) -> float:
        if self.step_index % RMSE_EVERY == 0:
            self.measure()
        return super().score(locations, values)


def _save_map(episode: Episode, path: Path) -> None:
    """The final posterior mean and standard deviation at the free poses, written atomically."""
    points, _ = episode.world.evaluation_points()
    mean, var = episode.belief.predict(points)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.npz")
    np.savez_compressed(tmp, mean=mean.astype(np.float32), std=np.sqrt(var).astype(np.float32))
    os.replace(tmp, path)


def _save_decisions(decisions: list, path: Path) -> None:
    import pickle

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(pickle.dumps(decisions, protocol=5))
    os.replace(tmp, path)


def read_decisions(path: Path) -> list:
    """The decisions :func:`run_one` kept in ``path`` (a file this evaluation wrote)."""
    import pickle

    return pickle.loads(Path(path).read_bytes())


def run_one(
    entry: MethodEntry,
    key: EpisodeKey,
    steps: int,
    base: dict[str, Any],
    source: EnvironmentSize | None = None,
    map_path: Path | None = None,
    decisions_path: Path | None = None,
) -> EvalEpisode:
    """Run one protocol episode of one method (the episode loop of :func:`rlpomcp.ipp.run_episode`, with
    the RMSE probe) and return its row; with ``map_path`` also keep its final posterior map there, with
    ``decisions_path`` the decisions of a learned RL-POMCP policy (pickled
    :class:`~rlpomcp.evaluation.dependence.RecordedDecision` list)."""
    world = _world(source or EnvironmentSize(key.env, 1, 1), key.world)
    config = entry_runner(entry, steps, base).episode_config(key.objective)
    move_policy, recorder = _policy(entry.method, str(entry.checkpoint or "")), None
    if decisions_path is not None:
        from rlpomcp.evaluation.dependence import recording

        move_policy, recorder = recording(move_policy)
        recorder.group, recorder.episode = (key.env, key.objective), (key.world, key.seed)
    policy = _TimedPolicy(move_policy)
    episode = _ProbedEpisode(world, config, key.seed)
    policy.reset(episode)
    while not episode.done:
        episode.execute(policy.act(episode))
    episode.measure()
    trace = episode.trace(policy.name)
    if map_path is not None:
        _save_map(episode, map_path)
    if recorder is not None and decisions_path is not None:
        _save_decisions(recorder.decisions, decisions_path)
    params = {
        name: [float(p[name]) for p in trace.params] for name in ("rollouts", "gamma", "ttest_p", "max_depth")
    }
    same = ("world", "steps", "cumulative_reward", "rmse", "max_found", "world_max", "generator_calls")
    same += ("rollouts_used", "rollout_budget", "plans", "start_pose")
    return EvalEpisode(
        method=entry.label,
        env=key.env,
        world_index=key.world,
        objective=key.objective,
        seed=key.seed,
        rewards=list(trace.rewards),
        plan_wall_s=round(policy.wall, 6),
        plan_steps=list(policy.plan_steps) if trace.params else [],
        poses=list(trace.poses),
        checkpoint=str(entry.checkpoint or ""),
        deployment=deployment_of(world),
        rmse_moves=list(episode.rmse_moves),
        rmse_curve=list(episode.rmse_curve),
        **{name: getattr(trace, name) for name in same},
        **params,
    )


def _row_from_json(raw: dict[str, Any]) -> EvalEpisode:
    """A row from its JSON; fields added to :class:`EvalEpisode` since a row was written take their
    defaults."""
    known = EvalEpisode._field_defaults
    return EvalEpisode(**{k: raw.get(k, known[k]) if k in known else raw[k] for k in EvalEpisode._fields})


def read_rows(path: Path) -> list[EvalEpisode]:
    """The rows of an ``episodes.jsonl`` (a last line cut short by a kill is dropped)."""
    rows: list[EvalEpisode] = []
    if not path.exists():
        return rows
    lines = path.read_text().splitlines()
    for i, line in enumerate(lines):
        try:
            rows.append(_row_from_json(json.loads(line)))
        except (json.JSONDecodeError, KeyError, TypeError) as err:
            if i == len(lines) - 1:
                break
            raise UsageError(f"{path}: line {i + 1} is not an evaluation row ({err}); use --fresh") from err
    return rows


def _settings_record(
    cfg: EvalConfig, entries: list[MethodEntry], base: dict[str, Any], sizes: tuple[EnvironmentSize, ...]
) -> dict[str, Any]:
    """What a resumed evaluation must match: the settings, the methods, the episode settings and the
    environments as resolved (a corpus whose held-out windows changed is another evaluation)."""
    return {
        "config": asdict(cfg) | {"workers": None},
        "environments": [list(e) for e in sizes],
        "methods": [[e.label, e.method, str(e.checkpoint or "")] for e in entries],
        "episode": base | {"steps": cfg.move_budget},
    }


def _prepare(out_dir: Path, record: dict[str, Any], fresh: bool) -> list[EvalEpisode]:
    """Create or reopen the output folder; return the rows already done."""
    out_dir.mkdir(parents=True, exist_ok=True)
    settings, rows_path = out_dir / SETTINGS_FILE, out_dir / ROWS_FILE
    if fresh:
        rows_path.unlink(missing_ok=True)
        settings.unlink(missing_ok=True)
        shutil.rmtree(out_dir / MAPS_DIR, ignore_errors=True)
        shutil.rmtree(out_dir / DECISIONS_DIR, ignore_errors=True)
    if settings.exists():
        old = json.loads(settings.read_text())
        if old != json.loads(json.dumps(record)):
            raise UsageError(
                f"{out_dir} holds an evaluation with other settings; "
                "pass --fresh to start over or another --out"
            )
    else:
        settings.write_text(json.dumps(record, indent=2) + "\n")
    rows = read_rows(rows_path)
    with rows_path.open("w") as fh:  # rewrite without a cut-short last line
        for row in rows:
            fh.write(json.dumps(row._asdict()) + "\n")
    return rows


def _append(fh: Any, row: EvalEpisode) -> None:
    fh.write(json.dumps(row._asdict()) + "\n")
    fh.flush()
    os.fsync(fh.fileno())


def run_evaluation(
    cfg: EvalConfig,
    entries: list[MethodEntry],
    out_dir: Path,
    *,
    fresh: bool = False,
    progress: bool = True,
) -> list[EvalEpisode]:
    """Run every (method, episode) of ``cfg`` not yet in ``out_dir``; return all rows in protocol order."""
    from tqdm import tqdm

    if not entries:
        raise UsageError("nothing to evaluate: give --methods or --checkpoint")
    base = episode_base(entries)
    sizes = cfg.environment_sizes()
    sources = {e.label: e for e in sizes}
    keys = episode_keys(cfg, sizes)
    check_held_out(entries, keys, sources)
    done = {r.key: r for r in _prepare(Path(out_dir), _settings_record(cfg, entries, base, sizes), fresh)}
    examples = set(example_keys(keys).values())
    recorded = set(dependence_keys(keys))
    tasks = [
        (
            e,
            k,
            sources[k.env],
            map_file(out_dir, k.env, e.label) if k in examples else None,
            decisions_file(out_dir, e.label, k) if k in recorded and selects_parameters(e) else None,
        )
        for k in keys
        for e in entries
        if (e.label, *k) not in done
    ]
    workers = cfg.workers or os.cpu_count() or 1
    bar = tqdm(
        total=len(keys) * len(entries),
        initial=len(done),
        desc="evaluate",
        unit="episode",
        disable=not progress,
    )
    with (Path(out_dir) / ROWS_FILE).open("a") as fh:
        for row in execute(tasks, cfg.move_budget, base, workers):
            _append(fh, row)
            done[row.key] = row
            bar.update()
    bar.close()
    rows = [done[(e.label, *k)] for e in entries for k in keys]
    write_table(rows, Path(out_dir) / TABLE_FILE)
    return rows


def execute(tasks: list[tuple], steps: int, base: dict[str, Any], workers: int) -> Iterable[EvalEpisode]:
    """Yield rows as episodes finish (:func:`rlpomcp.pool.imap_unordered`: in this process for one worker,
    else in a spawned pool); a task is (entry, key[, source, map path, decisions path])."""
    from rlpomcp.pool import imap_unordered

    return imap_unordered(run_one, [(t[0], t[1], steps, base, *t[2:]) for t in tasks], workers)


def write_table(rows: list[EvalEpisode], path: Path) -> Path:
    """Write the rows as parquet (list columns stay lists)."""
    import pandas as pd

    frame = pd.DataFrame([r._asdict() for r in rows], columns=list(EvalEpisode._fields))
    tmp = path.with_suffix(".parquet.tmp")
    frame.to_parquet(tmp, index=False)
    os.replace(tmp, path)
    return path
