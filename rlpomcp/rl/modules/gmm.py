"""A fixed-degree GMMConv: PyG's ``GMMConv(separate_gaussians=False)`` on k-NN graphs, without a scatter.

In a k-NN graph every node has exactly ``k`` incoming edges (fewer only in graphs of at most ``k`` nodes),
so the messages fit a dense ``(n, k, ...)`` tensor and the ``mean`` aggregation is a masked sum.
:class:`DenseGMMConv` holds PyG's parameters (same names, shapes and initialisation) and computes the same
function, ``out_i = root(x_i) + bias + 1/|N(i)| sum_j sum_K w_K(e_ij) (x_j g)_K``, with the sums reordered
(``sum_j w_K(e_ij) x_j`` first, then one product with ``g``); equal up to float rounding. On the CPU it is
:class:`GMMConvFunction` (numba kernels, blocked, on the layer threads of
:mod:`rlpomcp.rl.modules.parallel`); elsewhere the same formulas in torch ops. The Gaussian weights are
:class:`GaussianWeights`. Why this shape: docs/design/training-speed.md."""

from __future__ import annotations

import math
from typing import Any

import numba as nb
import numpy as np
import torch
from torch import nn
from torch.nn import functional

from rlpomcp.rl.modules.parallel import layer_threads, ranges, run_ranges, scratch

#: PyG's guard against a zero ``sigma``.
_EPS = 1e-15


#: numba's fast-math flags for the kernels: reassociation (vectorised sums) and contraction (FMA), but not
#: ``nnan``/``ninf``: an empty slot's log-weight is ``-inf`` (see :func:`_gauss_exponent`).
_FAST = {"reassoc", "contract", "nsz", "arcp", "afn"}


@nb.njit(cache=True, fastmath=_FAST, boundscheck=False, nogil=True)
def _gather(x: np.ndarray, nbr: np.ndarray, w: np.ndarray, lo: int, out: np.ndarray, zero: Any) -> None:
    """A block's matmul input: ``out[i, 0] = x[lo + i]`` (the root term's) and ``out[i, 1 + c] = sum_j
    w[i, j, c] x[nbr[i, j]]`` for the block's rows ``i`` (node ``lo + i``). ``zero`` is a 0 of the data's
    dtype.

    Shapes: ``x`` ``(n, F)``, ``nbr`` ``(b, k)``, ``w`` ``(b, k, K)``, ``out`` ``(b, K + 1, F)``.
    """
    k, K, F = nbr.shape[1], w.shape[2], x.shape[1]
    for i in range(nbr.shape[0]):
        oi, xi = out[i], x[lo + i]
        for f in range(F):
            oi[0, f] = xi[f]
        for c in range(1, K + 1):
            for f in range(F):
                oi[c, f] = zero
        for j in range(k):
            xs = x[nbr[i, j]]
            for c in range(K):
                wc, oc = w[i, j, c], oi[c + 1]
                for f in range(F):
                    oc[f] += wc * xs[f]


@nb.njit(cache=True, fastmath=_FAST, boundscheck=False, nogil=True)
def _gather3(x: np.ndarray, nbr: np.ndarray, w: np.ndarray, lo: int, out: np.ndarray, zero: Any) -> None:
    """:func:`_gather` for ``K = 3`` (the paper's kernel size): each neighbour's row read once for the three
    sums."""
    k, F = nbr.shape[1], x.shape[1]
    for i in range(nbr.shape[0]):
        oi, xi = out[i], x[lo + i]
        r, m0, m1, m2 = oi[0], oi[1], oi[2], oi[3]
        for f in range(F):
            r[f] = xi[f]
            m0[f] = zero
            m1[f] = zero
            m2[f] = zero
        for j in range(k):
            xs = x[nbr[i, j]]
            w0, w1, w2 = w[i, j, 0], w[i, j, 1], w[i, j, 2]
            for f in range(F):
                v = xs[f]
                m0[f] += w0 * v
                m1[f] += w1 * v
                m2[f] += w2 * v


