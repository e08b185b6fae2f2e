"""The belief is translation invariant: an episode in a frame shifted by up to 1e7 m makes the same moves.

Real deployments use UTM-like frames (eastings ~5e5 m, northings ~4e6 m); squared distances computed as
``|a|^2 + |b|^2 - 2ab`` lose every digit there and the Cholesky factorisation fails mid-mission.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rlpomcp.belief.gp import JITTER_STEPS, CholeskyError, GPBelief, SEKernel, cholesky
from rlpomcp.deploy.robot import Deployment, deploy
from rlpomcp.scenarios import make_world

_FIELD = make_world("light-field", 0).field

#: Offsets the property test tried, collected so the count can be asserted and reported.
OFFSETS_TRIED: list[tuple[float, float]] = []


class ShiftedRobot:
    """A simulated robot whose field lives at the origin while the area is given in a shifted frame."""

    def __init__(self, offset: tuple[float, float]) -> None:
        self.offset = np.asarray(offset, dtype=np.float64)

    def measure(self, locations: np.ndarray) -> np.ndarray:
        local = np.array(locations, dtype=np.float64)
        local[:, :2] -= self.offset
        # The protocol rounds requests to micrometres in each frame; snapping to 0.1 mm (far below the
        # spacing) makes both frames measure the same field values, so only the belief's numerics differ.
        return _FIELD(np.clip(np.round(local, 4), 0.0, None))


def _episode(offset: tuple[float, float], method: str, objective: str, seed: int, spacing: float):
    ox, oy = offset
    spec = Deployment(
        area=(ox, oy, ox + 4.0, oy + 4.0),
        spacing=spacing,
        measurements=6,
        objective=objective,
        seed=seed,
    )
    return deploy(spec, ShiftedRobot(offset), method)


def test_utm_frame_deployment_no_longer_fails_to_factorise():
    trace = _episode((500000.0, 4100000.0), "naive-pomcp", "ei", 3, 0.5)
    assert trace.steps == 6 and "cholesky_jitter_retries" not in trace.info


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    ox=st.floats(-1e7, 1e7, allow_nan=False),
    oy=st.floats(-1e7, 1e7, allow_nan=False),
    method=st.sampled_from(["naive-pomcp", "greedy", "tuned-pomcp"]),
    objective=st.sampled_from(["entropy", "ei", "pi"]),
    seed=st.integers(0, 2**16),
    spacing=st.sampled_from([0.25, 0.5, 1.0]),
)
def test_a_shifted_frame_gives_the_same_moves(ox, oy, method, objective, seed, spacing):
    OFFSETS_TRIED.append((ox, oy))
    at_origin = _episode((0.0, 0.0), method, objective, seed, spacing)
    shifted = _episode((ox, oy), method, objective, seed, spacing)
    assert shifted.poses == at_origin.poses
    np.testing.assert_allclose(shifted.rewards, at_origin.rewards, rtol=1e-6, atol=1e-9)


def test_the_property_tried_offsets_up_to_1e7():
    if not OFFSETS_TRIED:
        pytest.skip("run together with test_a_shifted_frame_gives_the_same_moves")
    assert len(OFFSETS_TRIED) >= 150
    assert max(max(abs(x), abs(y)) for x, y in OFFSETS_TRIED) > 1e6


def test_kernel_distances_are_exact_far_from_the_origin():
    kernel = SEKernel(signal_var=1.0, lengthscale=0.5)
    near = np.array([[0.0, 0.0], [0.5, 0.0], [0.0, 1e-3]])
    for shift in (0.0, 1e5, 4.1e6, 1e7):
        np.testing.assert_allclose(kernel(near + shift, near + shift), kernel(near, near), atol=1e-8)


def test_cholesky_retries_with_jitter_and_says_so(caplog):
    K = np.ones((3, 3)) - 1e-9 * np.eye(3)  # rank one, a hair short of positive semi-definite
    with caplog.at_level(logging.WARNING, logger="rlpomcp.belief.gp"):
        L, retries = cholesky(K, "test covariance")
    assert retries >= 1 and np.all(np.isfinite(L))
    assert "not positive definite" in caplog.text and "jitter" in caplog.text


def test_cholesky_that_cannot_be_saved_names_the_matrix():
    K = -np.eye(2)
    with pytest.raises(CholeskyError, match="test covariance"):
        cholesky(K, "test covariance")
    assert JITTER_STEPS[-1] < 1e-3


def test_duplicate_samples_are_counted_not_fatal():
    belief = GPBelief(SEKernel(signal_var=1.0, lengthscale=1.0, noise_var=0.0), 2)
    x = np.array([[5e5, 4.1e6]])
    belief.add(np.vstack([x, x]), np.array([0.3, 0.3]))
    assert belief.jitter_retries >= 1 and belief.n == 2
