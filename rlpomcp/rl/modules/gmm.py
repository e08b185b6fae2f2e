"""A fixed-degree GMMConv: PyG's ``GMMConv(separate_gaussians=False)`` on k-NN graphs, without a scatter.

In a k-NN graph every node has exactly ``k`` incoming edges (fewer only in graphs of at most ``k`` nodes),
so a node's incoming messages fit a dense ``(n, k, ...)`` tensor and the ``mean`` aggregation is a masked
sum over its second axis. The layer holds the same parameters as PyG's (``g``, ``mu``, ``sigma``, ``root``,
``bias``, same shapes and initialisation) and computes the same function:

    out_i = root(x_i) + bias + 1/|N(i)| sum_{j in N(i)} sum_K w_K(e_ij) (x_j g)_K

(0 for the neighbour term of a node without incoming edges, as PyG's scatter-mean gives). The sums are
reordered: ``sum_j w_K(e_ij) x_j`` is formed first (gathering ``F`` input channels per edge rather than
``K x M`` transformed ones) and then multiplied by ``g`` once per node (with the root term, one ``addmm``);
equal up to float rounding.

On the CPU the layer is :class:`GMMConvFunction`: numba kernels for the neighbour sum ``sum_j w_K(e_ij)
x_j`` (reading ``x_j`` in place, both gradients in one pass over the edges; the gather, the batched
``(n, K, k) x (n, k, F)`` products of tiny matrices and the scatter they replace were ~42 % of an SGD
step), and the sum and its matmul with ``g`` done block by block so that their intermediates stay in
cache. The Gaussian weights are :class:`GaussianWeights`, a vectorised pass. Elsewhere (a GPU) both are
the same formulas in torch ops.
"""

from __future__ import annotations

import math
from typing import Any

import numba as nb
import numpy as np
import torch
from torch import nn
from torch.nn import functional

#: PyG's guard against a zero ``sigma``.
_EPS = 1e-15


#: numba's fast-math flags for the kernels: reassociation (vectorised sums) and contraction (FMA), but not
#: ``nnan``/``ninf``: an empty slot's log-weight is ``-inf`` (see :func:`_gauss_exponent`).
_FAST = {"reassoc", "contract", "nsz", "arcp", "afn"}


@nb.njit(cache=True, fastmath=_FAST, boundscheck=False, nogil=True)
def _mix_forward(x: np.ndarray, nbr: np.ndarray, w: np.ndarray, out: np.ndarray) -> None:
    """``out[i, c] = sum_j w[i, j, c] x[nbr[i, j]]`` for every row ``i`` of ``nbr`` (a block of the nodes).

    Shapes: ``x`` ``(n, F)``, ``nbr`` ``(b, k)``, ``w`` ``(b, k, K)``, ``out`` ``(b, K, F)``.
    """
    k, K, F = nbr.shape[1], w.shape[2], x.shape[1]
    for i in range(nbr.shape[0]):
        oi = out[i]
        oi[:] = 0.0
        for j in range(k):
            xs = x[nbr[i, j]]
            for c in range(K):
                wc = w[i, j, c]
                oc = oi[c]
                for f in range(F):
                    oc[f] += wc * xs[f]


@nb.njit(cache=True, fastmath=_FAST, boundscheck=False, nogil=True)
def _mix_backward(
    x: np.ndarray,
    nbr: np.ndarray,
    w: np.ndarray,
    g: np.ndarray,
    gx: np.ndarray,
    gw: np.ndarray,
    want_x: bool,
    zero: Any,
) -> None:
    """Gradients of :func:`_mix_forward` for the output gradient ``g`` of a block of nodes:
    ``gw[i, j, c] = <g[i, c], x[nbr[i, j]]>`` and, if ``want_x``, ``gx[s] += sum_c w[i, j, c] g[i, c]`` for
    every edge ``s = nbr[i, j]`` (``gx`` is added to: it holds every node, ``nbr`` indexes it). ``zero`` is
    a 0 of the arrays' dtype: the dot products accumulate in it (a float64 accumulator over float32 data
    would convert every term and halve the vector width).

    Shapes: ``x`` and ``gx`` ``(n, F)``, ``nbr`` ``(b, k)``, ``w`` and ``gw`` ``(b, k, K)``, ``g``
    ``(b, K, F)``.
    """
    k, K, F = nbr.shape[1], w.shape[2], x.shape[1]
    for i in range(nbr.shape[0]):
        gi = g[i]
        for j in range(k):
            s = nbr[i, j]
            xs = x[s]
            for c in range(K):
                gc = gi[c]
                acc = zero
                for f in range(F):
                    acc += gc[f] * xs[f]
                gw[i, j, c] = acc
            if want_x:
                gxs = gx[s]
                for c in range(K):
                    wc = w[i, j, c]
                    gc = gi[c]
                    for f in range(F):
                        gxs[f] += wc * gc[f]


