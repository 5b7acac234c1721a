"""Scene-aware goal sampling for a trained SSAGCN. Not part of the SSAGCN paper: an optional second
training stage (like :mod:`ssagcn.purposive`), reported beside the paper's random sampling.

The Gaussians stay those of the frozen model. Per agent, a G x G grid of cells covers the
heading-frame noise z of its final Gaussian in [-goal_box, goal_box]^2; cell q stands for the final
position ``mean_end + F z_q``. A small network (:class:`ssagcn.model.GoalHeatmap`) gives a logit per
cell from the cell's z, the walkable mask at its world point (read through the scene's homography)
and the agent's observed motion and Gaussian (:func:`ssagcn.sampling.purposive_features`); it is
trained with the cross-entropy of the cell of the true endpoint (z clamped to the box), as Y-Net's
goal heatmaps are (Mangalam et al., ICCV 2021). At test time the heatmap, sharpened by
``goal_temperature`` (chosen on val), is reduced to K goals by weighted k-means
(:func:`ssagcn.sampling.weighted_kmeans`, deterministic), the counterpart of Y-Net's test-time
sampling trick; sample k is then the same heading-frame quantile z_k of every step's Gaussian.
The epoch is chosen on val best-of-K FDE. With ``model.goal_members`` > 1 several heatmaps are
trained side by side, each on its own cross-entropy, and averaged (a deep ensemble).

The stage does not rotate its batches: the mask is read at the true, unrotated positions.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import lightning as L
import torch
import torch.nn.functional as F

from .config import Config
from .data import Batch
from .model import SSAGCN
from .predictors import sample_positions
from .purposive import SamplerStageModule, fit_sampler_stage
from .sampling import GOAL, final_factor, goal_logits


def goal_cell(model: SSAGCN, M: torch.Tensor, obs: torch.Tensor, heading: torch.Tensor,
              future: torch.Tensor) -> torch.Tensor:
    """The grid cell (B, N) of ``model.goal`` nearest to the true endpoint's noise z, which is
    clamped to the box: ``z = F^-1 (future[:, -1] - obs[:, -1] - heading)``."""
    z = torch.linalg.solve(final_factor(model, M), (future[:, -1] - obs[:, -1] - heading).unsqueeze(-1)).squeeze(-1)
    G, box = model.goal.grid, model.goal.box
    ij = ((z.clamp(-box, box) + box) / (2 * box) * (G - 1)).round().long()
    return ij[..., 0] * G + ij[..., 1]


class GoalModule(SamplerStageModule):
    """Trains the :class:`~ssagcn.model.GoalHeatmap` (or :class:`~ssagcn.model.GoalEnsemble`) of
    ``model`` (``model.goal``); the rest of the SSAGCN is frozen (loaded from the base checkpoint by
    :func:`train_goal`)."""

    SAMPLER = GOAL

    def training_step(self, batch: Batch, batch_idx: int) -> torch.Tensor:
        T = self.cfg.data.obs_len
        obs, future = batch.traj[:, :T], batch.traj[:, T:]
        with torch.no_grad():
            g = self.model(obs, batch.mask, batch.adj, batch.scene)
            heading = self.model.to_positions(obs, g.mu)[:, -1] - obs[:, -1]
        logits, M, _ = goal_logits(self.model, obs, g, heading, batch.scene, per_member=True)  # (E, B, N, Q)
        target = goal_cell(self.model, M, obs, heading, future)[batch.mask]
        loss = torch.stack([F.cross_entropy(member[batch.mask], target) for member in logits]).mean()
        self.log("train/loss", loss, prog_bar=True, batch_size=batch.traj.shape[0])
        return loss

    def val_samples(self, batch: Batch) -> torch.Tensor:
        obs = batch.traj[:, : self.cfg.data.obs_len]
        g = self.model(obs, batch.mask, batch.adj, batch.scene)
        mean = self.model.to_positions(obs, g.mu)
        return sample_positions(self.model, obs, g, mean, self.cfg.eval.samples, GOAL, torch.Generator(),
                                batch.scene, batch.mask)


def train_goal(
    base_checkpoint: str | Path,
    datamodule: L.LightningDataModule,
    cfg: Config,
    out_dir: str | Path,
    export_path: str | Path | None = None,
    progress: bool = True,
    accelerator: str = "cpu",
    devices: int | str = 1,
) -> dict[str, Any]:
    """Train a goal sampler for the model in ``base_checkpoint`` (frozen) and export the model with
    its sampler (the epoch with the lowest val best-of-K FDE) to ``export_path``."""
    return fit_sampler_stage(GoalModule, base_checkpoint, datamodule, cfg, out_dir, export_path,
                             progress, accelerator, devices)
