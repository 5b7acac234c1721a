"""Per-step adjacency: the social soft attention function (paper Eq. 5), its normalisations (Eq. 6
and the public code's), the Social-STGCNN kernel and a plain complete graph.

Every function works on ``(..., T, N, ...)`` tensors (any leading batch dims) with a ``mask``
``(..., N)`` of real agents; padded agents get all-zero rows and columns. No loop over agents.

Velocity is the backward difference ``u^t = p^t - p^{t-1}`` with ``u^1 = 0`` (no future point).
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import torch

from .config import GraphConfig

_EPS = 1e-12


def velocities(pos: torch.Tensor) -> torch.Tensor:
    """Backward differences over the time axis -3 of ``(..., T, N, 2)``; the first step is zero."""
    vel = torch.zeros_like(pos)
    vel[..., 1:, :, :] = pos[..., 1:, :, :] - pos[..., :-1, :, :]
    return vel


def _eye(n: int, device: torch.device) -> torch.Tensor:
    """Boolean identity built from ``arange`` (exports to ONNX with a dynamic N)."""
    r = torch.arange(n, device=device)
    return r[:, None] == r[None, :]


def _diag(x: torch.Tensor) -> torch.Tensor:
    """``diag_embed`` as a product with the identity (``diag_embed`` has no ONNX translation)."""
    return x.unsqueeze(-1) * _eye(x.shape[-1], x.device).to(x.dtype)


def _pair_mask(mask: torch.Tensor, T: int) -> torch.Tensor:
    """(..., N) -> (..., T, N, N) true where both agents are real and i != j."""
    n = mask.shape[-1]
    pm = mask[..., :, None] & mask[..., None, :]
    pm = pm & ~_eye(n, mask.device)
    return pm.unsqueeze(-3).expand(*mask.shape[:-1], T, n, n)


def ssa_weights(pos: torch.Tensor, mask: torch.Tensor, cfg: GraphConfig) -> torch.Tensor:
    """Raw social soft attention ``a_ij^t`` of Eq. 5 for i != j (the diagonal is left at 0).

    ``a_ij = max(0, (|u_i| cos(alpha) + |u_j| cos(beta)) / l_ij)`` where alpha is the angle between
    u_i and p_j - p_i, beta between u_j and p_i - p_j. A cosine with zero speed or zero distance is
    taken as 0; the distance factor uses ``max(l_ij, min_distance)``. Ablation switches (Table 6):
    speed off -> unit speeds; direction off -> cosines of 1; distance off -> no 1/l factor.
    """
    vel = velocities(pos)
    diff = pos[..., None, :, :] - pos[..., :, None, :]  # (..., T, i, j, 2) = p_j - p_i
    dist = diff.norm(dim=-1)
    scale = dist.clamp_min(cfg.min_distance) if cfg.use_distance else torch.ones_like(dist)
    if cfg.use_speed and cfg.use_direction:
        # |u_i| cos(alpha) + |u_j| cos(beta) = (u_i - u_j) . (p_j - p_i) / l  (0 when l = 0)
        closing = ((vel[..., :, None, :] - vel[..., None, :, :]) * diff).sum(-1)
        a = (closing / (dist.clamp_min(_EPS) * scale)).clamp_min(0.0)
        return torch.where(_pair_mask(mask, pos.shape[-3]), a, torch.zeros_like(a))
    unit = torch.where(dist[..., None] > _EPS, diff / dist.clamp_min(_EPS)[..., None], torch.zeros_like(diff))
    speed = vel.norm(dim=-1)  # (..., T, N)
    if cfg.use_direction:
        heading = torch.where(speed[..., None] > _EPS, vel / speed.clamp_min(_EPS)[..., None], torch.zeros_like(vel))
        cos_a = (heading[..., :, None, :] * unit).sum(-1)  # u_i . (p_j - p_i)
        cos_b = -(heading[..., None, :, :] * unit).sum(-1)  # u_j . (p_i - p_j)
    else:
        cos_a = cos_b = torch.ones_like(dist)
    if cfg.use_speed:
        s_i, s_j = speed[..., :, None], speed[..., None, :]
    else:
        s_i = s_j = torch.ones_like(dist)
    a = ((s_i * cos_a + s_j * cos_b) / scale).clamp_min(0.0)
    return torch.where(_pair_mask(mask, pos.shape[-3]), a, torch.zeros_like(a))


def stgcnn_weights(pos: torch.Tensor, mask: torch.Tensor, cfg: GraphConfig) -> torch.Tensor:
    """Social-STGCNN's kernel ``1 / |v_i - v_j|`` on velocities (0 where they are equal)."""
    vel = velocities(pos)
    d = (vel[..., :, None, :] - vel[..., None, :, :]).norm(dim=-1)
    a = torch.where(d > _EPS, 1.0 / d.clamp_min(_EPS), torch.zeros_like(d))
    return torch.where(_pair_mask(mask, pos.shape[-3]), a, torch.zeros_like(a))


