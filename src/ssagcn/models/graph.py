"""Per-step adjacency: the social soft attention function (paper Eq. 5), its normalisations (Eq. 6
and the public code's), the Social-STGCNN kernel and a plain complete graph.

Every function works on ``(..., T, N, ...)`` tensors (any leading batch dims) with a ``mask``
``(..., N)`` of real agents; padded agents get all-zero rows and columns. No loop over agents.

Velocity is the backward difference ``u^t = p^t - p^{t-1}`` with ``u^1 = 0`` (no future point).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable

from dataclasses import dataclass

import numpy as np
import torch

if TYPE_CHECKING:
    from ssagcn.config import GraphConfig


_EPS = 1e-12


def velocities(pos: torch.Tensor) -> torch.Tensor:
    """Backward differences over the time axis -3 of ``(..., T, N, 2)``; the first step is zero."""
    vel = torch.zeros_like(pos)
    vel[..., 1:, :, :] = pos[..., 1:, :, :] - pos[..., :-1, :, :]
    return vel


def heading_frame(heading: torch.Tensor) -> torch.Tensor:
    """Rotation (..., 2, 2) with columns e1 (along ``heading`` (..., 2); the x axis where it is
    zero) and e2 (e1 turned by +90 degrees): an agent's heading frame."""
    norm = heading.norm(dim=-1, keepdim=True)
    e1 = torch.where(norm > 1e-6, heading / norm.clamp_min(1e-6), torch.tensor([1.0, 0.0], dtype=heading.dtype))
    return torch.stack([e1, torch.stack([-e1[..., 1], e1[..., 0]], -1)], -1)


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
    # the pairs' offsets p_j - p_i (..., T, i, j) per coordinate: elementwise over contiguous
    # (i, j) planes, twice as fast on CPU as over a trailing axis of 2
    dx = pos[..., None, :, 0] - pos[..., :, None, 0]
    dy = pos[..., None, :, 1] - pos[..., :, None, 1]
    dist = torch.sqrt(dx * dx + dy * dy)
    scale = dist.clamp_min(cfg.min_distance) if cfg.use_distance else torch.ones_like(dist)
    if cfg.use_speed and cfg.use_direction:
        # |u_i| cos(alpha) + |u_j| cos(beta) = (u_i - u_j) . (p_j - p_i) / l  (0 when l = 0)
        vx, vy = vel[..., 0], vel[..., 1]
        closing = (vx[..., :, None] - vx[..., None, :]) * dx + (vy[..., :, None] - vy[..., None, :]) * dy
        a = (closing / (dist.clamp_min(_EPS) * scale)).clamp_min(0.0)
        return torch.where(_pair_mask(mask, pos.shape[-3]), a, torch.zeros_like(a))
    diff = torch.stack([dx, dy], -1)  # (..., T, i, j, 2)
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


def agent_mask(mask: torch.Tensor) -> torch.Tensor:
    """The real agents ``mask`` (..., N) as booleans; a numeric 0 / 1 mask (the exported files' input)
    is read as ``mask != 0``."""
    return mask if mask.dtype == torch.bool else mask != 0


def adjacency(pos: torch.Tensor, mask: torch.Tensor, cfg: GraphConfig) -> torch.Tensor:
    """Normalised adjacency ``(..., T, N, N)`` for observed positions ``(..., T, N, 2)`` and real
    agents ``mask`` (..., N; booleans, or 0 / 1 numbers); with a sparse ``graph.neighbours``
    (:func:`sparse_adjacency`) the same graph as a dense matrix."""
    mask = agent_mask(mask)
    if cfg.kernel not in KERNELS:
        raise ValueError(f"unknown graph kernel {cfg.kernel!r}; choose from {sorted(KERNELS)}")
    if cfg.normalization not in NORMALISATIONS:
        raise ValueError(f"unknown normalization {cfg.normalization!r}; choose from {sorted(NORMALISATIONS)}")
    check_finite(pos, mask)
    if uses_sparse(cfg, pos.shape[-2]):  # graph.neighbours (issue 20): the kept pairs only, as a matrix
        return sparse_adjacency(pos, mask, cfg).to_dense()
    weights = KERNELS[cfg.kernel](pos, mask, cfg)
    return NORMALISATIONS[cfg.normalization](weights, mask, cfg.theta)


