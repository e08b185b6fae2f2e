"""The RLModules: the GNN ignores sample order and padding and its dense GMMConv equals PyG's, the LSTM
carries and resets its state."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from ray.rllib.core.columns import Columns

from rlpomcp.rl.encoders import GraphEncoder, LastSampleEncoder
from rlpomcp.rl.modules import GNNModule, LSTMModule, MLPModule
from rlpomcp.rl.modules.gmm import DenseGMMConv
from rlpomcp.rl.modules.gnn import knn_graph_batch, knn_neighbours

BOX = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)


def _gnn(max_points: int = 32) -> GNNModule:
    torch.manual_seed(0)
    return GNNModule(observation_space=GraphEncoder(max_points).space(), action_space=BOX, model_config={})


def _graph_obs(points: np.ndarray, max_points: int, meta: np.ndarray) -> dict[str, torch.Tensor]:
    padded = np.zeros((max_points, 4), np.float32)
    mask = np.zeros(max_points, np.float32)
    padded[: len(points)] = points
    mask[: len(points)] = 1
    return {
        "points": torch.tensor(padded)[None],
        "mask": torch.tensor(mask)[None],
        "meta": torch.tensor(meta)[None],
    }


def test_knn_on_a_hand_built_line():
    pos = torch.tensor([[[0.0, 0, 0], [1, 0, 0], [3, 0, 0], [9, 9, 9]]])
    mask = torch.tensor([[True, True, True, False]])
    edge_index, edge_attr, batch = knn_graph_batch(pos, mask, k=1)
    edges = {(int(s), int(d)) for s, d in edge_index.T}
    assert edges == {(1, 0), (0, 1), (1, 2)}
    assert batch.tolist() == [0, 0, 0]
    by_target = {int(d): edge_attr[i].tolist() for i, d in enumerate(edge_index[1])}
    assert by_target[2] == [-2.0, 0.0, 0.0]


@settings(max_examples=25, deadline=None)
@given(n=st.integers(1, 20), extra=st.integers(0, 12), seed=st.integers(0, 10_000))
def test_gnn_invariant_to_sample_order_and_padding(n, extra, seed):
    rng = np.random.default_rng(seed)
    points = np.concatenate([rng.integers(0, 40, (n, 3)) / 10.0 * 0.25, rng.random((n, 1))], axis=1).astype(
        np.float32
    )
    meta = rng.random(7).astype(np.float32)
    module = _gnn(32 + extra)
    small = _gnn(32)
    with torch.no_grad():
        base = small.forward_inference({Columns.OBS: _graph_obs(points, 32, meta)})[
            Columns.ACTION_DIST_INPUTS
        ]
        perm = module.forward_inference(
            {Columns.OBS: _graph_obs(points[rng.permutation(n)], 32 + extra, meta)}
        )
    assert torch.allclose(base, perm[Columns.ACTION_DIST_INPUTS], atol=1e-4, rtol=1e-4)


def test_gnn_values_reuse_embeddings():
    module = _gnn()
    obs = _graph_obs(np.random.default_rng(0).random((6, 4)).astype(np.float32), 32, np.ones(7, np.float32))
    out = module.forward_train({Columns.OBS: obs})
    assert torch.allclose(
        module.compute_values({Columns.OBS: obs}, out[Columns.EMBEDDINGS]),
        module.compute_values({Columns.OBS: obs}),
    )


def _lstm() -> LSTMModule:
    torch.manual_seed(0)
    space = LastSampleEncoder().space()
    return LSTMModule(
        observation_space=space, action_space=BOX, model_config={"cell_size": 16, "dense": [16]}
    )


def test_lstm_carries_state_and_resets():
    from rlpomcp.methods import METHODS
    from rlpomcp.rl.inference import ModuleActor

    actor = ModuleActor(_lstm(), METHODS.get("lstm-rl-pomcp"))
    obs = {"meta": np.ones(7, np.float32), "last": np.full(4, 0.5, np.float32)}
    first = actor.act(obs)
    h1 = actor.state["h"].clone()
    second = actor.act(obs)
    assert not torch.allclose(h1, torch.zeros_like(h1))
    assert not np.allclose(first, second), "the same input must give a different output once the state moved"
    actor.reset()
    assert torch.equal(actor.state["h"], torch.zeros_like(h1))
    np.testing.assert_allclose(actor.act(obs), first, rtol=1e-6)


def test_lstm_time_major_shapes():
    module = _lstm()
    B, T = 3, 5
    batch = {
        Columns.OBS: {"meta": torch.zeros(B, T, 7), "last": torch.zeros(B, T, 4)},
        Columns.STATE_IN: {k: torch.zeros(B, 16) for k in ("h", "c")},
    }
    out = module.forward_train(batch)
    assert out[Columns.ACTION_DIST_INPUTS].shape == (B, T, 8)
    assert module.compute_values(batch, out[Columns.EMBEDDINGS]).shape == (B, T)


def test_mlp_masks_illegal_moves():
    space = gym.spaces.Dict({"meta": gym.spaces.Box(-1, 1, (7,)), "action_mask": gym.spaces.Box(0, 1, (6,))})
    module = MLPModule(observation_space=space, action_space=gym.spaces.Discrete(6), model_config={})
    mask = torch.tensor([[1.0, 0, 1, 0, 0, 0]])
    logits = module.forward_inference({Columns.OBS: {"meta": torch.ones(1, 7), "action_mask": mask}})
    probs = torch.softmax(logits[Columns.ACTION_DIST_INPUTS], -1)
    assert probs[0, [1, 3, 4, 5]].max() < 1e-10


def test_unknown_model_config_key_names_it():
    from rlpomcp.errors import UsageError

    with pytest.raises(UsageError, match="hidden_size"):
        MLPModule(
            observation_space=LastSampleEncoder().space(), action_space=BOX, model_config={"hidden_size": 3}
        )


def _pyg_and_dense_gmm(in_channels: int, seed: int):
    """PyG's GMMConv (random bias) and a DenseGMMConv holding a copy of its parameters."""
    from torch_geometric.nn import GMMConv

    torch.manual_seed(seed)
    pyg = GMMConv(in_channels, 16, dim=3, kernel_size=3)
    with torch.no_grad():
        pyg.bias.normal_()
    dense = DenseGMMConv(in_channels, 16, dim=3, kernel_size=3)
    dense.load_state_dict(pyg.state_dict())
    return pyg, dense


