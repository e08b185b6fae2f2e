"""The scattered-data field: interpolates, stays in [0, 1], is continuous and fast on real windows."""

from __future__ import annotations

import time

import numpy as np
import pytest

from rlpomcp.data.corpus import corpus_trajectories
from rlpomcp.data.windows import WindowConfig, cut_windows
from rlpomcp.world.scattered import ScatteredField, voxel_means


@pytest.fixture(scope="module")
def window():
    whoi = next(t for t in corpus_trajectories() if t.id.startswith("whoi_406"))
    return cut_windows(whoi, "temperature", WindowConfig(1000.0, 50, 250.0), seed=0)[0]


def test_voxel_means_average_points_in_one_voxel():
    pts = np.array([[0.1, 0.1], [0.3, 0.2], [1.5, 0.1]])
    centres, means = voxel_means(pts, np.array([1.0, 3.0, 5.0]), voxel=1.0)
    assert np.allclose(centres, [[0.2, 0.15], [1.5, 0.1]]) and np.allclose(means, [2.0, 5.0])


def test_field_reproduces_well_separated_samples_and_stays_in_unit_range():
    rng = np.random.default_rng(1)
    pts = rng.uniform(0, 100, size=(60, 3))
    vals = rng.uniform(0, 1, size=60)
    f = ScatteredField(pts, vals, scale=np.array([1.0, 1.0, 1.0]), voxel=0.01, smoothing=0.0)
    assert np.allclose(f(pts), vals, atol=1e-6)
    far = f(rng.uniform(-500, 600, size=(500, 3)))
    assert far.shape == (500,) and far.min() >= 0.0 and far.max() <= 1.0


def test_field_on_a_real_window_is_continuous_and_fast(window):
    scale = np.array([100.0, 100.0, 9.0])
    t0 = time.perf_counter()
    f = ScatteredField(window.points, window.values, scale=scale)
    q = np.random.default_rng(0).uniform(0, 1, size=(3000, 3)) * window.points.max(axis=0)
    v = f(q)
    elapsed = time.perf_counter() - t0
    assert elapsed < 1.0
    assert v.shape == (3000,) and np.all((v >= 0) & (v <= 1))
    step = f(q + 0.01) - v
    assert np.max(np.abs(step)) < 0.01
    # near the data it follows the data: the samples' error is a fraction of their spread
    assert np.sqrt(np.mean((f(window.points) - window.values) ** 2)) < 0.1 * 3 * np.std(window.values)
