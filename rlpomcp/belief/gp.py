"""Gaussian-process belief over the scalar field: squared-exponential kernel, incremental Cholesky.

The belief is what the robot knows: it is conditioned only on the robot's own samples. Adding samples
extends the Cholesky factor (O(n^2 k) for k new points) instead of refactorising.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solve_triangular


@dataclass(frozen=True)
class SEKernel:
    """Squared-exponential kernel ``s2 * exp(-0.5 * |(x - x') / l|^2)`` plus observation noise.

    Attributes:
        signal_var: ``s2``, the prior variance of the field.
        lengthscale: ``l`` in metres, one per axis (or a scalar for all axes).
        noise_var: observation noise variance added on the diagonal.
    """

    signal_var: float = 0.1
    lengthscale: tuple[float, ...] | float = 100.0
    noise_var: float = 1e-4

    def scales(self, dim: int) -> np.ndarray:
        """Lengthscales broadcast to ``dim`` axes. Shape ``(dim,)``."""
        return np.broadcast_to(np.asarray(self.lengthscale, dtype=np.float64), (dim,)).copy()

    def __call__(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Cross-covariance (noise-free). Shapes: ``(n, d), (m, d) -> (n, m)``."""
        ls = self.scales(a.shape[1])
        a = a / ls
        b = b / ls
        d2 = np.sum(a * a, 1)[:, None] + np.sum(b * b, 1)[None, :] - 2.0 * a @ b.T
        return self.signal_var * np.exp(-0.5 * np.maximum(d2, 0.0))


@dataclass(eq=False)
class GPBelief:
    """Exact GP posterior over samples ``(X, y)`` with a constant prior mean.

    Shapes: ``X`` is ``(n, d)``, ``y`` is ``(n,)``.
    """

    kernel: SEKernel
    dim: int
    prior_mean: float = 0.0
    X: np.ndarray = field(init=False)
    y: np.ndarray = field(init=False)
    L: np.ndarray = field(init=False, repr=False)
    alpha: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.X = np.zeros((0, self.dim))
        self.y = np.zeros(0)
        self.L = np.zeros((0, 0))
        self.alpha = np.zeros(0)

    @property
    def n(self) -> int:
        """Number of samples conditioned on."""
        return int(self.y.shape[0])

    def add(self, X: np.ndarray, y: np.ndarray) -> None:
        """Condition on new samples by extending the Cholesky factor. Shapes: ``(k, d), (k,)``."""
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        y = np.asarray(y, dtype=np.float64).reshape(-1)
        k_new = self.kernel(X, X) + self.kernel.noise_var * np.eye(len(X))
        if self.n == 0:
            L = np.linalg.cholesky(k_new)
        else:
            k_cross = self.kernel(self.X, X)
            b = solve_triangular(self.L, k_cross, lower=True)
            c = np.linalg.cholesky(k_new - b.T @ b)
            L = np.block([[self.L, np.zeros((self.n, len(X)))], [b.T, c]])
        self.L = L
        self.X = np.vstack([self.X, X])
        self.y = np.concatenate([self.y, y])
        self.alpha = solve_triangular(L.T, solve_triangular(L, self.y - self.prior_mean, lower=True))

    def predict(self, Xq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and (noise-free) variance. Shapes: ``(m, d) -> (m,), (m,)``."""
        Xq = np.atleast_2d(np.asarray(Xq, dtype=np.float64))
        if self.n == 0:
            return np.full(len(Xq), self.prior_mean), np.full(len(Xq), self.kernel.signal_var)
        ks = self.kernel(self.X, Xq)
        mean = self.prior_mean + ks.T @ self.alpha
        v = solve_triangular(self.L, ks, lower=True)
        var = self.kernel.signal_var - np.sum(v * v, axis=0)
        return mean, np.maximum(var, 0.0)

    def best_mean(self) -> float:
        """``max mu(X#)``: the largest posterior mean at the sampled locations (prior mean if none)."""
        if self.n == 0:
            return float(self.prior_mean)
        return float(np.max(self.predict(self.X)[0]))
