"""Lake-Chlorophyll worlds: SG542 fluorescence, 3 m lattice, deterministic per seed."""

from __future__ import annotations

import numpy as np

from rlpomcp.scenarios import make_world
from rlpomcp.scenarios.common import plan_split, window_pool
from rlpomcp.scenarios.lake import LAKE_CHLOROPHYLL, describe_lake_split
from rlpomcp.scenarios.ocean import OCEAN_CTD


def test_same_seed_builds_the_same_lake_world():
    a, b = make_world("lake-chlorophyll", 2), make_world("lake-chlorophyll", 2)
    probe = a.lattice.positions(a.lattice.free_indices())
    assert a.name == b.name and a.start == b.start
    assert np.array_equal(a.lattice.free, b.lattice.free)
    assert np.array_equal(a.field(probe), b.field(probe))


def test_lake_world_is_chlorophyll_on_a_3_m_lattice():
    w = make_world("lake-chlorophyll", 0, "test")
    assert w.info["variable"] == "chlorophyll" and w.info["units"] == "counts"
    assert w.info["source_id"] == "SG542" and w.sensor.name == "along-path"
    assert "rescaled to [0, 1]" in w.info["rescaled"] and "counts" in w.info["rescaled"]
    assert w.lattice.spacing[0] == w.lattice.spacing[1] == 3.0 and w.lattice.n_moves == 6
    assert w.lattice.free.ravel()[w.start]
    lo, hi = w.info["value_range"]
    assert 0 < lo < hi


def test_lake_seeds_give_distinct_windows_and_its_held_out_deployments_are_never_ocean_training():
    names = {make_world("lake-chlorophyll", s, "test").name for s in range(10)}
    assert len(names) == 10
    lake = plan_split(LAKE_CHLOROPHYLL, "chlorophyll")
    assert lake.mode == "deployment" and {p.trajectory_id for p in lake.test} >= {"SG542"}
    for variable in ("temperature", "salinity", "conductivity"):
        ocean_train = {p.trajectory_id for p in plan_split(OCEAN_CTD, variable).train}
        assert not ocean_train & {p.trajectory_id for p in lake.test}
    assert {w.trajectory_id for w in window_pool(LAKE_CHLOROPHYLL, "chlorophyll", "train")}.isdisjoint(
        {p.trajectory_id for p in lake.test}
    )
    assert "chlorophyll (split by deployment)" in describe_lake_split()
