"""Compiled inner loop of the POMCP planner (numba): cached kernel rows, fantasy updates, the tree search.

One plan is up to 300 simulations x 15 generator calls, each a GP update; numba keeps the
whole simulation loop in machine code (checked against the pure-Python reference,
:mod:`rlpomcp.planner.reference`; ``python -m benchmarks planner`` measures both). A generator call is a
small update against cached rows ``v_u = L^-1 k(X, u)``, extended lazily as the belief grows, never a
factorisation; fantasised points get their own Cholesky factor, extended per move and reset to undo. The
seam with Python is a handful of NamedTuples (:class:`SearchSettings`, :class:`GPArrays`,
:class:`RowArrays`, :class:`EdgeArrays`, :class:`PixelArrays`, :class:`TreeArrays`, :class:`PathArrays`)
that numba compiles to plain tuples. The algebra: docs/design/planner.md ("The compiled generator")."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit


class SearchSettings(NamedTuple):
    """The scalars of one search.

    Attributes:
        root: the pose searched from.
        depth: generator calls per simulation at most.
        sims: simulations at most.
        gamma: discount.
        explore: UCB1 constant, relative to the spread of the returns seen.
        objective: objective code (``Objective.code``).
        zcode: z-score code (``Objective.zscore_code``).
        sampling: simulated observations drawn from the predictive (else its mean).
        best0: the incumbent ``max mu(X#)`` at the root.
        early_stop: stop once the best root arm cannot be overtaken.
    """

    root: int
    depth: int
    sims: int
    gamma: float
    explore: float
    objective: int
    zcode: int
    sampling: bool
    best0: float
    early_stop: bool


class GPArrays(NamedTuple):
    """The belief. Shapes: ``X (n, d)``, ``L (n, n)``, ``beta (n,)``, ``theta (3,)`` = (s2, noise, prior
    mean), ``inv_ls (d,)``."""

    X: np.ndarray
    L: np.ndarray
    beta: np.ndarray
    theta: np.ndarray
    inv_ls: np.ndarray


class RowArrays(NamedTuple):
    """The :class:`~rlpomcp.planner.rows.RowCache` arrays. Shapes: ``slot_of (U,)`` the slot of each
    location (-1 if none), ``V (slots, n_cap)`` rows, ``V_len (slots,)`` valid entries,
    ``pmu``/``pvar``/``pstamp (slots,)`` the per-plan mean and variance, ``ctr (2,)`` = (next slot, plan
    stamp)."""

    slot_of: np.ndarray
    V: np.ndarray
    V_len: np.ndarray
    pmu: np.ndarray
    pvar: np.ndarray
    pstamp: np.ndarray
    ctr: np.ndarray


class EdgeArrays(NamedTuple):
    """The edge table. Shapes: ``edge_loc (E, k)`` locations sensed by each edge, ``loc_xyz (U, d)``,
    ``loc_w (U,)`` reward weights, ``loc_noise (U,)`` observation noise variances."""

    edge_loc: np.ndarray
    loc_xyz: np.ndarray
    loc_w: np.ndarray
    loc_noise: np.ndarray


class PixelArrays(NamedTuple):
    """The binned path's scored points. Shapes: ``edge_px (E, kp)`` (``kp = 0`` on the exact path),
    ``px_cell (E, kp)`` the position in the edge's cell list of each point's cell."""

    edge_px: np.ndarray
    px_cell: np.ndarray


class LocalArrays(NamedTuple):
    """The local planning belief (:mod:`rlpomcp.planner.local`): per cell (the point set one edge senses)
    its points' posterior and the simulation's fantasy counts.

    Shapes: ``edge_cell (E,)`` the cell each edge senses (-1 if illegal; zero length off the local
    path), ``nbr (C, 4)`` each cell's neighbours (-1 none), ``cell_mu (C, k)`` posterior mean of each
    point, ``cell_best (C,)`` the largest mean among the scored points, ``patch (C, k + 4 s, k + 4 s)``
    the posterior covariance of the cell's points and of the ``s`` points of each neighbour nearest to
    it (``strip``), ``version (C,)`` bumped when a cell's posterior is recomputed, ``entry_var (C, J,
    2^4, k)`` the variance after ``j`` self-fantasies and the fantasies of the neighbours in a bit mask
    (``j = J - 1`` stands for more), filled lazily, valid where ``entry_ver`` equals ``version``;
    ``count (C,)`` fantasies of each cell in the current simulation (zero between simulations),
    ``touched (depth,)`` and ``ctr (1,)`` the cells counted so far; ``theta (3,)`` = (s2, noise, prior
    mean).
    """

    edge_cell: np.ndarray
    nbr: np.ndarray
    cell_mu: np.ndarray
    cell_best: np.ndarray
    patch: np.ndarray
    version: np.ndarray
    entry_var: np.ndarray
    entry_ver: np.ndarray
    count: np.ndarray
    touched: np.ndarray
    ctr: np.ndarray
    theta: np.ndarray


class TreeArrays(NamedTuple):
    """The search tree, filled in. Shapes: ``child (cap, A)``, ``npose``/``nvis``/``nW``/``expanded
    (cap,)``, ``ret_node``/``ret_val (sims * depth,)`` every stored return and its node."""

    child: np.ndarray
    npose: np.ndarray
    nvis: np.ndarray
    nW: np.ndarray  # noqa: N815 - the math name, as in the kernels
    expanded: np.ndarray
    ret_node: np.ndarray
    ret_val: np.ndarray


class PathArrays(NamedTuple):
    """Each simulation's path, filled in. Shapes: ``actions``/``rewards (sims, depth)``, ``lengths
    (sims,)``."""

    actions: np.ndarray
    rewards: np.ndarray
    lengths: np.ndarray


class Scratch(NamedTuple):
    """A simulation's fantasy state (made inside :func:`search`). Shapes: ``f_slot``/``f_loc (m_max,)``,
    ``LF (m_max, m_max)``, ``betaF (m_max,)``, ``C (k, m_max)``, ``S (k, k)``, ``yv``/``varv (k,)``."""

    f_slot: np.ndarray
    f_loc: np.ndarray
    LF: np.ndarray
    betaF: np.ndarray  # noqa: N815 - the math name, as in the kernels
    C: np.ndarray
    S: np.ndarray
    yv: np.ndarray
    varv: np.ndarray


class PixelScratch(NamedTuple):
    """The binned path's per-point state. Shapes: ``px_slot (kp,)``, ``Cp (kp, m_max)``,
    ``px_mu``/``px_var (kp,)``."""

    px_slot: np.ndarray
    Cp: np.ndarray
    px_mu: np.ndarray
    px_var: np.ndarray


_LOG_2PIE = math.log(2.0 * math.pi * math.e)
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)
_SQRT2 = math.sqrt(2.0)
VAR_FLOOR = 1e-12


@njit(cache=True, fastmath={"reassoc", "contract", "nsz", "arcp"})
def _dot(a: np.ndarray, b: np.ndarray, n: int) -> float:
    s = 0.0
    for i in range(n):
        s += a[i] * b[i]
    return s


@njit(cache=True, fastmath={"reassoc", "contract", "nsz", "arcp"})
def _dot4(a: np.ndarray, b0: np.ndarray, b1: np.ndarray, b2: np.ndarray, b3: np.ndarray, n: int):  # noqa: ANN202
    """Four dot products sharing the loads of ``a`` (the fantasy row against four new rows)."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    for i in range(n):
        ai = a[i]
        s0 += ai * b0[i]
        s1 += ai * b1[i]
        s2 += ai * b2[i]
        s3 += ai * b3[i]
    return s0, s1, s2, s3