@pytest.mark.parametrize("n_nodes", [1, 2, 4, 7, 40])
@pytest.mark.parametrize("in_channels", [1, 5])
def test_dense_gmm_conv_equals_pyg_gmm_conv(n_nodes, in_channels):
    """Outputs and gradients on k-NN graphs; graph 0 has ``n_nodes`` real nodes (< k + 1 for most)."""
    pyg, dense = _pyg_and_dense_gmm(in_channels, n_nodes)
    pos = torch.rand(2, n_nodes + 3, 3) * 4
    mask = torch.ones(2, n_nodes + 3, dtype=torch.bool)
    mask[0, n_nodes:] = False
    nbr, valid, offset, _ = knn_neighbours(pos, mask, k=6)
    edge_index, edge_attr, _ = knn_graph_batch(pos, mask, k=6)
    x = torch.randn(len(nbr), in_channels, requires_grad=True)
    x2 = x.detach().clone().requires_grad_(True)
    expected = pyg(x, edge_index, edge_attr)
    got = dense(x2, nbr, valid, offset)
    assert torch.allclose(got, expected, atol=1e-5, rtol=1e-5)
    expected.pow(2).sum().backward()
    got.pow(2).sum().backward()
    assert torch.allclose(x2.grad, x.grad, atol=1e-4, rtol=1e-4)
    dense_params = dict(dense.named_parameters())
    assert set(dense_params) == {name for name, _ in pyg.named_parameters()}
    for name, p in pyg.named_parameters():
        assert torch.allclose(dense_params[name].grad, p.grad, atol=1e-4, rtol=1e-4), name


def test_dense_gmm_conv_equals_pyg_on_random_fixed_degree_graphs():
    pyg, dense = _pyg_and_dense_gmm(4, 0)
    n, k = 30, 6
    nbr = torch.randint(0, n, (n, k))
    valid = torch.rand(n, k) > 0.3
    valid[0] = False
    offset = torch.randn(n, k, 3) * valid[..., None]
    node, slot = valid.nonzero(as_tuple=True)
    x = torch.randn(n, 4)
    expected = pyg(x, torch.stack([nbr[node, slot], node]), offset[node, slot])
    assert torch.allclose(dense(x, nbr, valid, offset), expected, atol=1e-5, rtol=1e-5)


def test_knn_grouped_by_size_equals_one_graph_at_a_time():
    rng = np.random.default_rng(3)
    sizes = rng.integers(1, 40, 24)
    pos = torch.tensor(rng.integers(0, 30, (24, 48, 3)) / 10.0, dtype=torch.float32)
    mask = torch.arange(48)[None, :] < torch.tensor(sizes)[:, None]
    nbr, valid, offset, batch = knn_neighbours(pos, mask, k=6)
    start = 0
    for b, n in enumerate(sizes.tolist()):
        one_nbr, one_valid, one_offset, _ = knn_neighbours(pos[b : b + 1], mask[b : b + 1], k=6)
        assert torch.equal(nbr[start : start + n] - start, one_nbr)
        assert torch.equal(valid[start : start + n], one_valid)
        assert torch.equal(offset[start : start + n], one_offset)
        assert torch.equal(batch[start : start + n], torch.full((n,), b))
        start += n


