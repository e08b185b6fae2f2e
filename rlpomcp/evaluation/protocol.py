"""Which episodes an evaluation runs: environments, worlds, seeds and objectives, the same for every method.

The **world** (a held-out window or raster, ``make_world(spec, world, "test")``) is separate from the
**episode seed**: seed ``s`` of world ``w`` is ``1000 * w + s``. Every method runs exactly the list
:func:`episode_keys` returns, so any two methods are paired episode by episode. :data:`SIZES` names the
sizes (``quick``, ``paper``, ``full``); a size's glider worlds of :data:`ALL_WORLDS` are counted at run time
from the split, so a growing corpus is evaluated whole. Besides the named environments an evaluation can
run on an ingested ``dataset`` or on a raster ``world`` with its ``mask``. The paper's design and how each
family reads the world index: docs/design/evaluation.md ("The protocol")."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from rlpomcp.errors import UsageError
from rlpomcp.methods import REFERENCE_METHOD, classical_methods
from rlpomcp.objectives import OBJECTIVE_NAMES, OBJECTIVES

#: The classical methods every evaluation runs beside the trained ones.
CLASSICAL_METHODS = classical_methods()
#: Baselines the paired differences are taken against.
BASELINES = (REFERENCE_METHOD, "tuned-pomcp", "searched-pomcp")
#: A size's world count meaning "every held-out window of the split" (glider families; counted at run time).
ALL_WORLDS = 0
#: The protocol's move budget.
PROTOCOL_MOVES = 50
#: Glider families: their worlds are windows of the corpus split.
GLIDER_FAMILIES = ("ocean-ctd", "lake-chlorophyll")
#: Environment label of a user raster (``--world``).
RASTER_SPEC = "bay-camera"


class EnvironmentSize(NamedTuple):
    """How many worlds and seeds per world one environment gets, and where its worlds come from.

    Attributes:
        spec: the scenario spec (``bay-camera:srtm``).
        worlds: worlds run (:data:`ALL_WORLDS`: every held-out window of a glider family).
        seeds: episode seeds per world.
        dataset: an ingested deployment whose windows are the worlds ("" for the held-out split's).
        raster: a user raster file the worlds are built over ("" for none).
        mask: the raster's mask rule (``land:>0``).
        pool: the glider windows the worlds are spread over (0: the worlds are ``0 .. worlds - 1``).
    """

    spec: str
    worlds: int
    seeds: int
    dataset: str = ""
    raster: str = ""
    mask: str = ""
    pool: int = 0

    def world_indices(self) -> list[int]:
        """The world indices run: ``worlds`` of them spread evenly over the ``pool`` windows from window 0
        (a split's windows come grouped by deployment and in time order, so the first few would all be one
        deployment's, one stretch of it), else ``0 .. worlds - 1``."""
        if self.pool <= self.worlds:
            return list(range(self.worlds))
        return [i * self.pool // self.worlds for i in range(self.worlds)]

    @property
    def label(self) -> str:
        """The environment's name in tables, rows and figures."""
        if self.raster:
            return f"raster[{Path(self.raster).name}]"
        if self.dataset:
            return f"{self.spec}[{self.dataset}]"
        return self.spec


#: Named evaluation sizes (``--size``): environments with their worlds and seeds, and the move budget.
SIZES: dict[str, tuple[tuple[EnvironmentSize, ...], int]] = {
    "quick": (
        (
            EnvironmentSize("ocean-ctd", 3, 1),
            EnvironmentSize("lake-chlorophyll", 1, 1),
            EnvironmentSize("bay-camera:srtm", 1, 1),
            EnvironmentSize("bay-camera:topobathy", 1, 1),
            EnvironmentSize("light-field", 1, 1),
        ),
        PROTOCOL_MOVES,
    ),
    "paper": (
        (
            EnvironmentSize("ocean-ctd", 30, 1),
            EnvironmentSize("lake-chlorophyll", 5, 3),
            EnvironmentSize("bay-camera:srtm", 2, 3),
            EnvironmentSize("bay-camera:topobathy", 2, 3),
            EnvironmentSize("light-field", 1, 3),
        ),
        PROTOCOL_MOVES,
    ),
    "full": (
        (
            EnvironmentSize("ocean-ctd", ALL_WORLDS, 2),
            EnvironmentSize("lake-chlorophyll", ALL_WORLDS, 1),
            EnvironmentSize("bay-camera:srtm", 10, 2),
            EnvironmentSize("bay-camera:topobathy", 10, 2),
            EnvironmentSize("light-field", 10, 2),
        ),
        PROTOCOL_MOVES,
    ),
}


def held_out_windows(spec: str) -> int:
    """How many distinct held-out windows glider family ``spec`` has in the corpus now."""
    from rlpomcp.scenarios import list_windows

    return len(list_windows(spec, "test"))


def dataset_split(dataset: str) -> str:
    """The side of the split (``train`` or ``test``) that ingested deployment ``dataset`` lies on."""
    from rlpomcp.data.corpus import corpus_entries

    for entry in corpus_entries():
        if entry.dataset_id == dataset:
            return "test" if entry.held_out else "train"
    raise UsageError(f"--dataset {dataset!r} is not a kept dataset of the store; see `rlpomcp data list`")


def dataset_windows(dataset: str) -> dict[str, int]:
    """Per glider family, how many windows ``dataset`` has (families without any are left out)."""
    from rlpomcp.scenarios import list_windows

    split = dataset_split(dataset)
    counts = {spec: sum(r.dataset == dataset for r in list_windows(spec, split)) for spec in GLIDER_FAMILIES}
    return {spec: n for spec, n in counts.items() if n}


@dataclass(frozen=True)
class EvalConfig:
    """The evaluation protocol's settings (the ``evaluation:`` section of an experiment file).

    Attributes:
        size: a named size of :data:`SIZES` (``quick``, ``paper`` or ``full``).
        environments: restrict to these environment specs of the size (empty: all of them).
        objectives: objectives run on every (world, seed).
        methods: classical methods evaluated beside the trained checkpoints; ``searched-pomcp@SOURCE``
            runs searched-pomcp with the parameters of SOURCE (a file or a scenario's search), labelled so.
        steps: move budget per episode (0: the size's; a checkpoint's own budget is not forced on it).
        worlds: override the worlds per environment (0: the size's).
        seeds: override the seeds per world (0: the size's).
        workers: processes running episodes (0: one per CPU core).
        enabled: run the evaluation after training at all.
        dataset: evaluate on this ingested deployment's windows instead of the size's environments.
        world: evaluate on this raster file (a bay-camera world over it) instead of the size's environments.
        mask: the mask rule of ``world`` (``land:>0``), as ``simulate --world`` takes it.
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
    dataset: str = ""
    world: str = ""
    mask: str = ""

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
        self._check_sources()

    def _check_sources(self) -> None:
        """The user-data sources: one at a time, not with ``environments``, a raster with a mask."""
        if self.dataset and self.world:
            raise UsageError("give --dataset or --world, not both")
        if (self.dataset or self.world) and self.environments:
            raise UsageError("--dataset / --world replace the size's environments; drop --environments")
        if self.mask and not self.world:
            raise UsageError("--mask applies to --world only")
        if self.world:
            if not self.mask:
                raise UsageError("--world needs --mask, e.g. --mask 'land:>0' (values above 0 are masked)")
            if not Path(self.world).is_file():
                raise UsageError(f"--world {self.world}: no such file; give a .npy, GeoTIFF or netCDF grid")
            from rlpomcp.scenarios.user_raster import parse_mask

            parse_mask(self.mask)

    @property
    def move_budget(self) -> int:
        """Moves per episode."""
        return self.steps or SIZES[self.size][1]

    def environment_sizes(self) -> tuple[EnvironmentSize, ...]:
        """The environments run, with the overrides applied and every count resolved (the corpus is read
        for :data:`ALL_WORLDS` and for ``dataset``)."""
        sized = {e.spec: e for e in SIZES[self.size][0]}
        if self.world:
            like = sized["bay-camera:srtm"]
            return (
                EnvironmentSize(
                    RASTER_SPEC,
                    self.worlds or like.worlds,
                    self.seeds or like.seeds,
                    raster=str(Path(self.world).resolve()),
                    mask=self.mask,
                ),
            )
        if self.dataset:
            found = dataset_windows(self.dataset)
            if not found:
                raise UsageError(
                    f"--dataset {self.dataset!r} has no windows of {' or '.join(GLIDER_FAMILIES)} "
                    "(too short, or no variable they use); see `rlpomcp windows --scenario ocean-ctd`"
                )
            out = []
            for spec, n in found.items():
                e = sized[spec]
                want = self.worlds or (e.worlds if e.worlds != ALL_WORLDS else n)
                size = EnvironmentSize(
                    spec, min(want, n), self.seeds or e.seeds, dataset=self.dataset, pool=n
                )
                out.append(size)
            return tuple(out)
        chosen = [e for e in sized.values() if not self.environments or e.spec in self.environments]
        out = []
        for e in chosen:
            worlds = self.worlds or e.worlds
            pool = held_out_windows(e.spec) if e.spec in GLIDER_FAMILIES or worlds == ALL_WORLDS else 0
            if worlds == ALL_WORLDS:
                worlds = pool
            out.append(EnvironmentSize(e.spec, worlds, self.seeds or e.seeds, pool=pool))
        return tuple(out)

    def sources(self) -> dict[str, EnvironmentSize]:
        """The environments run, by their label (what rows and keys name them by)."""
        return {e.label: e for e in self.environment_sizes()}


class EpisodeKey(NamedTuple):
    """One episode of the protocol: the same for every method (what pairs them)."""

    env: str
    world: int
    objective: str
    seed: int


def build_world(source: EnvironmentSize, world: int):
    """World ``world`` of an environment: a held-out one, a window of ``source.dataset``, or the user's
    raster with start pose ``world``."""
    from rlpomcp.scenarios import make_world

    if source.raster:
        from rlpomcp.scenarios.user_raster import build_user_raster_world

        return build_user_raster_world(source.raster, source.mask, world)
    if source.dataset:
        return make_world(source.spec, world, dataset_split(source.dataset), dataset=source.dataset)
    return make_world(source.spec, world, "test")


def episode_seed(world: int, seed: int) -> int:
    """The episode seed of seed index ``seed`` on world ``world``."""
    return 1000 * int(world) + int(seed)


def episode_keys(cfg: EvalConfig, sizes: tuple[EnvironmentSize, ...] | None = None) -> list[EpisodeKey]:
    """Every (environment, world, objective, seed) of ``cfg`` (of ``sizes`` if given: the resolved
    :meth:`EvalConfig.environment_sizes`), in a fixed order."""
    return [
        EpisodeKey(e.label, w, objective, episode_seed(w, s))
        for e in (cfg.environment_sizes() if sizes is None else sizes)
        for w in e.world_indices()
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

    Methods and checkpoints resolve as :class:`~rlpomcp.rl.runner.MethodRunner` resolves them: a learned
    method named among ``classical`` without a checkpoint of its own runs its shipped policy. Two
    checkpoints of one method are labelled ``method@<trial directory>`` so both stay in the table; a
    ``searched-pomcp@path/to/FILE.json`` is labelled ``searched-pomcp@FILE.json``.
    """
    from rlpomcp.rl.runner import MethodRunner

    entries: list[MethodEntry] = []
    learned = [(MethodRunner.resolve(None, c).method, Path(c)) for c in checkpoints]
    for name in dict.fromkeys(classical):
        shipped = MethodRunner.resolve(name).checkpoint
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
