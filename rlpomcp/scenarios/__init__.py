"""The scenario families of the paper, built by name and seed.

A scenario spec is ``family`` or ``family:variant`` (``bay-camera:topobathy``). Each family declares its
variants statically so that ``rlpomcp scenarios`` lists them without loading data; its builder is
imported only when a world is built.

Builders have the signature ``build(variant: str | None, seed: int, split: str) -> World`` where
``split`` is ``"train"`` or ``"test"`` (held-out) and ``variant=None`` lets the family draw one per seed.

Layer 8 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``, ``registry``, ``argtypes``, ``tracking``, ``objectives``, ``base``, ``records``,
``methods``, ``data``, ``world``, ``belief``); never a layer above.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from rlpomcp.errors import UsageError
from rlpomcp.registry import Registry, choose
from rlpomcp.world.base import World

SPLITS = ("train", "test")


@dataclass(frozen=True)
class ScenarioFamily:
    """One family: a name, what it is, its variants and where its builder lives (``module:function``).

    ``split`` names a ``module:function`` returning a printable description of the train/held-out split
    (for families whose split comes from the corpus).
    """

    name: str
    description: str
    variants: tuple[str, ...]
    builder: str
    split: str | None = None
    windows: str | None = None
    """``module:function(variant, split) -> list`` enumerating the family's windows (glider families)."""

    def describe_split(self) -> str:
        """The family's train/held-out split as text."""
        if self.split is None:
            return f"{self.name}: no corpus split (worlds are drawn by seed; see the builder's docstring)"
        module, _, attr = self.split.partition(":")
        return getattr(importlib.import_module(module), attr)()

    def _check(self, variant: str | None, split: str) -> None:
        if variant is not None and variant not in self.variants:
            raise UsageError(
                f"scenario {self.name!r} has no variant {variant!r}; variants: {', '.join(self.variants)}"
            )
        choose("split", split, SPLITS)

    def build(
        self,
        variant: str | None,
        seed: int,
        split: str,
        dataset: str | None = None,
        window: int | None = None,
    ) -> World:
        """Build one world of this family (``dataset`` / ``window`` name a glider window exactly)."""
        self._check(variant, split)
        module, _, attr = self.builder.partition(":")
        builder = getattr(importlib.import_module(module), attr)
        if dataset is None and window is None:
            return builder(variant, int(seed), split)
        if self.windows is None:
            raise UsageError(
                f"scenario {self.name!r} has no corpus windows; --dataset/--window apply to "
                f"ocean-ctd and lake-chlorophyll"
            )
        return builder(variant, int(seed), split, dataset=dataset, window=window)

    def list_windows(self, variant: str | None, split: str) -> list:
        """The family's windows of ``split`` in seed order (UsageError for families without a corpus)."""
        self._check(variant, split)
        if self.windows is None:
            raise UsageError(f"scenario {self.name!r} has no corpus windows (worlds are drawn by seed)")
        module, _, attr = self.windows.partition(":")
        return getattr(importlib.import_module(module), attr)(variant, split)


SCENARIOS: Registry[ScenarioFamily] = Registry("scenario")
for _family in (
    ScenarioFamily(
        "ocean-ctd",
        "real glider CTD windows (~1 km, 25 m lattice, 6 moves in 3-D, along-path sensing); the sensor "
        "is drawn per episode",
        ("temperature", "salinity", "conductivity"),
        "rlpomcp.scenarios.ocean:build_ocean_ctd",
        "rlpomcp.scenarios.ocean:describe_ocean_split",
        "rlpomcp.scenarios.ocean:list_ocean_windows",
    ),
    ScenarioFamily(
        "lake-chlorophyll",
        "chlorophyll fluorescence of real glider deployments (a sensor never used in training), 3 m "
        "lattice, along-path sensing; each window rescaled to [0, 1] from its own units",
        ("chlorophyll",),
        "rlpomcp.scenarios.lake:build_lake_chlorophyll",
        "rlpomcp.scenarios.lake:describe_lake_split",
        "rlpomcp.scenarios.lake:list_lake_windows",
    ),
    ScenarioFamily(
        "bay-camera",
        "2-D raster with non-water masked, 4 moves, camera-footprint sensing at discrete poses",
        ("srtm", "topobathy"),
        "rlpomcp.scenarios.bay:build_bay_camera",
    ),
    ScenarioFamily(
        "light-field",
        "the paper's field trial simulated: 15 x 15 grid 0.5 m apart, two 1440-lm lights, reflecting walls",
        ("two-lights",),
        "rlpomcp.scenarios.light:build_light_field",
    ),
):
    SCENARIOS.register(_family.name, _family, _family.description)


def parse_spec(spec: str) -> tuple[ScenarioFamily, str | None]:
    """Split ``family[:variant]`` and look the family up (UsageError naming the families if unknown)."""
    name, _, variant = spec.partition(":")
    return SCENARIOS.get(name), (variant or None)


def make_world(
    spec: str, seed: int, split: str = "test", dataset: str | None = None, window: int | None = None
) -> World:
    """Build the world named by ``spec`` for ``seed`` (held-out split by default).

    ``dataset`` (and ``window``, its index among that deployment's windows) choose exactly that glider
    window; ``info["window_id"]`` names it (``<dataset>/<variable>/<index>``).
    """
    family, variant = parse_spec(spec)
    return family.build(variant, seed, split, dataset, window)


def list_windows(spec: str, split: str = "test") -> list:
    """The windows of ``spec`` on ``split`` in seed order: seed ``k`` builds entry ``k``
    (:class:`~rlpomcp.scenarios.common.WindowRef`: ``window_id``, dataset, variable, index, seed...)."""
    family, variant = parse_spec(spec)
    return family.list_windows(variant, split)