@njit(cache=True, inline="always")
def _kern(x: np.ndarray, z: np.ndarray, inv_ls: np.ndarray, s2: float) -> float:
    d2 = 0.0
    for i in range(x.shape[0]):
        t = (x[i] - z[i]) * inv_ls[i]
        d2 += t * t
    return s2 * math.exp(-0.5 * d2)


#: Objective codes: positions in :data:`rlpomcp.objectives.OBJECTIVE_NAMES` (``Objective.code``; tested).
ENTROPY_CODE, EI_CODE, PI_CODE = 0, 1, 2
#: ``zcode`` of the paper's ``I / sigma^2`` (``Objective.zscore_code``; 0 is the textbook ``I / sigma``).
PAPER_ZCODE = 1


@njit(cache=True)
def objective_value(code: int, zcode: int, y: float, var: float, best: float) -> float:
    """One location's reward for objective ``code``, z-score ``zcode`` (``Objective.code``, ``.zscore_code``).

    The compiled twin of :mod:`rlpomcp.objectives` (tested equal on random inputs); Phi is written with
    ``erfc``.
    """
    v = max(var, VAR_FLOOR)
    if code == ENTROPY_CODE:
        return 0.5 * (_LOG_2PIE + math.log(v))
    imp = y - best
    sd = math.sqrt(v)
    z = imp / v if zcode == PAPER_ZCODE else imp / sd
    phi_cdf = 0.5 * math.erfc(-z / _SQRT2)
    if code == PI_CODE:
        return phi_cdf
    return imp * phi_cdf + sd * _INV_SQRT_2PI * math.exp(-0.5 * z * z)


