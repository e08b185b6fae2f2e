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

The neighbour sum ``sum_j w_K(e_ij) x_j`` is :class:`NeighbourMix`: on the CPU two numba kernels, the
forward reading ``x_j`` in place (no ``(n, k, F)`` gathered copy) and the backward forming both
gradients in one pass over the edges (no scatter-add through a gathered copy): the gather, the batched
``(n, K, k) x (n, k, F)`` products of tiny matrices and the scatter were ~42 % of an SGD step's time,
the fused kernels take about half as long. The Gaussian weights are :class:`GaussianWeights`, one pass
too. Elsewhere (a GPU) both are the same formulas in torch ops.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numba as nb
import numpy as np
import torch
from torch import nn
from torch.nn import functional

#: PyG's guard against a zero ``sigma``.
_EPS = 1e-15


@nb.njit(cache=True, fastmath=True, boundscheck=False, nogil=True)
def _mix_forward(x: np.ndarray, nbr: np.ndarray, w: np.ndarray, out: np.ndarray, lo: int, hi: int) -> None:
    """``out[i, c] = sum_j w[i, j, c] x[nbr[i, j]]`` for nodes ``lo <= i < hi``.

    Shapes: ``x`` ``(n, F)``, ``nbr`` ``(n, k)``, ``w`` ``(n, k, K)``, ``out`` ``(n, K, F)``.
    """
    k, K, F = nbr.shape[1], w.shape[2], x.shape[1]
    for i in range(lo, hi):
        for c in range(K):
            for f in range(F):
                out[i, c, f] = 0.0
        for j in range(k):
            s = nbr[i, j]
            for c in range(K):
                wc = w[i, j, c]
                if wc != 0.0:
                    for f in range(F):
                        out[i, c, f] += wc * x[s, f]


@nb.njit(cache=True, fastmath=True, boundscheck=False, nogil=True)
def _mix_backward(
    x: np.ndarray,
    nbr: np.ndarray,
    w: np.ndarray,
    g: np.ndarray,
    gx: np.ndarray,
    gw: np.ndarray,
    want_x: bool,
    lo: int,
    hi: int,
) -> None:
    """Gradients of :func:`_mix_forward` for the output gradient ``g``, over nodes ``lo <= i < hi``:
    ``gw[i, j, c] = <g[i, c], x[nbr[i, j]]>`` and, if ``want_x``, ``gx[s] += sum_c w[i, j, c] g[i, c]`` for
    every edge ``s = nbr[i, j]`` (``gx`` zeroed here: each part of the nodes has its own, summed by the
    caller, so parts run on threads of their own without two adding into the same row).

    Shapes: ``x`` ``(n, F)``, ``nbr`` ``(n, k)``, ``w`` and ``gw`` ``(n, k, K)``, ``g`` ``(n, K, F)``,
    ``gx`` ``(n, F)``.
    """
    k, K, F = nbr.shape[1], w.shape[2], x.shape[1]
    if want_x:
        gx[:] = 0.0
    for i in range(lo, hi):
        for j in range(k):
            s = nbr[i, j]
            for c in range(K):
                acc = 0.0
                for f in range(F):
                    acc += g[i, c, f] * x[s, f]
                gw[i, j, c] = acc
            if want_x:
                for c in range(K):
                    wc = w[i, j, c]
                    for f in range(F):
                        gx[s, f] += wc * g[i, c, f]


#: Nodes below which the kernels run on the calling thread only.
_PARALLEL_MIN_NODES = 2048
_POOL: dict[int, ThreadPoolExecutor] = {}