@nb.njit(cache=True, fastmath=_FAST, boundscheck=False, nogil=True)
def _scatter(
    x: np.ndarray,
    nbr: np.ndarray,
    w: np.ndarray,
    g: np.ndarray,
    lo: int,
    gx: np.ndarray,
    gw: np.ndarray,
    want_x: bool,
    zero: Any,
) -> None:
    """Gradients of :func:`_gather` for the gradient ``g`` of its output: ``gw[i, j, c] = <g[i, 1 + c],
    x[nbr[i, j]]>`` and, if ``want_x``, ``gx[lo + i] += g[i, 0]`` and ``gx[s] += sum_c w[i, j, c]
    g[i, 1 + c]`` for every edge ``s = nbr[i, j]`` (``gx`` is added to: it holds every node). The dot
    products accumulate in ``zero``, a 0 of the data's dtype (a float64 accumulator over float32 data would
    convert every term and halve the vector width).

    Shapes: ``x`` and ``gx`` ``(n, F)``, ``nbr`` ``(b, k)``, ``w`` and ``gw`` ``(b, k, K)``, ``g``
    ``(b, K + 1, F)``.
    """
    k, K, F = nbr.shape[1], w.shape[2], x.shape[1]
    for i in range(nbr.shape[0]):
        gi = g[i]
        if want_x:
            gxi, gr = gx[lo + i], gi[0]
            for f in range(F):
                gxi[f] += gr[f]
        for j in range(k):
            s = nbr[i, j]
            xs = x[s]
            for c in range(K):
                gc = gi[c + 1]
                acc = zero
                for f in range(F):
                    acc += gc[f] * xs[f]
                gw[i, j, c] = acc
            if want_x:
                gxs = gx[s]
                for c in range(K):
                    wc, gc = w[i, j, c], gi[c + 1]
                    for f in range(F):
                        gxs[f] += wc * gc[f]


@nb.njit(cache=True, fastmath=_FAST, boundscheck=False, nogil=True)
def _scatter3(
    x: np.ndarray,
    nbr: np.ndarray,
    w: np.ndarray,
    g: np.ndarray,
    lo: int,
    gx: np.ndarray,
    gw: np.ndarray,
    want_x: bool,
    zero: Any,
) -> None:
    """:func:`_scatter` for ``K = 3``: the three dot products and the input gradient's update in one pass
    over each edge's channels, faster than the general loop."""
    k, F = nbr.shape[1], x.shape[1]
    for i in range(nbr.shape[0]):
        gr, g0, g1, g2 = g[i, 0], g[i, 1], g[i, 2], g[i, 3]
        if want_x:
            gxi = gx[lo + i]
            for f in range(F):
                gxi[f] += gr[f]
        for j in range(k):
            s = nbr[i, j]
            xs, gxs = x[s], gx[s]
            w0, w1, w2 = w[i, j, 0], w[i, j, 1], w[i, j, 2]
            a0 = a1 = a2 = zero
            if want_x:
                for f in range(F):
                    xv, u0, u1, u2 = xs[f], g0[f], g1[f], g2[f]
                    a0 += u0 * xv
                    a1 += u1 * xv
                    a2 += u2 * xv
                    gxs[f] += w0 * u0 + w1 * u1 + w2 * u2
            else:
                for f in range(F):
                    xv = xs[f]
                    a0 += g0[f] * xv
                    a1 += g1[f] * xv
                    a2 += g2[f] * xv
            gw[i, j, 0], gw[i, j, 1], gw[i, j, 2] = a0, a1, a2


@nb.njit(cache=True, fastmath=_FAST, boundscheck=False, nogil=True)
def _narrow_forward(
    x: np.ndarray,
    nbr: np.ndarray,
    w: np.ndarray,
    wcat: np.ndarray,
    bias: np.ndarray,
    lo: int,
    out: np.ndarray,
    relu: bool,
    zero: Any,
) -> None:
    """The whole layer for a narrow input (``(K + 1) F <=`` :data:`NARROW_WIDTH`, the first layer's one
    channel): ``out[i] = bias + [x_i, mix_i] @ wcat`` node by node (then its ReLU if ``relu``), where a
    matmul with an inner dimension of 4 would run far below its rate.

    Shapes: ``x`` ``(n, F)``, ``nbr`` ``(b, k)``, ``w`` ``(b, k, K)``, ``wcat`` ``((K + 1) F, M)``,
    ``bias`` ``(M,)``, ``out`` ``(b, M)`` (the block's rows).
    """
    k, K, F, M = nbr.shape[1], w.shape[2], x.shape[1], wcat.shape[1]
    xm = np.empty(wcat.shape[0], dtype=x.dtype)
    for i in range(nbr.shape[0]):
        for f in range(F):
            xm[f] = x[lo + i, f]
        for q in range(F, xm.shape[0]):
            xm[q] = zero
        for j in range(k):
            s = nbr[i, j]
            for c in range(K):
                wc = w[i, j, c]
                for f in range(F):
                    xm[F + c * F + f] += wc * x[s, f]
        oi = out[i]
        for m in range(M):
            oi[m] = bias[m]
        for q in range(xm.shape[0]):
            v, wq = xm[q], wcat[q]
            for m in range(M):
                oi[m] += v * wq[m]
        if relu:
            for m in range(M):
                oi[m] = max(oi[m], zero)


