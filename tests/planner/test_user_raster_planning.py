"""The approximate planning beliefs on a tiny user raster decide as the exact planner where they must.

* local: when the kernel's correlation between different footprints vanishes (a lengthscale far below
  the points' spacing), each footprint's posterior depends only on its own samples and fantasies, which
  the local belief keeps exactly; so every simulated reward, hence the tree and the committed moves,
  equals the exact planner's;
* binned: when every sub-cell holds one camera point (a stride of 3 pixels: 3 x 3 points per
  footprint, sub-cells of one pixel), the binned real belief is the exact GP, and with one step left (no
  fantasy) every move's reward is the exact one.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest

from rlpomcp.belief.gp import GPBelief, SEKernel
from rlpomcp.ipp import Episode, EpisodeConfig
from rlpomcp.planner.params import PlannerParams
from rlpomcp.planner.pomcp import POMCPConfig, POMCPPlanner
from rlpomcp.scenarios.user_raster import build_user_raster_world
from rlpomcp.world import World


@pytest.fixture(scope="module")
def crop(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 24 x 24-pixel crop of the shipped SRTM tile, saved as a user's .npy."""
    with (files("rlpomcp") / "assets" / "raster" / "N17E073.npy").open("rb") as fh:
        tile = np.load(fh)
    path = tmp_path_factory.mktemp("raster") / "crop.npy"
    np.save(path, tile[200:224, 150:174])
    return path


def _episode(world: World, kernel: SEKernel, objective: str, steps: int) -> Episode:
    belief = GPBelief(kernel, 2, 0.5)
    config = EpisodeConfig(steps=steps, seed_samples=3, rollout_budget=10**6, objective=objective)
    ep = Episode(world, config, 4, belief=belief)
    rng = np.random.default_rng(11)
    for _ in range(3):
        move = int(rng.choice(world.lattice.legal_moves(ep.pose)))
        ep.execute([move])
    return ep


@pytest.mark.parametrize("objective", ["entropy", "ei", "pi"])
def test_local_plans_as_exact_when_footprints_are_uncorrelated(crop: Path, objective: str) -> None:
    world = build_user_raster_world(crop, "land:<0", 0, stride=4)
    kernel = SEKernel(signal_var=1.0 / 12.0, lengthscale=0.08, noise_var=1e-3)
    params = PlannerParams(rollouts=60, gamma=0.9, ttest_p=0.2, max_depth=4)
    traces, moves = {}, {}
    for mode in ("exact", "auto"):
        ep = _episode(world, kernel, objective, steps=20)
        planner = POMCPPlanner(POMCPConfig(belief=mode))
        moves[mode] = planner.plan(ep, params).moves
        traces[mode] = planner.last
    assert traces["exact"].belief == "exact" and traces["auto"].belief == "local"
    np.testing.assert_allclose(traces["auto"].rewards, traces["exact"].rewards, atol=1e-9, rtol=0)
    np.testing.assert_array_equal(traces["auto"].actions, traces["exact"].actions)
    np.testing.assert_array_equal(traces["auto"].tree.visits, traces["exact"].tree.visits)
    assert moves["auto"] == moves["exact"]


@pytest.mark.parametrize("objective", ["entropy", "ei", "pi"])
def test_binned_one_step_rewards_are_exact_when_each_sub_cell_holds_one_pixel(crop: Path, objective: str):
    world = build_user_raster_world(crop, "land:<0", 0, stride=3)
    assert world.info["camera_points"] == 3
    kernel = SEKernel(signal_var=1.0 / 12.0, lengthscale=6.0, noise_var=1e-3)
    params = PlannerParams(rollouts=10, gamma=0.9, ttest_p=0.2, max_depth=3)
    rewards, moves = {}, {}
    for mode in ("exact", "auto"):
        ep = _episode(world, kernel, objective, steps=4)
        planner = POMCPPlanner(POMCPConfig(belief=mode))
        moves[mode] = planner.plan(ep, params).moves
        assert planner.last.depth == 1
        rewards[mode] = planner.last.rewards
    assert planner.last.belief == "binned"
    np.testing.assert_allclose(rewards["auto"], rewards["exact"], atol=1e-9, rtol=1e-9)
    assert moves["auto"] == moves["exact"]