def _parts(n: int) -> int:
    """How many parts the kernels split ``n`` nodes into: torch's intra-op threads, at most one per
    :data:`_PARALLEL_MIN_NODES` nodes."""
    return max(min(torch.get_num_threads(), n // _PARALLEL_MIN_NODES), 1)


def _run_parts(kernel: Callable[[int, int, int], None], n: int, parts: int) -> None:
    """Run ``kernel(part, lo, hi)`` over ``n`` nodes in ``parts`` contiguous parts, on threads of a small
    pool (numba's kernels release the GIL; torch's own OpenMP pool is idle meanwhile; numba's threading
    layer is not used, whose second OpenMP runtime fights torch's)."""
    bounds = [n * t // parts for t in range(parts + 1)]
    if parts == 1:
        kernel(0, 0, n)
        return
    pool = _POOL.get(parts)
    if pool is None:
        pool = _POOL[parts] = ThreadPoolExecutor(parts - 1, thread_name_prefix="rlpomcp-mix")
    futures = [pool.submit(kernel, t, bounds[t], bounds[t + 1]) for t in range(1, parts)]
    kernel(0, bounds[0], bounds[1])
    for future in futures:
        future.result()


class NeighbourMix(torch.autograd.Function):
    """``mixed[i, c] = sum_j weight[i, j, c] x[nbr[i, j]]`` with the numba kernels above (CPU tensors).

    Shapes: ``x`` ``(n, F)``, ``nbr`` ``(n, k)`` int64, ``weight`` ``(n, k, K)`` -> ``(n, K, F)``.
    """

    @staticmethod
    def forward(ctx: Any, x: torch.Tensor, nbr: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
        x, nbr, weight = x.detach().contiguous(), nbr.contiguous(), weight.detach().contiguous()
        out = x.new_empty((x.shape[0], weight.shape[2], x.shape[1]))
        xa, na, wa, oa = x.numpy(), nbr.numpy(), weight.numpy(), out.numpy()
        _run_parts(lambda t, lo, hi: _mix_forward(xa, na, wa, oa, lo, hi), len(x), _parts(len(x)))
        ctx.save_for_backward(x, nbr, weight)
        return out

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[torch.Tensor | None, None, torch.Tensor]:
        x, nbr, weight = ctx.saved_tensors
        want_x = bool(ctx.needs_input_grad[0])
        n = len(x)
        parts = _parts(n)
        gx, gw = x.new_empty((parts, *x.shape)), torch.empty_like(weight)
        xa, na, wa, ga = x.numpy(), nbr.numpy(), weight.numpy(), grad.contiguous().numpy()
        gxa, gwa = gx.numpy(), gw.numpy()
        _run_parts(lambda t, lo, hi: _mix_backward(xa, na, wa, ga, gxa[t], gwa, want_x, lo, hi), n, parts)
        return (gx.sum(0) if want_x else None), None, gw


def neighbour_mix(x: torch.Tensor, nbr: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """``sum_j weight[i, j, c] x[nbr[i, j]]`` (:class:`NeighbourMix` on the CPU, ``index_select`` + ``bmm``
    elsewhere). Shapes: ``x`` ``(n, F)``, ``nbr`` ``(n, k)``, ``weight`` ``(n, k, K)`` -> ``(n, K, F)``."""
    if x.device.type == "cpu" and x.dtype in (torch.float32, torch.float64) and x.dtype == weight.dtype:
        return NeighbourMix.apply(x, nbr.long(), weight)
    n, k = nbr.shape
    x_j = torch.index_select(x, 0, nbr.reshape(-1)).view(n, k, x.shape[1])
    return torch.bmm(weight.transpose(1, 2), x_j)


@nb.njit(cache=True, fastmath=False, boundscheck=False, nogil=True)
def _gauss_forward(
    e: np.ndarray, mu: np.ndarray, inv: np.ndarray, scale: np.ndarray, out: np.ndarray
) -> None:
    """``out[m, c] = scale[m] exp(-0.5 sum_D (e[m, D] - mu[c, D])^2 inv[c, D])``, accumulated in float64.

    Shapes: ``e`` ``(m, D)``, ``mu`` and ``inv`` ``(K, D)`` float64, ``scale`` ``(m,)``, ``out`` ``(m, K)``.
    """
    K, D = mu.shape
    for m in range(e.shape[0]):
        if scale[m] == 0.0:
            for c in range(K):
                out[m, c] = 0.0
            continue
        for c in range(K):
            acc = 0.0
            for d in range(D):
                diff = e[m, d] - mu[c, d]
                acc += diff * diff * inv[c, d]
            out[m, c] = scale[m] * np.exp(-0.5 * acc)


@nb.njit(cache=True, fastmath=False, boundscheck=False, nogil=True)
def _gauss_backward(
    e: np.ndarray,
    mu: np.ndarray,
    inv: np.ndarray,
    w: np.ndarray,
    g: np.ndarray,
    gmu: np.ndarray,
    ginv: np.ndarray,
) -> None:
    """Gradients of :func:`_gauss_forward` (output ``w``, its gradient ``g``) for ``mu`` and ``inv``."""
    K, D = mu.shape
    gmu[:] = 0.0
    ginv[:] = 0.0
    for m in range(e.shape[0]):
        for c in range(K):
            t = g[m, c] * w[m, c]  # d loss / d exponent
            if t == 0.0:
                continue
            for d in range(D):
                diff = e[m, d] - mu[c, d]
                gmu[c, d] += t * diff * inv[c, d]
                ginv[c, d] -= 0.5 * t * diff * diff


class GaussianWeights(torch.autograd.Function):
    """Each edge's Gaussian kernel weights times its slot's mean factor, with gradients for ``mu`` and
    ``inv`` only (the edges' offsets and the factors are data).

    Why a kernel: as torch ops the exponent was either an ``(m, K, D)`` elementwise chain or, expanded,
    ``(m, 3) x (3, 3)`` float64 products whose backward are ``(3, m) x (m, 3)`` reductions (the largest took
    ~5 ms each in a profile of the real learner on two threads). One pass over the edges here, in float64
    without the expansion's cancellation; the SGD step ~12 % faster on one thread.

    Shapes: ``e`` ``(m, D)``, ``mu``, ``inv`` ``(K, D)``, ``scale`` ``(m,)`` -> ``(m, K)`` of ``e``'s dtype.
    """

    @staticmethod
    def forward(
        ctx: Any, e: torch.Tensor, mu: torch.Tensor, inv: torch.Tensor, scale: torch.Tensor
    ) -> torch.Tensor:
        e, scale = e.detach().contiguous(), scale.detach().contiguous()
        mu64, inv64 = mu.detach().double().contiguous(), inv.detach().double().contiguous()
        out = e.new_empty((e.shape[0], mu.shape[0]))
        _gauss_forward(e.numpy(), mu64.numpy(), inv64.numpy(), scale.numpy(), out.numpy())
        ctx.save_for_backward(e, mu64, inv64, out)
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
    """:class:`GaussianWeights` on the CPU, the same as torch ops elsewhere. Shapes: see the class."""
    if e.device.type == "cpu" and e.dtype in (torch.float32, torch.float64):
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
        mixed = neighbour_mix(x, nbr, weight)  # (n, K, F)
        g = self.g.view(F, K, M).transpose(0, 1).reshape(K * F, M)
        return torch.addmm(functional.linear(x, self.root.weight, self.bias), mixed.reshape(n, K * F), g)