@njit(cache=True)
def ensure_row(u, gp, loc_xyz, cache):
    """Slot of location ``u`` with its row extended to the belief's ``n`` and its mean/variance current."""
    X, L, beta, theta, inv_ls = gp.X, gp.L, gp.beta, gp.theta, gp.inv_ls
    slot_of, V, V_len, ctr = cache.slot_of, cache.V, cache.V_len, cache.ctr
    pmu, pvar, pstamp = cache.pmu, cache.pvar, cache.pstamp
    n = X.shape[0]
    s = slot_of[u]
    if s < 0:
        s = ctr[0]
        ctr[0] += 1
        slot_of[u] = s
        V_len[s] = 0
        pstamp[s] = -1
    row = V[s]
    if V_len[s] < n:
        xu = loc_xyz[u]
        for i in range(V_len[s], n):
            acc = _kern(X[i], xu, inv_ls, theta[0]) - _dot(L[i], row, i)
            row[i] = acc / L[i, i]
        V_len[s] = n
    if pstamp[s] != ctr[1]:
        pmu[s] = theta[2] + _dot(row, beta, n)
        pvar[s] = theta[0] - _dot(row, row, n)
        pstamp[s] = ctr[1]
    return s


@njit(cache=True)
def generate(e, m, best, xi, settings, edges, gp, cache, scratch):
    """One generator call: reward of the move ``e`` given the fantasies ``F[:m]``; appends its points to F.

    ``edges`` (:class:`EdgeArrays`) holds each location's reward weight and observation noise variance
    (1 and the kernel's noise on the exact path; cell counts and cell noises on the binned one, see
    :mod:`rlpomcp.belief.summary`); ``gp`` the belief (:class:`GPArrays`), ``cache`` the row cache
    (:class:`RowArrays`), ``scratch`` the simulation's fantasy state (:class:`Scratch`); ``settings``
    gives the objective and the sampling. Returns ``(reward, new best)``; ``scratch.yv`` holds the
    simulated observations.
    """
    edge_loc, loc_xyz, loc_w, loc_noise = edges.edge_loc, edges.loc_xyz, edges.loc_w, edges.loc_noise
    X, inv_ls, theta = gp.X, gp.inv_ls, gp.theta
    V, pmu, pvar = cache.V, cache.pmu, cache.pvar
    f_slot, f_loc, LF, betaF = scratch.f_slot, scratch.f_loc, scratch.LF, scratch.betaF
    C, S, yv, varv = scratch.C, scratch.S, scratch.yv, scratch.varv
    sampling, objective, zcode = settings.sampling, settings.objective, settings.zcode
    k = edge_loc.shape[1]
    n = X.shape[0]
    s2 = theta[0]
    for j in range(k):
        u = edge_loc[e, j]
        sj = ensure_row(u, gp, loc_xyz, cache)
        f_slot[m + j] = sj
        f_loc[m + j] = u
    # Posterior covariance of the new points given D, and against the fantasies (C[j, i] = k_D(u_j, f_i)).
    # Fantasy-major order: each fantasy row is read from memory once for all k new points.
    for j in range(k):
        sj = f_slot[m + j]
        S[j, j] = pvar[sj]
        for j2 in range(j):
            s_2 = f_slot[m + j2]
            val = _kern(loc_xyz[f_loc[m + j]], loc_xyz[f_loc[m + j2]], inv_ls, s2) - _dot(V[sj], V[s_2], n)
            S[j, j2] = val
            S[j2, j] = val
    for i in range(m):
        vf = V[f_slot[i]]
        xf = loc_xyz[f_loc[i]]
        j = 0
        while j + 4 <= k:
            d0, d1, d2, d3 = _dot4(
                vf, V[f_slot[m + j]], V[f_slot[m + j + 1]], V[f_slot[m + j + 2]], V[f_slot[m + j + 3]], n
            )
            C[j, i] = _kern(xf, loc_xyz[f_loc[m + j]], inv_ls, s2) - d0
            C[j + 1, i] = _kern(xf, loc_xyz[f_loc[m + j + 1]], inv_ls, s2) - d1
            C[j + 2, i] = _kern(xf, loc_xyz[f_loc[m + j + 2]], inv_ls, s2) - d2
            C[j + 3, i] = _kern(xf, loc_xyz[f_loc[m + j + 3]], inv_ls, s2) - d3
            j += 4
        while j < k:
            C[j, i] = _kern(xf, loc_xyz[f_loc[m + j]], inv_ls, s2) - _dot(vf, V[f_slot[m + j]], n)
            j += 1
    # W = L_F^-1 C^T, in place in C (row j of C becomes column j of W).
    for j in range(k):
        cj = C[j]
        for i in range(m):
            cj[i] = (cj[i] - _dot(LF[i], cj, i)) / LF[i, i]
    for j in range(k):
        varv[j] = S[j, j] - _dot(C[j], C[j], m)
    # Extend L_F: rows m..m+k-1 are [W^T, chol(S + noise I - W^T W)].
    for j in range(k):
        for i in range(m):
            LF[m + j, i] = C[j, i]
    for j in range(k):
        for j2 in range(j + 1):
            acc = S[j, j2] + (loc_noise[f_loc[m + j]] if j == j2 else 0.0) - _dot(C[j], C[j2], m)
            for q in range(j2):
                acc -= LF[m + j, m + q] * LF[m + j2, m + q]
            if j == j2:
                LF[m + j, m + j] = math.sqrt(max(acc, 1e-300))
            else:
                LF[m + j, m + j2] = acc / LF[m + j2, m + j2]
    # Simulated observations: the posterior mean, or a draw from the predictive (beta_F extends by xi).
    for j in range(k):
        mu = pmu[f_slot[m + j]]
        if sampling:
            mu += _dot(C[j], betaF, m)
            for q in range(j + 1):
                mu += LF[m + j, m + q] * xi[q]
            betaF[m + j] = xi[j]
        yv[j] = mu
    reward = 0.0
    for j in range(k):
        reward += loc_w[f_loc[m + j]] * objective_value(objective, zcode, yv[j], varv[j], best)
    if objective != ENTROPY_CODE:
        for j in range(k):
            if loc_w[f_loc[m + j]] > 0.0:
                best = max(best, yv[j])
    return reward, best


