"""plot_episode draws 2-D and 3-D worlds to a PNG of a readable size."""

from __future__ import annotations

import numpy as np

from rlpomcp.baselines import Lawnmower
from rlpomcp.ipp import EpisodeConfig, run_episode
from rlpomcp.plot import plot_episode
from rlpomcp.scenarios import make_world
from rlpomcp.world.base import World
from rlpomcp.world.lattice import Lattice
from rlpomcp.world.sensors import AlongPath

PNG = b"\x89PNG\r\n\x1a\n"


def _size(path) -> tuple[int, int]:
    header = path.read_bytes()[:24]
    return int.from_bytes(header[16:20], "big"), int.from_bytes(header[20:24], "big")


def test_a_masked_2d_world_plots(tmp_path):
    world = make_world("bay-camera:topobathy", 0)
    trace = run_episode(world, Lawnmower(), EpisodeConfig(steps=2), seed=0)
    out = plot_episode(world, trace, tmp_path / "bay.png")
    assert out.read_bytes()[:8] == PNG
    width, height = _size(out)
    assert width >= 600 and height >= 500


def test_a_3d_world_plots_a_plan_view_and_a_depth_section(tmp_path):
    free = np.ones((6, 4, 5), dtype=bool)
    free[:, :, 4] = False  # seabed
    lattice = Lattice(origin=np.zeros(3), spacing=np.array([25.0, 25.0, 10.0]), free=free)
    world = World("toy3d", lambda p: p[:, 2] / 40.0, lattice, AlongPath(2), 0)
    trace = run_episode(world, Lawnmower(), EpisodeConfig(steps=8), seed=0)
    out = plot_episode(world, trace, tmp_path / "ocean.png")
    width, height = _size(out)
    assert out.read_bytes()[:8] == PNG and height > width


def test_a_pose_map_shows_values_at_the_free_poses_of_the_plan_view_level(tmp_path):
    from matplotlib.figure import Figure

    from rlpomcp.plot import draw_pose_map

    free = np.ones((6, 4, 5), dtype=bool)
    free[:, :, 4] = False
    free[0, 0, :] = False
    lattice = Lattice(origin=np.zeros(3), spacing=np.array([25.0, 25.0, 10.0]), free=free)
    world = World("toy3d", lambda p: p[:, 2] / 40.0, lattice, AlongPath(2), 5)
    values = np.arange(free.sum(), dtype=float)
    ax = Figure().subplots()
    mesh = draw_pose_map(ax, world, values, 5, [6, 7])  # poses (0, 1, z) for z = 0, 1, 2: median depth 1
    shown = np.ma.filled(mesh.get_array(), np.nan).reshape(4, 6).T  # back to (x, y)
    grid = np.full(free.size, np.nan)
    grid[lattice.free_indices()] = values
    expected = grid.reshape(free.shape)[:, :, 1]
    assert np.isnan(shown[0, 0]) and np.allclose(shown[1:, :], expected[1:, :])
