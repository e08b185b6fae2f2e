"""The Beta action distribution stays in the action box, and its log-density, entropy and KL are right."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from rlpomcp.rl.distributions import TorchBeta


def _logits(n=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(n, 8, generator=g) * 6.0  # softplus spans ~0 .. 18: near-uniform to very peaked


def test_beta_samples_stay_in_the_action_box_and_have_finite_log_density():
    dist = TorchBeta.from_logits(_logits())
    samples = dist.sample(sample_shape=(200,))
    assert samples.shape == (200, 64, 4)
    assert float(samples.min()) >= -1.0 and float(samples.max()) <= 1.0
    assert torch.isfinite(dist.logp(samples)).all()
    assert torch.isfinite(dist.logp(torch.ones(64, 4))).all()  # a range end (float rounding) stays finite


def test_beta_log_density_integrates_to_one_on_the_box():
    dist = TorchBeta.from_logits(torch.tensor([[0.3, -1.0, 2.0, 0.0, 1.0, 0.5, -0.5, 3.0]]))
    grid = torch.linspace(-1 + 1e-5, 1 - 1e-5, 20001)
    for i in range(4):
        one = TorchBeta(dist.alpha[:, i : i + 1], dist.beta[:, i : i + 1])
        density = one.logp(grid[:, None]).exp()
        assert float(torch.trapezoid(density, grid)) == pytest.approx(1.0, abs=1e-3)


def test_beta_entropy_matches_a_monte_carlo_estimate_and_kl_to_itself_is_zero():
    dist = TorchBeta.from_logits(_logits(8, seed=1))
    x = dist.sample(sample_shape=(40000,))
    mc = -dist.logp(x).mean(0)
    assert torch.allclose(dist.entropy(), mc, atol=0.05)
    assert torch.allclose(dist.kl(dist), torch.zeros(8), atol=1e-6)


def test_beta_deterministic_action_is_its_mean_inside_the_box():
    dist = TorchBeta.from_logits(_logits())
    mean = dist.to_deterministic().sample()
    expected = 2 * dist.alpha / (dist.alpha + dist.beta) - 1
    assert torch.allclose(mean, expected)
    assert float(mean.abs().max()) < 1.0


def test_zero_logits_give_a_wide_unimodal_start():
    dist = TorchBeta.from_logits(torch.zeros(1, 8))
    a = 1 + math.log(2.0)
    assert np.allclose(dist.alpha.numpy(), a) and np.allclose(dist.beta.numpy(), a)
    assert torch.allclose(dist.to_deterministic().sample(), torch.zeros(1, 4))
