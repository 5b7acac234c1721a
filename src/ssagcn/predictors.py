"""Predictors evaluated through the same code: the trained model and the constant-velocity baselines.

A predictor maps a padded :class:`~ssagcn.data.Batch` to the mean prediction (B, P, N, 2) and,
for ``k > 1``, K samples (K, B, P, N, 2), both in world coordinates.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import torch

from .data import Batch
from .model import SSAGCN, Gaussian2D
from .sampling import get_sampler

if TYPE_CHECKING:
    from .scene import SceneInputs

Prediction = tuple[torch.Tensor, torch.Tensor | None]


class Predictor(Protocol):
    name: str

    def predict(self, batch: Batch, obs_len: int, k: int, sampler: str, gen: torch.Generator) -> Prediction: ...


def sample_positions(
    model: SSAGCN, obs: torch.Tensor, g: Gaussian2D, mean: torch.Tensor, k: int, sampler: str, gen: torch.Generator,
    scene: "SceneInputs | None" = None, mask: torch.Tensor | None = None,
) -> torch.Tensor:
    """K samples (K, B, P, N, 2) in world positions; heading-frame samplers (and the learned ones)
    orient each agent along its predicted final offset ``mean[:, -1] - obs[:, -1]``. ``goal`` reads
    the batch's ``scene`` inputs and computes only the real agents of ``mask`` (B, N; default all)."""
    heading = mean[:, -1] - obs[:, -1]
    real = torch.ones(obs.shape[0], obs.shape[2], dtype=torch.bool, device=obs.device) if mask is None else mask
    return model.to_positions(obs, get_sampler(sampler).sample(model, obs, g, k, gen, heading, scene, real))


class ModelPredictor:
    """A trained :class:`SSAGCN`; uses the batch's cached adjacency and scene inputs when present."""

    def __init__(self, model: SSAGCN, name: str = "ssagcn"):
        self.model = model.eval()
        self.name = name

    @torch.no_grad()
    def predict(self, batch: Batch, obs_len: int, k: int, sampler: str, gen: torch.Generator) -> Prediction:
        obs = batch.traj[:, :obs_len]
        g = self.model(obs, batch.mask, batch.adj, batch.scene)
        mean = self.model.to_positions(obs, g.mu)
        samples = (sample_positions(self.model, obs, g, mean, k, sampler, gen, batch.scene, batch.mask)
                   if k > 1 else None)
        return mean, samples


class ConstantVelocity:
    """Constant velocity from the last observed step (K=1). With ``heading_std``/``speed_std`` > 0
    it samples, per agent and sample, a rotation of the velocity ~ N(0, heading_std) radians and a
    speed factor ~ exp(N(0, speed_std)), kept over the horizon (the sampled CV baseline)."""

    def __init__(self, pred_len: int, heading_std: float = 0.0, speed_std: float = 0.0):
        self.pred_len = pred_len
        self.heading_std = heading_std
        self.speed_std = speed_std
        self.name = "cv" if heading_std == speed_std == 0 else "cv_sampled"

    def predict(self, batch: Batch, obs_len: int, k: int, sampler: str, gen: torch.Generator) -> Prediction:
        obs = batch.traj[:, :obs_len]
        last = obs[:, -1]  # (B, N, 2)
        vel = obs[:, -1] - obs[:, -2]
        steps = torch.arange(1, self.pred_len + 1, dtype=obs.dtype, device=obs.device)[:, None, None]
        mean = last[:, None] + steps * vel[:, None]
        if k <= 1 or (self.heading_std == 0 and self.speed_std == 0):
            return mean, None
        B, N = last.shape[:2]
        ang = torch.randn(k, B, N, generator=gen, device=obs.device) * self.heading_std
        scale = torch.exp(torch.randn(k, B, N, generator=gen, device=obs.device) * self.speed_std)
        c, s = torch.cos(ang), torch.sin(ang)
        vx, vy = vel[..., 0], vel[..., 1]
        rv = torch.stack([c * vx - s * vy, s * vx + c * vy], -1) * scale[..., None]  # (K, B, N, 2)
        samples = last[None, :, None] + steps[None] * rv[:, :, None]
        return mean, samples