def plain_weights(pos: torch.Tensor, mask: torch.Tensor, cfg: GraphConfig) -> torch.Tensor:
    """The complete graph without social soft attention (paper's SSAGCN-w/o-ssa): all ones."""
    return _pair_mask(mask, pos.shape[-3]).to(pos.dtype)


KERNELS: dict[str, Callable[[torch.Tensor, torch.Tensor, GraphConfig], torch.Tensor]] = {
    "ssa": ssa_weights,
    "stgcnn": stgcnn_weights,
    "plain": plain_weights,
}


def _node_mask(mask: torch.Tensor, T: int) -> torch.Tensor:
    return mask.unsqueeze(-2).expand(*mask.shape[:-1], T, mask.shape[-1])


def _sym_normalise(m: torch.Tensor, node: torch.Tensor, deg: torch.Tensor | None = None) -> torch.Tensor:
    """``D^-1/2 m D^-1/2`` with ``D`` the row sums of ``m`` unless given; zero for padded or isolated rows."""
    deg = m.sum(-1) if deg is None else deg
    inv = torch.where(node & (deg > _EPS), deg.clamp_min(_EPS).rsqrt(), torch.zeros_like(deg))
    return inv[..., :, None] * m * inv[..., None, :]


def softmax_row(a: torch.Tensor, mask: torch.Tensor, theta: float) -> torch.Tensor:
    """Eq. 6 read literally: softmax over the whole row (zeros included, theta on the diagonal).
    Every pair gets weight >= e^0, so the max(0, .) filtering of Eq. 5 is largely undone."""
    return _masked_softmax(a, mask, theta, keep=None)


def softmax_positive(a: torch.Tensor, mask: torch.Tensor, theta: float) -> torch.Tensor:
    """Eq. 6 over the interacting pairs only: softmax over {j : a_ij > 0} plus self (theta);
    non-interacting pairs get no edge, as in the paper's Fig. 7."""
    return _masked_softmax(a, mask, theta, keep=a > 0)


def _masked_softmax(a: torch.Tensor, mask: torch.Tensor, theta: float, keep: torch.Tensor | None) -> torch.Tensor:
    T = a.shape[-3]
    node = _node_mask(mask, T)
    eye = _eye(a.shape[-1], a.device)
    valid = _pair_mask(mask, T) if keep is None else (_pair_mask(mask, T) & keep)
    valid = valid | (eye & node[..., :, None])
    logits = torch.where(eye, torch.full_like(a, theta), a)
    logits = torch.where(valid, logits, torch.full_like(a, -torch.inf))
    out = torch.softmax(logits, dim=-1)
    return torch.where(valid, out, torch.zeros_like(out))


def public_normalisation(a: torch.Tensor, mask: torch.Tensor, theta: float) -> torch.Tensor:
    """The authors' released code (REFERENCE.md section 1): diagonal ``theta + sum_{a_ij>0}(theta - a_ij)``,
    then ``D^-1/2 A D^-1/2`` with row sums ``D = theta * (1 + #positive)``."""
    T = a.shape[-3]
    node = _node_mask(mask, T).to(a.dtype)
    pos = (a > 0).to(a.dtype)
    diag = node * (theta + (pos * (theta - a)).sum(-1))
    full = a + _diag(diag)
    return _sym_normalise(full, node.bool())