def test_knn_column_gives_the_same_outputs_on_any_minibatch():
    """The learner's once-per-batch k-NN column, sliced and shuffled into a minibatch, changes nothing."""
    from benchmarks.roofline import synthetic_batch
    from rlpomcp.rl.modules.gnn import KNN_COLUMN

    module = _gnn(64)
    batch = synthetic_batch(module, 40, steps=14, seed=1)
    points = batch[Columns.OBS]["points"]
    # Distinct positions: between samples at one position the k-NN order is arbitrary with or without it.
    points[..., :3] = torch.rand(points[..., :3].shape, generator=torch.Generator().manual_seed(2))
    column = module.knn_column(batch[Columns.OBS])
    pick = torch.randperm(40, generator=torch.Generator().manual_seed(0))[:17]
    mini = {Columns.OBS: {k: v[pick] for k, v in batch[Columns.OBS].items()}}
    plain = module.forward_train(mini)[Columns.ACTION_DIST_INPUTS]
    cached = module.forward_train({**mini, KNN_COLUMN: column[pick]})[Columns.ACTION_DIST_INPUTS]
    assert torch.equal(plain, cached)


def test_gnn_log_std_bound_caps_the_policy_spread_and_leaves_the_mean():
    rng = np.random.default_rng(0)
    obs = _graph_obs(rng.random((12, 4)).astype(np.float32), 32, rng.random(7).astype(np.float32))
    torch.manual_seed(0)
    free = _gnn()
    torch.manual_seed(0)
    bounded = GNNModule(
        observation_space=GraphEncoder(32).space(), action_space=BOX, model_config={"log_std_max": -1.0}
    )
    with torch.no_grad():
        bounded._pi.bias[4:] = 2.0
        free._pi.bias[4:] = 2.0
        a = free.forward_inference({Columns.OBS: obs})[Columns.ACTION_DIST_INPUTS]
        b = bounded.forward_inference({Columns.OBS: obs})[Columns.ACTION_DIST_INPUTS]
    assert torch.equal(a[:, :4], b[:, :4])
    assert (b[:, 4:] <= -1.0).all() and (a[:, 4:] > -1.0).any()


def _reference_conv(x, nbr, weight, gmat, root_w, bias):
    """The layer as plain torch ops: index_select + bmm for the neighbour sum, then one addmm."""
    n, k = nbr.shape
    x_j = torch.index_select(x, 0, nbr.reshape(-1)).view(n, k, -1)
    mixed = torch.bmm(weight.transpose(1, 2), x_j).reshape(n, -1)
    return torch.addmm(torch.nn.functional.linear(x, root_w, bias), mixed, gmat)


def _conv_inputs(n, k, K, F, M, seed):
    gen = torch.Generator().manual_seed(seed)
    x = torch.randn(n, F, dtype=torch.float64, generator=gen)
    nbr = torch.randint(0, n, (n, k), generator=gen)
    weight = torch.rand(n, k, K, dtype=torch.float64, generator=gen)
    weight[torch.rand(n, k, generator=gen) < 0.2] = 0.0  # empty slots weigh 0
    gmat = torch.randn(K * F, M, dtype=torch.float64, generator=gen)
    root_w = torch.randn(M, F, dtype=torch.float64, generator=gen)
    bias = torch.randn(M, dtype=torch.float64, generator=gen)
    return [
        t.requires_grad_(True) if t.is_floating_point() else t for t in (x, nbr, weight, gmat, root_w, bias)
    ]


@pytest.mark.parametrize("K", [2, 3])
def test_blocked_gmm_conv_equals_torch_ops_with_every_gradient(K):
    """Output and the gradients of x, weight, g, root and bias, in float64, over several node blocks (the
    general kernel for K = 2, the paper's unrolled one for K = 3)."""
    from rlpomcp.rl.modules.gmm import BLOCK_NODES, GMMConvFunction

    inputs = _conv_inputs(2 * BLOCK_NODES + 37, 6, K, 5, 4, seed=K)
    grad = torch.randn(
        2 * BLOCK_NODES + 37, 4, dtype=torch.float64, generator=torch.Generator().manual_seed(9)
    )
    diff = [t for t in inputs if t.requires_grad]
    got = GMMConvFunction.apply(*inputs)
    want = _reference_conv(*inputs)
    assert torch.allclose(got, want, rtol=1e-12, atol=1e-12)
    for a, b in zip(torch.autograd.grad(got, diff, grad), torch.autograd.grad(want, diff, grad), strict=True):
        assert torch.allclose(a, b, rtol=1e-12, atol=1e-12)


