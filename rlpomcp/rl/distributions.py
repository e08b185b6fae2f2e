"""Action distributions of the parameter policy: RLlib's diagonal Gaussian, or a Beta bounded to the box.

The ParameterSelection action lives in ``[-1, 1]^4`` (:mod:`rlpomcp.rl.actions`). A Gaussian policy samples
outside it and the environment clips the sample to the range end, so once its std grows past the box
nearly every explored action is a range end while the evaluation plays the mean: the gradient then learns
about actions the policy never takes. :class:`TorchBeta` (Chou, Maturana & Scherer, "Improving Stochastic
Policy Gradients in Continuous Control with Deep Reinforcement Learning using the Beta Distribution",
ICML 2017) has its support exactly on the box: ``a = 2 x - 1``, ``x ~ Beta(alpha, beta)`` per coordinate,
``alpha, beta = 1 + softplus(logits)`` (both >= 1: unimodal, finite density at the ends), so no sample is
clipped; its deterministic action is the mean. Entropy and KL are analytic (PPO uses both).

:data:`ACTION_DISTRIBUTIONS` names them for the modules' ``action_dist`` setting.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import torch
from ray.rllib.core.distribution.distribution import Distribution
from ray.rllib.core.distribution.torch.torch_distribution import (
    TorchDeterministic,
    TorchDiagGaussian,
    TorchDistribution,
)
from ray.rllib.utils.annotations import override
from torch.nn.functional import softplus

#: How close to 0 or 1 a Beta sample is kept, so that its log-density stays finite in float32.
_EPS = 1e-6


class TorchBeta(TorchDistribution):
    """Independent Beta distributions on ``[-1, 1]`` per action coordinate.

    Shapes: ``alpha``, ``beta`` ``(..., A)``; samples ``(..., A)``; ``logp``/``entropy``/``kl`` ``(...)``.
    """

    @override(TorchDistribution)
    def __init__(self, alpha: torch.Tensor, beta: torch.Tensor):
        self.alpha = alpha
        self.beta = beta
        super().__init__(alpha=alpha, beta=beta)

    def _get_torch_distribution(self, alpha: torch.Tensor, beta: torch.Tensor) -> torch.distributions.Beta:
        return torch.distributions.Beta(alpha, beta, validate_args=False)

    @staticmethod
    def _to_box(x: torch.Tensor) -> torch.Tensor:
        return (2.0 * x - 1.0).clamp(-1.0, 1.0)

    @staticmethod
    def _to_unit(a: torch.Tensor) -> torch.Tensor:
        return ((a + 1.0) / 2.0).clamp(_EPS, 1.0 - _EPS)

    @override(TorchDistribution)
    def logp(self, value: torch.Tensor, **kwargs) -> torch.Tensor:
        return (self._dist.log_prob(self._to_unit(value)) - math.log(2.0)).sum(-1)

    @override(TorchDistribution)
    def entropy(self) -> torch.Tensor:
        return (self._dist.entropy() + math.log(2.0)).sum(-1)

    @override(TorchDistribution)
    def kl(self, other: TorchBeta) -> torch.Tensor:
        return torch.distributions.kl.kl_divergence(self._dist, other._dist).sum(-1)

    @override(TorchDistribution)
    def sample(self, *, sample_shape=None) -> torch.Tensor:
        return self._to_box(self._dist.sample(sample_shape if sample_shape is not None else torch.Size()))

    @override(TorchDistribution)
    def rsample(self, *, sample_shape=None) -> torch.Tensor:
        return self._to_box(self._dist.rsample(sample_shape if sample_shape is not None else torch.Size()))

    @staticmethod
    @override(Distribution)
    def required_input_dim(space: gym.Space, **kwargs) -> int:
        assert isinstance(space, gym.spaces.Box), space
        return int(np.prod(space.shape, dtype=np.int32) * 2)

    @classmethod
    @override(TorchDistribution)
    def from_logits(cls, logits: torch.Tensor, **kwargs) -> TorchBeta:
        a, b = logits.chunk(2, dim=-1)
        return cls(alpha=1.0 + softplus(a), beta=1.0 + softplus(b))

    def to_deterministic(self) -> TorchDeterministic:
        """The mean action ``2 alpha / (alpha + beta) - 1``."""
        return TorchDeterministic(loc=2.0 * self.alpha / (self.alpha + self.beta) - 1.0)


#: ``action_dist`` names of a Box policy.
ACTION_DISTRIBUTIONS: dict[str, type[TorchDistribution]] = {"gaussian": TorchDiagGaussian, "beta": TorchBeta}
