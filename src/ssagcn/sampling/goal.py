"""The scene-aware goal sampler (not in the SSAGCN paper): a heatmap over a grid of the final
Gaussian's heading-frame noise z, read with the scene's walkable mask at those points, reduced to K
goals per agent by weighted k-means; each goal is applied like the purposive points, the same
heading-frame quantile at every step. Its head (``goal.*`` settings) is trained by
:mod:`ssagcn.training.goal` on a frozen model."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import torch
import torch.nn.functional as F
from torch import nn

from ssagcn.models.ssagcn import SSAGCN, Gaussian2D
from ssagcn.sampling.base import Sampler, register_sampler
from ssagcn.sampling.noise import heading_scale
from ssagcn.sampling.purposive import purposive_features

if TYPE_CHECKING:
    from ssagcn.config import Config, GoalConfig
    from ssagcn.models.scene_attention import SceneInputs


#: radius (in z) of the sunflower spiral that the learned goals start around, and the width of
#: each start bump relative to the spacing of the spiral's points
SLOT_RADIUS, SLOT_WIDTH = 2.0, 1.0


def slot_prior(z: torch.Tensor, slots: int) -> torch.Tensor:
    """(S, Q): the start logits of the S placement maps over the cells ``z`` (Q, 2): a Gaussian bump
    of width ``SLOT_WIDTH * SLOT_RADIUS / sqrt(S)`` around point s of a sunflower spiral of radius
    ``SLOT_RADIUS`` (r_s = R sqrt((s + 1/2) / S), angle s times the golden angle), evenly spread."""
    s = torch.arange(slots, dtype=z.dtype)
    r = SLOT_RADIUS * torch.sqrt((s + 0.5) / slots)
    angle = s * math.pi * (3 - math.sqrt(5))
    centres = torch.stack([r * torch.cos(angle), r * torch.sin(angle)], -1)
    width = SLOT_WIDTH * SLOT_RADIUS / math.sqrt(slots)
    return -((z[None] - centres[:, None]) ** 2).sum(-1) / (2 * width**2)


class GoalHeatmap(nn.Module):
    """Logits (B, N, G * G) of an agent's endpoint over a G x G grid of the heading-frame noise z of
    its final Gaussian (z in [-box, box]^2). Per cell the input is its z,
    the standard-normal log density there (also added to the output, so the network learns the
    departure from the Gaussian) and the ``map_channels`` scene channels at that cell's world point
    (:func:`ssagcn.data.scenes.walkable_input`: walkable fraction, inside the image, and the fraction of
    each of ``goal.classes``); the agent's purposive features
    (:func:`ssagcn.sampling.purposive.purposive_features`) scale and shift the first layer. Convolutions over
    the grid share what the mask means across cells and scenes; ``context`` more dilated layers
    (dilation 4, 8, ...) widen their receptive field from 9 cells to 9 + 8 + 16 + ... cells. With
    ``path`` > 0 each cell also gets the scene channels at ``path`` points on the way to it
    (:func:`goal_logits`), ``map_channels * (1 + path)`` map inputs in all.

    With ``slots`` = S > 0 the network also places S goals itself (``goal.place=learned``, a learned
    k-means): a 1 x 1 convolution of the last hidden layer gives S maps over the cells, each started
    from a bump around its own point of a sunflower spiral in z (:func:`slot_prior`, so that the
    goals start apart) and added to the heatmap's logits, and goal s is the mean cell under the
    softmax of map s (:meth:`forward_all`): the heatmap's mean over the region map s selects, as a
    k-means centre is the mean over its cell."""

    def __init__(self, obs_len: int, grid: int, box: float, hidden: int, map_channels: int = 2, context: int = 0,
                 path: int = 0, slots: int = 0):
        super().__init__()
        self.grid, self.box, self.hidden, self.map_channels, self.path = grid, box, hidden, map_channels, path
        self.slots = slots
        t = torch.linspace(-box, box, grid)
        z = torch.stack(torch.meshgrid(t, t, indexing="ij"), -1).reshape(-1, 2)  # cell q = i * G + j
        prior = -0.5 * (z**2).sum(-1)
        self.register_buffer("z", z, persistent=False)
        self.register_buffer("prior", prior, persistent=False)
        self.register_buffer("coords", torch.cat([z / box, prior[:, None] / box**2], -1).T.reshape(3, grid, grid),
                             persistent=False)
        self.film = nn.Sequential(nn.Linear(2 * (obs_len - 1) + 4, 2 * hidden), nn.ReLU(),
                                  nn.Linear(2 * hidden, 2 * hidden))
        self.conv1 = nn.Conv2d(3 + map_channels * (1 + path), hidden, 3, padding=1)
        self.conv2 = nn.Conv2d(hidden, hidden, 3, padding=1)
        self.conv3 = nn.Conv2d(hidden, hidden, 3, padding=2, dilation=2)
        self.context = nn.ModuleList([nn.Conv2d(hidden, hidden, 3, padding=2 ** (i + 2), dilation=2 ** (i + 2))
                                      for i in range(context)])
        self.out = nn.Conv2d(hidden, 1, 1)
        if slots:
            self.slot_out = nn.Conv2d(hidden, slots, 1)
            self.register_buffer("slot_prior", slot_prior(z, slots), persistent=False)

    def forward(self, features: torch.Tensor, maps: torch.Tensor) -> torch.Tensor:
        """``features`` (B, N, F), ``maps`` (B, N, map_channels * (1 + path), G * G) -> logits (B, N, G * G).
        The grid runs channels-last (twice as fast on CPU as channels-first, the same numbers to
        float rounding)."""
        return self.forward_all(features, maps)[0]

    def forward_all(self, features: torch.Tensor, maps: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The logits (B, N, G * G) of :meth:`forward` and, with ``slots`` = S, the S placement maps'
        logits (B, N, S, G * G) from the same hidden layer (else None)."""
        B, N, _ = features.shape
        G, C = self.grid, self.hidden
        # channels-last throughout: h (B N, C, G, G) is stored as its view hv (B N, G, G, C), so that
        # the per-agent scale and shift and the 1 x 1 outputs run over contiguous channels. conv1
        # is linear in its input channels: the 3 coordinate channels, the same for every agent, are
        # convolved once; only the scene channels run per agent
        weight = self.conv1.weight
        x = maps.reshape(B * N, -1, G, G).contiguous(memory_format=torch.channels_last)
        h = F.conv2d(x, weight[:, 3:], None, padding=1)
        # (1, G, G, C) made contiguous: a strided operand would slow the broadcast add below 4x
        base = F.conv2d(self.coords[None], weight[:, :3], self.conv1.bias, padding=1).permute(0, 2, 3, 1).contiguous()
        scale, shift = self.film(features).reshape(B * N, 1, 1, 2 * C).chunk(2, -1)
        hv = torch.addcmul(shift, h.permute(0, 2, 3, 1) + base, 1 + scale).relu_()
        h = hv.permute(0, 3, 1, 2)
        h = torch.relu(self.conv3(torch.relu(self.conv2(h))))
        for conv in self.context:
            h = h + torch.relu(conv(h))
        hv = h.permute(0, 2, 3, 1).reshape(B * N, G * G, C)
        if not self.slots:
            return (hv @ self.out.weight.reshape(C, 1)).reshape(B, N, G * G) + (self.out.bias + self.prior), None
        # the heatmap and the placement maps are 1 x 1 maps of the same hidden layer. Each placement
        # map adds the heatmap's own logits (goal s is the heatmap's mean over the region its map
        # selects, Lloyd's centre where the region is the goal's Voronoi cell); both are linear in
        # the hidden layer, so that sum is folded into the maps' weights and biases, and the maps
        # are one batched product whose output (B N, S, G G) has the cells contiguous (for the softmax)
        w0, b0 = self.out.weight.reshape(C), self.out.bias + self.prior  # (C,), (G G,)
        logits = (hv @ w0).reshape(B, N, G * G) + b0
        weight = (self.slot_out.weight.reshape(self.slots, C) + w0).expand(B * N, -1, -1)
        bias = self.slot_out.bias[:, None] + self.slot_prior + b0
        slot_logits = torch.baddbmm(bias, weight, hv.transpose(1, 2)).reshape(B, N, self.slots, G * G)
        return logits, slot_logits

    def member_logits(self, features: torch.Tensor, maps: torch.Tensor) -> torch.Tensor:
        """(1, B, N, G * G): the logits as one member (see :class:`GoalEnsemble`)."""
        return self(features, maps)[None]


