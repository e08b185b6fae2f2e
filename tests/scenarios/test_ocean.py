"""Ocean-CTD worlds: deterministic per seed, varied across seeds, a split that never overlaps."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest

from rlpomcp.data.corpus import check_not_trained_on, split_record
from rlpomcp.data.windows import WindowConfig
from rlpomcp.errors import DataError, UsageError
from rlpomcp.scenarios import list_windows, make_world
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
    assert w.info["window_id"].startswith(w.info["source_id"] + "/temperature/")
    values = w.evaluation_points()[1]
    assert values.min() >= 0.0 and values.max() <= 1.0 and np.ptp(values) > 0.2


@pytest.mark.parametrize("variable", ["temperature", "salinity", "conductivity"])
def test_split_never_shares_a_deployment_or_rows(variable):
    plan = plan_split(OCEAN_CTD, variable)
    train, test = {p.trajectory_id for p in plan.train}, {p.trajectory_id for p in plan.test}
    assert train and test and not train & test and plan.mode == "deployment"
    for side, ids in (("train", train), ("test", test)):
        spans = sorted((w.trajectory_id, w.rows) for w in window_pool(OCEAN_CTD, variable, side))
        assert {t for t, _ in spans} <= ids
        for (ta, a), (tb, b) in zip(spans, spans[1:], strict=False):
            assert ta != tb or a[1] <= b[0]


def test_held_out_ocean_windows_are_at_least_thirty_distinct_and_seeds_pick_them_in_order():
    refs = list_windows("ocean-ctd", "test")
    ids = [r.window_id for r in refs]
    assert len(ids) == len(set(ids)) >= 30
    assert len([r for r in refs if r.variable == "temperature"]) >= 30
    worlds = [make_world("ocean-ctd", k, "test") for k in (0, 1, 2, len(refs))]
    assert [w.info["window_id"] for w in worlds[:3]] == ids[:3]
    assert worlds[3].info["window_id"] == ids[0] and worlds[3].info["pass"] == 1


def test_dataset_and_window_pick_exactly_that_window():
    w = make_world("ocean-ctd:temperature", 0, "test", dataset="sg005_isr_2008", window=3)
    assert w.info["window_id"] == "sg005_isr_2008/temperature/3" and w.info["source_id"] == "sg005_isr_2008"
    with pytest.raises(UsageError, match="not 999"):
        make_world("ocean-ctd:temperature", 0, "test", dataset="sg005_isr_2008", window=999)
    with pytest.raises(UsageError, match="no test windows"):
        make_world("ocean-ctd:temperature", 0, "test", dataset="sg249_nanoos_2024", window=0)


def test_a_world_of_the_training_split_is_refused_against_its_record():
    record = split_record()
    check_not_trained_on(make_world("ocean-ctd", 0, "test"), record)
    with pytest.raises(UsageError, match="trained on"):
        check_not_trained_on(make_world("ocean-ctd", 0, "train"), record)
    assert len(record["fingerprint"]) == 12 and "sha256" in record["rule"]


def test_the_split_is_printable():
    text = describe_ocean_split()
    assert "temperature (split by deployment)" in text and "held-out windows in all" in text


def test_building_again_is_fast():
    make_world("ocean-ctd", 11, "train")
    t0 = time.perf_counter()
    for s in range(5):
        make_world("ocean-ctd", s, "train")
    assert (time.perf_counter() - t0) / 5 < 0.2


def test_mask_keeps_only_poses_near_samples_and_within_their_depths():
    w = make_world("ocean-ctd:salinity", 1, "test")
    pool = window_pool(OCEAN_CTD, "salinity", "test")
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