def build_graphs(ws, obs_len: int, cfg: GraphConfig) -> tuple[np.ndarray, np.ndarray]:
    """Adjacency of every window of a :class:`~ssagcn.data.windows.WindowSet`, flattened, computed in one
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


# ----------------------------------------------------------------------------- sparse neighbourhoods
# Sparse neighbourhoods for crowds (issue 20): the social graph of each observed step restricted to
# pairs within ``graph.radius`` (``graph.neighbours=radius``), or to each agent's ``graph.k``
# nearest within that radius (``knn``, symmetrised: a pair is kept when either agent has the other
# among its k nearest), as an edge list; ``auto`` is the dense path up to ``graph.sparse_above``
# agents and ``radius`` above.
# 
# A cut pair is a pair whose kernel value is taken as 0. Every supported normalisation is then the
# dense one of the dense path above applied to that kernel, computed per row over the kept edges only
# (the public normalisation's degree ``theta (1 + #{a_ij > 0})``, Eq. 1-3's ``D^-1/2 (A + theta I)
# D^-1/2``, the Laplacian, and Eq. 6's softmax over the interacting pairs as a segment softmax);
# where no pair with ``a_ij > 0`` is cut, the result equals the dense matrix. ``softmax_row`` gives
# every pair a weight of at least e^0 / Z, so it has no sparse form and is refused (config check).
# 
# The pairs come from a cell list: agents are hashed to square cells of side ``radius / 2`` (per
# window and step), sorted, and each agent is compared with the agents of the cells within two cells
# of its own (a 5 x 5 block, each unordered pair once), so memory and time grow with the number of
# candidate pairs, about ``6.25 radius^2 * density`` per agent, not with N^2. Everything is torch
# operations (no Python loop over steps or agents), so the path traces for TorchScript.

#: graph.normalization values with a sparse form (softmax_row weights every pair)
SPARSE_NORMALISATIONS = ("public", "symmetric", "laplacian", "softmax_positive")

#: cells per axis beyond which the cell keys would overflow int64 (positions span too many radii)
_MAX_CELLS = 2**20
#: cells per radius: cells of side radius / 2 compared within 2 cells (a 5 x 5 block) hold 6.25
#: radius^2 of candidates around an agent against 9 radius^2 for cells of side radius
_REACH = 2


@dataclass
class SparseAdjacency:
    """Normalised adjacency of ``B x T`` graphs over ``N`` agent slots as directed edges between
    flat node ids ``(b * T + t) * N + i``: ``weight[e]`` is ``A_t[row[e], col[e]]`` (i != j), ``diag``
    (B, T, N) the self weights ``A_t[i, i]``; absent entries are 0."""

    row: torch.Tensor
    col: torch.Tensor
    weight: torch.Tensor
    diag: torch.Tensor

    def matmul(self, x: torch.Tensor) -> torch.Tensor:
        """``A_t x_t`` for ``x`` (B, T, N, C): the graph convolution's aggregation (Eq. 3) as a
        scatter-add over the edges, O(E + N) instead of the dense O(N^2)."""
        shape = x.shape
        flat = x.reshape(-1, shape[-1])
        out = flat * self.diag.reshape(-1, 1)
        return out.index_add(0, self.row, flat.index_select(0, self.col) * self.weight[:, None]).reshape(shape)

    def to_dense(self) -> torch.Tensor:
        """The (B, T, N, N) matrix (for caches, plots and tests; N^2 memory)."""
        B, T, N = self.diag.shape
        dense = torch.zeros(B * T * N * N, dtype=self.weight.dtype, device=self.weight.device)
        bt, i = self.row // N, self.row % N
        dense = dense.index_put((bt * N * N + i * N + self.col % N,), self.weight, accumulate=True)
        eye = torch.arange(N, device=self.diag.device)
        dense = dense.reshape(B, T, N, N)
        dense[:, :, eye, eye] = self.diag
        return dense


def sparse_switch(cfg: GraphConfig) -> int | None:
    """The agent count above which ``graph.neighbours=auto`` gives a scene the edge-list graph (None
    for any other setting, or a normalisation without a sparse form): batches of scenes on both
    sides of it are split (``size_sorted_chunks``, the exported files), so each scene gets the graph
    it gets alone."""
    if cfg.neighbours == "auto" and cfg.normalization in SPARSE_NORMALISATIONS:
        return cfg.sparse_above
    return None


def uses_sparse(cfg: GraphConfig, agents: int) -> bool:
    """Whether a scene of ``agents`` agent slots gets the edge-list path under ``cfg`` (``auto``
    stays dense for a normalisation without a sparse form)."""
    if cfg.neighbours == "auto":
        return agents > cfg.sparse_above and cfg.normalization in SPARSE_NORMALISATIONS
    return cfg.neighbours != "dense"


def neighbour_pairs(pos: torch.Tensor, mask: torch.Tensor, radius: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Unordered pairs of real agents of the same window and step within ``radius`` of each other,
    each once, from ``pos`` (B, T, N, 2) and ``mask`` (B, N), or (B, T, N) for the nodes to search
    per step: flat node ids ``(i, j)`` and the squared distance. Cell list over cells of side
    ``radius / 2`` (see the module doc)."""
    flat = pos.reshape(-1, 2)
    real = (mask if mask.dim() == 3 else mask[:, None, :]).expand_as(pos[..., 0])
    ids = real.reshape(-1).nonzero()[:, 0]
    # window-and-step group of each node, from shapes only (so a traced graph keeps B, T, N dynamic)
    group = (torch.ones_like(real, dtype=torch.long).flatten(0, 1).cumsum(0) - 1).reshape(-1).index_select(0, ids)
    p = flat.index_select(0, ids)
    origin = p.min(0).values if p.shape[0] else p.new_zeros(2)
    c = _REACH
    cell = torch.floor((p - origin) * (c / radius)).long() + c  # >= c: a neighbour cell -c stays in range
    span = (cell.max(0).values + c + 1) if p.shape[0] else cell.new_full((2,), 2 * c + 1)
    if bool((span > _MAX_CELLS).any()):
        raise ValueError(f"the positions span more than {_MAX_CELLS} cells of graph.radius={radius:g} / {c} per axis; "
                         "choose a larger radius or forecast far-apart groups separately")
    ny = span[1]
    key = (group * span[0] + cell[:, 0]) * ny + cell[:, 1]
    skey, order = torch.sort(key)
    sid = ids.index_select(0, order)  # agents in cell order
    # coordinates as separate contiguous vectors: elementwise work on them is several times faster
    # than reductions over a trailing axis of 2
    px, py = p[:, 0].index_select(0, order), p[:, 1].index_select(0, order)
    m = skey.shape[0]
    # keys run y fastest, so the candidates of an agent are c + 1 runs of the sorted order: the
    # agents after it in its own cell and those of cells (x, y+1 .. y+c) (keys k .. k+c), then for
    # each dx = 1 .. c the cells (x+dx, y-c .. y+c); each unordered pair of cells within reach once
    here = torch.arange(m, device=key.device) + 1
    lo = torch.stack([here] + [torch.searchsorted(skey, skey + (dx * ny - c)) for dx in range(1, c + 1)], 1)
    hi = torch.stack([torch.searchsorted(skey, skey + (dx * ny + c), right=True) for dx in range(c + 1)], 1)
    n = hi - lo
    counts = n.reshape(-1)
    # candidate pairs as int32 positions in cell order (index_select with int32 is the fastest gather)
    owner = torch.arange(m, device=key.device, dtype=torch.int32).repeat_interleave(n.sum(1))
    shift = (lo.reshape(-1) - (counts.cumsum(0) - counts)).to(torch.int32).repeat_interleave(counts)
    other = torch.arange(owner.shape[0], device=key.device, dtype=torch.int32) + shift
    dx = px.index_select(0, other) - px.index_select(0, owner)
    dy = py.index_select(0, other) - py.index_select(0, owner)
    d2 = torch.addcmul(dx * dx, dy, dy)
    near = (d2 <= radius * radius).nonzero()[:, 0]
    owner, other = owner.index_select(0, near), other.index_select(0, near)
    return sid.index_select(0, owner), sid.index_select(0, other), d2.index_select(0, near)


