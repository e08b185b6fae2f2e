"""Which episodes an evaluation runs: environments, worlds, seeds and objectives, the same for every method.

The paper's design: Ocean-CTD over 30 held-out trajectories (one seed each); Lake-Chlorophyll as 5 datasets
x 3 seeds; Bay-Camera as 2 images x 3 seeds (each variant); the field trial (light-field) as its one world
x 3 seeds. The **world** (a held-out window or raster, ``make_world(spec, world, "test")``) is separate from
the **episode seed** (belief seeding, policy sampling): seed ``s`` of world ``w`` is ``1000 * w + s``.

Every method runs exactly the list :func:`episode_keys` returns, so any two methods are paired episode by
episode. :data:`SIZES` names the sizes: ``quick`` (tests, the quickstart) and ``paper``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from rlpomcp.errors import UsageError
from rlpomcp.methods import classical_methods
from rlpomcp.objectives import OBJECTIVE_NAMES, OBJECTIVES

#: The classical methods every evaluation runs beside the trained ones.
CLASSICAL_METHODS = classical_methods()
#: Baselines the paired differences are taken against.
BASELINES = ("naive-pomcp", "tuned-pomcp", "searched-pomcp")


class EnvironmentSize(NamedTuple):
    """How many held-out worlds and seeds per world one environment gets."""

    spec: str
    worlds: int
    seeds: int


#: Named evaluation sizes (``--size``): environments with their worlds and seeds, and the move budget.
SIZES: dict[str, tuple[tuple[EnvironmentSize, ...], int]] = {
    "quick": (
        (
            EnvironmentSize("ocean-ctd", 3, 1),
            EnvironmentSize("lake-chlorophyll", 2, 1),
            EnvironmentSize("bay-camera:srtm", 1, 1),
            EnvironmentSize("bay-camera:topobathy", 1, 1),
            EnvironmentSize("light-field", 1, 2),
        ),
        20,
    ),
    "paper": (
        (
            EnvironmentSize("ocean-ctd", 30, 1),
            EnvironmentSize("lake-chlorophyll", 5, 3),
            EnvironmentSize("bay-camera:srtm", 2, 3),
            EnvironmentSize("bay-camera:topobathy", 2, 3),
            EnvironmentSize("light-field", 1, 3),
        ),
        50,
    ),
}


@dataclass(frozen=True)
class EvalConfig:
    """The evaluation protocol's settings (the ``evaluation:`` section of an experiment file).

    Attributes:
        size: a named size of :data:`SIZES` (``quick`` or ``paper``).
        environments: restrict to these environment specs of the size (empty: all of them).
        objectives: objectives run on every (world, seed).
        methods: classical methods evaluated beside the trained checkpoints; ``searched-pomcp@SOURCE``
            runs searched-pomcp with the parameters of SOURCE (a file or a scenario's search), labelled so.
        steps: move budget per episode (0: the size's; a checkpoint's own budget is not forced on it).
        worlds: override the worlds per environment (0: the size's).
        seeds: override the seeds per world (0: the size's).
        workers: processes running episodes (0: one per CPU core).
        enabled: run the evaluation after training at all.
    """

    size: str = "quick"
    environments: tuple[str, ...] = ()
    objectives: tuple[str, ...] = OBJECTIVE_NAMES
    methods: tuple[str, ...] = CLASSICAL_METHODS
    steps: int = 0
    worlds: int = 0
    seeds: int = 0
    workers: int = 0
    enabled: bool = True

    def __post_init__(self) -> None:
        for key in ("environments", "objectives", "methods"):
            value = getattr(self, key)
            object.__setattr__(self, key, (value,) if isinstance(value, str) else tuple(value))
        if self.size not in SIZES:
            raise UsageError(f"evaluation.size: unknown size {self.size!r}; known sizes: {', '.join(SIZES)}")
        known = [e.spec for e in SIZES[self.size][0]]
        for spec in self.environments:
            if spec not in known:
                raise UsageError(
                    f"evaluation.environments: {spec!r} is not an environment of size {self.size!r}; "
                    f"known: {', '.join(known)}"
                )
        if not self.objectives:
            raise UsageError("evaluation.objectives: give at least one objective")
        for name in self.objectives:
            if name not in OBJECTIVES:
                raise UsageError(
                    f"evaluation.objectives: unknown objective {name!r}; "
                    f"known: {', '.join(OBJECTIVES.names())}"
                )
        from rlpomcp.errors import DataError
        from rlpomcp.methods import check_method

        for name in self.methods:
            try:
                check_method(name)
            except (UsageError, DataError) as err:
                raise type(err)(f"evaluation.methods: {err}") from None
        for key in ("steps", "worlds", "seeds", "workers"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise UsageError(f"evaluation.{key}={value!r} must be an integer >= 0 (0: the default)")
        if self.steps > 10_000:
            raise UsageError(f"evaluation.steps={self.steps} is beyond the 10,000-move limit")

    @property
    def move_budget(self) -> int:
        """Moves per episode."""
        return self.steps or SIZES[self.size][1]

    def environment_sizes(self) -> tuple[EnvironmentSize, ...]:
        """The environments run, with the overrides applied."""
        chosen = [e for e in SIZES[self.size][0] if not self.environments or e.spec in self.environments]
        return tuple(EnvironmentSize(e.spec, self.worlds or e.worlds, self.seeds or e.seeds) for e in chosen)


class EpisodeKey(NamedTuple):
    """One episode of the protocol: the same for every method (what pairs them)."""

    env: str
    world: int
    objective: str
    seed: int


def episode_seed(world: int, seed: int) -> int:
    """The episode seed of seed index ``seed`` on world ``world``."""
    return 1000 * int(world) + int(seed)


def episode_keys(cfg: EvalConfig) -> list[EpisodeKey]:
    """Every (environment, world, objective, seed) of ``cfg``, in a fixed order."""
    return [
        EpisodeKey(e.spec, w, objective, episode_seed(w, s))
        for e in cfg.environment_sizes()
        for w in range(e.worlds)
        for objective in cfg.objectives
        for s in range(e.seeds)
    ]


class MethodEntry(NamedTuple):
    """One evaluated method: its label in tables, its registered name and its checkpoint (learned ones)."""

    label: str
    method: str
    checkpoint: Path | None = None


def method_entries(classical: tuple[str, ...], checkpoints: list[Path]) -> list[MethodEntry]:
    """The classical methods plus one entry per checkpoint (its method read from its run settings).

    A learned method named among ``classical`` without a checkpoint of its own runs its shipped policy
    (:func:`rlpomcp.rl.policies.checkpoint_for`). Two checkpoints of one method are labelled
    ``method@<trial directory>`` so both stay in the table; a ``searched-pomcp@path/to/FILE.json`` is
    labelled ``searched-pomcp@FILE.json``.
    """
    from rlpomcp.rl.policies import checkpoint_for
    from rlpomcp.rl.settings import read_settings

    entries: list[MethodEntry] = []
    learned = [(read_settings(c).method, Path(c)) for c in checkpoints]
    for name in dict.fromkeys(classical):
        shipped = checkpoint_for(name, None)
        if shipped is not None:
            if name not in {m for m, _ in learned}:
                learned.append((name, shipped))
            continue
        base, _, source = name.partition("@")
        label = f"{base}@{Path(source).name}" if source else name
        if any(e.label == label for e in entries):
            raise UsageError(f"{name!r} would be labelled {label!r} like another method; rename a file")
        entries.append(MethodEntry(label, name))
    counts: dict[str, int] = {}
    for method, _ in learned:
        counts[method] = counts.get(method, 0) + 1
    for method, path in learned:
        label = method if counts[method] == 1 else f"{method}@{_trial_dir(path)}"
        if any(e.label == label for e in entries):
            raise UsageError(f"{label} is given twice; pass each method or checkpoint once")
        entries.append(MethodEntry(label, method, path))
    return entries


def _trial_dir(checkpoint: Path) -> str:
    """The trial directory's name of a checkpoint (or the checkpoint's own name)."""
    path = Path(checkpoint).resolve()
    return path.parent.name if path.name.startswith("checkpoint_") else path.name