@nb.njit(cache=True, fastmath=_FAST, boundscheck=False, nogil=True)
def _narrow_backward(
    x: np.ndarray,
    nbr: np.ndarray,
    w: np.ndarray,
    wcat: np.ndarray,
    g: np.ndarray,
    lo: int,
    gx: np.ndarray,
    gw: np.ndarray,
    gwcat: np.ndarray,
    want_x: bool,
    zero: Any,
) -> None:
    """Gradients of :func:`_narrow_forward` for the output gradient ``g`` of a block's rows: ``gwcat +=
    [x_i, mix_i]^T g_i``, ``gw`` and (if ``want_x``) ``gx`` as in :func:`_scatter` (both added to but
    ``gw``).

    Shapes: as :func:`_narrow_forward`; ``g`` ``(b, M)``, ``gx`` ``(n, F)``, ``gw`` ``(b, k, K)``,
    ``gwcat`` ``((K + 1) F, M)``.
    """
    k, K, F, M = nbr.shape[1], w.shape[2], x.shape[1], wcat.shape[1]
    Q = wcat.shape[0]
    xm = np.empty(Q, dtype=x.dtype)
    gxm = np.empty(Q, dtype=x.dtype)
    for i in range(nbr.shape[0]):
        for f in range(F):
            xm[f] = x[lo + i, f]
        for q in range(F, Q):
            xm[q] = zero
        for j in range(k):
            s = nbr[i, j]
            for c in range(K):
                wc = w[i, j, c]
                for f in range(F):
                    xm[F + c * F + f] += wc * x[s, f]
        gi = g[i]
        for q in range(Q):
            v, wq, gq = xm[q], wcat[q], gwcat[q]
            acc = zero
            for m in range(M):
                gq[m] += v * gi[m]
                acc += gi[m] * wq[m]
            gxm[q] = acc
        if want_x:
            for f in range(F):
                gx[lo + i, f] += gxm[f]
        for j in range(k):
            s = nbr[i, j]
            for c in range(K):
                acc = zero
                for f in range(F):
                    acc += gxm[F + c * F + f] * x[s, f]
                gw[i, j, c] = acc
                if want_x:
                    wc = w[i, j, c]
                    for f in range(F):
                        gx[s, f] += wc * gxm[F + c * F + f]


@nb.njit(cache=True, fastmath=_FAST, boundscheck=False, nogil=True)
def _relu_grad(g: np.ndarray, out: np.ndarray, dst: np.ndarray, g_bias: np.ndarray, zero: Any) -> None:
    """The gradient through a ReLU whose output is ``out``: ``dst = g`` where ``out > 0``, else ``zero``
    (a 0 of the data's dtype), and its column sums added to ``g_bias`` (the bias's gradient).

    Shapes: ``g``, ``out``, ``dst`` ``(b, M)``, ``g_bias`` ``(M,)``.
    """
    for i in range(g.shape[0]):
        gi, oi, di = g[i], out[i], dst[i]
        for m in range(g.shape[1]):
            v = gi[m] if oi[m] > zero else zero
            di[m] = v
            g_bias[m] += v


#: Nodes per block of :class:`GMMConvFunction`: a block's ``(nodes, (K + 1) F)`` matmul input and its
#: gradient are written by a kernel and read by a matmul at once, while they are still in cache.
BLOCK_NODES = 2048
#: Widest matmul input ``(K + 1) F`` the layer computes node by node (:func:`_narrow_forward`) instead.
NARROW_WIDTH = 8


