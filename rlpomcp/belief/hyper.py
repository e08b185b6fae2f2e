"""GP hyperparameters by maximum marginal likelihood (ML-II), on a bounded schedule.

The fit uses only the robot's own samples: the belief calls :func:`fit_kernel` on its ``(X, y)`` when
its :class:`RefitSchedule` is due. Fitting on the ground truth is available only by name, through
:func:`oracle_kernel` (an upper-bound ablation, never a default).

The schedule is geometric (at ``first``, ``first * factor``, ... samples, at most ``max_refits`` times)
so an episode refits a handful of times at a bounded cost, and each fit is L-BFGS-B in log space with
box bounds relative to the belief's starting kernel and an iteration cap.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.linalg import cho_solve, lapack
from scipy.optimize import minimize

from rlpomcp.base import SEKernel

if TYPE_CHECKING:
    from rlpomcp.world.base import World


@dataclass(frozen=True)
class RefitSchedule:
    """When and within which bounds the belief refits its kernel.

    Attributes:
        first: sample count of the first refit.
        factor: each later refit waits for ``factor`` times as many samples.
        max_refits: refits per belief at most.
        max_points: the fit uses at most this many samples (the most recent), bounding its O(n^3) cost.
        maxiter: L-BFGS-B iterations per fit at most.
        lengthscale_factor: lengthscales stay within these multiples of the starting kernel's.
        signal_var_bounds: bounds of the signal variance.
        noise_var_bounds: bounds of the noise variance.
    """

    first: int = 25
    factor: float = 2.0
    max_refits: int = 4
    max_points: int = 400
    maxiter: int = 30
    lengthscale_factor: tuple[float, float] = (0.25, 4.0)
    signal_var_bounds: tuple[float, float] = (1e-3, 1.0)
    noise_var_bounds: tuple[float, float] = (1e-6, 1e-2)

    def due(self, n: int, refits: int) -> bool:
        """Whether a belief with ``n`` samples that has refit ``refits`` times should refit now."""
        return refits < self.max_refits and n >= self.first * self.factor**refits


def squared_differences(X: np.ndarray) -> np.ndarray:
    """Pairwise squared coordinate differences of ``X``, one ``(n, n)`` slab per dimension: ``(d, n, n)``.

    They do not depend on the kernel, so a fit computes them once for all its likelihood evaluations.
    """
    X = np.asarray(X, np.float64)
    return np.stack([np.subtract.outer(c, c) ** 2 for c in X.T])


def neg_log_marginal_likelihood(
    theta: np.ndarray, X: np.ndarray, y: np.ndarray, prior_mean: float
) -> tuple[float, np.ndarray]:
    """Negative log marginal likelihood and its gradient in ``theta = log(s2, l_1..l_d, noise)``.

    Shapes: ``theta`` ``(d + 2,)``, ``X`` ``(n, d)``, ``y`` ``(n,)``; returns a float and ``(d + 2,)``.
    """
    r = np.asarray(y, np.float64) - prior_mean
    return _nll_and_grad(theta, squared_differences(X), r)


def _nll_and_grad(theta: np.ndarray, D: np.ndarray, r: np.ndarray) -> tuple[float, np.ndarray]:
    """:func:`neg_log_marginal_likelihood` on precomputed :func:`squared_differences` ``D`` and residuals
    ``r``: one Cholesky factor, the inverse from it (LAPACK ``potri``) and the lengthscale gradients as one
    matrix-vector product, about 4x faster than forming the differences and the inverse anew at n = 200."""
    d, n = D.shape[0], D.shape[1]
    s2, ls2, noise = np.exp(theta[0]), np.exp(2.0 * theta[1 : 1 + d]), np.exp(theta[-1])
    Kf = np.tensordot(-0.5 / ls2, D, axes=1)
    np.exp(Kf, out=Kf)
    Kf *= s2
    K = Kf.copy()
    K.flat[:: n + 1] += noise
    L, info = lapack.dpotrf(K, lower=1, clean=1)
    if info != 0:
        return 1e25, np.zeros_like(theta)
    alpha = cho_solve((L, True), r)
    nll = 0.5 * r @ alpha + np.sum(np.log(np.diag(L))) + 0.5 * n * np.log(2.0 * np.pi)
    Kinv, _ = lapack.dpotri(L, lower=1)
    Kinv = np.tril(Kinv) + np.tril(Kinv, -1).T
    inner = np.outer(alpha, alpha) - Kinv
    W = inner * Kf
    grad = np.empty_like(theta)
    grad[0] = -0.5 * W.sum()
    grad[1 : 1 + d] = -0.5 * (D.reshape(d, -1) @ W.ravel()) / ls2
    grad[-1] = -0.5 * noise * np.trace(inner)
    return float(nll), grad


def fit_kernel(
    X: np.ndarray,
    y: np.ndarray,
    kernel: SEKernel,
    prior_mean: float,
    schedule: RefitSchedule,
    reference: SEKernel | None = None,
) -> SEKernel:
    """ML-II kernel for samples ``(X, y)``, started at ``kernel``, bounded around ``reference``.

    Returns ``kernel`` unchanged if the optimiser fails to improve on it. Shapes: ``(n, d), (n,)``.
    """
    X = np.asarray(X, np.float64)[-schedule.max_points :]
    y = np.asarray(y, np.float64)[-schedule.max_points :]
    d = X.shape[1]
    ref = reference or kernel
    ls_ref = ref.scales(d)
    lo_f, hi_f = schedule.lengthscale_factor
    bounds = (
        [tuple(np.log(schedule.signal_var_bounds))]
        + [(float(np.log(lo_f * s)), float(np.log(hi_f * s))) for s in ls_ref]
        + [tuple(np.log(schedule.noise_var_bounds))]
    )
    theta0 = np.concatenate(
        [[np.log(kernel.signal_var)], np.log(kernel.scales(d)), [np.log(kernel.noise_var)]]
    )
    theta0 = np.clip(theta0, [b[0] for b in bounds], [b[1] for b in bounds])
    D, r = squared_differences(X), y - prior_mean
    start, _ = _nll_and_grad(theta0, D, r)
    res = minimize(
        _nll_and_grad,
        theta0,
        args=(D, r),
        jac=True,
        method="L-BFGS-B",
        bounds=bounds,
        options={"maxiter": schedule.maxiter},
    )
    if not np.all(np.isfinite(res.x)) or res.fun > start:
        return kernel
    th = np.exp(res.x)
    return SEKernel(
        signal_var=float(th[0]), lengthscale=tuple(float(v) for v in th[1 : 1 + d]), noise_var=float(th[-1])
    )


def oracle_kernel(
    world: World, kernel: SEKernel, n_points: int = 300, seed: int = 0, schedule: RefitSchedule | None = None
) -> SEKernel:
    """The ``oracle`` option: ML-II on the *ground truth* at random free poses (an ablation only)."""
    rng = np.random.default_rng(seed)
    free = world.lattice.free_indices()
    picks = rng.choice(free, size=min(n_points, len(free)), replace=False)
    X = world.lattice.positions(picks)
    y = world.sense(X)
    sched = schedule or RefitSchedule(max_points=n_points, maxiter=100)
    return fit_kernel(X, y, kernel, float(np.mean(y)), sched)


def default_kernel(world: World) -> SEKernel:
    """The belief's starting kernel: the world's own :attr:`~rlpomcp.world.base.World.kernel` or one
    scaled to its lattice.

    Lengthscales default to 4 lattice spacings per axis; the signal variance to that of a uniform
    field on [0, 1] (1/12), since every world rescales its values to [0, 1].
    """
    if world.kernel is not None:
        return world.kernel
    return SEKernel(signal_var=1.0 / 12.0, lengthscale=tuple(4.0 * world.lattice.spacing), noise_var=1e-4)
