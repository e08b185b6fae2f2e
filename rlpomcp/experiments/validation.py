"""The validation curve: every K updates the deterministic policy plays a fixed set of validation episodes
from training-side windows outside the training pool, paired against the control.

The curve is what checkpoint selection reads (:func:`best_checkpoint`), so the held-out side is never
used to pick a policy. Each validation point is the mean paired difference ``100 * (learned - control) /
scale_obj`` (the paired-control reward's unit: percent of the control's mean gain over random moves on the
training pool) with a 95 % bootstrap CI over validation windows (each window's objectives and seeds
averaged first). It is a result key ``validation/...`` (so MLflow shows ``validation/paired_change``)
and a figure (:func:`validation_figure`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from rlpomcp.errors import UsageError
from rlpomcp.methods import REFERENCE_METHOD
from rlpomcp.rl.checkpoint import best_validated, validation_score

if TYPE_CHECKING:
    from rlpomcp.rl.envs import EnvConfig


@dataclass(frozen=True)
class ValidationConfig:
    """The ``validation:`` section of an experiment.

    Attributes:
        every: play the validation episodes every ``every`` updates (0: never). Checkpoints are taken at
            the same updates, so that every validation point has its checkpoint.
        windows: validation windows, taken in turn from each training-side deployment among the windows
            outside the training pool (:func:`rlpomcp.rl.envs.pool_windows`).
        seeds: episode seeds per (window, objective).
        control: the fixed-parameter method the policy is paired against (empty: the env's
            ``reward.control``, else ``naive-pomcp``).
    """

    every: int = 0
    windows: int = 12
    seeds: int = 1
    control: str = ""

    def __post_init__(self) -> None:
        for name in ("every", "windows", "seeds"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise UsageError(f"validation.{name}={value!r} must be an integer >= 0")
        if self.every and (self.windows < 2 or self.seeds < 1):
            raise UsageError("validation needs windows >= 2 and seeds >= 1 (a CI needs two windows)")


class ValidationPoint(NamedTuple):
    """One point of the curve.

    Attributes:
        paired_change: mean paired difference against the control, in percent of its gain over random.
        ci_low: lower end of its 95 % CI (over windows).
        ci_high: upper end.
        episodes: episodes played.
        windows: windows they came from.
    """

    paired_change: float
    ci_low: float
    ci_high: float
    episodes: int
    windows: int

    def metrics(self) -> dict[str, float]:
        """The result keys (``validation/<name>`` in MLflow)."""
        return {k: float(v) for k, v in self._asdict().items()}


def validation_env_config(env_config: Mapping[str, Any] | EnvConfig, cfg: ValidationConfig) -> EnvConfig:
    """The env settings the validation episodes use: the training env's (an ``EnvConfig``, or RLlib's
    ``env_config`` dict of one), with the control of ``cfg``, one seed pool and the training pool's
    scales."""
    from dataclasses import replace

    from rlpomcp.rl.envs import EnvConfig

    env = env_config if isinstance(env_config, EnvConfig) else EnvConfig.from_dict(env_config)
    control = cfg.control or env.reward.control or REFERENCE_METHOD
    reward = replace(
        env.reward, control=control, scales=dict(env.reward.scales) if control == env.reward.control else {}
    )
    return replace(env, reward=reward, seeds_per_world=max(cfg.seeds, 1))


def validation_keys(env, cfg: ValidationConfig) -> list:
    """The validation episodes: ``cfg.windows`` training-side windows outside the training pool, balanced
    over deployments, x the env's objectives x ``cfg.seeds`` seeds."""
    from rlpomcp.rl.envs import pool_windows

    windows = pool_windows(env.scenario, env.split, cfg.windows, "balanced", exclude=env.windows())
    if len(windows) < 2:
        raise UsageError(
            f"validation: fewer than 2 {env.split} windows of {env.scenario} lie outside the training pool "
            f"(env.world_pool={env.world_pool}); lower world_pool or validation.windows"
        )
    return env.episode_keys(windows)


