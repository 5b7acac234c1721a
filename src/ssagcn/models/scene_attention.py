"""The scene branch's network side (paper Sec. III-D, Eq. 7-10): the inputs it reads per batch
(:class:`SceneInputs`) and the scene attention (:class:`SceneAttention`, Eq. 8). Pure torch: the
files, images and feature caches that produce the inputs live in :mod:`ssagcn.data.scenes`, so the
network imports no image or file I/O."""

from __future__ import annotations

from typing import TYPE_CHECKING

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from ssagcn.models.encoders import ENCODERS
from ssagcn.models.graph import velocities

if TYPE_CHECKING:
    from ssagcn.config import ModelConfig


def is_affine(G: torch.Tensor) -> bool:
    """Whether the world -> grid map ``G`` (3, 3) is affine (last row 0, 0, 1, as SDD's): its
    homogeneous coordinate is then 1 and need not be computed."""
    return bool((G[2, :2].abs().max() < 1e-12) & ((G[2, 2] - 1).abs() < 1e-12))


@dataclass
class SceneInputs:
    """What the scene attention reads for a batch of B windows over S scenes: ``maps`` (S, C, h, w)
    encoder inputs or cached features, ``world_to_grid`` (S, 3, 3) (see :meth:`Scene.world_to_grid`),
    ``index`` (B,) the scene of each window, ``positions`` (B, T_obs, N, 2) the observed world positions
    *before* any augmentation, ``mask`` (B, N) the real agents; ``walkable`` (S, C, h', w') the maps
    of :func:`walkable_input` for a goal sampler (None without one)."""

    maps: torch.Tensor
    world_to_grid: torch.Tensor
    index: torch.Tensor
    positions: torch.Tensor
    mask: torch.Tensor
    walkable: torch.Tensor | None = None

    def to(self, device: torch.device | str) -> "SceneInputs":
        return SceneInputs(self.maps.to(device), self.world_to_grid.to(device), self.index.to(device),
                           self.positions.to(device), self.mask.to(device),
                           None if self.walkable is None else self.walkable.to(device))

    def walkable_at(self, points: torch.Tensor) -> torch.Tensor:
        """The ``walkable`` channels (B, N, C, Q) at world ``points`` (B, N, Q, 2) of each window's
        scene, bilinear; 0 outside the image (and behind the horizon of a perspective homography)."""
        if self.walkable is None:
            raise ValueError("these scene inputs carry no walkable maps; build them for a model with a goal sampler")
        scenes = self.index.unique().tolist()
        if len(scenes) == 1:  # one scene: no gather, no scatter
            return self._walkable_in(scenes[0], points)
        B, N, Q, _ = points.shape
        out = points.new_zeros(B, N, self.walkable.shape[1], Q)
        for s in scenes:
            rows = (self.index == s).nonzero()[:, 0]
            out[rows] = self._walkable_in(s, points[rows])
        return out

    def _walkable_in(self, s: int, points: torch.Tensor) -> torch.Tensor:
        """The ``walkable`` channels (n, N, C, Q) of scene ``s`` at its windows' world ``points``
        (n, N, Q, 2), through its homography; for an affine one (last row 0, 0, 1, as SDD's) the
        homogeneous coordinate is 1 and is not computed."""
        n, N, Q, _ = points.shape
        G = self.world_to_grid[s]
        affine = is_affine(G)
        rows = G[:2] if affine else G
        # the image coordinates (n N Q, 2 or 3) as two elementwise products: a matrix product over
        # an inner dimension of 2 runs at a fraction of the CPU's speed
        xy = points.reshape(-1, 2)
        h = torch.addcmul(torch.addcmul(rows[:, 2], xy[:, :1], rows[:, 0]), xy[:, 1:], rows[:, 1])
        if affine:
            uv = h.clamp_(-2.0, 2.0)
        else:
            w = h[:, 2:]
            uv = torch.where(w > 1e-9, h[:, :2] / w.clamp_min(1e-9), 2.0).clamp_(-2.0, 2.0)
        v = F.grid_sample(self.walkable[s : s + 1], uv.reshape(1, -1, 1, 2), align_corners=False)
        return v.reshape(-1, n, N, Q).permute(1, 2, 0, 3)


