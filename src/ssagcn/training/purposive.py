"""The purposive sampler's training stage (NPSN: Bae, Park and Jeon, CVPR 2022): NPSN's loss, the
best-of-K distance plus a discrepancy term that keeps the K points apart, on a frozen SSAGCN."""

from __future__ import annotations

import dataclasses
from typing import Any

import torch

from ssagcn.data.batches import Batch
from ssagcn.evaluation.metrics import displacement_errors
from ssagcn.sampling import PURPOSIVE, purposive_gaussians
from ssagcn.training.stages import SamplerStageModule, register_stage
from ssagcn.training.trainer import rotate_scenes


#: weight of the discrepancy term (NPSN's)
DISCREPANCY_WEIGHT = 0.01
def discrepancy(u: torch.Tensor) -> torch.Tensor:
    """NPSN's discrepancy term per agent (B, N): minus the mean log distance of each of the K points
    ``u`` (K, B, N, 2) to its nearest other point."""
    K = u.shape[0]
    d = (u[:, None] - u[None]).norm(dim=-1)  # (K, K, B, N)
    d = d + torch.eye(K, dtype=u.dtype, device=u.device)[:, :, None, None] * 1e6
    return -d.min(dim=1).values.clamp_min(1e-6).log().mean(0)


@register_stage
class PurposiveModule(SamplerStageModule):
    """Trains the :class:`~ssagcn.sampling.purposive.PurposiveHead` of ``model``; the rest of the
    SSAGCN is frozen (loaded from the base checkpoint by :func:`train_sampler`)."""

    SAMPLER = PURPOSIVE

    @classmethod
    def stage_settings(cls, samples: int) -> dict[str, Any]:
        return {"purposive": {"samples": samples}}  # the head learns exactly K points

    def sample(self, batch: Batch) -> tuple[torch.Tensor, torch.Tensor]:
        """The K purposive samples (K, B, P, N, 2) in world positions, and the points u (K, B, N, 2)."""
        obs = batch.traj[:, : self.cfg.data.obs_len]
        with torch.no_grad():
            g = self.model(obs, batch.mask, batch.adj, batch.scene)
            heading = self.model.to_positions(obs, g.mu)[:, -1] - obs[:, -1]
        samples, u = purposive_gaussians(self.model, obs, g, self.cfg.purposive.samples, heading)
        return self.model.to_positions(obs, samples), u

    def training_step(self, batch: Batch, batch_idx: int) -> torch.Tensor:
        if self.cfg.data.augment_rotate:
            batch = dataclasses.replace(batch, traj=rotate_scenes(batch.traj))
        pos, u = self.sample(batch)
        ade, fde = displacement_errors(pos, batch.traj[None, :, self.cfg.data.obs_len :])  # (K, B, N)
        dist = (ade + fde).min(0).values / self.cfg.model.input_scale  # best of K, per agent
        m = batch.mask.to(dist.dtype)
        loss = ((dist + DISCREPANCY_WEIGHT * discrepancy(u)) * m).sum() / m.sum()
        self.log("train/loss", loss, prog_bar=True, batch_size=batch.traj.shape[0])
        return loss

    def val_samples(self, batch: Batch) -> torch.Tensor:
        return self.sample(batch)[0]
