"""Gaussian-process belief over the scalar field: squared-exponential kernel, incremental Cholesky.

The belief is what the robot knows: it is conditioned only on the robot's own samples. Adding samples
extends the Cholesky factor (O(n^2 k) for k new points) instead of refactorising, and never changes
the existing rows of the factor, so caches of ``L^-1 k(X, x)`` stay valid (the planner relies on it).
Hyperparameters are refit by maximum marginal likelihood on a bounded schedule (:mod:`.hyper`); a refit
refactorises and bumps :attr:`GPBelief.generation`.

Fantasy conditioning (:meth:`GPBelief.fantasize` / :meth:`GPBelief.undo`) conditions on simulated
observations and restores the exact previous arrays afterwards (bit for bit: no array is ever modified
in place, a fantasy only swaps references).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
from scipy.linalg import solve_triangular

from rlpomcp.base import SEKernel
from rlpomcp.belief.hyper import RefitSchedule, default_kernel, fit_kernel, oracle_kernel

if TYPE_CHECKING:
    from rlpomcp.world.base import World

logger = logging.getLogger(__name__)

#: Jitter added to the diagonal on a failed Cholesky, relative to the mean diagonal: tried in order.
JITTER_STEPS = (1e-10, 1e-8, 1e-6, 1e-4)


class CholeskyError(np.linalg.LinAlgError):
    """The covariance stayed non-positive-definite after every jitter of :data:`JITTER_STEPS`."""


def cholesky(K: np.ndarray, what: str = "covariance") -> tuple[np.ndarray, int]:
    """Lower Cholesky factor of ``K``, adding diagonal jitter on failure; returns ``(L, retries)``.

    Rounding can leave a covariance of nearly coincident samples a hair short of positive definite. Each
    retry adds ``JITTER_STEPS[i] * mean(diag K)`` to the diagonal and logs a warning, so a failure is
    never silent; past the last step :class:`CholeskyError` says what failed. Shapes: ``(n, n) -> (n, n)``.
    """
    try:
        return np.linalg.cholesky(K), 0
    except np.linalg.LinAlgError:
        pass
    scale = float(np.mean(np.abs(np.diag(K)))) if K.size else 1.0
    scale = scale if np.isfinite(scale) and scale > 0 else 1.0
    for retries, rel in enumerate(JITTER_STEPS, start=1):
        try:
            L = np.linalg.cholesky(K + rel * scale * np.eye(len(K)))
        except np.linalg.LinAlgError:
            continue
        logger.warning(
            "%s of %d samples not positive definite; factorised with jitter %.1e (retry %d)",
            what,
            len(K),
            rel * scale,
            retries,
        )
        return L, retries
    raise CholeskyError(
        f"{what} of {len(K)} samples is not positive definite even with jitter {JITTER_STEPS[-1]:g} x "
        "its mean variance (are the samples finite?)"
    )


@dataclass(eq=False)
class GPBelief:
    """Exact GP posterior over samples ``(X, y)`` with a constant prior mean.

    Attributes:
        kernel: the current kernel (replaced by a refit).
        dim: workspace dimension d.
        prior_mean: constant prior mean of the field.
        refit: hyperparameter refit schedule, or None for fixed hyperparameters.
        generation: bumped whenever the factor is rebuilt from scratch (a refit or a new kernel).
        jitter_retries: Cholesky retries with diagonal jitter so far (:func:`cholesky`; 0 normally).

    Shapes: ``X`` is ``(n, d)``, ``y`` is ``(n,)``, ``L`` is ``(n, n)`` lower triangular with
    ``L L^T = k(X, X) + noise I``, ``beta = L^-1 (y - prior_mean)`` and ``alpha = L^-T beta``, both ``(n,)``.
    """

    kernel: SEKernel
    dim: int
    prior_mean: float = 0.0
    refit: RefitSchedule | None = None
    generation: int = field(init=False, default=0)
    X: np.ndarray = field(init=False)
    y: np.ndarray = field(init=False)
    L: np.ndarray = field(init=False, repr=False)
    alpha: np.ndarray = field(init=False, repr=False)
    beta: np.ndarray = field(init=False, repr=False)
    refits: int = field(init=False, default=0)
    jitter_retries: int = field(init=False, default=0)
    _stack: list[tuple[np.ndarray, ...]] = field(init=False, default_factory=list, repr=False)
    _kernel0: SEKernel | None = field(init=False, default=None, repr=False)
    _best: float | None = field(init=False, default=None, repr=False)

    def __post_init__(self) -> None:
        self._kernel0 = self.kernel
        self.X = np.zeros((0, self.dim))
        self.y = np.zeros(0)
        self.L = np.zeros((0, 0))
        self.alpha = np.zeros(0)
        self.beta = np.zeros(0)

    @property
    def n(self) -> int:
        """Number of samples conditioned on (fantasies included while active)."""
        return int(self.y.shape[0])

    @property
    def n_fantasies(self) -> int:
        """Number of :meth:`fantasize` calls not yet undone."""
        return len(self._stack)

    def add(self, X: np.ndarray, y: np.ndarray) -> None:
        """Condition on new samples by extending the Cholesky factor. Shapes: ``(k, d), (k,)``."""
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        y = np.asarray(y, dtype=np.float64).reshape(-1)
        k_new = self.kernel(X, X) + self.kernel.noise_var * np.eye(len(X))
        if self.n == 0:
            L = self._cholesky(k_new)
        else:
            k_cross = self.kernel(self.X, X)
            b = solve_triangular(self.L, k_cross, lower=True)
            c = self._cholesky(k_new - b.T @ b)
            L = np.block([[self.L, np.zeros((self.n, len(X)))], [b.T, c]])
        self.L = L
        self.X = np.vstack([self.X, X])
        self.y = np.concatenate([self.y, y])
        self._solve()

    def _cholesky(self, K: np.ndarray) -> np.ndarray:
        L, retries = cholesky(K, "GP covariance")
        self.jitter_retries += retries
        return L

    def _solve(self) -> None:
        self._best = None
        self.beta = solve_triangular(self.L, self.y - self.prior_mean, lower=True)
        self.alpha = solve_triangular(self.L.T, self.beta, lower=False)

    def set_kernel(self, kernel: SEKernel) -> None:
        """Replace the kernel and refactorise from scratch (O(n^3)); bumps :attr:`generation`."""
        if self._stack:
            raise RuntimeError("cannot change the kernel while fantasies are active; undo them first")
        self.kernel = kernel
        self.generation += 1
        if self.n:
            K = self.kernel(self.X, self.X) + self.kernel.noise_var * np.eye(self.n)
            self.L = self._cholesky(K)
            self._solve()

    def maybe_refit(self) -> bool:
        """Refit the hyperparameters if the schedule says so (called by the episode after each decision)."""
        if self.refit is None or self._stack or not self.refit.due(self.n, self.refits):
            return False
        self.set_kernel(fit_kernel(self.X, self.y, self.kernel, self.prior_mean, self.refit, self._kernel0))
        self.refits += 1
        return True

    def fantasize(self, X: np.ndarray, y: np.ndarray | None = None) -> None:
        """Condition on simulated observations (the posterior mean if ``y`` is None); :meth:`undo` drops them.

        Shapes: ``X`` ``(k, d)``, ``y`` ``(k,)``.
        """
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        if y is None:
            y = self.predict(X)[0]
        self._stack.append((self.X, self.y, self.L, self.alpha, self.beta))
        self.add(X, y)

    def undo(self) -> None:
        """Drop the most recent fantasy, restoring the previous arrays exactly."""
        if not self._stack:
            raise RuntimeError("undo() without an active fantasize()")
        self.X, self.y, self.L, self.alpha, self.beta = self._stack.pop()
        self._best = None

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

    def predict_joint(self, Xq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and full (noise-free) covariance. Shapes: ``(m, d) -> (m,), (m, m)``."""
        Xq = np.atleast_2d(np.asarray(Xq, dtype=np.float64))
        prior = self.kernel(Xq, Xq)
        if self.n == 0:
            return np.full(len(Xq), self.prior_mean), prior
        ks = self.kernel(self.X, Xq)
        v = solve_triangular(self.L, ks, lower=True)
        return self.prior_mean + ks.T @ self.alpha, prior - v.T @ v

    def predict_mean(self, Xq: np.ndarray) -> np.ndarray:
        """Posterior mean only (O(n m), no triangular solve). Shapes: ``(m, d) -> (m,)``."""
        Xq = np.atleast_2d(np.asarray(Xq, dtype=np.float64))
        if self.n == 0:
            return np.full(len(Xq), self.prior_mean)
        return self.prior_mean + self.kernel(self.X, Xq).T @ self.alpha

    def best_mean(self) -> float:
        """``max mu(X#)``: the largest posterior mean at the sampled locations (prior mean if none)."""
        if self.n == 0:
            return float(self.prior_mean)
        if self._best is None:
            self._best = float(np.max(self.predict_mean(self.X)))
        return self._best

    def copy_fixed(self) -> GPBelief:
        """A copy of this belief's samples and kernel without a refit schedule (same arrays, shared)."""
        other = GPBelief(replace(self.kernel), self.dim, self.prior_mean)
        other.X, other.y, other.L, other.alpha, other.beta = self.X, self.y, self.L, self.alpha, self.beta
        return other


def oracle_belief(world: World, prior_mean: float = 0.5) -> GPBelief:
    """The ``oracle`` belief factory (``Episode(..., belief_factory=oracle_belief)``): hyperparameters
    fit once on the ground truth, then fixed. For ablations only; every default fits on own samples."""
    return GPBelief(oracle_kernel(world, default_kernel(world)), world.ndim, prior_mean)
