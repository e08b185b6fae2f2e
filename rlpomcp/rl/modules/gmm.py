"""A fixed-degree GMMConv: PyG's ``GMMConv(separate_gaussians=False)`` on k-NN graphs, without a scatter.

In a k-NN graph every node has exactly ``k`` incoming edges (fewer only in graphs of at most ``k`` nodes),
so a node's incoming messages fit a dense ``(n, k, ...)`` tensor and the ``mean`` aggregation is a masked
sum over its second axis. The layer holds the same parameters as PyG's (``g``, ``mu``, ``sigma``, ``root``,
``bias``, same shapes and initialisation) and computes the same function:

    out_i = root(x_i) + bias + 1/|N(i)| sum_{j in N(i)} sum_K w_K(e_ij) (x_j g)_K

(0 for the neighbour term of a node without incoming edges, as PyG's scatter-mean gives). The sums are
reordered: ``sum_j w_K(e_ij) x_j`` is formed first (gathering ``F`` input channels per edge rather than
``K x M`` transformed ones) and then multiplied by ``g`` once per node, and the Gaussian's exponent is
expanded into small matmuls; equal up to float rounding.
"""

from __future__ import annotations

import math

import torch
from torch import nn

#: PyG's guard against a zero ``sigma``.
_EPS = 1e-15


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
        # The Gaussian exponent -0.5 sum_D (e_D - mu_KD)^2 / sigma_KD^2 expanded into two (n k, D) x (D, K)
        # products: a few small matmuls instead of an (n, k, K, D) elementwise chain and its backward. In
        # float64, as the expansion cancels (|e| / sigma reaches tens); the products are (n k, 3) x (3, 3).
        inv = 1.0 / (_EPS + self.sigma.double().pow(2))  # (K, D)
        mu = self.mu.double()
        e = edge_attr.reshape(n * k, -1).double()
        expo = (e * e) @ (-0.5 * inv).T + e @ (mu * inv).T - 0.5 * (mu.pow(2) * inv).sum(-1)
        gaussian = torch.exp(expo).to(x.dtype).view(n, k, K)
        count = valid.sum(-1, keepdim=True).clamp(min=1).to(x.dtype)  # (n, 1)
        weight = gaussian * (valid.to(x.dtype) / count).unsqueeze(-1)  # (n, k, K)
        x_j = torch.index_select(x, 0, nbr.reshape(-1)).view(n, k, F)  # (n, k, F)
        mixed = torch.bmm(weight.transpose(1, 2), x_j)  # (n, K, F)
        g = self.g.view(F, K, M).transpose(0, 1).reshape(K * F, M)
        return mixed.reshape(n, K * F) @ g + self.root(x) + self.bias
