"""Sparse neighbourhoods for crowds (issue 20): the social graph of each observed step restricted to
pairs within ``graph.radius`` (``graph.neighbours=radius``), or to each agent's ``graph.k``
nearest within that radius (``knn``, symmetrised: a pair is kept when either agent has the other
among its k nearest), as an edge list; ``auto`` is the dense path up to ``graph.sparse_above``
agents and ``radius`` above.

A cut pair is a pair whose kernel value is taken as 0. Every supported normalisation is then the
dense one of :mod:`ssagcn.graph` applied to that kernel, computed per row over the kept edges only
(the public normalisation's degree ``theta (1 + #{a_ij > 0})``, Eq. 1-3's ``D^-1/2 (A + theta I)
D^-1/2``, the Laplacian, and Eq. 6's softmax over the interacting pairs as a segment softmax);
where no pair with ``a_ij > 0`` is cut, the result equals the dense matrix. ``softmax_row`` gives
every pair a weight of at least e^0 / Z, so it has no sparse form and is refused (config check).

The pairs come from a cell list: agents are hashed to square cells of side ``radius`` (per window
and step), sorted, and each agent is compared with the agents of its own and four neighbouring
cells (each unordered pair once), so memory and time grow with the number of candidate pairs,
about ``9 radius^2 * density`` per agent, not with N^2. Everything is torch operations (no Python
loop over steps or agents), so the path traces for TorchScript.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from .config import SPARSE_NORMALISATIONS, GraphConfig
from .graph import _EPS, KERNELS, velocities
#: cells per axis beyond which the cell keys would overflow int64 (positions span too many radii)
_MAX_CELLS = 2**20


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


def uses_sparse(cfg: GraphConfig, agents: int) -> bool:
    """Whether a scene of ``agents`` agent slots gets the edge-list path under ``cfg`` (``auto``
    stays dense for a normalisation without a sparse form)."""
    if cfg.neighbours == "auto":
        return agents > cfg.sparse_above and cfg.normalization in SPARSE_NORMALISATIONS
    return cfg.neighbours != "dense"


def neighbour_pairs(pos: torch.Tensor, mask: torch.Tensor, radius: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Unordered pairs of real agents of the same window and step within ``radius`` of each other,
    each once, from ``pos`` (B, T, N, 2) and ``mask`` (B, N): flat node ids ``(i, j)`` and the
    squared distance. Cell list over cells of side ``radius`` (see the module doc)."""
    flat = pos.reshape(-1, 2)
    real = mask[:, None, :].expand_as(pos[..., 0])
    ids = real.reshape(-1).nonzero()[:, 0]
    # window-and-step group of each node, from shapes only (so a traced graph keeps B, T, N dynamic)
    group = (torch.ones_like(real, dtype=torch.long).flatten(0, 1).cumsum(0) - 1).reshape(-1).index_select(0, ids)
    p = flat.index_select(0, ids)
    origin = p.min(0).values if p.shape[0] else p.new_zeros(2)
    cell = torch.floor((p - origin) / radius).long() + 1  # >= 1: a neighbour cell -1 stays in range
    span = (cell.max(0).values + 2) if p.shape[0] else cell.new_full((2,), 3)
    if bool((span > _MAX_CELLS).any()):
        raise ValueError(f"the positions span more than {_MAX_CELLS} cells of graph.radius={radius:g} per axis; "
                         "choose a larger radius or forecast far-apart groups separately")
    ny = span[1]
    key = (group * span[0] + cell[:, 0]) * ny + cell[:, 1]
    skey, order = torch.sort(key)
    sid = ids.index_select(0, order)  # agents in cell order
    px, py = p[:, 0].index_select(0, order), p[:, 1].index_select(0, order)
    cells, start, size = _runs(skey)
    m = skey.shape[0]
    rank = torch.arange(m, device=key.device) - start.repeat_interleave(size)
    # per occupied cell: its own agents, then those of cells (x, y+1) and (x+1, y-1 .. y+1)
    one = torch.ones_like(ny)
    target = cells[:, None] + torch.stack([one, ny - 1, ny, ny + 1])[None, :]
    # a key beyond the last cell lands on a repeat of the last cell, which it does not equal
    at = torch.searchsorted(cells, target).reshape(-1)
    cells_x, start_x, size_x = (torch.cat([x, x[-1:]]) for x in (cells, start, size))
    hit = cells_x.index_select(0, at).view_as(target) == target
    lo = torch.cat([start[:, None], torch.where(hit, start_x.index_select(0, at).view_as(target), 0)], 1)
    n = torch.cat([size[:, None], torch.where(hit, size_x.index_select(0, at).view_as(target), 0)], 1)
    # each agent: the agents after it in its own cell, then all of the four neighbour cells
    lo = lo.repeat_interleave(size, 0)
    n = n.repeat_interleave(size, 0)
    lo[:, 0] += rank + 1
    n[:, 0] -= rank + 1
    counts = n.reshape(-1)
    # candidate pairs as int32 positions in cell order (index_select with int32 is the fastest gather)
    owner = torch.arange(m, device=key.device, dtype=torch.int32).repeat_interleave(n.sum(1))
    shift = (lo.reshape(-1) - (counts.cumsum(0) - counts)).to(torch.int32).repeat_interleave(counts)
    other = torch.arange(owner.shape[0], device=key.device, dtype=torch.int32) + shift
    dx = px.index_select(0, other) - px.index_select(0, owner)
    dy = py.index_select(0, other) - py.index_select(0, owner)
    d2 = dx * dx + dy * dy
    near = (d2 <= radius * radius).nonzero()[:, 0]
    owner, other = owner.index_select(0, near), other.index_select(0, near)
    return sid.index_select(0, owner), sid.index_select(0, other), d2.index_select(0, near)


