"""Tests of ssagcn.graph: social soft attention (Eq. 5), kernels, normalisations, padding, batching."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
import torch

from ssagcn.config import GraphConfig
from ssagcn.data.windows import build_windows
from ssagcn.models.graph import (KERNELS, NORMALISATIONS, adjacency, build_graphs, laplacian_normalisation, public_normalisation, softmax_positive, softmax_row, ssa_weights, stgcnn_weights, symmetric_normalisation, velocities)

DT = torch.float64
COMBOS = list(itertools.product(sorted(KERNELS), sorted(NORMALISATIONS)))


# ----------------------------------------------------------------------------- helpers


def two_step(p_now, u):
    """Positions (1, 2, N, 2) whose step-1 velocity is ``u`` and step-1 position ``p_now``."""
    p_now = torch.tensor(p_now, dtype=DT)
    u = torch.tensor(u, dtype=DT)
    return torch.stack([p_now - u, p_now])[None]


def ones_mask(B, N):
    return torch.ones(B, N, dtype=torch.bool)


def random_scene(B=2, T=5, N=6, seed=0, spacing=2.0):
    """Agents near the points of a grid (spacing metres, pairwise distance >= spacing - 1) with
    random steps: all distances well above ``min_distance``."""
    g = torch.Generator().manual_seed(seed)
    side = int(np.ceil(np.sqrt(N)))
    grid = torch.tensor([[i * spacing, j * spacing] for i in range(side) for j in range(side)][:N], dtype=DT)
    jitter = (torch.rand(B, T, N, 2, generator=g, dtype=DT) - 0.5) * 0.9
    return grid + jitter


def all_cfgs(**kw):
    return [GraphConfig(kernel=k, normalization=n, **kw) for k, n in COMBOS]


# ----------------------------------------------------------------------------- Fig. 3 cases


def test_velocities_backward_difference_first_zero():
    pos = torch.tensor([[[0.0, 0.0]], [[1.0, 2.0]], [[4.0, 2.0]]], dtype=DT)  # (T=3, N=1, 2)
    v = velocities(pos)
    assert v.tolist() == [[[0.0, 0.0]], [[1.0, 2.0]], [[3.0, 0.0]]]


def test_fig3a_meeting_head_on_positive():
    # A at (0,0) walking +x, B at (4,0) walking -x, speed 1: a = (2,0).(4,0)/16 = 0.5
    pos = two_step([[0.0, 0.0], [4.0, 0.0]], [[1.0, 0.0], [-1.0, 0.0]])
    a = ssa_weights(pos, ones_mask(1, 2), GraphConfig())
    assert a[0, 1, 0, 1] > 0
    assert a[0, 1, 0, 1].item() == pytest.approx(0.5, abs=1e-12)
    assert a[0, 1, 1, 0].item() == pytest.approx(0.5, abs=1e-12)


def test_fig3b_leaving_opposite_directions_zero():
    pos = two_step([[0.0, 0.0], [4.0, 0.0]], [[-1.0, 0.0], [1.0, 0.0]])
    a = ssa_weights(pos, ones_mask(1, 2), GraphConfig())
    assert a[0, 1, 0, 1].item() == 0.0
    assert a[0, 1, 1, 0].item() == 0.0


def test_fig3c_same_line_faster_behind_positive():
    # A behind at (0,0) speed 2 along +x, B in front at (2,0) speed 1: a = (1,0).(2,0)/4 = 0.5
    pos = two_step([[0.0, 0.0], [2.0, 0.0]], [[2.0, 0.0], [1.0, 0.0]])
    a = ssa_weights(pos, ones_mask(1, 2), GraphConfig())
    assert a[0, 1, 0, 1] > 0
    assert a[0, 1, 0, 1].item() == pytest.approx(0.5, abs=1e-12)
    assert a[0, 1, 1, 0].item() == pytest.approx(0.5, abs=1e-12)


def test_fig3c_same_line_slower_behind_zero():
    pos = two_step([[0.0, 0.0], [2.0, 0.0]], [[1.0, 0.0], [2.0, 0.0]])
    a = ssa_weights(pos, ones_mask(1, 2), GraphConfig())
    assert a[0, 1, 0, 1].item() == 0.0
    assert a[0, 1, 1, 0].item() == 0.0


def test_fig3c_side_by_side_same_velocity_zero():
    pos = two_step([[0.0, 0.0], [0.0, 1.0]], [[1.0, 0.0], [1.0, 0.0]])
    a = ssa_weights(pos, ones_mask(1, 2), GraphConfig())
    assert a[0, 1, 0, 1].item() == 0.0
    assert a[0, 1, 1, 0].item() == 0.0


# ----------------------------------------------------------------------------- Eq. 5 values


def test_hand_computed_three_agents():
    # step 1 positions and velocities:
    #   agent 0: p0 = (0, 0), u0 = (1, 0)
    #   agent 1: p1 = (3, 4), u1 = (0, -1)
    #   agent 2: p2 = (0, 2), u2 = (0, 1)
    # a_01: l = 5, cos(alpha) = (1,0).(3,4)/5 = 0.6, cos(beta) = (0,-1).(-3,-4)/5 = 0.8,
    #       a = (1*0.6 + 1*0.8)/5 = 0.28   [closing form: (1,1).(3,4)/25 = 7/25]
    # a_02: l = 2, cos(alpha) = (1,0).(0,2)/2 = 0, cos(beta) = (0,1).(0,-2)/2 = -1,
    #       (0 - 1)/2 = -0.5 -> max(0, .) = 0
    # a_12: l = sqrt(13), cos(alpha) = (0,-1).(-3,-2)/sqrt13 = 2/sqrt13,
    #       cos(beta) = (0,1).(3,2)/sqrt13 = 2/sqrt13, a = (4/sqrt13)/sqrt13 = 4/13
    pos = two_step([[0.0, 0.0], [3.0, 4.0], [0.0, 2.0]], [[1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])
    a = ssa_weights(pos, ones_mask(1, 3), GraphConfig())
    expected = np.array([[0.0, 0.28, 0.0], [0.28, 0.0, 4 / 13], [0.0, 4 / 13, 0.0]])
    np.testing.assert_allclose(a[0, 1].numpy(), expected, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(a[0, 0].numpy(), np.zeros((3, 3)))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_identity_closing_speed_over_distance(seed):
    pos = random_scene(B=2, T=6, N=7, seed=seed)
    a = ssa_weights(pos, ones_mask(2, 7), GraphConfig()).numpy()
    p = pos.numpy()
    u = np.zeros_like(p)
    u[:, 1:] = p[:, 1:] - p[:, :-1]
    B, T, N, _ = p.shape
    expected = np.zeros((B, T, N, N))
    for b, t, i, j in itertools.product(range(B), range(T), range(N), range(N)):
        if i == j:
            continue
        d = p[b, t, j] - p[b, t, i]
        l2 = d @ d
        assert np.sqrt(l2) > 0.5  # well above min_distance
        expected[b, t, i, j] = max(0.0, (u[b, t, i] - u[b, t, j]) @ d / l2)
    np.testing.assert_allclose(a, expected, rtol=1e-10, atol=1e-12)
    assert (a > 0).any() and (a[:, 1:] == 0).any(), "random scene should have both kinds of pair"


@pytest.mark.parametrize(
    "cfg",
    [
        GraphConfig(),
        GraphConfig(use_speed=False),
        GraphConfig(use_direction=False),
        GraphConfig(use_distance=False),
        GraphConfig(kernel="stgcnn"),
    ],
)
def test_raw_weights_symmetric_and_first_step_zero(cfg):
    pos = random_scene(B=3, T=5, N=6, seed=4)
    a = KERNELS[cfg.kernel](pos, ones_mask(3, 6), cfg)
    torch.testing.assert_close(a, a.transpose(-1, -2), rtol=1e-12, atol=1e-12)
    assert (torch.diagonal(a, dim1=-2, dim2=-1) == 0).all()
    if cfg.use_speed:  # zero velocity at the first step -> no weight
        assert (a[:, 0] == 0).all()
    assert (a[:, 1:] != 0).any()


def test_ssa_first_step_zero_default():
    pos = random_scene(B=2, T=4, N=5, seed=7)
    a = ssa_weights(pos, ones_mask(2, 5), GraphConfig())
    assert (a[:, 0] == 0).all()


# ----------------------------------------------------------------------------- ablations


def test_ablation_all_off_is_two():
    pos = random_scene(B=2, T=4, N=5, seed=3)
    cfg = GraphConfig(use_direction=False, use_speed=False, use_distance=False)
    a = ssa_weights(pos, ones_mask(2, 5), cfg)
    off = ~torch.eye(5, dtype=torch.bool).expand_as(a)
    assert (a[off] == 2.0).all()
    assert (a[~off] == 0).all()


def test_ablation_distance_only():
    # agents 0 and 1 closer than min_distance (0.01 < 0.05) to exercise the clamp
    pos = random_scene(B=1, T=3, N=4, seed=5)
    pos[0, :, 1] = pos[0, :, 0] + torch.tensor([0.01, 0.0], dtype=DT)
    cfg = GraphConfig(use_direction=False, use_speed=False, use_distance=True)
    a = ssa_weights(pos, ones_mask(1, 4), cfg).numpy()
    p = pos.numpy()
    l = np.linalg.norm(p[:, :, None, :, :] - p[:, :, :, None, :], axis=-1)
    expected = 2.0 / np.maximum(l, cfg.min_distance)
    expected[..., np.arange(4), np.arange(4)] = 0.0
    np.testing.assert_allclose(a, expected, rtol=1e-12)
    assert a[0, 0, 0, 1] == pytest.approx(2.0 / 0.05)


def test_ablation_speed_only():
    pos = random_scene(B=2, T=4, N=5, seed=6)
    cfg = GraphConfig(use_direction=False, use_speed=True, use_distance=False)
    a = ssa_weights(pos, ones_mask(2, 5), cfg).numpy()
    p = pos.numpy()
    u = np.zeros_like(p)
    u[:, 1:] = p[:, 1:] - p[:, :-1]
    s = np.linalg.norm(u, axis=-1)
    expected = s[..., :, None] + s[..., None, :]
    expected[..., np.arange(5), np.arange(5)] = 0.0
    np.testing.assert_allclose(a, expected, rtol=1e-12)


# ----------------------------------------------------------------------------- stgcnn kernel


def test_stgcnn_kernel_inverse_relative_speed():
    # step 1 velocities: u0 = (1,0), u1 = (1,0) (equal), u2 = (0,3)
    # |u0-u2| = |(1,-3)| = sqrt(10) -> 1/sqrt(10); u0 == u1 -> 0
    pos = two_step([[0.0, 0.0], [5.0, 0.0], [0.0, 5.0]], [[1.0, 0.0], [1.0, 0.0], [0.0, 3.0]])
    a = stgcnn_weights(pos, ones_mask(1, 3), GraphConfig(kernel="stgcnn")).numpy()
    r = 1 / np.sqrt(10)
    np.testing.assert_allclose(a[0, 1], [[0, 0, r], [0, 0, r], [r, r, 0]], atol=1e-12)
    np.testing.assert_array_equal(a[0, 0], np.zeros((3, 3)))


def test_stgcnn_kernel_random():
    pos = random_scene(B=1, T=4, N=4, seed=8)
    a = stgcnn_weights(pos, ones_mask(1, 4), GraphConfig(kernel="stgcnn")).numpy()
    p = pos.numpy()
    u = np.zeros_like(p)
    u[:, 1:] = p[:, 1:] - p[:, :-1]
    d = np.linalg.norm(u[..., :, None, :] - u[..., None, :, :], axis=-1)
    with np.errstate(divide="ignore"):
        expected = np.where(d > 0, 1.0 / d, 0.0)
    np.testing.assert_allclose(a, expected, rtol=1e-12)


# ----------------------------------------------------------------------------- permutation / padding


@pytest.mark.parametrize("kernel,norm", COMBOS)
def test_permutation_equivariance(kernel, norm):
    cfg = GraphConfig(kernel=kernel, normalization=norm)
    pos = random_scene(B=2, T=5, N=6, seed=9)
    mask = torch.tensor([[1, 1, 1, 1, 1, 1], [1, 0, 1, 1, 0, 1]], dtype=torch.bool)
    perm = torch.tensor([3, 0, 5, 1, 4, 2])
    adj = adjacency(pos, mask, cfg)
    adj_p = adjacency(pos[:, :, perm], mask[:, perm], cfg)
    expected = adj[..., perm, :][..., :, perm]
    torch.testing.assert_close(adj_p, expected, rtol=1e-12, atol=1e-12)
    assert adj.abs().sum() > 0


@pytest.mark.parametrize("garbage", ["random", "nan"])
@pytest.mark.parametrize("kernel,norm", COMBOS)
def test_padding_leaves_real_block_unchanged(kernel, norm, garbage):
    cfg = GraphConfig(kernel=kernel, normalization=norm)
    n_real, n_pad = 4, 3
    pos = random_scene(B=2, T=5, N=n_real, seed=10)
    g = torch.Generator().manual_seed(11)
    pad = (torch.rand(2, 5, n_pad, 2, generator=g, dtype=DT) - 0.5) * 20
    if garbage == "nan":
        pad[:, :, 0] = float("nan")
    padded = torch.cat([pos, pad], dim=2)
    mask = torch.zeros(2, n_real + n_pad, dtype=torch.bool)
    mask[:, :n_real] = True
    ref = adjacency(pos, ones_mask(2, n_real), cfg)
    adj = adjacency(padded, mask, cfg)
    assert torch.isfinite(adj).all()
    torch.testing.assert_close(adj[..., :n_real, :n_real], ref, rtol=1e-12, atol=1e-12)
    assert (adj[..., n_real:, :] == 0).all()
    assert (adj[..., :, n_real:] == 0).all()
    # the exported files' float 0 / 1 mask reads as the boolean one
    for numeric in (mask.to(DT), mask.to(torch.float32), mask.long()):
        assert torch.equal(adjacency(padded, numeric, cfg), adj)


@pytest.mark.parametrize("kernel,norm", COMBOS)
def test_rotation_translation_invariance(kernel, norm):
    """training.py rotates scenes and keeps cached graphs: the adjacency must not change."""
    cfg = GraphConfig(kernel=kernel, normalization=norm)
    pos = random_scene(B=2, T=5, N=5, seed=17)
    mask = torch.tensor([[1, 1, 1, 1, 1], [1, 1, 0, 1, 1]], dtype=torch.bool)
    c, s = np.cos(0.7), np.sin(0.7)
    rot = torch.tensor([[c, -s], [s, c]], dtype=DT)
    moved = pos @ rot.T + torch.tensor([3.0, -1.5], dtype=DT)
    torch.testing.assert_close(adjacency(moved, mask, cfg), adjacency(pos, mask, cfg), rtol=1e-9, atol=1e-9)


# ----------------------------------------------------------------------------- degenerate inputs


def degenerate_scene():
    """T=3, N=4: agent 0 stands still, agents 1 and 2 share every position (moving), agent 3 walks;
    agent 0 and 3 also coincide at step 2."""
    T, N = 3, 4
    pos = torch.zeros(1, T, N, 2, dtype=DT)
    pos[0, :, 0] = torch.tensor([1.0, 1.0])
    pos[0, :, 1] = torch.tensor([[0.0, 0.0], [0.5, 0.0], [1.0, 0.5]], dtype=DT)
    pos[0, :, 2] = pos[0, :, 1]
    pos[0, :, 3] = torch.tensor([[3.0, 1.0], [2.0, 1.0], [1.0, 1.0]], dtype=DT)
    return pos


@pytest.mark.parametrize(
    "cfg",
    all_cfgs()
    + all_cfgs(use_direction=False)
    + all_cfgs(use_speed=False, use_direction=False, use_distance=True)
    + all_cfgs(theta=0.0),
    ids=lambda c: f"{c.kernel}-{c.normalization}-d{int(c.use_direction)}s{int(c.use_speed)}t{c.theta}",
)
def test_zero_speed_zero_distance_finite(cfg):
    pos = degenerate_scene()
    mask = ones_mask(1, 4)
    raw = KERNELS[cfg.kernel](pos, mask, cfg)
    adj = adjacency(pos, mask, cfg)
    assert torch.isfinite(raw).all()
    assert torch.isfinite(adj).all()


def test_coincident_pair_zero_under_ssa():
    pos = degenerate_scene()
    a = ssa_weights(pos, ones_mask(1, 4), GraphConfig())
    assert (a[0, :, 1, 2] == 0).all() and (a[0, :, 2, 1] == 0).all()
    # agents 0 (standing) and 3 coincide at step 2
    assert a[0, 2, 0, 3] == 0 and a[0, 2, 3, 0] == 0
    # at step 1 agent 3 approaches the standing agent 0: u3 = (-1,0), p0 - p3 = (-1,0), l = 1 -> a = 1
    assert a[0, 1, 0, 3].item() == pytest.approx(1.0, abs=1e-12)


# ----------------------------------------------------------------------------- normalisations


def random_weights(B=2, T=3, N=5, seed=12):
    """Symmetric non-negative weights with exact zeros, as the ssa kernel gives, plus a mask with a
    padded agent in the second scene."""
    g = torch.Generator().manual_seed(seed)
    a = torch.rand(B, T, N, N, generator=g, dtype=DT) * 2
    a = torch.where(torch.rand(B, T, N, N, generator=g, dtype=DT) < 0.4, torch.zeros_like(a), a)
    a = torch.triu(a, 1)
    a = a + a.transpose(-1, -2)
    mask = torch.ones(B, N, dtype=torch.bool)
    if B > 1:
        mask[1, 2] = False
    pm = mask[:, None, :, None] & mask[:, None, None, :]
    a = torch.where(pm, a, torch.zeros_like(a))
    return a, mask


def real_blocks(a, mask):
    B, T = a.shape[:2]
    for b in range(B):
        idx = torch.nonzero(mask[b]).flatten().numpy()
        for t in range(T):
            yield b, t, idx, a[b, t].numpy()[np.ix_(idx, idx)]


def test_softmax_row():
    a, mask = random_weights()
    theta = 0.1
    out = softmax_row(a, mask, theta)
    for b, t, idx, blk in real_blocks(out, mask):
        np.testing.assert_allclose(blk.sum(-1), 1.0, rtol=1e-12)
        assert (blk > 0).all()  # every real pair, zeros of a included
        araw = a[b, t].numpy()[np.ix_(idx, idx)].copy()
        np.fill_diagonal(araw, theta)
        e = np.exp(araw)
        np.testing.assert_allclose(blk, e / e.sum(-1, keepdims=True), rtol=1e-12)
    pad = ~mask
    assert (out.permute(0, 2, 1, 3)[pad] == 0).all() and (out.permute(0, 3, 1, 2)[pad] == 0).all()


def test_softmax_positive():
    a, mask = random_weights()
    theta = 0.1
    out = softmax_positive(a, mask, theta)
    assert ((a == 0) & (a.transpose(-1, -2) == 0)).any()
    for b, t, idx, blk in real_blocks(out, mask):
        np.testing.assert_allclose(blk.sum(-1), 1.0, rtol=1e-12)
        araw = a[b, t].numpy()[np.ix_(idx, idx)]
        off = ~np.eye(len(idx), dtype=bool)
        assert (blk[off & (araw == 0)] == 0).all()
        assert (blk[off & (araw > 0)] > 0).all()
        assert (np.diag(blk) > 0).all()
        logits = araw.copy()
        np.fill_diagonal(logits, theta)
        e = np.where(off & (araw == 0), 0.0, np.exp(logits))
        np.testing.assert_allclose(blk, e / e.sum(-1, keepdims=True), rtol=1e-12)
    assert (out.permute(0, 2, 1, 3)[~mask] == 0).all()


def np_public(a, theta):
    A = np.where(a > 0, a, 0.0)
    np.fill_diagonal(A, 0.0)
    for i in range(len(A)):
        A[i, i] = theta + sum(theta - A[i, j] for j in range(len(A)) if j != i and A[i, j] > 0)
    D = A.sum(1)
    Dm = np.diag(D ** -0.5)
    return Dm @ A @ Dm


def np_symmetric(a, theta):
    A = a + theta * np.eye(len(a))
    Dm = np.diag(A.sum(1) ** -0.5)
    return Dm @ A @ Dm


def np_laplacian(a, theta):
    A = a + theta * np.eye(len(a))  # self loops of weight theta
    D = np.diag(A.sum(1))
    Dm = np.diag(A.sum(1) ** -0.5)
    return Dm @ (D - A) @ Dm


@pytest.mark.parametrize(
    "fn,ref", [(public_normalisation, np_public), (symmetric_normalisation, np_symmetric), (laplacian_normalisation, np_laplacian)]
)
@pytest.mark.parametrize("theta", [0.1, 0.35])
def test_matrix_normalisations_match_numpy(fn, ref, theta):
    a, mask = random_weights()
    out = fn(a, mask, theta)
    for b, t, idx, blk in real_blocks(out, mask):
        araw = a[b, t].numpy()[np.ix_(idx, idx)]
        np.testing.assert_allclose(blk, ref(araw, theta), rtol=1e-10, atol=1e-12)
    assert (out.permute(0, 2, 1, 3)[~mask] == 0).all() and (out.permute(0, 3, 1, 2)[~mask] == 0).all()


def test_public_normalisation_degree():
    # documented: row sums D = theta * (1 + #positive); check on a hand case
    # a = [[0, 2, 0], [2, 0, 0.5], [0, 0.5, 0]], theta = 0.1
    # A diag: 0.1 + (0.1 - 2) = -1.8 ; 0.1 + (0.1-2) + (0.1-0.5) = -2.2 ; 0.1 + (0.1 - 0.5) = -0.3
    # D = [0.2, 0.3, 0.2]
    a = torch.tensor([[[[0, 2, 0], [2, 0, 0.5], [0, 0.5, 0]]]], dtype=DT)
    out = public_normalisation(a, ones_mask(1, 3), 0.1)[0, 0].numpy()
    A = np.array([[-1.8, 2, 0], [2, -2.2, 0.5], [0, 0.5, -0.3]])
    D = np.array([0.2, 0.3, 0.2])
    np.testing.assert_allclose(out, A / np.sqrt(np.outer(D, D)), rtol=1e-12)


def test_laplacian_matches_networkx():
    nx = pytest.importorskip("networkx")
    a, mask = random_weights(B=1, T=2, N=5, seed=13)
    theta = 0.1
    out = laplacian_normalisation(a, mask, theta)
    for t in range(2):
        A = a[0, t].numpy() + theta * np.eye(5)
        G = nx.from_numpy_array(A)
        L = nx.normalized_laplacian_matrix(G, nodelist=range(5)).toarray()
        np.testing.assert_allclose(out[0, t].numpy(), L, rtol=1e-10, atol=1e-12)


# ----------------------------------------------------------------------------- errors


def test_adjacency_rejects_nan_and_inf_of_real_agents():
    pos = random_scene(B=1, T=3, N=3, seed=14)
    for bad in (float("nan"), float("inf")):
        p = pos.clone()
        p[0, 1, 2, 0] = bad
        with pytest.raises(ValueError):
            adjacency(p, ones_mask(1, 3), GraphConfig())
        mask = ones_mask(1, 3)
        mask[0, 2] = False  # the same value on a padded agent is ignored
        assert torch.isfinite(adjacency(p, mask, GraphConfig())).all()


def test_adjacency_rejects_unknown_names():
    pos = random_scene(B=1, T=3, N=3, seed=15)
    with pytest.raises(ValueError, match="kernel"):
        adjacency(pos, ones_mask(1, 3), GraphConfig(kernel="nope"))
    with pytest.raises(ValueError, match="normalization"):
        adjacency(pos, ones_mask(1, 3), GraphConfig(normalization="nope"))


# ----------------------------------------------------------------------------- build_graphs


def _synthetic_windows(tmp_path: Path):
    rng = np.random.default_rng(16)
    presence = {
        1: range(30),
        2: range(0, 25),
        3: range(5, 30),
        4: range(0, 22),
        5: range(3, 27),
        6: [k for k in range(30) if k != 12],
    }
    rows = []
    for ped, frames in presence.items():
        xy = rng.uniform(-5, 5, 2) + np.cumsum(rng.normal(0, 0.3, (30, 2)), axis=0)
        rows += [f"{k * 10}\t{ped}\t{xy[k, 0]:.3f}\t{xy[k, 1]:.3f}\n" for k in frames]
    f = tmp_path / "scene.txt"
    f.write_text("".join(rows))
    return build_windows([f], 20, 1)


@pytest.mark.parametrize(
    "cfg", [GraphConfig(), GraphConfig(kernel="stgcnn", normalization="laplacian"), GraphConfig(normalization="softmax_positive")]
)
def test_build_graphs_matches_per_window_adjacency(tmp_path, cfg):
    ws = _synthetic_windows(tmp_path)
    obs = 8
    assert len(set(ws.sizes.tolist())) >= 3, "fixture should give several agent counts"
    graphs, offsets = build_graphs(ws, obs, cfg)
    assert graphs.dtype == np.float32
    assert offsets[-1] == len(graphs) == int((obs * ws.sizes.astype(np.int64) ** 2).sum())
    for w in range(len(ws)):
        n = int(ws.sizes[w])
        pos = torch.from_numpy(ws.tracks(w)[:, :obs]).permute(1, 0, 2)[None].double()
        ref = adjacency(pos, ones_mask(1, n), cfg)[0].float().numpy()
        got = graphs[offsets[w] : offsets[w + 1]].reshape(obs, n, n)
        np.testing.assert_allclose(got, ref, rtol=1e-6, atol=1e-7)
    assert np.abs(graphs).sum() > 0
