"""Predictors evaluated through the same code: the trained model and the constant-velocity baselines.

A predictor maps a padded :class:`~ssagcn.data.batches.Batch` to a :class:`Prediction`: its K=1
forecast, for ``k > 1`` K samples, and the Gaussians' mean, all in world coordinates.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import torch

from ssagcn.data.batches import Batch
from ssagcn.models.ssagcn import SSAGCN
from ssagcn.sampling import forecast_positions, get_sampler


class Prediction(NamedTuple):
    """``point``: the K=1 forecast (B, P, N, 2) that the K=1 metrics score (the Gaussians' mean, or
    e.g. the path toward the goal heatmap's goal); ``samples``: K samples (K, B, P, N, 2) for k > 1,
    else None; ``mean``: the Gaussians' mean (B, P, N, 2) (a baseline's: its one forecast)."""

    point: torch.Tensor
    samples: torch.Tensor | None
    mean: torch.Tensor


class Predictor(Protocol):
    name: str

    def predict(self, batch: Batch, obs_len: int, k: int, sampler: str, gen: torch.Generator) -> Prediction: ...

    def deterministic(self, k: int, sampler: str) -> bool:
        """Whether :meth:`predict` ignores the generator (every seed gives the same result)."""
        ...


class ModelPredictor:
    """A trained :class:`SSAGCN`; uses the batch's cached adjacency and scene inputs when present. Its
    K=1 forecast is ``point`` (a model config's ``eval.point``, :func:`ssagcn.sampling.forecast_positions`)."""

    def __init__(self, model: SSAGCN, name: str = "ssagcn", point: str = "mean"):
        self.model = model.eval()
        self.name = name
        self.point = point

    @torch.inference_mode()
    def predict(self, batch: Batch, obs_len: int, k: int, sampler: str, gen: torch.Generator) -> Prediction:
        obs = batch.traj[:, :obs_len]
        g = self.model(obs, batch.mask, batch.adj, batch.scene)
        mean = self.model.to_positions(obs, g.mu)
        point, samples = forecast_positions(self.model, obs, g, mean, k if k > 1 else 0, sampler, self.point, gen,
                                            batch.scene, batch.mask)
        return Prediction(point, samples, mean)

    def deterministic(self, k: int, sampler: str) -> bool:
        return k <= 1 or get_sampler(sampler).deterministic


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
            return Prediction(mean, None, mean)
        B, N = last.shape[:2]
        ang = torch.randn(k, B, N, generator=gen, device=obs.device) * self.heading_std
        scale = torch.exp(torch.randn(k, B, N, generator=gen, device=obs.device) * self.speed_std)
        c, s = torch.cos(ang), torch.sin(ang)
        vx, vy = vel[..., 0], vel[..., 1]
        rv = torch.stack([c * vx - s * vy, s * vx + c * vy], -1) * scale[..., None]  # (K, B, N, 2)
        samples = last[None, :, None] + steps[None] * rv[:, :, None]
        return Prediction(mean, samples, mean)

    def deterministic(self, k: int, sampler: str) -> bool:
        return k <= 1 or self.heading_std == self.speed_std == 0