def validation_scales(env, keys: Sequence, cache) -> dict[str, float]:
    """The scales of the paired difference: the env's (the training pool's), else measured on ``keys``."""
    return dict(env.reward.scales) or cache.scales(keys)


def play_validation(policy: Any, env, keys: Sequence, cache, scales: dict[str, float]) -> ValidationPoint:
    """Play ``policy`` on every validation key and pair it with the control. ``policy`` is a move policy
    (the deterministic learned one)."""
    from rlpomcp.evaluation.stats import mean_ci
    from rlpomcp.ipp import run_episode
    from rlpomcp.scenarios import make_world

    per_window: dict[int, list[float]] = {}
    worlds: dict[int, Any] = {}
    for key in keys:
        if key.world not in worlds:
            worlds[key.world] = make_world(env.scenario, key.world, env.split)
        trace = run_episode(worlds[key.world], policy, env.episode_config(key.objective), key.seed)
        control = cache.get(key)
        diff = 100.0 * (math.fsum(trace.rewards) - math.fsum(control.rewards)) / scales[key.objective]
        per_window.setdefault(key.world, []).append(diff)
    units = np.array([np.mean(v) for v in per_window.values()])
    ci = mean_ci(units)
    return ValidationPoint(ci.value, ci.low, ci.high, len(keys), len(units))


def _flat(metrics: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in metrics.items():
        if isinstance(value, dict):
            out.update({f"{key}/{k}": v for k, v in _flat(value).items()})
        else:
            out[key] = value
    return out


def best_checkpoint(pairs: Sequence[tuple[Any, dict[str, Any]]]) -> tuple[Any, dict[str, Any]] | None:
    """Of Tune's ``(checkpoint, metrics)`` pairs (``Result.best_checkpoints``), the one with the highest
    ``validation/paired_change`` (the later one on a tie); None when no checkpoint has a validation point."""
    changes = [_flat(metrics or {}).get("validation/paired_change") for _, metrics in pairs]
    best = best_validated([validation_score({"validation": {"paired_change": v}}) for v in changes])
    return None if best is None else pairs[best]


def validation_curve(rows: Sequence[dict[str, Any]]) -> list[tuple[int, int, ValidationPoint]]:
    """``(iteration, env steps, point)`` of every result row (Tune's result dicts) that has a point."""
    out = []
    for row in rows:
        flat = _flat(row)
        value = flat.get("validation/paired_change")
        if isinstance(value, (int, float)) and math.isfinite(value):
            point = ValidationPoint(*(float(flat[f"validation/{k}"]) for k in ValidationPoint._fields))
            out.append(
                (
                    int(flat.get("training_iteration", 0)),
                    int(flat.get("num_env_steps_sampled_lifetime", 0)),
                    point,
                )
            )
    return out


def validation_figure(curves: dict[str, list[tuple[int, int, ValidationPoint]]], out: Path) -> Path | None:
    """The validation curves (mean paired difference against the control with its 95 % CI band, against
    env steps), one line per trial; None when no trial has a point."""
    curves = {k: v for k, v in curves.items() if v}
    if not curves:
        return None
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.6), constrained_layout=True)
    for label, curve in sorted(curves.items()):
        steps = np.array([s for _, s, _ in curve])
        mean = np.array([p.paired_change for _, _, p in curve])
        low = np.array([p.ci_low for _, _, p in curve])
        high = np.array([p.ci_high for _, _, p in curve])
        (line,) = ax.plot(steps, mean, marker="o", ms=3, label=label)
        ax.fill_between(steps, low, high, color=line.get_color(), alpha=0.2)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("env steps")
    ax.set_ylabel("paired difference vs control\n(% of control's gain over random)")
    ax.set_title("validation (training-side windows outside the training pool), 95 % CI")
    ax.legend(fontsize=7)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