class GMMConvFunction(torch.autograd.Function):
    """One GMMConv layer on the CPU: ``[x, mix(x)] @ [root_w^T; gmat] + bias``, where ``mix(x)[i, c] =
    sum_j weight[i, j, c] x[nbr[i, j]]``, computed block by block of :data:`BLOCK_NODES` nodes, the node
    ranges of :func:`~rlpomcp.rl.modules.parallel.run_ranges` side by side on the layer threads.

    The root term shares the neighbour sum's matmul; a block's matmul input stays in cache between the
    kernel that writes it and the product that reads it, and the backward recomputes it. A narrow input
    (``(K + 1) F <=`` :data:`NARROW_WIDTH`) is one kernel node by node. With ``relu`` the ReLU is applied
    block by block. Accumulating products are written ``torch.addmm(a, b, c, out=a)`` because
    ``torch.utils.flop_counter`` (:mod:`benchmarks.roofline`) does not count ``addmm_``. Why this shape:
    docs/design/training-speed.md ("The blocked GMMConv layer").

    Shapes: ``x`` ``(n, F)``, ``nbr`` ``(n, k)`` int64, ``weight`` ``(n, k, K)``, ``gmat`` ``(K F, M)``,
    ``root_w`` ``(M, F)``, ``bias`` ``(M,)`` -> ``(n, M)``.
    """

    @staticmethod
    def forward(
        ctx: Any,
        x: torch.Tensor,
        nbr: torch.Tensor,
        weight: torch.Tensor,
        gmat: torch.Tensor,
        root_w: torch.Tensor,
        bias: torch.Tensor,
        relu: bool = False,
    ) -> torch.Tensor:
        x, nbr, weight = x.detach().contiguous(), nbr.contiguous(), weight.detach().contiguous()
        wcat = torch.cat([root_w.detach().t(), gmat.detach()]).to(x.dtype).contiguous()
        bias = bias.detach().to(x.dtype).contiguous()
        n, F, K, M = x.shape[0], x.shape[1], weight.shape[2], wcat.shape[1]
        out = x.new_empty((n, M))
        xa, na, wa, oa = x.numpy(), nbr.numpy(), weight.numpy(), out.numpy()
        zero = xa.dtype.type(0)
        gather = _gather3 if K == 3 else _gather

        def part(_: int, lo: int, hi: int) -> None:
            if (K + 1) * F <= NARROW_WIDTH:
                _narrow_forward(
                    xa, na[lo:hi], wa[lo:hi], wcat.numpy(), bias.numpy(), lo, oa[lo:hi], relu, zero
                )
                return
            block = scratch("input", (min(BLOCK_NODES, hi - lo), K + 1, F), x.dtype)
            for blo in range(lo, hi, BLOCK_NODES):
                bhi = min(blo + BLOCK_NODES, hi)
                xm = block[: bhi - blo]
                gather(xa, na[blo:bhi], wa[blo:bhi], blo, xm.numpy(), zero)
                rows = out[blo:bhi]
                torch.addmm(bias, xm.view(bhi - blo, -1), wcat, out=rows)
                if relu:
                    rows.clamp_min_(0)

        run_ranges(part, n)
        ctx.save_for_backward(x, nbr, weight, wcat, out if relu else out.new_empty(0))
        ctx.relu = relu
        return out

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[torch.Tensor | None, None, torch.Tensor, ...]:
        x, nbr, weight, wcat, out = ctx.saved_tensors
        want_x, relu = bool(ctx.needs_input_grad[0]), ctx.relu
        grad = grad.contiguous()
        n, F, K, M = x.shape[0], x.shape[1], weight.shape[2], wcat.shape[1]
        g_weight = torch.empty_like(weight)
        parts = len(ranges(n, layer_threads()))
        g_xs: list[torch.Tensor] = [x.new_empty((0, F))] * parts
        g_wcats = [torch.zeros_like(wcat) for _ in range(parts)]
        g_biases = [x.new_zeros(M) for _ in range(parts)]
        xa, na, wa, gwa = x.numpy(), nbr.numpy(), weight.numpy(), g_weight.numpy()
        zero = xa.dtype.type(0)
        gather, scatter = (_gather3, _scatter3) if K == 3 else (_gather, _scatter)

        def part(p: int, lo: int, hi: int) -> None:
            if want_x:
                g_xs[p] = torch.zeros_like(x)  # written by this range's thread, first touched there
            gx, gwcat, g_bias = g_xs[p].numpy(), g_wcats[p], g_biases[p].numpy()
            size = (min(BLOCK_NODES, hi - lo), K + 1, F)
            g_out = scratch("relu", (size[0], M), x.dtype) if relu else None
            narrow = (K + 1) * F <= NARROW_WIDTH
            if not narrow:
                block, g_block = scratch("input", size, x.dtype), scratch("grad", size, x.dtype)
            for blo in range(lo, hi, BLOCK_NODES):
                bhi = min(blo + BLOCK_NODES, hi)
                rows = grad[blo:bhi]
                if relu:
                    rows = g_out[: bhi - blo]
                    _relu_grad(grad[blo:bhi].numpy(), out[blo:bhi].numpy(), rows.numpy(), g_bias, zero)
                if narrow:
                    _narrow_backward(
                        xa, na[blo:bhi], wa[blo:bhi], wcat.numpy(), rows.numpy(), blo, gx, gwa[blo:bhi],
                        gwcat.numpy(), want_x, zero,
                    )  # fmt: skip
                    continue
                xm, gxm = block[: bhi - blo], g_block[: bhi - blo]
                gather(xa, na[blo:bhi], wa[blo:bhi], blo, xm.numpy(), zero)
                torch.addmm(gwcat, xm.view(bhi - blo, -1).t(), rows, out=gwcat)
                torch.mm(rows, wcat.t(), out=gxm.view(bhi - blo, -1))
                scatter(xa, na[blo:bhi], wa[blo:bhi], gxm.numpy(), blo, gx, gwa[blo:bhi], want_x, zero)

        run_ranges(part, n)
        g_x, g_wcat, g_bias = g_xs[0], g_wcats[0], g_biases[0]
        for more_w, more_b in zip(g_wcats[1:], g_biases[1:], strict=True):
            g_wcat += more_w
            g_bias += more_b
        if want_x and parts > 1:

            def add_rows(_: int, lo: int, hi: int) -> None:
                for more_x in g_xs[1:]:
                    g_x[lo:hi] += more_x[lo:hi]

            run_ranges(add_rows, n)
        return (
            g_x if want_x else None,
            None,
            g_weight,
            g_wcat[F:],
            g_wcat[:F].t().contiguous(),
            g_bias if relu else grad.sum(0),
            None,
        )