@nb.njit(cache=True, fastmath=_FAST, boundscheck=False, nogil=True)
def _mix_backward3(
    x: np.ndarray,
    nbr: np.ndarray,
    w: np.ndarray,
    g: np.ndarray,
    gx: np.ndarray,
    gw: np.ndarray,
    want_x: bool,
    zero: Any,
) -> None:
    """:func:`_mix_backward` for ``K = 3`` (the paper's kernel size): the three dot products and the input
    gradient's update in one pass over each edge's channels (~1.6x the general loop's speed)."""
    k, F = nbr.shape[1], x.shape[1]
    for i in range(nbr.shape[0]):
        g0, g1, g2 = g[i, 0], g[i, 1], g[i, 2]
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


#: Nodes per block of :class:`GMMConvFunction`: a block's ``(nodes, K F)`` neighbour sum (1.5 MB at
#: ``K F = 192``) and its gradient stay in a core's L2 cache (2 MB here) between the kernel and the matmul.
#: Measured on a 13,232-node minibatch, one 64-channel layer forward and backward: 27.4 ms unblocked,
#: 22.3 ms in blocks of 1,024 nodes, 21.9 ms of 2,048, 23.9 ms of 4,096.
BLOCK_NODES = 2048


class GMMConvFunction(torch.autograd.Function):
    """One GMMConv layer on the CPU: ``x root_w^T + bias + mix(x).reshape(n, K F) @ gmat``, where
    ``mix(x)[i, c] = sum_j weight[i, j, c] x[nbr[i, j]]``, computed block by block of :data:`BLOCK_NODES`.

    Why blocks: unblocked, the ``(n, K F)`` neighbour sum and its gradient (10 MB each for a 13,000-node
    minibatch) went to memory between the kernels and the matmuls, which ran at about half their in-cache
    rate (MKL_VERBOSE: 5.97 vs 2.58 ms for the same product). In blocks each stays in cache; the backward
    recomputes a block's sum (cheaper than keeping and re-reading it). The neighbour sum's kernels read
    ``x_j`` in place (no ``(n, k, F)`` gathered copy) and its backward forms both gradients in one pass over
    the edges (no scatter-add). The kernels run on the calling thread; the matmuls on torch's intra-op
    threads.
    Accumulating products are written ``torch.addmm(a, b, c, out=a)``, not ``a.addmm_(b, c)``:
    ``torch.utils.flop_counter`` (the roofline's work count, :mod:`rlpomcp.experiments.roofline`) does
    not count ``addmm_``.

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
    ) -> torch.Tensor:
        x, nbr, weight = x.detach().contiguous(), nbr.contiguous(), weight.detach().contiguous()
        gmat, root_w = gmat.detach(), root_w.detach()
        n, F, K = x.shape[0], x.shape[1], weight.shape[2]
        out = torch.addmm(bias.detach(), x, root_w.t())
        block = x.new_empty((min(BLOCK_NODES, n), K * F))
        xa, na, wa = x.numpy(), nbr.numpy(), weight.numpy()
        for lo in range(0, n, BLOCK_NODES):
            hi = min(lo + BLOCK_NODES, n)
            mixed = block[: hi - lo]
            _mix_forward(xa, na[lo:hi], wa[lo:hi], mixed.view(hi - lo, K, F).numpy())
            rows = out[lo:hi]
            torch.addmm(rows, mixed, gmat, out=rows)
        ctx.save_for_backward(x, nbr, weight, gmat, root_w)
        return out

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[torch.Tensor | None, None, torch.Tensor, ...]:
        x, nbr, weight, gmat, root_w = ctx.saved_tensors
        want_x = bool(ctx.needs_input_grad[0])
        grad = grad.contiguous()
        n, F, K = x.shape[0], x.shape[1], weight.shape[2]
        g_gmat, g_weight = torch.zeros_like(gmat), torch.empty_like(weight)
        g_x = torch.zeros_like(x) if want_x else x.new_empty((0, F))
        block, g_block = x.new_empty((2, min(BLOCK_NODES, n), K * F)).unbind(0)
        xa, na, wa, gwa, gxa = x.numpy(), nbr.numpy(), weight.numpy(), g_weight.numpy(), g_x.numpy()
        kernel, zero = (_mix_backward3 if K == 3 else _mix_backward), xa.dtype.type(0)
        for lo in range(0, n, BLOCK_NODES):
            hi = min(lo + BLOCK_NODES, n)
            mixed, g_mixed, rows = block[: hi - lo], g_block[: hi - lo], grad[lo:hi]
            _mix_forward(xa, na[lo:hi], wa[lo:hi], mixed.view(hi - lo, K, F).numpy())
            torch.addmm(g_gmat, mixed.t(), rows, out=g_gmat)
            torch.mm(rows, gmat.t(), out=g_mixed)
            g_rows = g_mixed.view(hi - lo, K, F).numpy()
            kernel(xa, na[lo:hi], wa[lo:hi], g_rows, gxa, gwa[lo:hi], want_x, zero)
        if want_x:
            torch.addmm(g_x, grad, root_w, out=g_x)
        return (g_x if want_x else None), None, g_weight, g_gmat, grad.t() @ x, grad.sum(0)


def gmm_conv(
    x: torch.Tensor,
    nbr: torch.Tensor,
    weight: torch.Tensor,
    gmat: torch.Tensor,
    root_w: torch.Tensor,
    bias: torch.Tensor,
) -> torch.Tensor:
    """:class:`GMMConvFunction` on the CPU; elsewhere (a GPU) the same function in torch ops (``index_select``
    + ``bmm`` for the neighbour sum, one ``addmm``). Shapes: see the class."""
    if x.device.type == "cpu" and x.dtype in (torch.float32, torch.float64) and x.dtype == weight.dtype:
        return GMMConvFunction.apply(x, nbr.long(), weight, gmat, root_w, bias)
    n, k = nbr.shape
    x_j = torch.index_select(x, 0, nbr.reshape(-1)).view(n, k, x.shape[1])
    mixed = torch.bmm(weight.transpose(1, 2), x_j).reshape(n, -1)
    return torch.addmm(functional.linear(x, root_w, bias), mixed, gmat)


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

    Why kernels: as torch ops the exponent was an ``(m, K, D)`` elementwise chain (or, expanded, float64
    products whose backward were ``(3, m) x (m, 3)`` reductions of ~5 ms each in a profile of the real
    learner). Here the exponent, with the factor as its log (an empty slot's ``-inf`` gives exactly 0), is
    one vectorised pass in the data's dtype, the exponential torch's; the gradients one float64 pass.

    Shapes: ``e`` ``(m, 3)``, ``mu``, ``inv`` ``(K, 3)``, ``scale`` ``(m,)`` -> ``(m, K)`` of ``e``'s dtype.
    """

    @staticmethod
    def forward(
        ctx: Any, e: torch.Tensor, mu: torch.Tensor, inv: torch.Tensor, scale: torch.Tensor
    ) -> torch.Tensor:
        e = e.detach().contiguous()
        dtype = e.dtype
        out = e.new_empty((e.shape[0], mu.shape[0]))
        _gauss_exponent(
            e.numpy(),
            mu.detach().to(dtype).contiguous().numpy(),
            inv.detach().to(dtype).contiguous().numpy(),
            scale.detach().to(dtype).log().numpy(),
            out.numpy(),
        )
        out.exp_()
        ctx.save_for_backward(e, mu.detach().double().contiguous(), inv.detach().double().contiguous(), out)
        ctx.dtypes = (mu.dtype, inv.dtype)
        return out

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[None, torch.Tensor, torch.Tensor, None]:
        e, mu64, inv64, out = ctx.saved_tensors
        gmu, ginv = torch.empty_like(mu64), torch.empty_like(inv64)
        _gauss_backward(
            e.numpy(),
            mu64.numpy(),
            inv64.numpy(),
            out.numpy(),
            grad.contiguous().numpy(),
            gmu.numpy(),
            ginv.numpy(),
        )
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
        self, x: torch.Tensor, nbr: torch.Tensor, valid: torch.Tensor, edge_attr: torch.Tensor
    ) -> torch.Tensor:
        """Shapes: see the class docstring."""
        n, k = nbr.shape
        F, M, K = self.in_channels, self.out_channels, self.kernel_size
        # w_K(e_ij) / |N(i)| for every slot (0 in an empty one): :class:`GaussianWeights`.
        inv = 1.0 / (_EPS + self.sigma.pow(2))  # (K, D)
        count = valid.sum(-1, keepdim=True).clamp(min=1).to(x.dtype)  # (n, 1)
        scale = (valid.to(x.dtype) / count).reshape(n * k)
        e = edge_attr.reshape(n * k, -1).to(x.dtype)
        weight = gaussian_weights(e, self.mu, inv, scale).view(n, k, K)  # (n, k, K)
        g = self.g.view(F, K, M).transpose(0, 1).reshape(K * F, M)
        return gmm_conv(x, nbr, weight, g, self.root.weight, self.bias)