class SceneAttention(nn.Module):
    """SceneAtt(V_ph, X_i^t) (Eq. 8): (B, T_obs, N, scene_dim) scene attention of every agent at every
    observed step (``scene=full``) or at the last one, repeated (``scene=last``). See the module doc.

    A 1x1 convolution turns V_ph into, per head, an attention-logit and a value channel, plus
    ``scene_hidden`` feature channels. Per agent and step, the logit and value channels are read at
    the attention points, the feature channels at the agent's own position; each head returns its
    attended value and attended offset (forward, left) / scene_radius; a linear map gives C_i^t."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        spec = ENCODERS[cfg.scene_encoder]
        self.last_only = cfg.scene == "last"
        self.heads = cfg.scene_heads
        #: the trainable encoder runs once per scene per batch; frozen ones arrive as cached features
        self.encoder = None if spec.frozen else spec.build(cfg)
        self.proj = nn.Conv2d(spec.channels(cfg), 2 * cfg.scene_heads + cfg.scene_hidden, 1)
        g = torch.linspace(-1.0, 1.0, cfg.scene_grid)
        fwd, lat = (a.reshape(-1) for a in torch.meshgrid(g, g, indexing="ij"))
        #: attention points (forward, left) in units of scene_radius, and in world units (M, 1, 1, 1)
        self.register_buffer("offsets", torch.stack([fwd, lat], -1), persistent=False)
        self.register_buffer("fwd_steps", (fwd * cfg.scene_radius).view(-1, 1, 1, 1), persistent=False)
        self.register_buffer("lat_steps", (lat * cfg.scene_radius).view(-1, 1, 1, 1), persistent=False)
        self.point_bias = nn.Parameter(torch.zeros(cfg.scene_heads, len(fwd), 1, 1))
        self.speed_gain = nn.Parameter(torch.zeros(cfg.scene_heads, len(fwd), 1, 1))
        self.out = nn.Linear(cfg.scene_hidden + 3 * cfg.scene_heads, cfg.scene_dim)

    def feature_maps(self, scene: SceneInputs) -> torch.Tensor:
        """Projected V_ph of each scene of the batch, (S, 2 heads + scene_hidden, h, w)."""
        maps = scene.maps if self.encoder is None else self.encoder(scene.maps)
        return self.proj(maps)

    def glimpse(self, pos: torch.Tensor, G: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """For P agents of one scene, positions ``pos`` (P, T, 2), world -> grid map ``G`` (3, 3):
        normalised image coordinates of the attention points (M, P, T', 2) and of the agents
        (1, P, T', 2), and the speed (P, T') in world units per step; T' is 1 for ``scene=last``.
        The heading at step t is p^t - p^{t-1} (p^1 - p^0 at the first step). The projection
        through inv(H) is exact (points beyond the horizon of a perspective H land outside the
        image; for an affine H the homogeneous coordinate is 1 and is not computed). Points come
        first: reductions over them are then elementwise over contiguous planes (fast on CPU)."""
        vel = velocities(pos[:, :, None])[:, :, 0]
        vel = torch.cat([vel[:, 1:2], vel[:, 1:]], 1)
        if self.last_only:
            pos, vel = pos[:, -1:], vel[:, -1:]
        speed = vel.norm(dim=-1)
        unit = torch.tensor([1.0, 0.0], dtype=pos.dtype, device=pos.device)
        heading = torch.where(speed[..., None] > 1e-6, vel / speed.clamp_min(1e-6)[..., None], unit)
        left = torch.stack([-heading[..., 1], heading[..., 0]], -1)
        rows = 2 if is_affine(G) else 3
        # image-space position of the agent and directions of 1 world unit forward / left (homogeneous)
        frame = torch.matmul(torch.stack([pos, heading, left]), G[:rows, :2].t())  # (3, P, T', rows)
        frame[0] += G[:rows, 2]
        q = torch.addcmul(frame[0], self.fwd_steps, frame[1]).addcmul_(self.lat_steps, frame[2])  # (M, P, T', rows)
        if rows == 2:
            return q.clamp_(-2.0, 2.0), frame[0].clamp(-2.0, 2.0)[None], speed
        grid = (q[..., :2] / q[..., 2:].clamp_min(1e-9)).clamp_(-2.0, 2.0)
        here = (frame[0, ..., :2] / frame[0, ..., 2:].clamp_min(1e-9)).clamp_(-2.0, 2.0)[None]
        return grid, here, speed

    def read(self, fmap: torch.Tensor, pos: torch.Tensor, G: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """One scene's projected map ``fmap`` (1, 2 heads + hidden, h, w) read bilinearly (zero outside
        the image) for agents ``pos`` (P, T, 2): logit and value channels at the attention points
        (2 heads, M, P, T'), feature channels at the agents (hidden, P, T'), and the speed (P, T')."""
        grid, here, speed = self.glimpse(pos, G)
        M, P, T, _ = grid.shape
        H = self.heads
        att = F.grid_sample(fmap[:, : 2 * H], grid.reshape(1, M, P * T, 2), align_corners=False)
        feat = F.grid_sample(fmap[:, 2 * H :], here.reshape(1, 1, P * T, 2), align_corners=False)
        return att.view(2 * H, M, P, T), feat.view(-1, P, T), speed

    def forward(self, scene: SceneInputs) -> torch.Tensor:
        """(B, T_obs, N, scene_dim); zero for padded agents, which are not computed."""
        B, T, N, _ = scene.positions.shape
        win, agent = scene.mask.nonzero().unbind(1)  # the real agents
        pos = scene.positions[win, :, agent]  # (P, T, 2)
        flat = win * N + agent
        fmap = self.feature_maps(scene)
        if fmap.shape[0] == 1:
            att, feat, speed = self.read(fmap, pos, scene.world_to_grid[0])
        else:  # one read per scene of the batch, agents regrouped by scene
            index = scene.index[win]
            groups = [(index == s).nonzero()[:, 0] for s in range(fmap.shape[0])]
            parts = [self.read(fmap[s : s + 1], pos[rows], scene.world_to_grid[s]) for s, rows in enumerate(groups)]
            att, feat, speed = (torch.cat(x, dim=d) for x, d in zip(zip(*parts), (2, 1, 0)))
            flat = flat[torch.cat(groups)]
        H = self.heads
        logits = (att[:H] + self.point_bias).addcmul_(self.speed_gain, speed)  # (H, M, P, T')
        alpha = torch.softmax(logits, dim=1)  # over the M points, per head
        value = (alpha * att[H:]).sum(1)  # (H, P, T')
        where = torch.matmul(self.offsets.t(), alpha.flatten(2)).view(2 * H, *speed.shape)  # (2H, P, T')
        # the output layer, channels first: (scene_dim, P, T')
        c = torch.addmm(self.out.bias[:, None], self.out.weight, torch.cat([feat, value, where]).flatten(1))
        D = c.shape[0]
        out = c.new_zeros(D, B * N, speed.shape[1]).index_copy_(1, flat, c.view(D, *speed.shape))
        out = out.view(D, B, N, -1).permute(1, 3, 2, 0)  # (B, T', N, scene_dim)
        return out.expand(B, T, N, D) if self.last_only else out