def _runs(sorted_keys: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Distinct values of a sorted 1-D tensor with the start and length of each run."""
    values, size = torch.unique_consecutive(sorted_keys, return_counts=True)
    return values, size.cumsum(0) - size, size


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
    """The kernel value ``a_ij`` of each pair, the formulas of :func:`ssagcn.graph.ssa_weights`
    (Eq. 5), :func:`~ssagcn.graph.stgcnn_weights` and :func:`~ssagcn.graph.plain_weights` per pair
    (all three are symmetric, so one value serves both directions)."""
    flat = pos.reshape(-1, 2)
    vel = velocities(pos).reshape(-1, 2)
    if cfg.kernel == "plain":
        return torch.ones_like(i, dtype=pos.dtype)
    u_i, u_j = vel.index_select(0, i), vel.index_select(0, j)
    if cfg.kernel == "stgcnn":
        d = (u_i - u_j).norm(dim=-1)
        return torch.where(d > _EPS, 1.0 / d.clamp_min(_EPS), torch.zeros_like(d))
    diff = flat.index_select(0, j) - flat.index_select(0, i)  # p_j - p_i
    dist = diff.norm(dim=-1)
    scale = dist.clamp_min(cfg.min_distance) if cfg.use_distance else torch.ones_like(dist)
    if cfg.use_speed and cfg.use_direction:
        closing = ((u_i - u_j) * diff).sum(-1)
        return (closing / (dist.clamp_min(_EPS) * scale)).clamp_min(0.0)
    unit = torch.where(dist[:, None] > _EPS, diff / dist.clamp_min(_EPS)[:, None], torch.zeros_like(diff))
    s_i, s_j = u_i.norm(dim=-1), u_j.norm(dim=-1)
    if cfg.use_direction:
        h_i = torch.where(s_i[:, None] > _EPS, u_i / s_i.clamp_min(_EPS)[:, None], torch.zeros_like(u_i))
        h_j = torch.where(s_j[:, None] > _EPS, u_j / s_j.clamp_min(_EPS)[:, None], torch.zeros_like(u_j))
        cos_a = (h_i * unit).sum(-1)
        cos_b = -(h_j * unit).sum(-1)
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
    if cfg.kernel not in KERNELS:
        raise ValueError(f"unknown graph kernel {cfg.kernel!r}; choose from {sorted(KERNELS)}")
    if cfg.normalization not in SPARSE_NORMALISATIONS:
        raise ValueError(f"graph.normalization={cfg.normalization} has no sparse form; sparse neighbourhoods "
                         f"need one of {', '.join(SPARSE_NORMALISATIONS)}")
    i, j, d2 = neighbour_pairs(pos, mask, cfg.radius)
    if cfg.neighbours == "knn":
        keep = nearest_of_each(i, j, d2, cfg.k).nonzero()[:, 0]
        i, j = i.index_select(0, keep), j.index_select(0, keep)
    a = pair_weights(pos, i, j, cfg)
    live = (a > 0).nonzero()[:, 0]  # a pair with a_ij = 0 adds nothing to any supported normalisation
    i, j, a = i.index_select(0, live), j.index_select(0, live), a.index_select(0, live)
    row, col, a = torch.cat([i, j]), torch.cat([j, i]), torch.cat([a, a])
    node = mask[:, None, :].expand_as(pos[..., 0])
    weight, diag = _normalise(row, col, a, node.reshape(-1), cfg)
    return SparseAdjacency(row, col, weight, diag.view_as(node))


def social_graph(pos: torch.Tensor, mask: torch.Tensor, cfg: GraphConfig) -> torch.Tensor | SparseAdjacency:
    """What the graph convolution multiplies with: the dense (B, T, N, N) adjacency of
    :func:`ssagcn.graph.adjacency`, or the :class:`SparseAdjacency` when :func:`uses_sparse`."""
    from .graph import adjacency, check_finite

    if not uses_sparse(cfg, pos.shape[-2]):
        return adjacency(pos, mask, cfg)
    check_finite(pos, mask)
    return sparse_adjacency(pos, mask, cfg)