def symmetric_normalisation(a: torch.Tensor, mask: torch.Tensor, theta: float) -> torch.Tensor:
    """GCN normalisation (Eq. 1-3) with self weight theta: ``D^-1/2 (A + theta I) D^-1/2``."""
    node = _node_mask(mask, a.shape[-3])
    full = a + _diag(node.to(a.dtype) * theta)
    return _sym_normalise(full, node)


def laplacian_normalisation(a: torch.Tensor, mask: torch.Tensor, theta: float) -> torch.Tensor:
    """Social-STGCNN's networkx ``normalized_laplacian_matrix`` of A with self loops of weight theta:
    ``D^-1/2 (D - A) D^-1/2``, D the row sums (self loop included)."""
    node = _node_mask(mask, a.shape[-3])
    full = a + _diag(node.to(a.dtype) * theta)
    deg = full.sum(-1)
    lap = _diag(deg) - full
    return _sym_normalise(lap, node, deg)


NORMALISATIONS: dict[str, Callable[[torch.Tensor, torch.Tensor, float], torch.Tensor]] = {
    "softmax_row": softmax_row,
    "softmax_positive": softmax_positive,
    "public": public_normalisation,
    "symmetric": symmetric_normalisation,
    "laplacian": laplacian_normalisation,
}


def check_finite(pos: torch.Tensor, mask: torch.Tensor) -> None:
    """ValueError if a real agent's position is NaN or inf."""
    if not (torch.isfinite(pos).all(-1) | ~mask.unsqueeze(-2)).all():
        raise ValueError("positions contain NaN or inf")


def adjacency(pos: torch.Tensor, mask: torch.Tensor, cfg: GraphConfig) -> torch.Tensor:
    """Normalised adjacency ``(..., T, N, N)`` for observed positions ``(..., T, N, 2)``; with a
    sparse ``graph.neighbours`` (:mod:`ssagcn.sparse_graph`) the same graph as a dense matrix."""
    if cfg.kernel not in KERNELS:
        raise ValueError(f"unknown graph kernel {cfg.kernel!r}; choose from {sorted(KERNELS)}")
    if cfg.normalization not in NORMALISATIONS:
        raise ValueError(f"unknown normalization {cfg.normalization!r}; choose from {sorted(NORMALISATIONS)}")
    check_finite(pos, mask)
    from .sparse_graph import sparse_adjacency, uses_sparse  # local import: sparse_graph builds on this module

    if uses_sparse(cfg, pos.shape[-2]):  # graph.neighbours (issue 20): the kept pairs only, as a matrix
        return sparse_adjacency(pos, mask, cfg).to_dense()
    weights = KERNELS[cfg.kernel](pos, mask, cfg)
    return NORMALISATIONS[cfg.normalization](weights, mask, cfg.theta)


def build_graphs(ws, obs_len: int, cfg: GraphConfig) -> tuple[np.ndarray, np.ndarray]:
    """Adjacency of every window of a :class:`~ssagcn.data.WindowSet`, flattened, computed in one
    batched call per distinct agent count (no padding, no per-window loop)."""
    sizes = ws.sizes
    graph_sizes = obs_len * sizes.astype(np.int64) ** 2
    graph_offsets = np.concatenate([[0], np.cumsum(graph_sizes)]).astype(np.int64)
    graphs = np.zeros(int(graph_offsets[-1]), np.float32)
    traj = torch.from_numpy(ws.traj[:, :obs_len])  # (M, obs, 2)
    for n in np.unique(sizes):
        wins = np.nonzero(sizes == n)[0]
        rows = (ws.offsets[wins][:, None] + np.arange(n)).reshape(-1)
        pos = traj[rows].reshape(len(wins), n, obs_len, 2).permute(0, 2, 1, 3)
        mask = torch.ones(len(wins), n, dtype=torch.bool)
        adj = adjacency(pos.double(), mask, cfg).float().numpy().reshape(len(wins), -1)
        cols = graph_offsets[wins][:, None] + np.arange(obs_len * n * n)
        graphs[cols] = adj
    return graphs, graph_offsets
