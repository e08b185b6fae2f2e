"""Bay-Camera worlds: water only, one connected region, camera footprints, deterministic seeds."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest

from rlpomcp.scenarios import make_world
from rlpomcp.scenarios.bay import (
    SRTM_WINDOW_PX,
    depth_field,
    load_srtm,
    load_topobathy,
    srtm_windows,
)

VARIANTS = ["srtm", "topobathy"]


def _reachable(world) -> set[int]:
    seen, queue = {world.start}, deque([world.start])
    while queue:
        for nxt in world.lattice.transitions[queue.popleft()]:
            if nxt >= 0 and int(nxt) not in seen:
                seen.add(int(nxt))
                queue.append(int(nxt))
    return seen


@pytest.mark.parametrize("variant", VARIANTS)
def test_every_free_pose_is_reachable_from_the_start(variant):
    world = make_world(f"bay-camera:{variant}", 1)
    assert _reachable(world) == set(world.lattice.free_indices().tolist())


@pytest.mark.parametrize("variant", VARIANTS)
def test_the_workspace_is_not_a_rectangle_and_the_lattice_is_20_to_40_poses_a_side(variant):
    world = make_world(f"bay-camera:{variant}", 0)
    assert all(20 <= n <= 40 for n in world.lattice.shape)
    assert 0.2 < world.lattice.free.mean() < 0.9


@pytest.mark.parametrize("variant", VARIANTS)
def test_same_seed_same_world_and_seeds_vary_the_start(variant):
    a, b = make_world(f"bay-camera:{variant}", 3), make_world(f"bay-camera:{variant}", 3)
    assert a.name == b.name and a.start == b.start
    assert np.array_equal(a.lattice.free, b.lattice.free)
    starts = {make_world(f"bay-camera:{variant}", s).start for s in range(6)}
    assert len(starts) > 1


def test_topobathy_masks_land_and_free_poses_lie_over_water():
    heights = load_topobathy()
    world = make_world("bay-camera:topobathy", 0)
    stride = world.info["stride_px"]
    gx, gy = np.nonzero(world.lattice.free)
    assert np.all(heights[gx * stride, gy * stride] <= 0.0)
    land = np.argwhere(heights[::stride, ::stride] > 0)
    assert not world.lattice.free[land[:, 0], land[:, 1]].any()


def test_topobathy_is_north_up_with_the_deep_pacific_in_the_south_west():
    heights = load_topobathy()
    nx, ny = heights.shape
    assert heights[: nx // 4, : ny // 4].min() < -1000.0  # off Cape Flattery / Juan de Fuca mouth
    assert heights[nx // 2 :, ny // 2 :].min() > -600.0  # the Strait of Georgia is shallower


def test_field_is_depth_rescaled_to_unit_range_and_zero_on_land():
    world = make_world("bay-camera:topobathy", 0)
    heights = load_topobathy()
    land = np.argwhere(heights > 0)[:50].astype(float) * world.info["pixel_size_m"]
    assert np.allclose(world.sense(land), 0.0)
    points, truth = world.evaluation_points()
    assert truth.min() >= 0.0 and truth.max() <= 1.0


def test_depth_field_hand_example():
    water, depth, deepest = depth_field(2.0, np.array([[0.0, 1.0], [2.0, 5.0]]))
    assert water.tolist() == [[True, True], [True, False]]
    assert np.allclose(depth, [[1.0, 0.5], [0.0, 0.0]]) and deepest == 2.0


def test_srtm_water_is_the_lowest_half_of_the_window():
    world = make_world("bay-camera:srtm", 2)
    tile = load_srtm()
    x0, y0 = (int(v[1:].split("-")[0]) for v in world.info["window_px"].split(","))
    window = tile[x0 : x0 + SRTM_WINDOW_PX, y0 : y0 + SRTM_WINDOW_PX]
    level = world.info["flood_level"]
    assert np.mean(window <= level) == pytest.approx(0.5, abs=0.01)
    stride = world.info["stride_px"]
    gx, gy = np.nonzero(world.lattice.free)
    assert np.all(window[gx * stride, gy * stride] <= level)


def test_srtm_windows_keep_clear_of_the_flat_sea():
    tile = load_srtm()
    sea = tile <= tile.min() + 0.5
    for split in ("train", "test"):
        for x0, y0 in srtm_windows(split):
            assert sea[x0 : x0 + SRTM_WINDOW_PX, y0 : y0 + SRTM_WINDOW_PX].mean() < 0.02


def test_srtm_train_and_test_windows_never_share_a_pixel():
    train = np.zeros((360, 360), dtype=bool)
    for x0, y0 in srtm_windows("train"):
        train[x0 : x0 + SRTM_WINDOW_PX, y0 : y0 + SRTM_WINDOW_PX] = True
    for x0, y0 in srtm_windows("test"):
        assert not train[x0 : x0 + SRTM_WINDOW_PX, y0 : y0 + SRTM_WINDOW_PX].any()
    assert make_world("bay-camera:srtm", 0, "train").info["split"] == "train"


def test_no_variant_draws_one_per_seed():
    variants = {make_world("bay-camera", s).info["variant"] for s in range(8)}
    assert variants == {"srtm", "topobathy"}
