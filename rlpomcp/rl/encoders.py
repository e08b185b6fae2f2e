"""Observation encoders: what the learned model sees of an episode, each as a fixed gymnasium space.

Every encoder returns a ``gymnasium.spaces.Dict`` with ``meta``: the paper's metadata scaled to order one
(remaining rollouts / 1,000, remaining rollout fraction, remaining IPP iterations / 50, remaining iteration
fraction, one-hot objective), seven floats. Samples are rows ``[x, y, z, value]``: the position in lattice
cells divided by :data:`POS_SCALE` (``z = 0`` in 2-D) and the sensed value. ``metadata``: ``meta`` only;
``fixed-length``: also ``recent``, the last 10 samples with a validity column ``(10, 5)``; ``graph``:
``points`` ``(max_points, 4)`` and ``mask``, where a belief larger than ``max_points`` is thinned evenly
over the whole history (first and newest kept, one warning per environment); ``last-sample``: ``last``,
the latest sample (for the LSTM). :data:`GRAPH_MAX_POINTS` holds every sample of every shipped scenario
after 50 moves (docs/design/training-speed.md)."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING

import gymnasium as gym
import numpy as np

from rlpomcp.registry import Registry

if TYPE_CHECKING:
    from rlpomcp.ipp import Episode

logger = logging.getLogger(__name__)

#: Bound of every observation entry (finite so that space checks pass).
OBS_BOUND = 1e4
#: Lattice cells per unit of encoded position.
POS_SCALE = 10.0
#: Default maximum number of samples in a graph observation.
GRAPH_MAX_POINTS = 1280
#: Length of the metadata vector.
META_DIM = 7
#: Columns of a sample row: x, y, z, value.
SAMPLE_DIM = 4
#: Samples in the fixed-length history.
HISTORY = 10
_ROLLOUT_SCALE = 1000.0
_STEP_SCALE = 50.0


def encode_metadata(episode: Episode) -> np.ndarray:
    """The episode's metadata scaled to order one. Shapes: returns ``(7,)`` float32."""
    meta = episode.metadata().astype(np.float32)
    meta[0] /= _ROLLOUT_SCALE
    meta[2] /= _STEP_SCALE
    return meta


def encode_samples(episode: Episode) -> np.ndarray:
    """All samples so far as ``[x, y, z, value]`` rows, oldest first. Shapes: returns ``(n, 4)`` float32."""
    lattice = episode.world.lattice
    X = np.asarray(episode.belief.X, dtype=np.float64)
    grid = (X - lattice.origin) / lattice.spacing / POS_SCALE
    out = np.zeros((len(X), SAMPLE_DIM), dtype=np.float32)
    out[:, : grid.shape[1]] = grid
    out[:, 3] = np.asarray(episode.belief.y, dtype=np.float32)
    return out


def thin_indices(n: int, keep: int) -> np.ndarray:
    """``keep`` indices spread evenly over ``0 .. n - 1``, first and last included, in order.

    Shapes: returns ``(min(n, keep),)`` int64.
    """
    if n <= keep:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, keep).round().astype(np.int64))


def _meta_space() -> gym.spaces.Box:
    return gym.spaces.Box(-OBS_BOUND, OBS_BOUND, (META_DIM,), np.float32)


@dataclass
class MetadataEncoder:
    """The metadata alone (Metadata RL-POMCP)."""

    name: str = "metadata"

    def space(self) -> gym.spaces.Dict:
        """The observation space."""
        return gym.spaces.Dict({"meta": _meta_space()})

    def encode(self, episode: Episode) -> dict[str, np.ndarray]:
        """Observation of the episode now."""
        return {"meta": encode_metadata(episode)}


@dataclass
class FixedLengthEncoder:
    """Metadata and the last :data:`HISTORY` samples (Fixed-Length RL-POMCP)."""

    history: int = HISTORY
    name: str = "fixed-length"

    def space(self) -> gym.spaces.Dict:
        """The observation space."""
        recent = gym.spaces.Box(-OBS_BOUND, OBS_BOUND, (self.history, SAMPLE_DIM + 1), np.float32)
        return gym.spaces.Dict({"meta": _meta_space(), "recent": recent})

    def encode(self, episode: Episode) -> dict[str, np.ndarray]:
        """Observation of the episode now."""
        samples = encode_samples(episode)[-self.history :]
        recent = np.zeros((self.history, SAMPLE_DIM + 1), dtype=np.float32)
        if len(samples):
            recent[-len(samples) :, :SAMPLE_DIM] = samples
            recent[-len(samples) :, SAMPLE_DIM] = 1.0
        return {"meta": encode_metadata(episode), "recent": recent}


@dataclass
class LastSampleEncoder:
    """Metadata and the latest sample (the LSTM methods)."""

    name: str = "last-sample"

    def space(self) -> gym.spaces.Dict:
        """The observation space."""
        return gym.spaces.Dict(
            {"meta": _meta_space(), "last": gym.spaces.Box(-OBS_BOUND, OBS_BOUND, (SAMPLE_DIM,), np.float32)}
        )

    def encode(self, episode: Episode) -> dict[str, np.ndarray]:
        """Observation of the episode now."""
        samples = encode_samples(episode)
        last = samples[-1] if len(samples) else np.zeros(SAMPLE_DIM, dtype=np.float32)
        return {"meta": encode_metadata(episode), "last": last.astype(np.float32)}


@dataclass
class GraphEncoder:
    """All samples, padded to ``max_points`` with a mask (the GNN methods)."""

    max_points: int = GRAPH_MAX_POINTS
    name: str = "graph"
    _warned: bool = False

    def space(self) -> gym.spaces.Dict:
        """The observation space."""
        return gym.spaces.Dict(
            {
                "points": gym.spaces.Box(-OBS_BOUND, OBS_BOUND, (self.max_points, SAMPLE_DIM), np.float32),
                "mask": gym.spaces.Box(0.0, 1.0, (self.max_points,), np.float32),
                "meta": _meta_space(),
            }
        )

    def encode(self, episode: Episode) -> dict[str, np.ndarray]:
        """Observation of the episode now (thinned evenly over the history beyond ``max_points``)."""
        samples = encode_samples(episode)
        if len(samples) > self.max_points:
            if not self._warned:
                logger.warning(
                    "graph observation: %d samples exceed max_points=%d; every %.1fth is kept over the "
                    "whole history (raise env.max_points to keep all)",
                    len(samples),
                    self.max_points,
                    len(samples) / self.max_points,
                )
                self._warned = True
            samples = samples[thin_indices(len(samples), self.max_points)]
        points = np.zeros((self.max_points, SAMPLE_DIM), dtype=np.float32)
        mask = np.zeros(self.max_points, dtype=np.float32)
        points[: len(samples)] = samples
        mask[: len(samples)] = 1.0
        return {"points": points, "mask": mask, "meta": encode_metadata(episode)}


ENCODERS: Registry = Registry("encoder")
ENCODERS.register("metadata", MetadataEncoder, "the metadata only")
ENCODERS.register("fixed-length", FixedLengthEncoder, "metadata + the last 10 samples")
ENCODERS.register("graph", GraphEncoder, "all samples as a padded point set with a mask")
ENCODERS.register("last-sample", LastSampleEncoder, "metadata + the latest sample")


def make_encoder(name: str, max_points: int = GRAPH_MAX_POINTS):
    """Build the encoder registered as ``name``."""
    cls = ENCODERS.get(name)
    return cls(max_points=max_points) if cls is GraphEncoder else cls()