@njit(cache=True)
def generate_binned(e, m, best, xi, settings, edges, pixels, gp, cache, scratch, pscratch):
    """A generator call of the binned belief: rewards at the edge's scored points, fantasies per cell.

    ``pixels`` (:class:`PixelArrays`): the scored points of each edge (sub-cell centroids, indices into
    ``loc_xyz``, rewards weighted by ``loc_w``) and the position in the edge's cell list of the cell each
    belongs to; ``pscratch`` their state (:class:`PixelScratch`). Each point is scored with its mean
    and variance under the binned belief and the earlier cell fantasies (a rank-``m`` term, where the
    exact path's is rank ``m`` in points); then :func:`generate` conditions on the move's cells. With
    sampled observations a point's observation is its predictive mean plus its cell's drawn residual.
    Returns ``(reward, new best)``.
    """
    edge_px, px_cell = pixels.edge_px, pixels.px_cell
    edge_loc, loc_xyz, loc_w = edges.edge_loc, edges.loc_xyz, edges.loc_w
    X, theta, inv_ls = gp.X, gp.theta, gp.inv_ls
    V, pmu, pvar = cache.V, cache.pmu, cache.pvar
    f_slot, f_loc, LF, betaF, C, yv = (
        scratch.f_slot,
        scratch.f_loc,
        scratch.LF,
        scratch.betaF,
        scratch.C,
        scratch.yv,
    )
    px_slot, Cp, px_mu, px_var = pscratch.px_slot, pscratch.Cp, pscratch.px_mu, pscratch.px_var
    sampling, objective, zcode = settings.sampling, settings.objective, settings.zcode
    kp = edge_px.shape[1]
    n = X.shape[0]
    s2 = theta[0]
    for j in range(kp):
        px_slot[j] = ensure_row(edge_px[e, j], gp, loc_xyz, cache)
    for j in range(kp):
        vj = V[px_slot[j]]
        xu = loc_xyz[edge_px[e, j]]
        cj = Cp[j]
        for i in range(m):
            cj[i] = _kern(xu, loc_xyz[f_loc[i]], inv_ls, s2) - _dot(vj, V[f_slot[i]], n)
        for i in range(m):
            cj[i] = (cj[i] - _dot(LF[i], cj, i)) / LF[i, i]
        px_var[j] = pvar[px_slot[j]] - _dot(cj, cj, m)
        px_mu[j] = pmu[px_slot[j]] + (_dot(cj, betaF, m) if sampling else 0.0)
    q = edge_loc.shape[1]
    pred = np.empty(q)
    if sampling:
        for c in range(q):
            pred[c] = pmu[ensure_row(edge_loc[e, c], gp, loc_xyz, cache)]
    _, _ = generate(e, m, best, xi, settings, edges, gp, cache, scratch)
    if sampling:
        # generate left W_c = L_F^-1 k_D(F, c) in C[c, :m]: the cell's predictive mean before its own draw.
        for c in range(q):
            pred[c] = yv[c] - pred[c] - _dot(C[c], betaF, m)
    reward = 0.0
    for j in range(kp):
        y = px_mu[j] + (pred[px_cell[e, j]] if sampling else 0.0)
        px_mu[j] = y
        reward += loc_w[edge_px[e, j]] * objective_value(objective, zcode, y, px_var[j], best)
    if objective != ENTROPY_CODE:
        for j in range(kp):
            if loc_w[edge_px[e, j]] > 0.0:
                best = max(best, px_mu[j])
    return reward, best