def nearest_of_each(i: torch.Tensor, j: torch.Tensor, d2: torch.Tensor, k: int) -> torch.Tensor:
    """Which unordered pairs ``(i, j)`` to keep so that every agent keeps its ``k`` nearest
    (ties by order): a pair stays when it is among the k nearest of either agent."""
    rows = torch.cat([i, j])
    dist = torch.cat([d2, d2])
    by_dist = torch.sort(dist, stable=True).indices
    by_row = by_dist[torch.sort(rows[by_dist], stable=True).indices]
    sorted_rows = rows[by_row]
    rank = torch.arange(rows.shape[0], device=rows.device) - torch.searchsorted(sorted_rows, sorted_rows)
    keep = torch.zeros_like(rows, dtype=torch.bool).index_put((by_row,), rank < k)
    return keep.view(2, -1).any(0)


def pair_weights(pos: torch.Tensor, i: torch.Tensor, j: torch.Tensor, cfg: GraphConfig) -> torch.Tensor:
    """The kernel value ``a_ij`` of each pair, the formulas of :func:`ssagcn.models.graph.ssa_weights`
    (Eq. 5), :func:`~ssagcn.models.graph.stgcnn_weights` and :func:`~ssagcn.models.graph.plain_weights` per pair
    (all three are symmetric, so one value serves both directions), on x and y components."""
    if cfg.kernel == "plain":
        return torch.ones_like(i, dtype=pos.dtype)
    vel = velocities(pos).reshape(-1, 2)
    ux, uy = vel[:, 0].contiguous(), vel[:, 1].contiguous()
    uxi, uyi, uxj, uyj = ux.index_select(0, i), uy.index_select(0, i), ux.index_select(0, j), uy.index_select(0, j)
    if cfg.kernel == "stgcnn":
        d = torch.hypot(uxi - uxj, uyi - uyj)
        return torch.where(d > _EPS, 1.0 / d.clamp_min(_EPS), torch.zeros_like(d))
    flat = pos.reshape(-1, 2)
    px, py = flat[:, 0].contiguous(), flat[:, 1].contiguous()
    dx = px.index_select(0, j) - px.index_select(0, i)  # p_j - p_i
    dy = py.index_select(0, j) - py.index_select(0, i)
    dist = torch.hypot(dx, dy)
    scale = dist.clamp_min(cfg.min_distance) if cfg.use_distance else torch.ones_like(dist)
    if cfg.use_speed and cfg.use_direction:
        closing = torch.addcmul((uxi - uxj) * dx, uyi - uyj, dy)  # (u_i - u_j) . (p_j - p_i)
        return (closing / (dist.clamp_min(_EPS) * scale)).clamp_min(0.0)
    apart = dist > _EPS
    ex = torch.where(apart, dx / dist.clamp_min(_EPS), torch.zeros_like(dx))
    ey = torch.where(apart, dy / dist.clamp_min(_EPS), torch.zeros_like(dy))
    s_i, s_j = torch.hypot(uxi, uyi), torch.hypot(uxj, uyj)
    if cfg.use_direction:
        moving_i, moving_j = s_i > _EPS, s_j > _EPS
        cos_a = torch.where(moving_i, (uxi * ex + uyi * ey) / s_i.clamp_min(_EPS), torch.zeros_like(s_i))
        cos_b = -torch.where(moving_j, (uxj * ex + uyj * ey) / s_j.clamp_min(_EPS), torch.zeros_like(s_j))
    else:
        cos_a = cos_b = torch.ones_like(dist)
    if not cfg.use_speed:
        s_i = s_j = torch.ones_like(dist)
    return ((s_i * cos_a + s_j * cos_b) / scale).clamp_min(0.0)


