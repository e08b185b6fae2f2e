"""The paper's GNN RLModule (GNN RL-POMCP and GNN RL).

Graph side: each sample is a node (feature: its value) with edges from its ``k = 6`` nearest samples
(``torch.cdist`` + ``topk``) whose features are the offsets ``pos_j - pos_i`` in lattice cells; three
GMMConv layers (kernel size 3, :class:`~rlpomcp.rl.modules.gmm.DenseGMMConv`, each with its ReLU fused
in), global add pool, dense 192. Metadata side: dense 92. Both concatenated, dense 256, then the policy
and value heads. A learner runs the layers on its threads (:func:`prepare_gnn_learner`). Padding rows
(``mask == 0``) and unused padding columns are removed before message passing, and distance ties are
broken by an order-independent function of the neighbour's position, so neither padding nor sample
order changes the output."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np
import torch
from ray.rllib.connectors.connector_v2 import ConnectorV2
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.torch import TorchRLModule
from ray.rllib.utils.annotations import override
from torch import nn
from torch_geometric.nn import global_add_pool

from rlpomcp.rl.encoders import POS_SCALE
from rlpomcp.rl.modules.common import (
    EmbeddingHeadsModule,
    PolicyHeadConfig,
    config_from_model_config,
    policy_output_dim,
    set_action_dist,
)
from rlpomcp.rl.modules.gmm import DenseGMMConv
from rlpomcp.rl.modules.parallel import set_layer_threads

_TIE_BREAK = torch.tensor([0.5773, 0.3183, 0.7548])
_TIE_EPS = 1e-5
#: Size groups the k-NN search of a batch is split into.
_KNN_GROUPS = 8
#: Train-batch column holding :func:`knn_local` of each observation (added by :class:`KNNColumn`).
KNN_COLUMN = "gnn_knn"


@dataclass(frozen=True)
class GNNConfig(PolicyHeadConfig):
    """GNN sizes (the paper's by default), and the action distribution (:class:`PolicyHeadConfig`).

    Attributes:
        k: nearest neighbours per node.
        conv_channels: width of each GMMConv layer (the paper does not state it).
        conv_layers: number of GMMConv layers.
        kernel_size: Gaussian kernels per GMMConv layer.
        graph_dense: dense layer after the pool.
        meta_dense: dense layer of the metadata side.
        dense: dense layer after the concatenation (the embedding the heads read).
        log_std_max: upper bound of the parameter policy's log-std (None: unbounded). An unbounded std can
            grow until nearly every sampled action lies outside ``[-1, 1]`` and is clipped to a range end,
            so exploration is bang-bang (docs/design/learning.md).
    """

    k: int = 6
    conv_channels: int = 64
    conv_layers: int = 3
    kernel_size: int = 3
    graph_dense: int = 192
    meta_dense: int = 92
    dense: int = 256
    log_std_max: float | None = None


def _nearest(pos: torch.Tensor, mask: torch.Tensor, kk: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The ``kk`` nearest real points of every point (``inf`` distance where there are fewer).

    Shapes: ``pos`` ``(B, N, 3)``, ``mask`` ``(B, N)`` bool -> distances and indices ``(B, N, kk)``.
    """
    N = pos.shape[1]
    dist = torch.cdist(pos, pos, compute_mode="donot_use_mm_for_euclid_dist")
    dist = dist + _TIE_EPS * (pos @ _TIE_BREAK.to(pos))[:, None, :]
    eye = torch.eye(N, dtype=torch.bool, device=pos.device)[None]
    dist = dist.masked_fill(~mask[:, None, :] | eye, float("inf"))
    return dist.topk(kk, dim=-1, largest=False)


def knn_local(pos: torch.Tensor, mask: torch.Tensor, k: int) -> torch.Tensor:
    """Each point's ``kk = max(min(k, N - 1), 1)`` nearest real points of its own graph (-1: none).

    The graphs are searched in :data:`_KNN_GROUPS` groups of similar size, each cut to its own width,
    which gives the same neighbours for less work.

    Shapes: ``pos`` ``(B, N, 3)``, ``mask`` ``(B, N)`` bool -> ``(B, N, kk)`` int64 column indices.
    """
    B, N, _ = pos.shape
    kk = max(min(k, N - 1), 1)
    if B < 2 * _KNN_GROUPS:
        values, nbr = _nearest(pos, mask, kk)
    else:
        widths = torch.where(mask, torch.arange(1, N + 1, device=pos.device), 0).amax(1)
        values = pos.new_full((B, N, kk), float("inf"))
        nbr = torch.zeros((B, N, kk), dtype=torch.long, device=pos.device)
        for group in widths.argsort().chunk(_KNN_GROUPS):
            w = min(max(int(widths[group].max()), kk + 1), N)
            values[group, :w], nbr[group, :w] = _nearest(pos[group, :w], mask[group, :w], kk)
    return torch.where(torch.isfinite(values), nbr, -1)


def knn_neighbours(
    pos: torch.Tensor, mask: torch.Tensor, k: int, local: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """k-NN neighbourhoods of a padded batch of point sets, over the real points only, as fixed-degree rows.

    Every real node gets ``kk = max(min(k, N - 1), 1)`` neighbour slots; a slot is invalid only when its
    graph has fewer than ``kk + 1`` real nodes. ``local`` is :func:`knn_local`'s answer when it is
    already known (the learner computes it once per train batch, see :class:`KNNColumn`).

    Shapes: ``pos`` ``(B, N, 3)``, ``mask`` ``(B, N)`` bool, ``local`` ``(B, N, kk)`` -> ``nbr``
    ``(n_real, kk)`` neighbour index into the compacted real nodes (the node itself in an invalid slot),
    ``valid`` ``(n_real, kk)`` bool, ``offset`` ``(n_real, kk, 3)`` ``pos[neighbour] - pos[node]`` (0 in
    an invalid slot), and ``batch`` ``(n_real,)`` graph index of each real node.
    """
    if local is None:
        local = knn_local(pos, mask, k)
    if pos.device.type == "cpu":
        return _compact_cpu(pos, mask, local)
    return _compact_torch(pos, mask, local)


def _compact_torch(
    pos: torch.Tensor, mask: torch.Tensor, local: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """:func:`knn_neighbours`'s compaction as torch ops (any device). Shapes: as :func:`knn_neighbours`."""
    B, N, _ = pos.shape
    kk = local.shape[-1]
    found = local >= 0
    flat_mask = mask.reshape(-1)
    valid = found.reshape(B * N, kk)[flat_mask]
    nbr = torch.where(found, local, torch.arange(N, device=pos.device)[None, :, None])
    src = (nbr + N * torch.arange(B, device=pos.device)[:, None, None]).reshape(B * N, kk)[flat_mask]
    new_id = torch.cumsum(flat_mask.long(), 0) - 1
    flat_pos = pos.reshape(-1, pos.shape[-1])
    offset = flat_pos[src] - flat_pos[flat_mask][:, None, :]
    batch = torch.arange(B, device=pos.device).repeat_interleave(N)[flat_mask]
    return new_id[src], valid, offset, batch


def _compact_cpu(
    pos: torch.Tensor, mask: torch.Tensor, local: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """:func:`_compact_torch` on the CPU in one numba pass (:func:`_compact`; the torch ops' boolean
    indexing, gathers and cumsum cost more than the rest of the compaction). Shapes: as
    :func:`knn_neighbours`."""
    B, N, D = pos.shape
    kk = local.shape[-1]
    flat_mask = mask.reshape(-1).contiguous()
    n_real = int(flat_mask.sum())
    nbr = torch.empty((n_real, kk), dtype=torch.long)
    valid = torch.empty((n_real, kk), dtype=torch.bool)
    offset = torch.empty((n_real, kk, D), dtype=pos.dtype)
    batch = torch.empty(n_real, dtype=torch.long)
    flat_pos = pos.detach().reshape(B * N, D).contiguous()
    flat_local = local.reshape(B * N, kk).contiguous()
    _compact(flat_local.numpy(), flat_mask.numpy(), flat_pos.numpy(), N, nbr.numpy(), valid.numpy(),
             offset.numpy(), batch.numpy())  # fmt: skip
    return nbr, valid, offset, batch


@nb.njit(cache=True, boundscheck=False, nogil=True)
def _compact(
    local: np.ndarray,
    mask: np.ndarray,
    pos: np.ndarray,
    N: int,
    nbr: np.ndarray,
    valid: np.ndarray,
    offset: np.ndarray,
    batch: np.ndarray,
) -> None:
    """:func:`knn_neighbours` on the CPU in one pass: each real node's slots as compacted node ids (the node
    itself in an invalid slot), their validity and offsets ``pos[neighbour] - pos[node]``, and its graph.

    Shapes: ``local`` ``(B N, kk)`` (-1: no neighbour), ``mask`` ``(B N,)`` bool, ``pos`` ``(B N, D)``;
    outputs ``nbr``, ``valid`` ``(n_real, kk)``, ``offset`` ``(n_real, kk, D)``, ``batch`` ``(n_real,)``.
    """
    new_id = np.empty(mask.shape[0], dtype=np.int64)
    count = 0
    for r in range(mask.shape[0]):
        new_id[r] = count
        if mask[r]:
            count += 1
    kk, D = local.shape[1], pos.shape[1]
    node = 0
    for r in range(mask.shape[0]):
        if not mask[r]:
            continue
        base = (r // N) * N
        batch[node] = r // N
        for j in range(kk):
            c = local[r, j]
            if c >= 0:
                src = base + c
                nbr[node, j] = new_id[src]
                valid[node, j] = True
                for d in range(D):
                    offset[node, j, d] = pos[src, d] - pos[r, d]
            else:
                nbr[node, j] = node
                valid[node, j] = False
                for d in range(D):
                    offset[node, j, d] = pos[r, d] - pos[r, d]
        node += 1


def knn_graph_batch(
    pos: torch.Tensor, mask: torch.Tensor, k: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """:func:`knn_neighbours` as a PyG edge list.

    Shapes: ``pos`` ``(B, N, 3)``, ``mask`` ``(B, N)`` bool -> ``edge_index`` ``(2, E)`` (source
    neighbour, target node) into the compacted real nodes, ``edge_attr`` ``(E, 3)`` offsets
    ``pos[source] - pos[target]``, and ``batch`` ``(n_real,)`` graph index of each real node.
    """
    nbr, valid, offset, batch = knn_neighbours(pos, mask, k)
    node, slot = valid.nonzero(as_tuple=True)
    return torch.stack([nbr[node, slot], node]), offset[node, slot], batch


class GNNModule(EmbeddingHeadsModule):
    """GMMConv graph side + metadata side -> dense 256 -> policy and value heads.

    Shapes: ``obs["points"]`` ``(B, N, 4)`` rows ``[x, y, z, value]``, ``obs["mask"]`` ``(B, N)``,
    ``obs["meta"]`` ``(B, 7)`` -> ``ACTION_DIST_INPUTS`` ``(B, A)``, values ``(B,)``.
    """

    @override(TorchRLModule)
    def setup(self) -> None:
        cfg = config_from_model_config(GNNConfig, self.model_config)
        self._k = cfg.k
        self._log_std_max = cfg.log_std_max
        set_action_dist(self, cfg.action_dist)
        width = 1
        self._convs = nn.ModuleList()
        for _ in range(cfg.conv_layers):
            self._convs.append(DenseGMMConv(width, cfg.conv_channels, dim=3, kernel_size=cfg.kernel_size))
            width = cfg.conv_channels
        self._graph_dense = nn.Sequential(nn.Linear(width, cfg.graph_dense), nn.ReLU())
        meta_dim = int(self.observation_space["meta"].shape[0])
        self._meta_dense = nn.Sequential(nn.Linear(meta_dim, cfg.meta_dense), nn.ReLU())
        self._dense = nn.Sequential(nn.Linear(cfg.graph_dense + cfg.meta_dense, cfg.dense), nn.ReLU())
        self._pi = nn.Linear(cfg.dense, policy_output_dim(self.action_space))
        self._vf = nn.Linear(cfg.dense, 1)

    def _embed(self, batch: dict[str, Any]) -> torch.Tensor:
        obs = batch[Columns.OBS]
        mask = obs["mask"] > 0.5
        used = torch.nonzero(mask.any(0))
        width = int(used.max()) + 1 if len(used) else 1
        points, mask = obs["points"][:, :width].float(), mask[:, :width]
        pos = points[..., :3] * POS_SCALE
        local = batch.get(KNN_COLUMN) if hasattr(batch, "get") else None
        if local is not None and local.shape[-1] == max(min(self._k, width - 1), 1):
            local = local[:, :width].long()
        else:
            local = None
        nbr, valid, offset, graph = knn_neighbours(pos, mask, self._k, local)
        h = points[..., 3:4].reshape(-1, 1)[mask.reshape(-1)]
        for conv in self._convs:
            h = conv(h, nbr, valid, offset, relu=True)
        pooled = global_add_pool(h, graph, size=points.shape[0])
        joint = torch.cat([self._graph_dense(pooled), self._meta_dense(obs["meta"].float())], dim=-1)
        return self._dense(joint)

    def knn_column(self, obs: dict[str, Any]) -> torch.Tensor:
        """:func:`knn_local` of a batch of observations (the :data:`KNN_COLUMN` of a train batch).

        Shapes: ``obs["points"]`` ``(B, N, 4)``, ``obs["mask"]`` ``(B, N)`` -> ``(B, W, kk)`` int32,
        ``W`` the widest graph of the batch.
        """
        mask = torch.as_tensor(obs["mask"]) > 0.5
        used = torch.nonzero(mask.any(0))
        width = int(used.max()) + 1 if len(used) else 1
        pos = torch.as_tensor(obs["points"])[:, :width, :3].float() * POS_SCALE
        with torch.no_grad():
            return knn_local(pos, mask[:, :width], self._k).to(torch.int32)


class KNNColumn(ConnectorV2):
    """Learner connector piece: the k-NN graph of every GNN observation, once per train batch.

    RLlib's learner runs its connector pipeline once per update and then slices and shuffles the batch
    into minibatches for every epoch; a per-sample column travels with its sample, so
    :meth:`GNNModule._embed` reads the neighbours instead of searching them in every minibatch of every
    epoch (30 x per sample at the paper's settings). Same neighbours, so the same function.
    """

    def __call__(self, *, rl_module: Any, batch: dict[str, Any], episodes: Any, **kwargs) -> Any:
        for module_id, module_batch in batch.items():
            module = rl_module.get(module_id, None)
            if isinstance(module, GNNModule) and Columns.OBS in module_batch:
                module_batch[KNN_COLUMN] = module.knn_column(module_batch[Columns.OBS])
        return batch


def prepare_gnn_learner(learner: Any) -> bool:
    """For a learner with a :class:`GNNModule`: :func:`add_knn_column`, and its GMMConv layers on the
    learner's torch threads (:func:`~rlpomcp.rl.modules.parallel.set_layer_threads`; torch itself then
    keeps one). True if the learner has a GNN."""
    if not any(isinstance(m, GNNModule) for m in learner.module.values()):
        return False
    add_knn_column(learner)
    set_layer_threads(torch.get_num_threads())
    return True


def add_knn_column(learner: Any) -> bool:
    """Put :class:`KNNColumn` into ``learner``'s connector pipeline (before GAE, whose value pass then
    uses it too) when one of its modules is a :class:`GNNModule`; True if added."""
    from ray.rllib.connectors.learner import GeneralAdvantageEstimation

    pipeline = getattr(learner, "_learner_connector", None)
    if pipeline is None or not any(isinstance(m, GNNModule) for m in learner.module.values()):
        return False
    if any(type(c) is GeneralAdvantageEstimation for c in pipeline.connectors):
        pipeline.insert_before(GeneralAdvantageEstimation, KNNColumn())
    else:
        pipeline.append(KNNColumn())
    return True
