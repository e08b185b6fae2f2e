"""Lake-Chlorophyll: glider chlorophyll fluorescence, small scale, 3 m lattice, along-path sensing.

Chlorophyll is a sensor never used in training (Ocean-CTD draws temperature, salinity, conductivity).
The split is by whole deployments (:mod:`rlpomcp.data.split`): the held-out deployments (SG542, pinned,
and those the hash rule holds out) are held out for Ocean-CTD too, so a lake-chlorophyll test window is
never from a deployment trained on. Units differ between deployments (raw fluorometer counts, mg m-3):
every window is rescaled to [0, 1] from its own range, and ``info["units"]`` / ``info["rescaled"]`` say
from which units.
Windows: 120 m extent (40 poses of 3 m), at least 20 fluorescence samples, a long side of at least 30 m,
samples no deeper than 150 m (below it the raw signal sits at the sensor's dark count, ~53, with no
structure). Lattice at most 40 x 8 x 8 poses, vertical spacing spanning the window's depth range.
Split, mask and field: :mod:`rlpomcp.scenarios.common`.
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

LAKE_CHLOROPHYLL = GliderScenario(
    name="lake-chlorophyll",
    variables=("chlorophyll",),
    spacing=3.0,
    window=WindowConfig(extent=120.0, min_points=20, min_span=30.0, max_depth=150.0),
)


def build_lake_chlorophyll(
    variant: str | None, seed: int, split: str, *, dataset: str | None = None, window: int | None = None
) -> World:
    """One Lake-Chlorophyll world for ``seed`` on the ``train`` or ``test`` (held-out) side of the split."""
    return build_glider_world(LAKE_CHLOROPHYLL, variant, seed, split, dataset=dataset, window=window)


def list_lake_windows(variant: str | None, split: str) -> list[WindowRef]:
    """The windows of ``split`` in seed order (see :func:`rlpomcp.scenarios.common.list_glider_windows`)."""
    return list_glider_windows(LAKE_CHLOROPHYLL, variant, split)


def describe_lake_split(split_seed: int = DEFAULT_SPLIT_SEED) -> str:
    """The Lake-Chlorophyll train/held-out split, printable."""
    return describe_split(LAKE_CHLOROPHYLL, split_seed)