@njit(cache=True)
def local_variance(c, j, mask, local):
    """The variance of cell ``c``'s points after ``j`` self-fantasies and one fantasy of each neighbour in
    ``mask`` (bit ``b``: ``local.nbr[c, b]``), each neighbour's conditioned through its ``s`` points
    nearest to ``c``; cached in ``local.entry_var``. Shape ``(k,)``."""
    if local.entry_ver[c, j, mask] == local.version[c]:
        return local.entry_var[c, j, mask]
    k = local.cell_mu.shape[1]
    s = (local.patch.shape[1] - k) // 4
    noise = local.theta[1]
    obs = np.empty(k + 4 * s, np.int64)
    nz = np.empty(k + 4 * s)
    q = 0
    if j > 0:
        for p in range(k):
            obs[q] = p
            nz[q] = noise / j
            q += 1
    for b in range(4):
        if mask & (1 << b):
            for p in range(s):
                obs[q] = k + b * s + p
                nz[q] = noise
                q += 1
    S = local.patch[c]
    out = local.entry_var[c, j, mask]
    for p in range(k):
        out[p] = S[p, p]
    if q > 0:
        M = np.empty((q, q))
        for a in range(q):
            for a2 in range(q):
                M[a, a2] = S[obs[a], obs[a2]]
            M[a, a] += nz[a]
        L = np.linalg.cholesky(M)
        w = np.empty(q)
        for p in range(k):
            for a in range(q):
                acc = S[p, obs[a]]
                for a2 in range(a):
                    acc -= L[a, a2] * w[a2]
                w[a] = acc / L[a, a]
            out[p] = max(out[p] - _dot(w, w, q), 0.0)
    local.entry_ver[c, j, mask] = local.version[c]
    return out