def _normalise(row: torch.Tensor, col: torch.Tensor, a: torch.Tensor, node: torch.Tensor,
               cfg: GraphConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """Edge weights and self weights of ``cfg.normalization`` for directed edges ``row -> col`` with
    kernel values ``a`` > 0 over the flat nodes (``node`` true for real agents)."""
    theta = cfg.theta
    nf = node.to(a.dtype)
    total = torch.zeros_like(nf).index_add(0, row, a)
    if cfg.normalization == "softmax_positive":  # Eq. 6 over {j: a_ij > 0} and self: a segment softmax
        top = torch.full_like(nf, theta).scatter_reduce(0, row, a, "amax", include_self=True)
        ex = torch.exp(a - top.index_select(0, row))
        own = torch.exp(theta - top)
        z = own + torch.zeros_like(nf).index_add(0, row, ex)
        return ex / z.index_select(0, row), nf * own / z
    if cfg.normalization == "public":  # diagonal theta + sum_{a_ij > 0}(theta - a_ij)
        self_w = nf * (theta + torch.zeros_like(nf).index_add(0, row, theta - a))
        deg = total + self_w
    else:  # symmetric / laplacian: self loops of weight theta
        self_w = nf * theta
        deg = total + self_w
    inv = torch.where(node & (deg > _EPS), deg.clamp_min(_EPS).rsqrt(), torch.zeros_like(deg))
    w = inv.index_select(0, row) * a * inv.index_select(0, col)
    if cfg.normalization == "laplacian":  # D^-1/2 (D - A) D^-1/2
        return -w, inv * inv * (deg - self_w)
    return w, inv * inv * self_w


def sparse_adjacency(pos: torch.Tensor, mask: torch.Tensor, cfg: GraphConfig) -> SparseAdjacency:
    """Normalised adjacency of observed positions ``pos`` (B, T, N, 2) over the kept pairs
    (``graph.neighbours`` radius, knn or auto) as a :class:`SparseAdjacency`; no N x N tensor."""
    mask = agent_mask(mask)
    if cfg.kernel not in KERNELS:
        raise ValueError(f"unknown graph kernel {cfg.kernel!r}; choose from {sorted(KERNELS)}")
    if cfg.normalization not in SPARSE_NORMALISATIONS:
        raise ValueError(f"graph.normalization={cfg.normalization} has no sparse form; sparse neighbourhoods "
                         f"need one of {', '.join(SPARSE_NORMALISATIONS)}")
    node = mask[:, None, :].expand_as(pos[..., 0])
    search = node
    if cfg.kernel == "stgcnn" or (cfg.kernel == "ssa" and (cfg.use_speed or cfg.use_direction)):
        # u^1 = 0 makes these kernels 0 at the first observed step: its graph is the self loops alone
        search = node & (torch.ones_like(node).cumsum(1) > 1)
    i, j, d2 = neighbour_pairs(pos, search, cfg.radius)
    if cfg.neighbours == "knn":
        keep = nearest_of_each(i, j, d2, cfg.k).nonzero()[:, 0]
        i, j = i.index_select(0, keep), j.index_select(0, keep)
    a = pair_weights(pos, i, j, cfg)
    live = (a > 0).nonzero()[:, 0]  # a pair with a_ij = 0 adds nothing to any supported normalisation
    i, j, a = i.index_select(0, live), j.index_select(0, live), a.index_select(0, live)
    row, col, a = torch.cat([i, j]), torch.cat([j, i]), torch.cat([a, a])
    weight, diag = _normalise(row, col, a, node.reshape(-1), cfg)
    return SparseAdjacency(row, col, weight, diag.view_as(node))


def dense_neighbour_adjacency(pos: torch.Tensor, mask: torch.Tensor, cfg: GraphConfig) -> torch.Tensor:
    """The graph of ``graph.neighbours`` radius or auto as a dense (B, T, N, N) matrix built from N x N
    pair tensors with no sort or search (the ONNX export's graph): the dense kernel with every pair
    farther apart than ``graph.radius`` cut, for ``auto`` only in the scenes of more than
    ``graph.sparse_above`` real agents (:func:`sparse_switch`; padding does not count). A cut pair's
    kernel taken as 0 is what the edge-list path computes (the section's doc), so each scene gets the
    graph :func:`adjacency` gives it alone; the switch is arithmetic on the mask, so it stays a
    switch when traced. N^2 memory."""
    if cfg.neighbours not in ("radius", "auto"):
        raise ValueError(f"dense_neighbour_adjacency builds graph.neighbours radius or auto, not {cfg.neighbours}")
    mask = agent_mask(mask)
    a = KERNELS[cfg.kernel](pos, mask, cfg)
    if cfg.normalization in SPARSE_NORMALISATIONS:
        dx = pos[..., None, :, 0] - pos[..., :, None, 0]
        dy = pos[..., None, :, 1] - pos[..., :, None, 1]
        far = dx * dx + dy * dy > cfg.radius * cfg.radius
        if cfg.neighbours == "auto":  # per scene, by its real agents (a tensor, so a trace keeps the switch)
            crowd = mask.sum(-1) > cfg.sparse_above  # (B,)
            far = far & crowd[:, None, None, None]
        a = torch.where(far, torch.zeros_like(a), a)
    return NORMALISATIONS[cfg.normalization](a, mask, cfg.theta)


def social_graph(pos: torch.Tensor, mask: torch.Tensor, cfg: GraphConfig) -> torch.Tensor | SparseAdjacency:
    """What the graph convolution multiplies with: the dense (B, T, N, N) adjacency of
    :func:`ssagcn.models.graph.adjacency`, or the :class:`SparseAdjacency` when :func:`uses_sparse`."""
    if not uses_sparse(cfg, pos.shape[-2]):
        return adjacency(pos, mask, cfg)
    check_finite(pos, mask)
    return sparse_adjacency(pos, mask, cfg)
