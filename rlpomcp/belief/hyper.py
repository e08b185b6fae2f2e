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
from scipy.linalg import cho_solve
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


def neg_log_marginal_likelihood(
    theta: np.ndarray, X: np.ndarray, y: np.ndarray, prior_mean: float
) -> tuple[float, np.ndarray]:
    """Negative log marginal likelihood and its gradient in ``theta = log(s2, l_1..l_d, noise)``.

    Shapes: ``theta`` ``(d + 2,)``, ``X`` ``(n, d)``, ``y`` ``(n,)``; returns a float and ``(d + 2,)``.
    """
    n, d = X.shape
    s2, ls, noise = np.exp(theta[0]), np.exp(theta[1 : 1 + d]), np.exp(theta[-1])
    diff2 = ((X[:, None, :] - X[None, :, :]) / ls) ** 2
    Kf = s2 * np.exp(-0.5 * diff2.sum(-1))
    K = Kf + noise * np.eye(n)
    try:
        L = np.linalg.cholesky(K)
    except np.linalg.LinAlgError:
        return 1e25, np.zeros_like(theta)
    r = y - prior_mean
    alpha = cho_solve((L, True), r)
    nll = 0.5 * r @ alpha + np.sum(np.log(np.diag(L))) + 0.5 * n * np.log(2.0 * np.pi)
    inner = np.outer(alpha, alpha) - cho_solve((L, True), np.eye(n))
    grad = np.empty_like(theta)
    grad[0] = -0.5 * np.sum(inner * Kf)
    for i in range(d):
        grad[1 + i] = -0.5 * np.sum(inner * Kf * diff2[:, :, i])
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
    start, _ = neg_log_marginal_likelihood(theta0, X, y, prior_mean)
    res = minimize(
        neg_log_marginal_likelihood,
        theta0,
        args=(X, y, prior_mean),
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