def gmm_conv(
    x: torch.Tensor,
    nbr: torch.Tensor,
    weight: torch.Tensor,
    gmat: torch.Tensor,
    root_w: torch.Tensor,
    bias: torch.Tensor,
    relu: bool = False,
) -> torch.Tensor:
    """:class:`GMMConvFunction` on the CPU; elsewhere (a GPU) the same function in torch ops (``index_select``
    + ``bmm`` for the neighbour sum, one ``addmm``, then ``relu`` if asked). Shapes: see the class."""
    if x.device.type == "cpu" and x.dtype in (torch.float32, torch.float64) and x.dtype == weight.dtype:
        return GMMConvFunction.apply(x, nbr.long(), weight, gmat, root_w, bias, relu)
    n, k = nbr.shape
    x_j = torch.index_select(x, 0, nbr.reshape(-1)).view(n, k, x.shape[1])
    mixed = torch.bmm(weight.transpose(1, 2), x_j).reshape(n, -1)
    out = torch.addmm(functional.linear(x, root_w, bias), mixed, gmat)
    return torch.relu(out) if relu else out


@nb.njit(cache=True, fastmath=_FAST, boundscheck=False, nogil=True)
def _gauss_exponent(
    e: np.ndarray, mu: np.ndarray, inv: np.ndarray, logscale: np.ndarray, out: np.ndarray
) -> None:
    """``out[m, c] = logscale[m] - 0.5 sum_d (e[m, d] - mu[c, d])^2 inv[c, d]`` for ``D = 3``, one kernel
    ``c`` at a time so that the loop over the edges vectorises (the exponential is torch's, vectorised too).

    Shapes: ``e`` ``(m, 3)``, ``mu`` and ``inv`` ``(K, 3)``, ``logscale`` ``(m,)``, ``out`` ``(m, K)``,
    all of one dtype.
    """
    for c in range(mu.shape[0]):
        m0, m1, m2 = mu[c, 0], mu[c, 1], mu[c, 2]
        h0, h1, h2 = -0.5 * inv[c, 0], -0.5 * inv[c, 1], -0.5 * inv[c, 2]
        for m in range(e.shape[0]):
            d0, d1, d2 = e[m, 0] - m0, e[m, 1] - m1, e[m, 2] - m2
            out[m, c] = logscale[m] + h0 * d0 * d0 + h1 * d1 * d1 + h2 * d2 * d2


