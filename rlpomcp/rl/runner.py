"""One way to run a method: (method, checkpoint, overrides) -> episode settings, move policy, held-out check.

``simulate``, ``evaluate``, ``deploy``, inference and the parameter search all build a :class:`MethodRunner`
with :meth:`MethodRunner.resolve`; their commands only parse arguments. The **checkpoint** is the one given,
else a learned method's shipped policy (:func:`~rlpomcp.rl.policies.checkpoint_for`), else none; the
**method** is the checkpoint's (a method given must agree), else the one given, else the caller's default;
the **episode settings** are the checkpoint's :class:`~rlpomcp.rl.settings.RunSettings` (only the move
budget may differ: :data:`~rlpomcp.rl.settings.FIXED_EPISODE_FIELDS`), else
:data:`~rlpomcp.base.EPISODE_DEFAULTS` with the overrides; the **policy** comes from
:func:`~rlpomcp.methods.make_policy`; a world from a deployment the checkpoint trained on is refused
(:meth:`~rlpomcp.rl.settings.RunSettings.check_world`). Every refusal is one
:class:`~rlpomcp.errors.UsageError` line."""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from rlpomcp.base import EpisodeConfig, MethodOptions, MovePolicy, PlannerParams
from rlpomcp.errors import UsageError
from rlpomcp.methods import METHODS, make_policy, sourced_methods, split_method
from rlpomcp.rl.policies import checkpoint_for
from rlpomcp.rl.settings import FIXED_EPISODE_FIELDS, RunSettings, read_settings

__all__ = ["EPISODE_OVERRIDES", "MethodRunner", "resolve_method"]

#: The episode settings a run may override (the objective is chosen per episode).
EPISODE_OVERRIDES = tuple(f.name for f in fields(EpisodeConfig) if f.name != "objective")


def resolve_method(method: str | None, checkpoint: Path | str | None, default: str | None = None) -> str:
    """The method to run: the one ``checkpoint`` was trained as (``method`` may be left out, and must agree
    when given), else ``method``, else ``default`` (UsageError when none is given)."""
    if checkpoint is None:
        if not (method or default):
            raise UsageError("give --method (or a --checkpoint, whose method is read from it)")
        return str(method or default)
    trained = read_settings(checkpoint).method
    if method and method != trained:
        raise UsageError(
            f"checkpoint {checkpoint} was trained as {trained!r}, not {method!r}; "
            f"drop --method or pass {trained}"
        )
    return trained


@dataclass(frozen=True)
class MethodRunner:
    """A method resolved to run (see the module docstring for the rule).

    Attributes:
        method: the method as registered, with its ``@SOURCE`` when it has one.
        checkpoint: the trained checkpoint (a learned method's, shipped or given), None for the others.
        overrides: the episode settings set explicitly (keys of :data:`EPISODE_OVERRIDES`).
        params: fixed planner parameters replacing the method's own (``simulate --params``).
        params_source: searched-pomcp's parameters file (``--params-file``).
        settings: the checkpoint's run settings (None without a checkpoint).
    """

    method: str
    checkpoint: Path | None = None
    overrides: dict[str, Any] = field(default_factory=dict)
    params: PlannerParams | None = None
    params_source: str | None = None
    settings: RunSettings | None = None

    @classmethod
    def resolve(
        cls,
        method: str | None,
        checkpoint: Path | str | None = None,
        overrides: dict[str, Any] | None = None,
        *,
        params: PlannerParams | None = None,
        params_file: Path | str | None = None,
        default: str | None = None,
    ) -> MethodRunner:
        """Resolve ``method`` and ``checkpoint`` and check ``overrides`` against the checkpoint's run
        settings (entries that are None are unset). ``default`` is the method when neither is given."""
        overrides = {k: v for k, v in (overrides or {}).items() if v is not None}
        unknown = sorted(set(overrides) - set(EPISODE_OVERRIDES))
        if unknown:
            raise ValueError(f"not episode settings: {unknown}; known: {EPISODE_OVERRIDES}")
        path = checkpoint_for(method, checkpoint)
        if path is not None and not path.exists():
            raise UsageError(f"checkpoint {path} does not exist")
        name = resolve_method(method, path, default)
        settings = read_settings(path) if path is not None else None
        source = None if params_file is None else str(params_file)
        runner = cls(name, path, overrides, params, source, settings)
        runner.episode_config()
        if params_file is not None and METHODS.get(split_method(name)[0]).source_check is None:
            raise UsageError(f"--params-file applies to {' and '.join(sourced_methods())}, not {name!r}")
        return runner

    def episode_config(self, objective: str | None = None) -> EpisodeConfig:
        """The settings of an episode for ``objective`` (default: the episode default's)."""
        objective = objective or EpisodeConfig().objective
        if self.settings is None:
            return EpisodeConfig(**{**self.overrides, "objective": objective})
        config = self.settings.episode_config(objective, self.overrides.get("steps"))
        fixed = {k: v for k, v in self.overrides.items() if k in FIXED_EPISODE_FIELDS}
        self.settings.check_episode(replace(config, **fixed), "this run")
        return config

    def fixed_episode(self) -> dict[str, Any]:
        """The episode settings a checkpoint fixes (:data:`~rlpomcp.rl.settings.FIXED_EPISODE_FIELDS`), as
        this runner's episodes use them."""
        config = self.episode_config()
        return {k: getattr(config, k) for k in FIXED_EPISODE_FIELDS}

    def options(self) -> MethodOptions:
        """What the method's factory is given."""
        return MethodOptions(checkpoint=self.checkpoint, params=self.params, params_source=self.params_source)

    def policy(self) -> MovePolicy:
        """A new move policy of the method."""
        return make_policy(self.method, self.options())

    def check_world(self, world: Any) -> None:
        """UsageError (one line) if ``world`` comes from a deployment the checkpoint was trained on."""
        if self.settings is not None:
            self.settings.check_world(world)
