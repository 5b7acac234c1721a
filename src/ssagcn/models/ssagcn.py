"""SSAGCN network: node embedding (Eq. 9), one graph convolution over the per-step adjacency
(Eq. 3 with the social soft attention matrix), and a TCN stage with time as channels
(8 -> 12, as Social-STGCNN) that outputs a bivariate Gaussian per future step (Eq. 11-12).

Tensors are ``(B, T, N, C)``: batch, time, agents, channels; ``mask`` is ``(B, N)``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from dataclasses import dataclass

import torch
from torch import nn

from ssagcn.models.scene_attention import SceneAttention, SceneInputs
from ssagcn.models.graph import SparseAdjacency, heading_frame, social_graph, velocities

if TYPE_CHECKING:
    from ssagcn.config import GraphConfig, ModelConfig


@dataclass
class Gaussian2D:
    """Per-step bivariate Gaussians: ``mu``/``sigma`` (B, P, N, 2), ``rho`` (B, P, N)."""

    mu: torch.Tensor
    sigma: torch.Tensor
    rho: torch.Tensor

    def scale_tril(self) -> torch.Tensor:
        """Cholesky factor ``L`` (B, P, N, 2, 2) of the covariance."""
        sx, sy, r = self.sigma[..., 0], self.sigma[..., 1], self.rho
        zero = torch.zeros_like(sx)
        row0 = torch.stack([sx, zero], -1)
        row1 = torch.stack([r * sy, sy * torch.sqrt(1 - r**2)], -1)
        return torch.stack([row0, row1], -2)


class GraphConvBlock(nn.Module):
    """One spatial graph convolution per observed step, then a temporal convolution (Social-STGCNN's
    st-gcn block with LayerNorm instead of BatchNorm, so scenes in a batch never interact)."""

    def __init__(self, channels: int, kernel: int, dropout: float):
        super().__init__()
        self.weight = nn.Linear(channels, channels)
        self.norm1 = nn.LayerNorm(channels)
        self.act1 = nn.PReLU()
        self.temporal = nn.Conv1d(channels, channels, kernel, padding=kernel // 2)
        self.norm2 = nn.LayerNorm(channels)
        self.drop = nn.Dropout(dropout)
        self.act2 = nn.PReLU()

    def forward(self, v: torch.Tensor, adj: torch.Tensor | SparseAdjacency) -> torch.Tensor:
        B, T, N, C = v.shape
        if isinstance(adj, SparseAdjacency):  # graph.neighbours radius / knn (issue 20): scatter over the edges
            h = adj.matmul(self.weight(v))
        else:
            h = torch.einsum("btij,btjc->btic", adj, self.weight(v))  # Eq. 3: A_t V_t W
        h = self.act1(self.norm1(h))
        h = h.permute(0, 2, 3, 1).reshape(B * N, C, T)
        h = self.temporal(h).reshape(B, N, C, T).permute(0, 3, 1, 2)
        h = self.drop(self.norm2(h))
        return self.act2(h + v)


class TemporalHead(nn.Module):
    """TCN stage with time as channels: conv obs->pred, residual pred->pred convs, output conv."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        k, kn = cfg.tcn_kernel, cfg.tcn_node_kernel
        pad = (k // 2, kn // 2)
        self.convs = nn.ModuleList(
            [nn.Conv2d(cfg.obs_len, cfg.pred_len, (k, kn), padding=pad)]
            + [nn.Conv2d(cfg.pred_len, cfg.pred_len, (k, kn), padding=pad) for _ in range(cfg.tcn_layers - 2)]
        )
        self.acts = nn.ModuleList([nn.PReLU() for _ in self.convs])
        self.out = nn.Conv2d(cfg.pred_len, cfg.pred_len, (k, kn), padding=pad)

    def forward(self, v: torch.Tensor, node_mask: torch.Tensor) -> torch.Tensor:
        # v: (B, T_obs, N, C) -> conv input (B, T_obs, C, N): time as channels, (C, N) as the image
        h = v.transpose(2, 3)
        m = node_mask[:, None, None, :].to(h.dtype)
        for i, (conv, act) in enumerate(zip(self.convs, self.acts)):
            y = act(conv(h)) * m
            h = y if i == 0 else y + h
        return (self.out(h) * m).transpose(2, 3)  # (B, P, N, C)


def to_world(g: Gaussian2D, frame: torch.Tensor) -> Gaussian2D:
    """Gaussians given in each agent's heading ``frame`` (B, N, 2, 2), columns e1, e2, in world
    axes: ``mu -> R mu`` and ``Sigma -> R Sigma R^T`` (sigma and rho of the rotated covariance)."""
    R = frame[:, None]  # (B, 1, N, 2, 2)
    L = R @ g.scale_tril()
    cov = L @ L.transpose(-1, -2)
    sx, sy = cov[..., 0, 0].sqrt(), cov[..., 1, 1].sqrt()
    rho = (cov[..., 0, 1] / (sx * sy)).clamp(-0.999, 0.999)
    return Gaussian2D((R @ g.mu.unsqueeze(-1)).squeeze(-1), torch.stack([sx, sy], -1), rho)


class SSAGCN(nn.Module):
    """Social soft attention GCN. ``forward`` maps observed node features to Gaussian parameters in
    the target space (per-step displacement or offset from the last observation)."""

    def __init__(self, cfg: ModelConfig, graph_cfg: GraphConfig):
        super().__init__()
        self.cfg = cfg
        self.graph_cfg = graph_cfg
        self.embed = nn.Linear(cfg.node_dim + cfg.scene_dim, cfg.hidden)  # phi of Eq. 9
        self.gcn = GraphConvBlock(cfg.hidden, cfg.tcn_kernel, cfg.dropout)
        self.head = TemporalHead(cfg)
        if cfg.hidden != 5:
            self.proj = nn.Linear(cfg.hidden, 5)
        else:
            self.proj = nn.Identity()
        #: SceneAtt of Eq. 8 (None for model.scene=none, SSAGCN-w/o-sen)
        self.scene_att = SceneAttention(cfg) if cfg.scene != "none" else None
        #: trained heads of the learned samplers (not in the paper), by sampler name: attached by
        #: ssagcn.checkpoints.build_model from the config's sampler sections (ssagcn.sampling)
        self.sampler_heads = nn.ModuleDict()

    def node_features(self, obs: torch.Tensor, scene: SceneInputs | None = None,
                      frame: torch.Tensor | None = None) -> torch.Tensor:
        """Input of phi (Eq. 9): per-step displacement of each agent (B, T, N, 2) (in its heading
        ``frame`` (B, N, 2, 2) where given), with a scene branch followed by the scene attention
        C_i^t (B, T, N, scene_dim)."""
        feats = velocities(obs)
        if frame is not None:
            feats = torch.einsum("bnij,btni->btnj", frame, feats)  # R^T v: the agent's own axes
        if self.scene_att is not None:
            if scene is None:
                raise ValueError(
                    f"this model has a scene branch (model.scene={self.cfg.scene}); pass the batch's scene "
                    "inputs (collate(..., scenes=ssagcn.data.scenes.SceneBank.for_files(...)))"
                )
            feats = torch.cat([feats, self.scene_att(scene)], -1)
        return feats

    def forward(
        self,
        obs: torch.Tensor,
        mask: torch.Tensor,
        adj: torch.Tensor | SparseAdjacency | None = None,
        scene: SceneInputs | None = None,
    ) -> Gaussian2D:
        """``obs`` (B, T_obs, N, 2) world positions; ``adj`` (B, T_obs, N, N) or None to build it
        (dense or, per ``graph.neighbours``, a :class:`~ssagcn.models.graph.SparseAdjacency`);
        ``scene`` the batch's :class:`~ssagcn.models.scene_attention.SceneInputs` (models with a scene branch only)."""
        if adj is None:
            adj = social_graph(obs, mask, self.graph_cfg)
        node = mask.to(obs.dtype)[:, None, :, None]
        scale = self.cfg.input_scale  # input scale hook (issue #5): data units per network unit
        frame = heading_frame(obs[:, -1] - obs[:, 0]) if self.cfg.frame == "agent" else None  # (B, N, 2, 2)
        v = self.embed(self.node_features(obs if scale == 1.0 else obs / scale, scene, frame)) * node
        v = self.gcn(v, adj) * node
        raw = self.proj(self.head(v, mask))
        mu = raw[..., 0:2]
        sigma = torch.exp(raw[..., 2:4].clamp(max=15.0))
        if scale != 1.0:  # input scale hook (issue #5)
            mu, sigma = mu * scale, sigma * scale
        if self.cfg.sigma_max > 0:
            sigma = sigma.clamp(max=self.cfg.sigma_max)
        sigma = sigma + self.cfg.sigma_min
        rho = 0.999 * torch.tanh(raw[..., 4])
        if frame is not None:
            return to_world(Gaussian2D(mu, sigma, rho), frame)
        return Gaussian2D(mu, sigma, rho)

    def to_positions(self, obs: torch.Tensor, values: torch.Tensor) -> torch.Tensor:
        """Map target-space values (..., P, N, 2) (leading sample dims allowed) to world positions."""
        last = obs[:, -1:, :, :]
        if self.cfg.target == "displacement":
            return last + values.cumsum(dim=-3)
        return last + values

    def targets(self, obs: torch.Tensor, future: torch.Tensor) -> torch.Tensor:
        """Ground truth in target space for the NLL."""
        if self.cfg.target == "displacement":
            prev = torch.cat([obs[:, -1:], future[:, :-1]], 1)
            return future - prev
        return future - obs[:, -1:]


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


def scene_parameters(model: SSAGCN) -> int:
    """Trainable parameters of the scene part: the attention of Eq. 8 (with a trainable encoder) and
    phi's columns for C_i^t (Eq. 9). ``count_parameters(model) - scene_parameters(model)`` is the
    size of the same model without scene."""
    if model.scene_att is None:
        return 0
    return count_parameters(model.scene_att) + model.embed.weight[:, model.cfg.node_dim :].numel()