def test_blocked_gmm_conv_passes_torch_gradcheck_and_skips_a_constant_input():
    from rlpomcp.rl.modules.gmm import GMMConvFunction

    x, nbr, weight, gmat, root_w, bias = _conv_inputs(9, 4, 2, 3, 2, seed=0)
    assert torch.autograd.gradcheck(
        lambda *a: GMMConvFunction.apply(a[0], nbr, *a[1:]), (x, weight, gmat, root_w, bias)
    )
    data = x.detach()
    got = torch.autograd.grad(
        GMMConvFunction.apply(data, nbr, weight, gmat, root_w, bias).sum(), (weight, gmat)
    )
    want = torch.autograd.grad(_reference_conv(data, nbr, weight, gmat, root_w, bias).sum(), (weight, gmat))
    for a, b in zip(got, want, strict=True):
        assert torch.allclose(a, b, rtol=1e-12, atol=1e-12)


def test_gaussian_weights_kernel_equals_torch_ops_and_passes_gradcheck():
    """Values (empty slots 0) and the gradients for mu and inv, against the plain torch formula."""
    from rlpomcp.rl.modules.gmm import GaussianWeights

    gen = torch.Generator().manual_seed(0)
    e = torch.randn(50, 3, dtype=torch.float64, generator=gen) * 3
    scale = torch.rand(50, dtype=torch.float64, generator=gen)
    scale[::7] = 0.0
    mu = torch.randn(3, 3, dtype=torch.float64, generator=gen, requires_grad=True)
    inv = (torch.rand(3, 3, dtype=torch.float64, generator=gen) + 0.1).requires_grad_(True)
    got = GaussianWeights.apply(e, mu, inv, scale)
    want = torch.exp(-0.5 * ((e[:, None] - mu[None]) ** 2 * inv[None]).sum(-1)) * scale[:, None]
    assert torch.allclose(got, want, rtol=1e-12, atol=1e-14) and (got[::7] == 0).all()
    grad = torch.randn(50, 3, dtype=torch.float64, generator=gen)
    got_grads = torch.autograd.grad(got, (mu, inv), grad)
    for a, b in zip(got_grads, torch.autograd.grad(want, (mu, inv), grad), strict=True):
        assert torch.allclose(a, b, rtol=1e-10, atol=1e-12)
    assert torch.autograd.gradcheck(lambda m, i: GaussianWeights.apply(e, m, i, scale), (mu, inv))


def _reference_relu_conv(x, nbr, weight, gmat, root_w, bias):
    return torch.relu(_reference_conv(x, nbr, weight, gmat, root_w, bias))


@pytest.mark.parametrize("threads", [1, 2, 3])
@pytest.mark.parametrize("relu", [False, True])
@pytest.mark.parametrize(("K", "F"), [(3, 1), (2, 2), (3, 5)])
def test_gmm_conv_on_layer_threads_with_a_fused_relu_equals_torch_ops(threads, relu, K, F):
    """Output and every gradient in float64 over several node blocks, on 1-3 layer threads, with and without
    the fused ReLU; ``F = 1`` and ``(K, F) = (2, 2)`` take the narrow node-by-node kernels (the first layer's
    one channel), ``F = 5`` the blocked matmuls."""
    from rlpomcp.rl.modules.gmm import BLOCK_NODES, NARROW_WIDTH, GMMConvFunction
    from rlpomcp.rl.modules.parallel import using_layer_threads

    assert ((K + 1) * F <= NARROW_WIDTH) == (F < 5)
    n = 2 * BLOCK_NODES + 37
    inputs = _conv_inputs(n, 6, K, F, 4, seed=10 * K + F)
    grad = torch.randn(n, 4, dtype=torch.float64, generator=torch.Generator().manual_seed(9))
    diff = [t for t in inputs if t.requires_grad]
    reference = _reference_relu_conv if relu else _reference_conv
    want = reference(*inputs)
    with using_layer_threads(threads):
        got = GMMConvFunction.apply(*inputs, relu)
        got_grads = torch.autograd.grad(got, diff, grad)
    assert torch.allclose(got, want, rtol=1e-12, atol=1e-12)
    if relu:
        assert (got == 0).any() and (got > 0).any()
    for a, b in zip(got_grads, torch.autograd.grad(want, diff, grad), strict=True):
        assert torch.allclose(a, b, rtol=1e-12, atol=1e-11)