class GoalEnsemble(nn.Module):
    """``goal.members`` > 1 :class:`GoalHeatmap` members, each trained on its own loss (a deep
    ensemble); the heatmap is their mean probability, returned as log-probabilities (B, N, G * G)."""

    def __init__(self, obs_len: int, grid: int, box: float, hidden: int, members: int, map_channels: int = 2,
                 context: int = 0, path: int = 0):
        super().__init__()
        self.members = nn.ModuleList([GoalHeatmap(obs_len, grid, box, hidden, map_channels, context, path)
                                      for _ in range(members)])
        self.grid, self.box, self.map_channels, self.path = grid, box, map_channels, path
        self.register_buffer("z", self.members[0].z.clone(), persistent=False)

    def member_logits(self, features: torch.Tensor, maps: torch.Tensor) -> torch.Tensor:
        """(E, B, N, G * G) logits of the E members."""
        return torch.stack([m(features, maps) for m in self.members])

    def forward(self, features: torch.Tensor, maps: torch.Tensor) -> torch.Tensor:
        logp = torch.log_softmax(self.member_logits(features, maps), -1)
        return torch.logsumexp(logp, 0) - math.log(len(self.members))


GoalHead = GoalHeatmap | GoalEnsemble


def build_goal_head(cfg: GoalConfig, obs_len: int, pred_len: int) -> GoalHead:
    """The untrained head of ``cfg`` (one heatmap, or an ensemble of ``cfg.members``); its ``cfg``
    holds the settings, the test-time ones (temperature, refine) included. With
    ``goal.bridge=conditional`` it also holds the unfitted bridge (:func:`set_bridge`)."""
    channels = 2 + len(cfg.classes)
    if cfg.members > 1:
        head: GoalHead = GoalEnsemble(obs_len, cfg.grid, cfg.box, cfg.hidden, cfg.members, channels, cfg.context,
                                      cfg.path)
    else:
        head = GoalHeatmap(obs_len, cfg.grid, cfg.box, cfg.hidden, channels, cfg.context, cfg.path, cfg.slots)
    head.cfg = cfg
    conform_bridge(head, pred_len)
    return head


