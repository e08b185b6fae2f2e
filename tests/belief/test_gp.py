"""GP belief: agreement with scikit-learn, incremental updates, fantasy conditioning and undo."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from rlpomcp.belief.gp import GPBelief, SEKernel

KERNEL = SEKernel(signal_var=0.3, lengthscale=(40.0, 60.0, 25.0), noise_var=1e-3)


def _data(n: int = 40, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = rng.uniform(0, 200, size=(n, 3))
    y = np.sin(X[:, 0] / 50) + np.cos(X[:, 1] / 70) + 0.01 * rng.standard_normal(n)
    Xq = rng.uniform(0, 200, size=(25, 3))
    return X, y, Xq


def test_matches_sklearn_with_the_same_fixed_kernel() -> None:
    X, y, Xq = _data()
    prior = 0.4
    gp = GPBelief(KERNEL, 3, prior)
    gp.add(X, y)
    mean, var = gp.predict(Xq)
    sk_kernel = ConstantKernel(KERNEL.signal_var, "fixed") * RBF(np.array(KERNEL.lengthscale), "fixed")
    sk = GaussianProcessRegressor(sk_kernel, alpha=KERNEL.noise_var, optimizer=None).fit(X, y - prior)
    sk_mean, sk_std = sk.predict(Xq, return_std=True)
    np.testing.assert_allclose(mean, sk_mean + prior, atol=1e-6, rtol=0)
    np.testing.assert_allclose(var, sk_std**2, atol=1e-6, rtol=0)
    _, sk_cov = sk.predict(Xq[:5], return_cov=True)
    np.testing.assert_allclose(gp.predict_joint(Xq[:5])[1], sk_cov, atol=1e-6, rtol=0)


def test_empty_belief_is_the_prior() -> None:
    gp = GPBelief(KERNEL, 3, 0.5)
    mean, var = gp.predict(np.zeros((2, 3)))
    assert np.all(mean == 0.5) and np.all(var == KERNEL.signal_var)
    assert gp.best_mean() == 0.5


def test_incremental_updates_equal_a_refit() -> None:
    X, y, Xq = _data(60)
    inc = GPBelief(KERNEL, 3, 0.2)
    for lo in range(0, 60, 4):
        inc.add(X[lo : lo + 4], y[lo : lo + 4])
    full = GPBelief(KERNEL, 3, 0.2)
    full.add(X, y)
    np.testing.assert_allclose(inc.L, full.L, atol=1e-10, rtol=0)
    for a, b in zip(inc.predict(Xq), full.predict(Xq), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-10, rtol=0)
    assert inc.best_mean() == pytest.approx(full.best_mean(), abs=1e-10)


def test_extension_keeps_the_old_rows_of_the_factor() -> None:
    X, y, _ = _data(20)
    gp = GPBelief(KERNEL, 3, 0.0)
    gp.add(X[:12], y[:12])
    old = gp.L.copy()
    gp.add(X[12:], y[12:])
    assert np.array_equal(gp.L[:12, :12], old)


def test_fantasy_then_undo_is_bit_for_bit() -> None:
    X, y, Xq = _data(30)
    gp = GPBelief(KERNEL, 3, 0.1)
    gp.add(X, y)
    before = [a.copy() for a in (gp.X, gp.y, gp.L, gp.alpha, gp.beta)]
    pred = gp.predict(Xq)
    gp.fantasize(Xq[:4])
    gp.fantasize(Xq[4:8], np.ones(4))
    assert gp.n == 38 and gp.n_fantasies == 2
    gp.undo()
    gp.undo()
    for a, b in zip((gp.X, gp.y, gp.L, gp.alpha, gp.beta), before, strict=True):
        assert np.array_equal(a, b)
    for a, b in zip(gp.predict(Xq), pred, strict=True):
        assert np.array_equal(a, b)
    with pytest.raises(RuntimeError):
        gp.undo()


def test_fantasy_makes_sensing_the_same_place_again_worth_less() -> None:
    X, y, _ = _data(10)
    gp = GPBelief(KERNEL, 3, 0.0)
    gp.add(X, y)
    x = np.array([[150.0, 20.0, 100.0]])
    mean0, var0 = gp.predict(x)
    gp.fantasize(x)
    mean1, var1 = gp.predict(x)
    assert var1[0] < 0.01 * var0[0]
    assert mean1[0] == pytest.approx(mean0[0], abs=1e-9)


def test_set_kernel_refactorises_and_bumps_the_generation() -> None:
    X, y, Xq = _data(15)
    gp = GPBelief(KERNEL, 3, 0.0)
    gp.add(X, y)
    other = SEKernel(0.2, 80.0, 1e-4)
    gp.set_kernel(other)
    ref = GPBelief(other, 3, 0.0)
    ref.add(X, y)
    assert gp.generation == 1
    np.testing.assert_allclose(gp.predict(Xq)[1], ref.predict(Xq)[1], atol=1e-10)