@njit(cache=True)
def generate_local(e, m, best, settings, edges, local):
    """A generator call of the local belief: the exact-data reward of the move's points.

    The move ``e`` senses the points of cell ``c = local.edge_cell[e]``; each is scored with its
    posterior mean and its variance given the real data, the ``j`` earlier fantasies of the same cell
    and those of its neighbours in this simulation (:func:`local_variance`); fantasies of cells farther
    away are neglected (the local mode is chosen only where the lengthscale is a small fraction of a
    cell, see :mod:`rlpomcp.planner.local`). ``m == 0`` starts a simulation. Returns ``(reward, new
    best)``.
    """
    count, touched, ctr, nbr = local.count, local.touched, local.ctr, local.nbr
    if m == 0:
        for i in range(ctr[0]):
            count[touched[i]] = 0
        ctr[0] = 0
    c = local.edge_cell[e]
    J = local.entry_var.shape[1]
    j = min(count[c], J - 1)
    mask = 0
    for b in range(4):
        nb = nbr[c, b]
        if nb >= 0 and count[nb] > 0:
            mask |= 1 << b
    var = local_variance(c, j, mask, local)
    mu = local.cell_mu[c]
    loc_w = edges.loc_w
    px = edges.edge_loc[e]
    objective, zcode = settings.objective, settings.zcode
    reward = 0.0
    for p in range(mu.shape[0]):
        reward += loc_w[px[p]] * objective_value(objective, zcode, mu[p], var[p], best)
    if objective != ENTROPY_CODE:
        best = max(best, local.cell_best[c])
    count[c] += 1
    touched[ctr[0]] = c
    ctr[0] += 1
    return reward, best


