"""Ocean-CTD: real glider CTD windows of about 1 km, a 25 m lattice, 6 moves in 3-D, along-path sensing.

The sensor (temperature, salinity or conductivity, among those with windows on the requested side of the
split) and the window are drawn from the seed when no variant is given. Windows: 1,000 m extent, at
least 50 samples, a long side of at least 250 m. Lattice at most 40 x 8 x 8 poses (x along the window's
minimum bounding box, y across it, depth); the vertical spacing spans the window's depth range in up to
8 levels. Split, mask and field: :mod:`rlpomcp.scenarios.common`.
"""

from __future__ import annotations

from rlpomcp.data.windows import WindowConfig
from rlpomcp.scenarios.common import (
    DEFAULT_SPLIT_SEED,
    GliderScenario,
    WindowRef,
    build_glider_world,
    describe_split,
    list_glider_windows,
)
from rlpomcp.world.base import World

OCEAN_CTD = GliderScenario(
    name="ocean-ctd",
    variables=("temperature", "salinity", "conductivity"),
    spacing=25.0,
    window=WindowConfig(extent=1000.0, min_points=50, min_span=250.0),
)


def build_ocean_ctd(
    variant: str | None, seed: int, split: str, *, dataset: str | None = None, window: int | None = None
) -> World:
    """One Ocean-CTD world for ``seed`` on the ``train`` or ``test`` (held-out) side of the split."""
    return build_glider_world(OCEAN_CTD, variant, seed, split, dataset=dataset, window=window)


def list_ocean_windows(variant: str | None, split: str) -> list[WindowRef]:
    """The windows of ``split`` in seed order (see :func:`rlpomcp.scenarios.common.list_glider_windows`)."""
    return list_glider_windows(OCEAN_CTD, variant, split)


def describe_ocean_split(split_seed: int = DEFAULT_SPLIT_SEED) -> str:
    """The Ocean-CTD train/held-out split, printable."""
    return describe_split(OCEAN_CTD, split_seed)
