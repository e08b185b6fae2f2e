"""Ocean-CTD worlds: deterministic per seed, varied across seeds, a split that never overlaps."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest

from rlpomcp.data.windows import WindowConfig
from rlpomcp.errors import DataError
from rlpomcp.scenarios import make_world
from rlpomcp.scenarios.common import build_glider_world, plan_split, window_pool
from rlpomcp.scenarios.ocean import OCEAN_CTD, describe_ocean_split


def _probe(world):
    lo = world.lattice.origin
    hi = lo + (np.array(world.lattice.shape) - 1) * world.lattice.spacing
    return np.random.default_rng(0).uniform(lo, hi, size=(200, 3))


@pytest.mark.parametrize("split", ["train", "test"])
def test_same_seed_builds_the_same_world(split):
    a, b = make_world("ocean-ctd", 4, split), make_world("ocean-ctd", 4, split)
    assert a.name == b.name and a.start == b.start and a.info == b.info
    assert np.array_equal(a.lattice.free, b.lattice.free) and np.array_equal(
        a.lattice.origin, b.lattice.origin
    )
    assert np.array_equal(a.field(_probe(a)), b.field(_probe(b)))


def test_different_seeds_draw_different_windows_and_sensors():
    worlds = [make_world("ocean-ctd", s, "test") for s in range(12)]
    assert len({w.name for w in worlds}) >= 6
    assert {w.info["variable"] for w in worlds} == {"temperature", "salinity", "conductivity"}


def test_world_has_the_paper_lattice_and_provenance():
    w = make_world("ocean-ctd:temperature", 0, "test")
    lat = w.lattice
    assert lat.ndim == 3 and lat.n_moves == 6 and w.sensor.name == "along-path"
    assert lat.spacing[0] == lat.spacing[1] == 25.0
    assert all(n <= m for n, m in zip(lat.shape, (40, 8, 8), strict=True)) and lat.shape[2] == 8
    assert lat.free.ravel()[w.start] and lat.free.sum() >= 50
    assert w.info["scenario"] == "ocean-ctd" and w.info["variable"] == "temperature"
    assert w.info["units"] == "degC" and w.info["split"] == "test" and w.info["split_seed"] == 0
    assert isinstance(w.info["window_index"], int) and w.info["source_id"]
    values = w.evaluation_points()[1]
    assert values.min() >= 0.0 and values.max() <= 1.0 and np.ptp(values) > 0.2


@pytest.mark.parametrize("variable", ["temperature", "salinity", "conductivity"])
@pytest.mark.parametrize("split_seed", [0, 1, 2])
def test_split_never_shares_rows_or_windows(variable, split_seed):
    plan = plan_split(OCEAN_CTD, variable, split_seed)
    rows = {side: {(p.trajectory_id, r) for p in pieces for r in range(p.start, p.stop)}
            for side, pieces in (("train", plan.train), ("test", plan.test))}  # fmt: skip
    assert rows["train"] and rows["test"] and not rows["train"] & rows["test"]
    for side in ("train", "test"):
        spans = sorted((w.trajectory_id, w.rows) for w in window_pool(OCEAN_CTD, variable, side, split_seed))
        for (ta, a), (tb, b) in zip(spans, spans[1:], strict=False):
            assert ta != tb or a[1] <= b[0]
        assert all((t, r[0]) in rows[side] and (t, r[1] - 1) in rows[side] for t, r in spans)
    expected = "time-blocks" if variable == "conductivity" else "deployment"
    assert plan.mode == expected


def test_split_is_a_function_of_its_seed_and_printable():
    seeds = {plan_split(OCEAN_CTD, "temperature", s).test for s in range(6)}
    assert len(seeds) >= 2
    text = describe_ocean_split(0)
    assert "split seed 0" in text and "temperature (split by deployment)" in text and "windows" in text


def test_building_again_is_fast():
    make_world("ocean-ctd", 11, "train")
    t0 = time.perf_counter()
    for s in range(5):
        make_world("ocean-ctd", s, "train")
    assert (time.perf_counter() - t0) / 5 < 0.2


def test_mask_keeps_only_poses_near_samples_and_within_their_depths():
    w = make_world("ocean-ctd:salinity", 1, "test")
    pool = window_pool(OCEAN_CTD, "salinity", "test", 0)
    window = pool[w.info["window_index"]]
    lat = w.lattice
    free = lat.positions(lat.free_indices())
    dz = lat.spacing[2]
    reach = OCEAN_CTD.reach * OCEAN_CTD.spacing
    for p in free[:: max(1, len(free) // 60)]:
        near = np.hypot(*(window.points[:, :2] - p[:2]).T) <= reach
        assert near.any()
        assert window.points[near, 2].min() - dz - 1e-9 <= p[2] <= window.points[near, 2].max() + dz + 1e-9
    assert np.linalg.norm(lat.positions(w.start) - window.points[0]) < 2 * np.linalg.norm(lat.spacing)


def test_a_variable_without_windows_is_a_clear_data_error():
    strict = replace(OCEAN_CTD, window=WindowConfig(extent=1000.0, min_points=10**6, min_span=250.0))
    with pytest.raises(DataError, match="ocean-ctd:temperature has no test windows"):
        build_glider_world(strict, "temperature", 0, "test")
