"""An experiment's training results as tables: episode return against env steps, one column per method.

Read through Tune's own ``ResultGrid`` (``tune.Tuner.restore(<storage>/<name>, trainable=SettingsPPO)``,
the experiment's latest run), so the numbers are the ones Tune recorded: ``env_runners/episode_return_mean``
(the RL return, normalised reward) and ``planner/env_return`` (the objective summed over an episode), at
each update's ``num_env_steps_sampled_lifetime``. Across seeds of a method: mean and standard deviation, as
the RL Zoo's benchmark tables give them.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path
from typing import Any

from rlpomcp.errors import UsageError

#: Result columns of the tables.
RETURN = "env_runners/episode_return_mean"
OBJECTIVE = "planner/env_return"
ENV_STEPS = "num_env_steps_sampled_lifetime"
#: At most this many update rows in the reward-vs-env-steps table (the last update always shown).
MAX_ROWS = 10


def load_results(exp: Any, root: Path | None = None, storage: str | None = None) -> Any:
    """Tune's ``ResultGrid`` of experiment ``exp`` (:class:`~rlpomcp.experiments.config.ExperimentConfig`)
    from its storage root; a one-line error when it was never trained there."""
    from ray import tune

    from rlpomcp.experiments.storage import experiment_uri, local_copy
    from rlpomcp.experiments.train import SettingsPPO
    from rlpomcp.roots import project_root

    uri = experiment_uri(exp, root, storage)
    if not tune.Tuner.can_restore(uri):
        raise UsageError(f"no Tune results at {uri}; train it first: rlpomcp experiment {exp.name}")
    folder = local_copy(uri, project_root(root) / "runs" / ".cache")
    return tune.Tuner.restore(str(folder), trainable=SettingsPPO).get_results()


def _mean_std(values: list[float]) -> str:
    finite = [v for v in values if v == v]
    if not finite:
        return "n/a"
    mean = sum(finite) / len(finite)
    if len(finite) == 1:
        return f"{mean:.3f}"
    std = math.sqrt(sum((v - mean) ** 2 for v in finite) / (len(finite) - 1))
    return f"{mean:.3f} +/- {std:.3f}"


def _curves(grid: Any) -> list[tuple[str, int, Any]]:
    out = []
    for result in grid:
        config = result.config or {}
        method = str(config.get("env_config", {}).get("method", "?"))
        frame = result.metrics_dataframe
        if frame is None or frame.empty or "training_iteration" not in frame:
            continue
        out.append((method, int(config.get("seed") or 0), frame.sort_values("training_iteration")))
    return out


def reward_table(curves: list[tuple[str, int, Any]], column: str = RETURN) -> str:
    """Text table: one row per update (at most :data:`MAX_ROWS`, evenly spaced, the last included), the env
    steps reached, and per method the mean (+/- std over seeds) of ``column``."""
    methods = list(dict.fromkeys(m for m, _, _ in curves))
    by_update: dict[int, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    steps: dict[int, list[float]] = defaultdict(list)
    for method, _, frame in curves:
        for _, row in frame.iterrows():
            it = int(row["training_iteration"])
            by_update[it][method].append(float(row.get(column, float("nan"))))
            steps[it].append(float(row.get(ENV_STEPS, float("nan"))))
    updates = sorted(by_update)
    if len(updates) > MAX_ROWS:
        picks = {updates[round(i * (len(updates) - 1) / (MAX_ROWS - 1))] for i in range(MAX_ROWS)}
        updates = sorted(picks)
    width = max([18, *(len(m) + 2 for m in methods)])
    lines = [f"{'update':>6}  {'env steps':>10}  " + "".join(f"{m:>{width}}" for m in methods)]
    for it in updates:
        env_steps = [s for s in steps[it] if s == s]
        shown = f"{int(sorted(env_steps)[len(env_steps) // 2]):>10}" if env_steps else f"{'n/a':>10}"
        cells = "".join(f"{_mean_std(by_update[it].get(m, [])):>{width}}" for m in methods)
        lines.append(f"{it:>6}  {shown}  {cells}")
    return "\n".join(lines)


def trials_table(curves: list[tuple[str, int, Any]]) -> str:
    """Text table: one row per trial with its last update, env steps, last and best return, objective."""
    head = ("method", "seed", "updates", "env steps", "return", "best", "objective")
    lines = ["{:<24} {:>4} {:>7} {:>10} {:>9} {:>9} {:>10}".format(*head)]
    for method, seed, frame in curves:
        last = frame.iloc[-1]
        ret = frame.get(RETURN)
        objective = float(last.get(OBJECTIVE, float("nan")))
        lines.append(
            f"{method:<24} {seed:>4} {int(last['training_iteration']):>7} "
            f"{int(last.get(ENV_STEPS, 0) or 0):>10} "
            f"{float(last.get(RETURN, float('nan'))):>9.3f} "
            f"{(float(ret.max()) if ret is not None else float('nan')):>9.3f} {objective:>10.3f}"
        )
    return "\n".join(lines)


def summary_table(exp: Any, root: Path | None = None, storage: str | None = None) -> str:
    """What ``rlpomcp experiment NAME --summary`` prints: the reward-vs-env-steps table (RL return and the
    objective) and the per-trial table of the experiment's latest run."""
    curves = _curves(load_results(exp, root, storage))
    if not curves:
        raise UsageError(f"experiment {exp.name} has no trial with a reported update yet")
    return "\n".join(
        [
            f"experiment {exp.name}: episode return ({RETURN}), mean +/- std over seeds",
            reward_table(curves, RETURN),
            "",
            f"objective summed over an episode ({OBJECTIVE})",
            reward_table(curves, OBJECTIVE),
            "",
            trials_table(curves),
        ]
    )