@njit(cache=True)
def cell_posteriors(
    cells,
    cell_px,
    strip,
    loc_xyz,
    loc_w,
    Xd,
    yd,
    nd,
    ad,
    theta,
    inv_ls,
    radius,
    sig_radius,
    out_mu,
    out_best,
    patch,
    version,
    sig,
):
    """Posterior of each cell's points (and its neighbours' strips): the exact mean, the covariance from
    the samples within ``radius`` lengthscales of the cell.

    ``Xd``/``yd``/``nd`` are the belief's samples merged per location (``nd`` samples at one location
    with mean ``yd`` are one observation of noise ``noise / nd``: the same posterior); ``ad`` is the
    belief's ``alpha = K^-1 (y - prior)`` summed per merged location, so the mean is the full GP's. A cell
    is recomputed (``version`` bumped) only when the total sample count within ``sig_radius``
    lengthscales changed since ``sig[c]`` (the belief only grows; the caller resets ``sig`` when the
    kernel or the belief changes).

    Shapes: ``cells (q,)``, ``cell_px (C, k)``, ``strip (C, 4, s)`` (-1 where no neighbour), ``Xd (n,
    d)``, ``yd``/``nd``/``ad (n,)``, ``out_mu (C, k)``, ``out_best``/``version``/``sig (C,)``, ``patch (C,
    k + 4 s, k + 4 s)``. Returns the number of cells recomputed.
    """
    s2, noise, prior = theta[0], theta[1], theta[2]
    n, d = Xd.shape
    k = cell_px.shape[1]
    s = strip.shape[2]
    npt = k + 4 * s
    lo = np.empty(d)
    hi = np.empty(d)
    pick = np.empty(n, np.int64)
    pts = np.empty(npt, np.int64)
    r2 = radius * radius
    rs2 = sig_radius * sig_radius
    done = 0
    for c in cells:
        px = cell_px[c]
        for a in range(d):
            lo[a] = np.inf
            hi[a] = -np.inf
        for p in range(k):
            for a in range(d):
                lo[a] = min(lo[a], loc_xyz[px[p], a])
                hi[a] = max(hi[a], loc_xyz[px[p], a])
        m = 0
        total = 0
        for i in range(n):
            d2 = 0.0
            for a in range(d):
                t = max(lo[a] - Xd[i, a], 0.0, Xd[i, a] - hi[a]) * inv_ls[a]
                d2 += t * t
            if d2 <= rs2:
                total += nd[i]
                if d2 <= r2:
                    pick[m] = i
                    m += 1
        if total == sig[c]:
            continue
        sig[c] = total
        version[c] += 1
        done += 1
        for p in range(k):
            pts[p] = px[p]
        for b in range(4):
            for p in range(s):
                pts[k + b * s + p] = strip[c, b, p]
        K = np.empty((m, m))
        for i in range(m):
            xi = Xd[pick[i]]
            for i2 in range(i + 1):
                K[i, i2] = _kern(xi, Xd[pick[i2]], inv_ls, s2)
                K[i2, i] = K[i, i2]
            K[i, i] += noise / nd[pick[i]]
        L = np.linalg.cholesky(K) if m > 0 else K
        # W = L^-1 k(Xs, points) (m, npt); absent neighbours' points stay zero in the patch.
        W = np.zeros((m, npt))
        for i in range(m):
            xi = Xd[pick[i]]
            for p in range(npt):
                if pts[p] < 0:
                    continue
                acc = _kern(xi, loc_xyz[pts[p]], inv_ls, s2)
                for q in range(i):
                    acc -= L[i, q] * W[q, p]
                W[i, p] = acc / L[i, i]
        best = -np.inf
        for p in range(k):
            xp = loc_xyz[px[p]]
            mu = prior
            for i in range(n):
                mu += _kern(Xd[i], xp, inv_ls, s2) * ad[i]
            out_mu[c, p] = mu
            if loc_w[px[p]] > 0.0:
                best = max(best, mu)
        out_best[c] = best
        P = patch[c]
        for p in range(npt):
            for p2 in range(p + 1):
                if pts[p] < 0 or pts[p2] < 0:
                    acc = 1.0 if p == p2 else 0.0
                else:
                    acc = _kern(loc_xyz[pts[p]], loc_xyz[pts[p2]], inv_ls, s2)
                    for i in range(m):
                        acc -= W[i, p] * W[i, p2]
                P[p, p2] = acc
                P[p2, p] = acc
    return done


@njit(cache=True)
def _call(e, m, best, xi, settings, edges, pixels, local, gp, cache, scratch, pscratch):
    """:func:`generate_local` when the edges have cells (local), :func:`generate_binned` when they carry
    their sensed points (binned), else :func:`generate`."""
    if local.edge_cell.shape[0] > 0:
        return generate_local(e, m, best, settings, edges, local)
    if pixels.edge_px.shape[1] > 0:
        return generate_binned(e, m, best, xi, settings, edges, pixels, gp, cache, scratch, pscratch)
    return generate(e, m, best, xi, settings, edges, gp, cache, scratch)


