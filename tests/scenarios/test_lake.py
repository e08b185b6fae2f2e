"""Lake-Chlorophyll worlds: SG542 fluorescence, 3 m lattice, deterministic per seed."""

from __future__ import annotations

import numpy as np

from rlpomcp.scenarios import make_world
from rlpomcp.scenarios.common import plan_split, window_pool
from rlpomcp.scenarios.lake import LAKE_CHLOROPHYLL, describe_lake_split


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
    assert w.lattice.spacing[0] == w.lattice.spacing[1] == 3.0 and w.lattice.n_moves == 6
    assert w.lattice.free.ravel()[w.start]
    lo, hi = w.info["value_range"]
    assert 0 < lo < hi


def test_lake_seeds_give_different_windows_of_a_time_block_split():
    names = {make_world("lake-chlorophyll", s, "test").name for s in range(10)}
    assert len(names) >= 3
    plan = plan_split(LAKE_CHLOROPHYLL, "chlorophyll")
    assert plan.mode == "time-blocks" and len(plan.test) == 1
    test_rows = range(plan.test[0].start, plan.test[0].stop)
    for w in window_pool(LAKE_CHLOROPHYLL, "chlorophyll", "train"):
        assert w.rows[1] <= test_rows.start or w.rows[0] >= test_rows.stop
    assert "chlorophyll (split by time-blocks)" in describe_lake_split()