def conform_bridge(head: GoalHead, pred_len: int) -> None:
    """Give ``head`` the bridge buffer its ``cfg.bridge`` needs: for "conditional" an unfitted one
    (NaN, until :func:`set_bridge`) if it has none, for "quantile" none."""
    has = "bridge" in dict(head.named_buffers(recurse=False))
    if head.cfg.bridge == "conditional" and not has:
        set_bridge(head, torch.full((pred_len, 3, 2), float("nan")))
    elif head.cfg.bridge != "conditional" and has:
        delattr(head, "bridge")


def set_bridge(head: GoalHead, weights: torch.Tensor) -> None:
    """Store the fitted bridge ``weights`` (P, 3, 2) in ``head`` (saved with its weights): step t's
    position quantile is ``w_t = z @ weights[t, :2] + weights[t, 2]`` for a goal z (:func:`goal_values`)."""
    head.register_buffer("bridge", weights.detach().to(torch.float32).clone(), persistent=True)


def position_factor(model: SSAGCN, M: torch.Tensor) -> torch.Tensor:
    """(B, P, N, 2, 2): step t's position offset from its mean under a shared draw z is ``S_t z``
    (``M`` cumulated over the steps for displacement targets, ``M`` itself for offsets); its last
    step is :func:`final_factor`."""
    return M.cumsum(1) if model.cfg.target == "displacement" else M