@nb.njit(cache=True, fastmath=_FAST, boundscheck=False, nogil=True)
def _gauss_backward(
    e: np.ndarray,
    mu: np.ndarray,
    inv: np.ndarray,
    w: np.ndarray,
    g: np.ndarray,
    gmu: np.ndarray,
    ginv: np.ndarray,
) -> None:
    """Gradients of the weights ``w`` (their gradient ``g``) for ``mu`` and ``inv``, ``D = 3``, summed in
    float64 over the edges one kernel at a time (a vectorised reduction).

    Shapes: ``e``, ``w``, ``g`` as in :func:`_gauss_exponent`; ``mu``, ``inv``, ``gmu``, ``ginv`` ``(K, 3)``
    float64.
    """
    for c in range(mu.shape[0]):
        m0, m1, m2 = mu[c, 0], mu[c, 1], mu[c, 2]
        a0 = a1 = a2 = b0 = b1 = b2 = 0.0
        for m in range(e.shape[0]):
            t = g[m, c] * w[m, c]  # d loss / d exponent
            d0, d1, d2 = e[m, 0] - m0, e[m, 1] - m1, e[m, 2] - m2
            a0 += t * d0
            a1 += t * d1
            a2 += t * d2
            b0 += t * d0 * d0
            b1 += t * d1 * d1
            b2 += t * d2 * d2
        gmu[c, 0], gmu[c, 1], gmu[c, 2] = a0 * inv[c, 0], a1 * inv[c, 1], a2 * inv[c, 2]
        ginv[c, 0], ginv[c, 1], ginv[c, 2] = -0.5 * b0, -0.5 * b1, -0.5 * b2


class GaussianWeights(torch.autograd.Function):
    """Each edge's Gaussian kernel weights times its slot's mean factor, with gradients for ``mu`` and
    ``inv`` only (the edges' offsets and the factors are data); 3-D offsets.

    Why kernels: as torch ops the exponent is an ``(m, K, D)`` elementwise chain (or, expanded, float64
    products whose backward are slow ``(3, m) x (m, 3)`` reductions). Here the exponent, with the factor
    as its log (an empty slot's ``-inf`` gives exactly 0), is one vectorised pass in the data's dtype, the
    exponential torch's; the gradients one float64 pass.

    Shapes: ``e`` ``(m, 3)``, ``mu``, ``inv`` ``(K, 3)``, ``scale`` ``(m,)`` -> ``(m, K)`` of ``e``'s dtype.
    """

    @staticmethod
    def forward(
        ctx: Any, e: torch.Tensor, mu: torch.Tensor, inv: torch.Tensor, scale: torch.Tensor
    ) -> torch.Tensor:
        e = e.detach().contiguous()
        dtype = e.dtype
        out = e.new_empty((e.shape[0], mu.shape[0]))
        ea, oa, log_scale = e.numpy(), out.numpy(), scale.detach().to(dtype).log().numpy()
        mua = mu.detach().to(dtype).contiguous().numpy()
        inva = inv.detach().to(dtype).contiguous().numpy()

        def part(_: int, lo: int, hi: int) -> None:
            _gauss_exponent(ea[lo:hi], mua, inva, log_scale[lo:hi], oa[lo:hi])
            out[lo:hi].exp_()

        run_ranges(part, e.shape[0])
        ctx.save_for_backward(e, mu.detach().double().contiguous(), inv.detach().double().contiguous(), out)
        ctx.dtypes = (mu.dtype, inv.dtype)
        return out

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[None, torch.Tensor, torch.Tensor, None]:
        e, mu64, inv64, out = ctx.saved_tensors
        ea, mua, inva, oa, ga = e.numpy(), mu64.numpy(), inv64.numpy(), out.numpy(), grad.contiguous().numpy()

        def part(_: int, lo: int, hi: int) -> tuple[torch.Tensor, torch.Tensor]:
            gmu, ginv = torch.empty_like(mu64), torch.empty_like(inv64)
            _gauss_backward(ea[lo:hi], mua, inva, oa[lo:hi], ga[lo:hi], gmu.numpy(), ginv.numpy())
            return gmu, ginv

        sums = run_ranges(part, e.shape[0])
        gmu, ginv = sums[0]
        for more_mu, more_inv in sums[1:]:
            gmu += more_mu
            ginv += more_inv
        return None, gmu.to(ctx.dtypes[0]), ginv.to(ctx.dtypes[1]), None


