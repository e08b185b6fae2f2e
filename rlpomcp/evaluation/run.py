"""Run the protocol's episodes for every method, on every core, resumably.

Each finished episode is appended as one JSON line to ``episodes.jsonl`` in the output folder (flushed and
synced), so a killed evaluation resumed with the same settings runs only what is missing and never counts
an episode twice; a line cut short by the kill is dropped. At the end the rows are written, in the
protocol's fixed order, to ``episodes.parquet``. The settings of a run are kept in ``evaluation.json``;
resuming into a folder that holds another evaluation is refused.

Episodes run in a pool of spawned processes (``workers``; one per core by default), each limited to one
BLAS / torch thread, each caching its worlds and policies. ``workers=1`` runs in this process.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict
from functools import lru_cache
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from rlpomcp.base import EPISODE_DEFAULTS
from rlpomcp.errors import UsageError
from rlpomcp.evaluation.protocol import EpisodeKey, EvalConfig, MethodEntry, episode_keys
from rlpomcp.records import Decision, EvalEpisode

ROWS_FILE = "episodes.jsonl"
TABLE_FILE = "episodes.parquet"
SETTINGS_FILE = "evaluation.json"
#: Row fields that measure time: they differ between runs of the same episode.
TIMING_FIELDS = ("plan_wall_s",)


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
    from rlpomcp.rl.settings import FIXED_EPISODE_FIELDS, read_settings

    base = {k: getattr(EPISODE_DEFAULTS, k) for k in FIXED_EPISODE_FIELDS}
    seen: tuple[str, dict[str, Any]] | None = None
    for entry in entries:
        if entry.checkpoint is None:
            continue
        fixed = {k: read_settings(entry.checkpoint).episode[k] for k in FIXED_EPISODE_FIELDS}
        if seen is not None and fixed != seen[1]:
            raise UsageError(
                f"{seen[0]} was trained with {seen[1]} but {entry.label} with {fixed}: "
                "evaluate them separately"
            )
        seen = (entry.label, fixed)
    return dict(seen[1]) if seen else base


def check_held_out(entries: list[MethodEntry], keys: list[EpisodeKey]) -> None:
    """UsageError (one line) if any evaluation world comes from a deployment a checkpoint was trained on."""
    from rlpomcp.rl.settings import read_settings

    worlds = list(dict.fromkeys((k.env, k.world) for k in keys))
    for entry in entries:
        if entry.checkpoint is not None:
            settings = read_settings(entry.checkpoint)
            for env, world in worlds:
                settings.check_world(_world(env, world))


@lru_cache(maxsize=16)
def _world(env: str, world: int):
    from rlpomcp.scenarios import make_world

    return make_world(env, world, "test")


@lru_cache(maxsize=32)
def _policy(method: str, checkpoint: str):
    from rlpomcp.methods import MethodOptions, make_policy

    return make_policy(method, MethodOptions(checkpoint=Path(checkpoint) if checkpoint else None))


def run_one(entry: MethodEntry, key: EpisodeKey, steps: int, base: dict[str, Any]) -> EvalEpisode:
    """Run one protocol episode of one method (the one episode loop) and return its row."""
    from rlpomcp.ipp import EpisodeConfig, run_episode

    world = _world(key.env, key.world)
    policy = _TimedPolicy(_policy(entry.method, str(entry.checkpoint or "")))
    config = EpisodeConfig(steps=steps, objective=key.objective, **base)
    trace = run_episode(world, policy, config, key.seed)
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
        **{name: getattr(trace, name) for name in same},
        **params,
    )


def _exit_with_parent(parent: int, every_s: float = 1.0) -> None:
    """Exit this worker once its parent is gone (a killed evaluation would otherwise leave idle workers
    blocked on the pool's queue forever)."""
    while os.getppid() == parent:
        time.sleep(every_s)
    os._exit(0)


def _init_worker() -> None:
    """One thread per worker (the pool already uses every core); the worker exits with its parent."""
    import threading

    from threadpoolctl import threadpool_limits

    threading.Thread(target=_exit_with_parent, args=(os.getppid(),), daemon=True).start()
    threadpool_limits(1)
    try:
        import torch
    except ImportError:  # torch is a dependency; a broken install shows up when a learned method loads
        return
    torch.set_num_threads(1)


def _row_from_json(raw: dict[str, Any]) -> EvalEpisode:
    return EvalEpisode(**{k: raw[k] for k in EvalEpisode._fields})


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


def _settings_record(cfg: EvalConfig, entries: list[MethodEntry], base: dict[str, Any]) -> dict[str, Any]:
    return {
        "config": asdict(cfg) | {"workers": None},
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
    keys = episode_keys(cfg)
    check_held_out(entries, keys)
    done = {r.key: r for r in _prepare(Path(out_dir), _settings_record(cfg, entries, base), fresh)}
    tasks = [(e, k) for k in keys for e in entries if (e.label, *k) not in done]
    workers = cfg.workers or os.cpu_count() or 1
    bar = tqdm(
        total=len(keys) * len(entries),
        initial=len(done),
        desc="evaluate",
        unit="episode",
        disable=not progress,
    )
    with (Path(out_dir) / ROWS_FILE).open("a") as fh:
        for row in _execute(tasks, cfg.move_budget, base, workers):
            _append(fh, row)
            done[row.key] = row
            bar.update()
    bar.close()
    rows = [done[(e.label, *k)] for e in entries for k in keys]
    write_table(rows, Path(out_dir) / TABLE_FILE)
    return rows


def _execute(
    tasks: list[tuple[MethodEntry, EpisodeKey]], steps: int, base: dict[str, Any], workers: int
) -> Iterable[EvalEpisode]:
    """Yield rows as episodes finish (in this process for one worker, else in a spawned pool)."""
    if workers <= 1 or len(tasks) <= 1:
        for entry, key in tasks:
            yield run_one(entry, key, steps, base)
        return
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"), initializer=_init_worker)
    try:
        pending: set[Future] = set()
        queue = iter(tasks)
        for entry, key in queue:
            pending.add(pool.submit(run_one, entry, key, steps, base))
            if len(pending) >= 2 * workers:
                break
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                yield future.result()
                nxt = next(queue, None)
                if nxt is not None:
                    pending.add(pool.submit(run_one, nxt[0], nxt[1], steps, base))
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def write_table(rows: list[EvalEpisode], path: Path) -> Path:
    """Write the rows as parquet (list columns stay lists)."""
    import pandas as pd

    frame = pd.DataFrame([r._asdict() for r in rows], columns=list(EvalEpisode._fields))
    tmp = path.with_suffix(".parquet.tmp")
    frame.to_parquet(tmp, index=False)
    os.replace(tmp, path)
    return path