def goal_values(model: SSAGCN, g: Gaussian2D, M: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """Goals ``z`` (K, B, N, 2) (heading-frame noise of the final Gaussian) as paths (K, B, P, N, 2)
    in the Gaussians' space, each ending at its goal. ``goal.bridge="quantile"``: the same quantile
    of every step's Gaussian, ``mu_t + M_t z``. ``"conditional"``: step t's position is
    ``mean_t + S_t w_t`` (:func:`position_factor`) with ``w_t = z A_t + b_t`` the least-squares
    conditional mean of its quantile given the goal's, fitted on the training data
    (:func:`ssagcn.sampling.bridge.fit_goal_bridge`; ``A_P = I``, ``b_P = 0``), a Gaussian bridge
    from the observed past to the goal."""
    head = GOAL.head(model)
    if head.cfg.bridge != "conditional":
        return g.mu.unsqueeze(0) + torch.einsum("bpnij,kbnj->kbpni", M, z)
    W = head.bridge
    if not torch.isfinite(W).all():
        raise ValueError("goal.bridge=conditional but the bridge is not fitted: fit it on the model's training data "
                         "(ssagcn set-sampler --set goal.bridge=conditional, or ssagcn.sampling.bridge.fit_goal_bridge)")
    w = torch.einsum("kbni,pij->kbpnj", z, W[:, :2].to(z.dtype)) + W[:, 2].to(z.dtype)[:, None]
    D = torch.einsum("bpnij,kbpnj->kbpni", position_factor(model, M), w)
    if model.cfg.target == "displacement":
        D = torch.diff(D, dim=-3, prepend=torch.zeros_like(D[..., :1, :, :]))
    return g.mu.unsqueeze(0) + D


def final_factor(model: SSAGCN, M: torch.Tensor) -> torch.Tensor:
    """(B, N, 2, 2): the final position's offset from its mean under a shared draw z is ``F z``
    (``M`` summed over steps for displacement targets, its last step for offsets)."""
    return M.sum(1) if model.cfg.target == "displacement" else M[:, -1]


def check_goal(model: SSAGCN, scene: "SceneInputs | None") -> None:
    """ValueError unless ``model`` has a goal sampler and ``scene`` carries its walkable maps."""
    head = GOAL.head(model)
    if scene is None or scene.walkable is None:
        raise ValueError(f"sampler {GOAL.name!r} reads the scene's walkable mask; pass the batch's scene inputs "
                         "(built from the model's config, e.g. ssagcn.data.scenes.scene_bank or ssagcn.data.datasets.sdd.sdd_scene_bank)")
    want = head.map_channels
    if scene.walkable.shape[1] != want:
        raise ValueError(f"sampler {GOAL.name!r}: the scene inputs carry {scene.walkable.shape[1]} map channels but the "
                         f"model reads {want} (goal.classes={list(head.cfg.classes)}); build them from "
                         "this model's config")


def goal_inputs(
    model: SSAGCN, obs: torch.Tensor, g: Gaussian2D, heading: torch.Tensor, scene: "SceneInputs",
    mask: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """What the goal heatmap network reads and where its cells lie: the agents' features (B, N, F),
    the scene channels at the cells (B, N, C, Q), the heading-frame factors ``M`` (B, P, N, 2, 2) and
    the cells' world points (B, N, Q, 2), as :func:`goal_logits` describes; with ``mask`` (B, N)
    the real agents only: (1, A, F), (1, A, C, Q), ``M`` unchanged and (A, Q, 2)."""
    head = GOAL.head(model)
    M = heading_scale(g, heading)
    # F z_q for every cell as one batched product (B, N, 2, Q), laid out (B, N, Q, 2)
    points = (obs[:, -1] + heading)[:, :, None] + (final_factor(model, M) @ head.z.T).transpose(-1, -2)
    n = head.path
    last = obs[:, -1][:, :, None]
    maps = torch.cat([scene.walkable_at(points)] + [scene.walkable_at(last + i / (n + 1) * (points - last))
                                                    for i in range(1, n + 1)], 2)
    features = purposive_features(model, obs, g, M, heading)
    if mask is not None and not bool(mask.all()):  # (1, A, ...): padded agents cost nothing
        features, maps, points = features[mask][None], maps[mask][None], points[mask]
    elif mask is not None:  # every agent is real (B = 1 or all full): the same tensors, not copies
        A = mask.numel()
        features, maps, points = features.reshape(1, A, -1), maps.reshape(1, A, *maps.shape[2:]), points.reshape(A, -1, 2)
    return features, maps, M, points


def goal_logits(
    model: SSAGCN, obs: torch.Tensor, g: Gaussian2D, heading: torch.Tensor, scene: "SceneInputs",
    per_member: bool = False, mask: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The goal heatmap's logits (B, N, Q) over the cells z_q of the head's ``z`` (Q, 2) (with
    ``per_member``: each ensemble member's, (E, B, N, Q)), the heading-frame factors ``M``
    (B, P, N, 2, 2) and the cells' world points (B, N, Q, 2): cell q is the final position
    ``obs[:, -1] + heading + F z_q`` (``heading`` the predicted final offset, ``F`` from
    :func:`final_factor`), whose walkable-mask values the heatmap reads (with the head's ``path``
    = n > 0 also at the points ``obs[:, -1] + i / (n + 1) (point - obs[:, -1])``, i = 1 .. n).
    With ``mask`` (B, N), the network runs for its real agents only (A of them): logits (A, Q) or
    (E, A, Q) and points (A, Q, 2), in the order of ``mask.nonzero()``; ``M`` stays (B, P, N, 2, 2)."""
    head = GOAL.head(model)
    features, maps, M, points = goal_inputs(model, obs, g, heading, scene, mask)
    logits = head.member_logits(features, maps) if per_member else head(features, maps)
    if mask is not None:
        logits = logits[:, 0] if per_member else logits[0]
    return logits, M, points


def cell_mean(w: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """``w @ z``: the means (..., 2) of the cells ``z`` (Q, 2) under the weights ``w`` (..., Q),
    computed as ``(z^T w^T)^T``, which the CPU's BLAS runs several times faster for two columns."""
    return (z.T.to(w.dtype) @ w.reshape(-1, w.shape[-1]).T).T.reshape(*w.shape[:-1], 2)


def learned_goals(p: torch.Tensor | None, points: torch.Tensor, z: torch.Tensor, slot_logits: torch.Tensor,
                  ranked: bool = True) -> tuple[torch.Tensor, torch.Tensor | None]:
    """The S learned goals of the placement maps ``slot_logits`` (A, S, Q) over the cells ``z``
    (Q, 2): as noise z (A, S, 2) and as world points (A, S, 2). Goal s is the mean cell under the
    softmax of map s (its world point the same mean of the cells' ``points`` (A, Q, 2)); sorted,
    like :func:`weighted_kmeans`, by the heatmap mass ``p`` (A, Q) of the cells nearest to each in
    world distance, largest first. With ``ranked`` False (for a ``goal.order`` that renumbers the
    goals anyway) they keep their maps' numbers and no world points are made (None): the same
    goals, without the per-cell nearest-goal search (``p`` is then not read and may be None)."""
    w = torch.softmax(slot_logits, -1)
    goals = cell_mean(w, z)
    if not ranked:
        return goals, None
    world = w @ points
    nearest = torch.cdist(points, world).min(-1).indices
    mass = p.new_zeros(goals.shape[:2]).scatter_add_(1, nearest, p)
    order = mass.argsort(1, descending=True)[..., None].expand(-1, -1, 2)
    return torch.gather(goals, 1, order), torch.gather(world, 1, order)


#: the goal.place values that read the network's own goals (ssagcn.config.GOAL_PLACES)
LEARNED_PLACES = ("learned", "learned_lloyd")


def check_goal_samples(model: SSAGCN, k: int) -> None:
    """ValueError unless the goal sampler of ``model`` can place ``k`` goals (any K with
    ``goal.place=kmeans``, exactly ``goal.slots`` with the learned placements)."""
    cfg = GOAL.head(model).cfg
    if cfg.place in LEARNED_PLACES and k != cfg.slots:
        raise ValueError(f"the goal sampler places goal.slots={cfg.slots} learned goals, not {k}: ask for {cfg.slots} "
                         "samples, or place them by k-means for any K (ssagcn set-sampler --checkpoint FILE --set "
                         "goal.place=kmeans --output NEW)")


#: cells (agents x cells per agent) per block of :func:`weighted_kmeans`, so that a block's
#: (agents, K, cells) distances stay in cache: 8 agents of a 70 x 70 refined heatmap, 69 of 24 x 24
KMEANS_BLOCK_CELLS = 40_000
#: :func:`weighted_kmeans` adds k x this x r^2 to centre k's squared distances (r: an agent's largest
#: cell distance from its mean, so the bias is rotation and translation invariant), so that an exact
#: tie goes to the lower-numbered centre whatever the float rounding, for coordinates up to about 10 r
#: (docs/experiments.md, "Breaking the k-means' ties by centre number")
KMEANS_TIE_BIAS = 1e-5


def pool_cells(p: torch.Tensor, points: torch.Tensor, zz: torch.Tensor, pool: int
               ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The cells of a square S x S grid (cell q = i * S + j) pooled in ``pool`` x ``pool`` blocks
    (the last row and column of blocks may be narrower): each block's mass (A, Qb), and its
    mass-weighted mean of the world points ``points`` and of the noise ``zz`` ((A, Qb, 2) each; a block
    without mass takes its cells' plain mean). The weighted k-means objective of the cells, for
    centres that take whole blocks, is that of the pooled cells plus a constant (each block's own
    spread), so Lloyd's algorithm on the pooled cells is exact for such assignments."""
    A, Q = p.shape
    S = round(Q**0.5)
    if S * S != Q:
        raise ValueError(f"pooling needs a square grid of cells, got {Q}")
    rows = torch.arange(S, device=p.device) // pool
    n = int(rows[-1]) + 1
    index = (rows[:, None] * n + rows[None, :]).reshape(-1)
    mass = p.new_zeros(A, n * n).index_add_(1, index, p)
    count = p.new_zeros(n * n).index_add_(0, index, p.new_ones(Q))

    def pooled(v: torch.Tensor) -> torch.Tensor:
        weighted = v.new_zeros(A, n * n, 2).index_add_(1, index, p[..., None] * v)
        plain = v.new_zeros(A, n * n, 2).index_add_(1, index, v) / count[:, None]
        return torch.where(mass[..., None] > 0, weighted / mass[..., None].clamp_min(1e-30), plain)

    return mass, pooled(points), pooled(zz)


def weighted_kmeans(p: torch.Tensor, points: torch.Tensor, z: torch.Tensor, k: int, iters: int = 15,
                    cluster: str = "mean", spread: torch.Tensor | None = None,
                    init: tuple[torch.Tensor, torch.Tensor] | None = None, pool: int = 1,
                    polish: int = 0) -> torch.Tensor:
    """K centres per agent, as noise z (A, K, 2), of the cells ``z`` (Q, 2) weighted by ``p`` (A, Q),
    clustered by the distance of their world ``points`` (A, Q, 2): farthest-first initialisation
    from the most likely cell (deterministic), then Lloyd iterations; the centres are sorted by
    their probability mass, largest first. ``cluster="mean"``: k-means, each centre moved to the mean
    of its cells (the least expected squared distance to the nearest centre); ``"median"``: k-medians,
    after a first mean step each centre takes one Weiszfeld step toward its cells' geometric median
    per iteration (weights p / d, the least expected distance, what best-of-K FDE measures), with d
    the distance to the cell's own centre smoothed by the cell's extent ``spread`` (A,), the mean
    squared distance of a cell's area to its centre (:func:`cell_spread`; 0 if not given). Lloyd starts
    on cells of a regular grid, where a cell midway between two centres is exactly as far from both;
    such ties go to the lower-numbered centre (:data:`KMEANS_TIE_BIAS`), so that inputs that differ
    in their last bits (a rotated or shifted scene) give the same goals. ``init``: the K start
    centres as noise z and world points ((A, K, 2) each, e.g. :func:`learned_goals`) instead of the
    farthest-first cells. With ``pool`` > 1 (k-means only; the cells a square grid) the start and
    the ``iters`` iterations run on the cells pooled in ``pool`` x ``pool`` blocks
    (:func:`pool_cells`), ``pool``^2 times fewer, and ``polish`` more iterations on the cells
    themselves follow.

    Since ``points`` are an affine map of ``z`` per agent, a centre's weighted mean of cells maps to
    the same weighted mean of world points. Batched for speed: the points are centred per agent,
    the nearest centre is the argmin of ``|c|^2 - 2 x.c`` (one batched matrix product) and the sums
    are ``scatter_add`` over the cells' assignments (chosen on SDD val, docs/experiments.md); agents
    are clustered in blocks of :data:`KMEANS_BLOCK_CELLS` cells (each agent's result does not depend on the others)."""
    if cluster not in ("mean", "median"):
        raise ValueError(f"cluster must be 'mean' or 'median', got {cluster!r}")
    if pool < 1 or polish < 0 or (pool > 1 and cluster != "mean"):
        raise ValueError(f"pool={pool}, polish={polish}, cluster={cluster!r}: pooling needs pool >= 1, polish >= 0 "
                         "and the k-means (cluster='mean')")
    block = max(1, KMEANS_BLOCK_CELLS // p.shape[1])
    if len(p) > block:
        return torch.cat([weighted_kmeans(p[i : i + block], points[i : i + block], z, k, iters, cluster,
                                          None if spread is None else spread[i : i + block],
                                          None if init is None else (init[0][i : i + block], init[1][i : i + block]),
                                          pool, polish)
                          for i in range(0, len(p), block)])
    A, Q = p.shape
    zz = z.expand(A, -1, -1)
    centre = points.mean(1, keepdim=True)
    x = points - centre  # centred world points: small numbers for the expanded distance
    tie = KMEANS_TIE_BIAS * (x**2).sum(-1).amax(-1, keepdim=True) * torch.arange(k, dtype=p.dtype, device=p.device)
    stages = [(p, points, zz, iters)] if pool == 1 else [(*pool_cells(p, points, zz, pool), iters),
                                                        (p, points, zz, polish)]
    if pool > 1 and stages[0][0].shape[1] < k:
        raise ValueError(f"goal.pool={pool} leaves {stages[0][0].shape[1]} pooled cells of the {Q}, fewer than the "
                         f"{k} goals; use a smaller goal.pool")
    if init is None:
        cp, cpoints, cz0 = stages[0][:3]
        rows = torch.arange(A, device=p.device)
        j = cp.argmax(1)
        chosen = [j]
        d = ((cpoints - cpoints[rows, j][:, None]) ** 2).sum(-1)
        for _ in range(1, k):
            j = (cp * d).argmax(1)
            chosen.append(j)
            d = torch.minimum(d, ((cpoints - cpoints[rows, j][:, None]) ** 2).sum(-1))
        idx = torch.stack(chosen, 1)[..., None].expand(-1, -1, 2)  # (A, K, 2)
        cw, cz = torch.gather(cpoints, 1, idx) - centre, torch.gather(cz0, 1, idx)
    else:
        cz, cw = init[0].to(p.dtype), init[1].to(p.dtype) - centre
    smooth = (p.new_zeros(A) if spread is None else spread.to(p.dtype))[:, None].clamp_min(1e-12)
    mass = p.new_zeros(A, k)
    for sp, spoints, sz, steps in stages:
        if not steps:
            continue
        sx = x if spoints is points else spoints - centre
        xt = sx.transpose(1, 2).contiguous()
        px, pz = sp[..., None] * sx, sp[..., None] * sz
        for it in range(steps):
            # the nearest centre of each cell (A, Q), ties to the lower number: distances laid out (A, K, Q), so
            # that the min runs across rows (vectorised); min().indices is argmin, twice as fast
            assign = torch.baddbmm(((cw**2).sum(-1) + tie)[..., None], cw, xt, alpha=-2).min(1).indices
            at = assign[..., None].expand(-1, -1, 2)
            mass = p.new_zeros(A, k).scatter_add_(1, assign, sp)
            if cluster == "median" and it > 0:  # Weiszfeld: weights p / d to the cell's own centre
                w = sp / (((sx - torch.gather(cw, 1, at)) ** 2).sum(-1) + smooth).sqrt()
                wx, wz, wsum = w[..., None] * sx, w[..., None] * sz, p.new_zeros(A, k).scatter_add_(1, assign, w)
            else:
                wx, wz, wsum = px, pz, mass
            keep = mass[..., None] > 1e-12
            safe = wsum[..., None].clamp_min(1e-30)
            cw = torch.where(keep, p.new_zeros(A, k, 2).scatter_add_(1, at, wx) / safe, cw)
            cz = torch.where(keep, p.new_zeros(A, k, 2).scatter_add_(1, at, wz) / safe, cz)
    order = mass.argsort(1, descending=True)
    return torch.gather(cz, 1, order[..., None].expand(-1, -1, 2))


def cell_spread(points: torch.Tensor) -> torch.Tensor:
    """(A,): the mean squared distance of a uniform grid cell's area to its centre, in world units,
    from the cells' world ``points`` (A, S * S, 2) on an S x S grid (cell q = i * S + j; a cell is
    the parallelogram of the steps to its grid neighbours u, v, so the value is (|u|^2 + |v|^2) / 12)."""
    S = round(points.shape[1] ** 0.5)
    if S * S != points.shape[1] or S < 2:
        raise ValueError(f"{points.shape[1]} cells are not a square grid of at least 2 x 2")
    u, v = points[:, 1] - points[:, 0], points[:, S] - points[:, 0]
    return ((u**2).sum(-1) + (v**2).sum(-1)) / 12


#: goal.order -> the coordinate of z that numbers the goals (ssagcn.config.GOAL_ORDERS; "mass": none)
ORDER_AXIS = {"along": 0, "across": 1}


def order_goals(goals: torch.Tensor, order: str) -> torch.Tensor:
    """The K goals (A, K, 2) of :func:`weighted_kmeans` (largest mass first) renumbered by
    ``order``: "mass" keeps them; "along" / "across" sorts each agent's goals by their z_1 (along
    the heading) / z_2 (across it), ascending, ties kept in mass order (a stable sort). Joint
    best-of-K takes one number for every agent of a window, so it pairs the agents' goals of
    equal rank (e.g. each agent's slowest goal); the set of goals does not change."""
    if order == "mass":
        return goals
    idx = goals[..., ORDER_AXIS[order]].argsort(dim=1, stable=True)
    return torch.gather(goals, 1, idx[..., None].expand(-1, -1, 2))


def refine_heatmap(logits: torch.Tensor, points: torch.Tensor, z: torch.Tensor, factor: int
                   ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The heatmap on a grid ``factor`` times finer: the log-probabilities (``logits`` (A, G * G) up
    to a constant) of the cells ``z`` (G * G, 2) with world ``points`` (A, G * G, 2) interpolated
    bilinearly between cell centres onto (factor (G - 1) + 1)^2 cells (the corner cells stay) and
    normalised; returns the probabilities (A, Q'), world points (A, Q', 2) and cells (Q', 2). The
    points and z are affine in each other, so their interpolation is exact; k-means on the result
    approximates the k-means of the continuous heatmap density instead of its G * G point masses."""
    A, Q = logits.shape
    G = round(Q**0.5)
    if G * G != Q:
        raise ValueError(f"the heatmap has {Q} cells, not a square grid")
    if factor == 1:
        return torch.softmax(logits, -1), points, z
    size = (factor * (G - 1) + 1,) * 2

    def fine(x: torch.Tensor) -> torch.Tensor:  # (A, Q, C) -> (A, Q', C)
        C = x.shape[-1]
        y = F.interpolate(x.permute(0, 2, 1).reshape(x.shape[0], C, G, G), size=size, mode="bilinear",
                          align_corners=True)
        return y.reshape(x.shape[0], C, -1).permute(0, 2, 1)

    p = torch.softmax(fine(logits[..., None])[..., 0], -1)
    return p, fine(points), fine(z[None])[0]


Heatmap = tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, "torch.Tensor | None"]


def goal_heatmap(
    model: SSAGCN, obs: torch.Tensor, g: Gaussian2D, heading: torch.Tensor, scene: "SceneInputs | None",
    mask: torch.Tensor,
) -> Heatmap:
    """What the goal sampler and its K=1 point read, computed once: the heading-frame factors ``M``
    (B, P, N, 2, 2) and, for the real agents of ``mask`` (A of them), the heatmap sharpened by the
    head's ``goal.temperature`` and refined ``goal.refine`` times (:func:`refine_heatmap`):
    probabilities (A, Q'), the cells' world points (A, Q', 2) and their noise z (Q', 2); with
    ``goal.place`` learned or learned_lloyd also the network's goals, z and world points (A, S, 2)
    each (:func:`learned_goals`, else None)."""
    check_goal(model, scene)
    head = GOAL.head(model)
    features, maps, M, points = goal_inputs(model, obs, g, heading, scene, mask)
    learned = head.cfg.place in LEARNED_PLACES
    logits, slot_logits = head.forward_all(features, maps) if learned else (head(features, maps), None)
    logits = logits[0] / head.cfg.temperature
    # the goals' mass ranking is needed by the k-means started from them (its ties go to the lower
    # number) and by goal.order=mass; another order renumbers them
    ranked = head.cfg.place == "learned_lloyd" or head.cfg.order == "mass"
    p, cells, cz = refine_heatmap(logits, points, head.z, head.cfg.refine)
    if slot_logits is None:
        return M, p, cells, cz, None
    # unrefined (r = 1), the heatmap is already the coarse one that ranks the goals
    mass = (p if head.cfg.refine == 1 else torch.softmax(logits, -1)) if ranked else None
    return M, p, cells, cz, learned_goals(mass, points, head.z, slot_logits[0], ranked)


def goal_gaussians(
    model: SSAGCN, obs: torch.Tensor, g: Gaussian2D, k: int, heading: torch.Tensor, scene: "SceneInputs | None",
    mask: torch.Tensor, heatmap: Heatmap | None = None,
) -> torch.Tensor:
    """K samples (K, B, P, N, 2) in the Gaussians' space from the model's goal sampler: the K
    weighted k-means (or, ``goal.cluster="median"``, k-medians) centres after ``goal.iters`` Lloyd
    iterations (:func:`weighted_kmeans`; with ``goal.place=learned_lloyd`` started from the network's
    goals), or with ``goal.place=learned`` the network's own goals, of its heatmap (:func:`goal_heatmap`, or
    ``heatmap`` if given), each a path to its goal (:func:`goal_values`, ``goal.bridge``); sample k is an
    agent's k-th goal in the head's ``goal.order`` (:func:`order_goals`; "mass": its k-th most
    likely). Padded agents (``mask`` (B, N) False) get z = 0."""
    check_goal_samples(model, k)
    M, p, cells, cz, learned = heatmap or goal_heatmap(model, obs, g, heading, scene, mask)
    B, N = mask.shape
    z = torch.zeros(B, N, k, 2, dtype=g.mu.dtype, device=g.mu.device)
    cfg = GOAL.head(model).cfg
    if cfg.place == "learned":
        goals = learned[0]
    else:  # k-means, from the farthest-first cells or (learned_lloyd) from the network's goals
        spread = cell_spread(cells) if cfg.cluster == "median" else None
        goals = weighted_kmeans(p, cells, cz, k, cfg.iters, cfg.cluster, spread,
                                init=learned if cfg.place == "learned_lloyd" else None, pool=cfg.pool,
                                polish=cfg.polish)
    z[mask] = order_goals(goals, cfg.order).to(z.dtype)
    return goal_values(model, g, M, z.permute(2, 0, 1, 3))


def heatmap_median(p: torch.Tensor, points: torch.Tensor, z: torch.Tensor, iters: int = 30) -> torch.Tensor:
    """The geometric median of each agent's heatmap, as noise z (A, 2): the point that minimises
    the ``p``-weighted sum of Euclidean distances to the cells' world ``points`` (A, Q, 2), so the
    expected distance of a forecast to an endpoint drawn from the heatmap. Weiszfeld's iterations
    from the expected point (``iters`` fixed; deterministic), in coordinates re-centred on it in
    float64 before float32. Each iteration is a weighted mean of the cells, so the world point and
    its z are the same weighted mean of the ``points`` and of the cells' ``z`` (Q, 2) (a cell's
    world point is affine in its z)."""
    start = torch.einsum("aq,aqi->ai", p.double(), points.double())
    dx, dy = (points.double() - start[:, None]).to(p.dtype).unbind(-1)
    x = y = p.new_zeros(len(p), 1)
    scale = dx.abs().amax(-1, keepdim=True) + dy.abs().amax(-1, keepdim=True) + 1e-30
    for _ in range(iters):
        w = p / torch.hypot(dx - x, dy - y).clamp_min(1e-6 * scale)
        w = w / w.sum(-1, keepdim=True)
        x, y = (w * dx).sum(-1, keepdim=True), (w * dy).sum(-1, keepdim=True)
    return cell_mean(w, z)


def goal_point(
    model: SSAGCN, obs: torch.Tensor, g: Gaussian2D, heading: torch.Tensor, scene: "SceneInputs | None",
    mask: torch.Tensor, heatmap: Heatmap | None = None,
) -> torch.Tensor:
    """The K=1 forecast (B, P, N, 2) in the Gaussians' space toward one goal of the heatmap
    (:func:`goal_heatmap`, or ``heatmap`` if given): its probability-weighted mean z
    (``goal.point="expected"``), its geometric median (``"median"``, :func:`heatmap_median`) or its
    most probable cell (``"mode"``), applied like a sample (:func:`goal_values`). Padded agents get z = 0."""
    M, p, cells, cz, _ = heatmap or goal_heatmap(model, obs, g, heading, scene, mask)
    B, N = mask.shape
    z = torch.zeros(B, N, 2, dtype=g.mu.dtype, device=g.mu.device)
    z[mask] = GOAL_POINT[GOAL.head(model).cfg.point](p, cells, cz).to(z.dtype)
    return goal_values(model, g, M, z[None])[0]


#: goal.point -> the goal z (A, 2) of heatmaps ``p`` (A, Q) over cells with world points (A, Q, 2)
#: and noise z (Q, 2) (ssagcn.config.GOAL_POINTS)
GOAL_POINT = {
    "expected": lambda p, points, z: cell_mean(p, z),
    "median": heatmap_median,
    "mode": lambda p, points, z: z[p.argmax(-1)],
}


class GoalSampler(Sampler):
    """K goals per agent of the trained heatmap (:func:`goal_gaussians`); reads the walkable maps."""

    name = section = "goal"
    enabling_key = "goal.grid"
    needs_scene = heading_frame = has_point = deterministic = True

    def has_head(self, cfg: Config) -> bool:
        return cfg.goal.grid > 0

    def build_head(self, cfg: Config) -> GoalHead:
        return build_goal_head(cfg.goal, cfg.model.obs_len, cfg.model.pred_len)

    def configure(self, head, cfg):
        head.cfg = cfg.goal
        conform_bridge(head, cfg.model.pred_len)

    def check(self, model, k, scene=None):
        self.head(model)
        check_goal_samples(model, k)
        if scene is not None:
            check_goal(model, scene)

    def sample(self, model, obs, g, k, gen, heading, scene, mask):
        return goal_gaussians(model, obs, g, k, heading, scene, mask)

    def point(self, model, obs, g, heading, scene, mask):
        return goal_point(model, obs, g, heading, scene, mask)

    def sample_and_point(self, model, obs, g, k, gen, heading, scene, mask):
        heatmap = goal_heatmap(model, obs, g, heading, scene, mask)  # the network once for both
        return (goal_gaussians(model, obs, g, k, heading, scene, mask, heatmap),
                goal_point(model, obs, g, heading, scene, mask, heatmap))


GOAL = register_sampler(GoalSampler())
