"""Loss (Eq. 13) and metrics (Eq. 14-15), with the best-of-K protocols written down.

Best-of-K protocols, both over K samples of every agent of a window:
- ``per_agent``: for each agent, min over samples of its ADE, and (separately) min over samples of
  its FDE; averaged over all agents. This is the paper's and Social-STGCNN's protocol.
- ``joint``: for each window, the one sample index k whose mean ADE over the window's agents is
  lowest; ADE and FDE of that same sample k, averaged over all agents (each window weighted by its
  agent count). A scene-level prediction must be good for everyone at once.
"""

from __future__ import annotations

import math

import torch

from ssagcn.models.ssagcn import Gaussian2D


def gaussian_nll(g: Gaussian2D, target: torch.Tensor) -> torch.Tensor:
    """Negative log-likelihood of ``target`` (B, P, N, 2) under the bivariate Gaussians, per element
    (B, P, N). Finite whenever sigma > 0 and |rho| < 1, which the model guarantees."""
    sx, sy = g.sigma[..., 0], g.sigma[..., 1]
    dx = (target[..., 0] - g.mu[..., 0]) / sx
    dy = (target[..., 1] - g.mu[..., 1]) / sy
    one_m_r2 = 1 - g.rho**2
    z = dx**2 + dy**2 - 2 * g.rho * dx * dy
    return math.log(2 * math.pi) + torch.log(sx) + torch.log(sy) + 0.5 * torch.log(one_m_r2) + z / (2 * one_m_r2)


def scene_nll(g: Gaussian2D, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean NLL over each scene's agents and steps: (B,). The batch loss is the mean of these, so a
    batch gives the same loss and gradients as its scenes one at a time."""
    nll = gaussian_nll(g, target)  # (B, P, N)
    m = mask[:, None, :].to(nll.dtype)
    return (nll * m).sum((1, 2)) / (m.sum((1, 2)))


def displacement_errors(pred: torch.Tensor, future: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """ADE and FDE per agent for predictions (..., P, N, 2): each (..., N)."""
    err = (pred - future).norm(dim=-1)
    return err.mean(-2), err[..., -1, :]


class MetricAccumulator:
    """Sums of per-agent errors over batches: K=1 (mean), best-of-K per-agent and joint."""

    def __init__(self) -> None:
        self.sums = {k: 0.0 for k in ("ade", "fde", "min_ade", "min_fde", "joint_ade", "joint_fde")}
        self.agents = 0
        self.has_samples = False

    def update(self, mean: torch.Tensor | None, samples: torch.Tensor | None, future: torch.Tensor, mask: torch.Tensor) -> None:
        """``mean`` (B, P, N, 2), ``samples`` (K, B, P, N, 2), ``future`` (B, P, N, 2), ``mask`` (B, N)."""
        m = mask.to(future.dtype)
        self.agents += int(mask.sum())
        if mean is not None:
            ade, fde = displacement_errors(mean, future)
            self.sums["ade"] += float((ade * m).sum())
            self.sums["fde"] += float((fde * m).sum())
        if samples is not None:
            self.has_samples = True
            ade, fde = displacement_errors(samples, future.unsqueeze(0))  # (K, B, N)
            self.sums["min_ade"] += float((ade.min(0).values * m).sum())
            self.sums["min_fde"] += float((fde.min(0).values * m).sum())
            n = m.sum(-1).clamp_min(1)
            scene_ade = (ade * m).sum(-1) / n  # (K, B)
            best = scene_ade.argmin(0)  # (B,)
            pick = best[None, :, None].expand(1, *ade.shape[1:])
            self.sums["joint_ade"] += float((ade.gather(0, pick)[0] * m).sum())
            self.sums["joint_fde"] += float((fde.gather(0, pick)[0] * m).sum())

    def compute(self) -> dict[str, float]:
        if self.agents == 0:
            return {}
        keys = ("ade", "fde", "min_ade", "min_fde", "joint_ade", "joint_fde") if self.has_samples else ("ade", "fde")
        return {k: self.sums[k] / self.agents for k in keys}
