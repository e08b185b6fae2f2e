"""ML-II hyperparameters: the gradient, the fit, the bounded schedule."""

from __future__ import annotations

import numpy as np
import pytest

from rlpomcp.belief.gp import GPBelief, SEKernel, oracle_belief
from rlpomcp.belief.hyper import RefitSchedule, fit_kernel, neg_log_marginal_likelihood


def _gp_sample(n: int, lengthscale: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = rng.uniform(0, 500, size=(n, 2))
    truth = GPBelief(SEKernel(0.1, lengthscale, 1e-4), 2, 0.0)
    _, cov = truth.predict_joint(X)
    y = 0.5 + np.linalg.cholesky(cov + 1e-4 * np.eye(n)) @ rng.standard_normal(n)
    return X, y


def test_gradient_matches_finite_differences() -> None:
    X, y = _gp_sample(30, 80.0)
    theta = np.log([0.08, 60.0, 90.0, 1e-3])
    _, grad = neg_log_marginal_likelihood(theta, X, y, 0.5)
    eps = 1e-6
    for i in range(len(theta)):
        e = np.zeros_like(theta)
        e[i] = eps
        fd = (
            neg_log_marginal_likelihood(theta + e, X, y, 0.5)[0]
            - neg_log_marginal_likelihood(theta - e, X, y, 0.5)[0]
        )
        assert grad[i] == pytest.approx(fd / (2 * eps), rel=1e-4, abs=1e-6)


def test_fit_improves_the_likelihood_and_moves_towards_the_truth() -> None:
    X, y = _gp_sample(150, 60.0)
    start = SEKernel(0.1, 150.0, 1e-3)
    sched = RefitSchedule(maxiter=50)
    fitted = fit_kernel(X, y, start, 0.5, sched)

    def nll(k: SEKernel) -> float:
        th = np.log(np.concatenate([[k.signal_var], k.scales(2), [k.noise_var]]))
        return neg_log_marginal_likelihood(th, X, y, 0.5)[0]

    assert nll(fitted) < nll(start)
    assert np.all(fitted.scales(2) < 110.0)
    lo, hi = sched.lengthscale_factor
    assert np.all(fitted.scales(2) >= lo * 150.0 - 1e-9) and np.all(fitted.scales(2) <= hi * 150.0 + 1e-9)


def test_schedule_is_geometric_and_bounded() -> None:
    s = RefitSchedule(first=10, factor=2.0, max_refits=3)
    assert not s.due(9, 0) and s.due(10, 0)
    assert not s.due(19, 1) and s.due(20, 1)
    assert s.due(40, 2) and not s.due(10_000, 3)


def test_belief_refits_on_its_own_samples_on_schedule() -> None:
    X, y = _gp_sample(60, 60.0)
    gp = GPBelief(SEKernel(0.1, 150.0, 1e-3), 2, 0.5, refit=RefitSchedule(first=20, max_refits=2, maxiter=10))
    gp.add(X[:10], y[:10])
    assert not gp.maybe_refit()
    gp.add(X[10:20], y[10:20])
    gp.fantasize(X[20:24])
    assert not gp.maybe_refit()
    gp.undo()
    assert gp.maybe_refit() and gp.generation == 1
    assert not gp.maybe_refit()
    gp.add(X[20:], y[20:])
    assert gp.maybe_refit() and gp.refits == 2
    gp.add(X[:1], y[:1])
    assert not gp.maybe_refit()


def _tiny_world():  # noqa: ANN202
    from rlpomcp.world import AlongPath, Lattice, World

    lattice = Lattice(np.zeros(3), np.full(3, 25.0), np.ones((6, 6, 3), dtype=bool))
    return World("test/hyper", lambda p: 0.5 + 0.3 * np.sin(p[:, 0] / 60.0), lattice, AlongPath(4), 0)


def test_the_default_episode_belief_refits_on_its_own_samples() -> None:
    from rlpomcp.ipp import Episode, EpisodeConfig

    world = _tiny_world()
    ep = Episode(world, EpisodeConfig(steps=8, seed_samples=5), 0)
    assert ep.belief.refit is not None
    kernel0 = ep.belief.kernel
    for _ in range(6):
        ep.execute([int(ep.legal_moves()[0])])
    assert ep.belief.refits == 1 and ep.belief.kernel != kernel0


def test_oracle_is_only_a_named_factory() -> None:
    from rlpomcp.ipp import Episode, EpisodeConfig

    world = _tiny_world()
    ep = Episode(world, EpisodeConfig(steps=2), 0, belief_factory=oracle_belief)
    assert (
        ep.belief.refit is None
        and ep.belief.kernel != Episode(world, EpisodeConfig(steps=2), 0).belief.kernel
    )