def gaussian_weights(
    e: torch.Tensor, mu: torch.Tensor, inv: torch.Tensor, scale: torch.Tensor
) -> torch.Tensor:
    """:class:`GaussianWeights` on the CPU for 3-D offsets, the same formula as torch ops otherwise.
    Shapes: see the class."""
    if e.device.type == "cpu" and e.dtype in (torch.float32, torch.float64) and e.shape[1] == 3:
        return GaussianWeights.apply(e, mu, inv, scale)
    diff = e[:, None, :] - mu[None].to(e.dtype)
    return torch.exp(-0.5 * (diff * diff * inv[None].to(e.dtype)).sum(-1)) * scale[:, None]


class DenseGMMConv(nn.Module):
    """Gaussian mixture model convolution over fixed-degree neighbourhoods (PyG ``GMMConv`` semantics).

    Shapes: ``x`` ``(n, F)``, ``nbr`` ``(n, k)`` source node of each incoming slot, ``valid`` ``(n, k)``
    bool (False for an empty slot, whose ``nbr`` may be any node), ``edge_attr`` ``(n, k, D)`` pseudo
    coordinates ``pos_j - pos_i`` -> ``(n, M)``.
    """

    def __init__(self, in_channels: int, out_channels: int, dim: int, kernel_size: int) -> None:
        super().__init__()
        self.in_channels, self.out_channels = in_channels, out_channels
        self.dim, self.kernel_size = dim, kernel_size
        self.g = nn.Parameter(torch.empty(in_channels, out_channels * kernel_size))
        self.mu = nn.Parameter(torch.empty(kernel_size, dim))
        self.sigma = nn.Parameter(torch.empty(kernel_size, dim))
        self.root = nn.Linear(in_channels, out_channels, bias=False)
        self.bias = nn.Parameter(torch.empty(out_channels))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """PyG's initialisation: glorot ``g``, ``mu``, ``sigma`` and root weight, zero bias."""
        for weight in (self.g, self.mu, self.sigma, self.root.weight):
            bound = math.sqrt(6.0 / (weight.size(-2) + weight.size(-1)))
            nn.init.uniform_(weight, -bound, bound)
        nn.init.zeros_(self.bias)

    def forward(
        self,
        x: torch.Tensor,
        nbr: torch.Tensor,
        valid: torch.Tensor,
        edge_attr: torch.Tensor,
        relu: bool = False,
    ) -> torch.Tensor:
        """The layer, followed by a ReLU if ``relu`` (fused on the CPU). Shapes: see the class docstring."""
        n, k = nbr.shape
        F, M, K = self.in_channels, self.out_channels, self.kernel_size
        # w_K(e_ij) / |N(i)| for every slot (0 in an empty one): :class:`GaussianWeights`.
        inv = 1.0 / (_EPS + self.sigma.pow(2))  # (K, D)
        count = valid.sum(-1, keepdim=True).clamp(min=1).to(x.dtype)  # (n, 1)
        scale = (valid.to(x.dtype) / count).reshape(n * k)
        e = edge_attr.reshape(n * k, -1).to(x.dtype)
        weight = gaussian_weights(e, self.mu, inv, scale).view(n, k, K)  # (n, k, K)
        g = self.g.view(F, K, M).transpose(0, 1).reshape(K * F, M)
        return gmm_conv(x, nbr, weight, g, self.root.weight, self.bias, relu)