def test_gmm_conv_on_two_threads_repeats_itself_and_matches_one_thread():
    """A given thread count gives the same answer every time; another count differs by rounding only."""
    from rlpomcp.rl.modules.gmm import GMMConvFunction
    from rlpomcp.rl.modules.parallel import using_layer_threads

    x, nbr, weight, gmat, root_w, bias = (
        t.detach().float().requires_grad_(t.is_floating_point()) if t.is_floating_point() else t
        for t in _conv_inputs(5000, 6, 3, 16, 8, seed=4)
    )

    def run() -> list[torch.Tensor]:
        out = GMMConvFunction.apply(x, nbr, weight, gmat, root_w, bias, True)
        return [out, *torch.autograd.grad(out.sum(), (x, weight, gmat, root_w, bias))]

    with using_layer_threads(2):
        first, again = run(), run()
    with using_layer_threads(1):
        one = run()
    for a, b, c in zip(first, again, one, strict=True):
        assert torch.equal(a, b)
        assert torch.allclose(a, c, rtol=1e-4, atol=1e-4)


def test_layer_threads_restore_torch_threads_and_split_nodes_evenly():
    from rlpomcp.rl.modules.parallel import layer_threads, ranges, using_layer_threads

    assert ranges(10, 3) == [(0, 3), (3, 6), (6, 10)]
    assert ranges(2, 4) == [(0, 1), (1, 2)] and ranges(0, 2) == [(0, 0)]
    before = torch.get_num_threads()
    with using_layer_threads(2):
        assert layer_threads() == 2 and torch.get_num_threads() == 1
    assert layer_threads() == 1 and torch.get_num_threads() == before


def test_gaussian_weights_on_two_threads_equal_one_thread():
    from rlpomcp.rl.modules.gmm import GaussianWeights
    from rlpomcp.rl.modules.parallel import using_layer_threads

    gen = torch.Generator().manual_seed(1)
    e = torch.randn(1001, 3, dtype=torch.float64, generator=gen)
    scale = torch.rand(1001, dtype=torch.float64, generator=gen)
    mu = torch.randn(3, 3, dtype=torch.float64, generator=gen, requires_grad=True)
    inv = (torch.rand(3, 3, dtype=torch.float64, generator=gen) + 0.1).requires_grad_(True)
    grad = torch.randn(1001, 3, dtype=torch.float64, generator=gen)
    runs = []
    for threads in (1, 2):
        with using_layer_threads(threads):
            out = GaussianWeights.apply(e, mu, inv, scale)
            runs.append([out, *torch.autograd.grad(out, (mu, inv), grad)])
    assert torch.equal(runs[0][0], runs[1][0])
    for a, b in zip(runs[0][1:], runs[1][1:], strict=True):
        assert torch.allclose(a, b, rtol=1e-12, atol=1e-12)


def test_dense_gmm_conv_with_fused_relu_equals_relu_of_pyg_gmm_conv():
    pyg, dense = _pyg_and_dense_gmm(5, 3)
    pos = torch.rand(3, 12, 3) * 4
    mask = torch.rand(3, 12) > 0.2
    nbr, valid, offset, _ = knn_neighbours(pos, mask, k=6)
    edge_index, edge_attr, _ = knn_graph_batch(pos, mask, k=6)
    x = torch.randn(len(nbr), 5)
    expected = torch.relu(pyg(x, edge_index, edge_attr))
    assert torch.allclose(dense(x, nbr, valid, offset, relu=True), expected, atol=1e-5, rtol=1e-5)


def test_knn_compaction_kernel_equals_the_torch_ops():
    """The CPU kernel and the torch formula (used off the CPU) give the same slots, validity, offsets and
    graph ids, empty and tiny graphs included."""
    from rlpomcp.rl.modules.gnn import _compact_cpu, _compact_torch, knn_local

    rng = np.random.default_rng(5)
    pos = torch.tensor(rng.integers(0, 20, (9, 16, 3)) / 10.0, dtype=torch.float32)
    mask = torch.tensor(rng.random((9, 16)) > 0.4)
    mask[0] = False
    mask[1] = False
    mask[1, 3] = True
    mask[2, :2] = True
    mask[2, 2:] = False
    local = knn_local(pos, mask, 6)
    for a, b in zip(_compact_cpu(pos, mask, local), _compact_torch(pos, mask, local), strict=True):
        assert a.dtype == b.dtype and torch.equal(a, b)