@njit(cache=True)
def search(settings, transitions, edges, pixels, local, gp, cache, u_roll, xi, tree, paths):
    """Run up to ``settings.sims`` POMCP simulations of ``settings.depth`` generator calls from
    ``settings.root`` (:class:`SearchSettings`).

    ``pixels`` is :func:`generate_binned`'s (zero columns on the exact path), ``local``
    :func:`generate_local`'s (zero edges off the local path). ``tree`` (:class:`TreeArrays`)
    and ``paths`` (:class:`PathArrays`) are filled in. Shapes: ``transitions (P, A)``, ``u_roll (sims,
    depth)``, ``xi (sims, depth, k)``. Returns ``(simulations run, generator calls, tree nodes, stored
    returns)``.
    """
    root, depth, sims, gamma = settings.root, settings.depth, settings.sims, settings.gamma
    explore, best0, early_stop = settings.explore, settings.best0, settings.early_stop
    child, npose, nvis, nW, expanded = tree.child, tree.npose, tree.nvis, tree.nW, tree.expanded
    ret_node, ret_val = tree.ret_node, tree.ret_val
    path_act, path_rew, path_len = paths.actions, paths.rewards, paths.lengths
    A = transitions.shape[1]
    k = edges.edge_loc.shape[1]
    mmax = depth * k
    f_slot = np.empty(mmax, np.int64)
    f_loc = np.empty(mmax, np.int64)
    LF = np.zeros((mmax, mmax))
    betaF = np.zeros(mmax)
    C = np.empty((k, mmax))
    S = np.empty((k, k))
    yv = np.empty(k)
    varv = np.empty(k)
    scratch = Scratch(f_slot, f_loc, LF, betaF, C, S, yv, varv)
    kp = pixels.edge_px.shape[1]
    pscratch = PixelScratch(np.empty(kp, np.int64), np.empty((kp, mmax)), np.empty(kp), np.empty(kp))
    legal = np.empty(A, np.int64)
    nodes_on_path = np.empty(depth, np.int64)
    n_nodes = 1
    npose[0] = root
    nvis[0] = 0
    nW[0] = 0.0
    expanded[0] = True
    for a in range(A):
        child[0, a] = -1
    n_ret = 0
    calls = 0
    rmin = np.inf
    rmax = -np.inf
    done = 0
    for sim in range(sims):
        node = 0
        pose = root
        m = 0
        best = best0
        t = 0
        n_tree = 0
        c_eff = explore * (rmax - rmin) if rmax > rmin else 0.0
        while t < depth:
            if not expanded[node]:
                expanded[node] = True
                break
            log_n = math.log(max(nvis[node], 1))
            ba = -1
            bq = -np.inf
            for a in range(A):
                if transitions[pose, a] < 0:
                    continue
                ch = child[node, a]
                if ch < 0 or nvis[ch] == 0:
                    ba = a
                    break
                q = nW[ch] / nvis[ch] + c_eff * math.sqrt(log_n / nvis[ch])
                if q > bq:
                    bq = q
                    ba = a
            if ba < 0:
                break
            r, best = _call(
                pose * A + ba,
                m,
                best,
                xi[sim, t],
                settings,
                edges,
                pixels,
                local,
                gp,
                cache,
                scratch,
                pscratch,
            )
            m += k
            ch = child[node, ba]
            if ch < 0:
                ch = n_nodes
                n_nodes += 1
                child[node, ba] = ch
                npose[ch] = transitions[pose, ba]
                nvis[ch] = 0
                nW[ch] = 0.0
                expanded[ch] = False
                for a in range(A):
                    child[ch, a] = -1
            path_act[sim, t] = ba
            path_rew[sim, t] = r
            nodes_on_path[t] = ch
            n_tree += 1
            node = ch
            pose = npose[ch]
            t += 1
        while t < depth:
            nl = 0
            for a in range(A):
                if transitions[pose, a] >= 0:
                    legal[nl] = a
                    nl += 1
            if nl == 0:
                break
            a = legal[min(int(u_roll[sim, t] * nl), nl - 1)]
            r, best = _call(
                pose * A + a,
                m,
                best,
                xi[sim, t],
                settings,
                edges,
                pixels,
                local,
                gp,
                cache,
                scratch,
                pscratch,
            )
            m += k
            path_act[sim, t] = a
            path_rew[sim, t] = r
            pose = transitions[pose, a]
            t += 1
        path_len[sim] = t
        calls += t
        g = 0.0
        for q in range(t - 1, -1, -1):
            g = path_rew[sim, q] + gamma * g
            if q < n_tree:
                nd = nodes_on_path[q]
                nvis[nd] += 1
                nW[nd] += g
                ret_node[n_ret] = nd
                ret_val[n_ret] = g
                n_ret += 1
        nvis[0] += 1
        if t > 0:
            rmin = min(rmin, g)
            rmax = max(rmax, g)
        done = sim + 1
        if early_stop and done < sims:
            n1 = 0
            n2 = 0
            for a in range(A):
                ch = child[0, a]
                if ch >= 0:
                    v = nvis[ch]
                    if v > n1:
                        n2 = n1
                        n1 = v
                    elif v > n2:
                        n2 = v
            if n1 - n2 > sims - done:
                break
    return done, calls, n_nodes, n_ret
