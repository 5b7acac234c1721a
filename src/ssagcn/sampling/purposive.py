"""The learned purposive sampler (NPSN: Bae, Park and Jeon, "Non-Probability Sampling Network for
Stochastic Human Trajectory Prediction", CVPR 2022; not in the SSAGCN paper): a small network maps
each agent's observed motion and predicted final Gaussian to K points ``u`` in the unit square;
``z = ndtri(u)`` is applied, like the ``scene`` samplers, in the agent's heading frame and shared by
all predicted steps. Its head (``purposive.*`` settings) is trained by
:mod:`ssagcn.training.purposive` on a frozen model."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
from torch import nn

from ssagcn.models.ssagcn import SSAGCN, Gaussian2D
from ssagcn.sampling.base import Sampler, register_sampler
from ssagcn.models.graph import heading_frame, velocities
from ssagcn.sampling.noise import heading_scale

if TYPE_CHECKING:
    from ssagcn.config import Config


class PurposiveHead(nn.Module):
    """K sample points ``u`` per agent in the unit square (NPSN-style), from per-agent features
    (B, N, 2 * (obs_len - 1) + 4) built by :func:`purposive_features`."""

    #: NPSN keeps the points inside [0.01, 0.99]^2, i.e. |ndtri(u)| <= 2.33
    U_MIN, U_MAX = 0.01, 0.99

    def __init__(self, obs_len: int, samples: int, hidden: int):
        super().__init__()
        self.samples = samples
        self.net = nn.Sequential(
            nn.Linear(2 * (obs_len - 1) + 4, hidden), nn.ReLU(),
            nn.Linear(hidden, hidden), nn.ReLU(),
            nn.Linear(hidden, 2 * samples),
        )

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """``features`` (B, N, F) -> points ``u`` (K, B, N, 2) in [U_MIN, U_MAX]."""
        B, N, _ = features.shape
        u = torch.sigmoid(self.net(features)).clamp(self.U_MIN, self.U_MAX)
        return u.reshape(B, N, self.samples, 2).permute(2, 0, 1, 3)


def purposive_features(
    model: SSAGCN, obs: torch.Tensor, g: Gaussian2D, M: torch.Tensor, heading: torch.Tensor
) -> torch.Tensor:
    """Input of :class:`PurposiveHead` (B, N, 2 * (obs_len - 1) + 4), in network
    units (over ``model.input_scale``) and in each agent's heading frame, so rotation invariant: the
    observed displacements, the length of ``heading`` (the predicted final offset, as
    :func:`ssagcn.evaluation.predictors.sample_positions` passes it), and the three entries of the
    lower-triangular heading-frame factor of the final position under a shared draw (``M``
    (B, P, N, 2, 2) from :func:`heading_scale`, summed over steps for displacement targets), each
    through ``asinh``."""
    frame = heading_frame(heading)  # (B, N, 2, 2)
    total = M.sum(1) if model.cfg.target == "displacement" else M[:, -1]
    local = torch.einsum("bnij,btni->bntj", frame, velocities(obs)[:, 1:])
    along = (frame[..., :, 0] * heading).sum(-1, keepdim=True)
    C = frame.transpose(-1, -2) @ total
    B, N = obs.shape[0], obs.shape[2]
    feats = [local.reshape(B, N, -1), along, C[..., 0, 0, None], C[..., 1, 0, None], C[..., 1, 1, None]]
    # asinh: linear for ordinary motion, logarithmic for annotation jumps of hundreds of pixels,
    # which would otherwise saturate the sampler's outputs
    return torch.asinh(torch.cat(feats, -1) / model.cfg.input_scale)


def purposive_gaussians(
    model: SSAGCN, obs: torch.Tensor, g: Gaussian2D, k: int, heading: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """K samples (K, B, P, N, 2) in the Gaussians' space from the model's learned sampler, and its
    points ``u`` (K, B, N, 2); sample k of an agent is the same heading-frame quantile at every step.
    ``heading`` (B, N, 2): the predicted final offset."""
    PURPOSIVE.check(model, k)
    head = PURPOSIVE.head(model)
    M = heading_scale(g, heading)
    u = head(purposive_features(model, obs, g, M, heading))
    z = torch.special.ndtri(u)[:, :, None]  # (K, B, 1, N, 2): shared by all steps
    return g.mu.unsqueeze(0) + torch.einsum("bpnij,kbpnj->kbpni", M, z), u


class PurposiveSampler(Sampler):
    """K fixed points per agent from the trained :class:`PurposiveHead`; needs exactly its K."""

    name = section = "purposive"
    enabling_key = "purposive.samples"
    heading_frame = deterministic = True

    def has_head(self, cfg: Config) -> bool:
        return cfg.purposive.samples > 0

    def build_head(self, cfg: Config) -> PurposiveHead:
        head = PurposiveHead(cfg.model.obs_len, cfg.purposive.samples, cfg.purposive.hidden)
        head.cfg = cfg.purposive
        return head

    def check(self, model, k, scene=None):
        head = self.head(model)
        if k != head.samples:
            raise ValueError(f"this model's purposive sampler draws {head.samples} samples, not {k}: ask for "
                             f"{head.samples} (--samples {head.samples}), or for another K a sampler that draws any "
                             "number (--sampler scene_halton)")

    def sample(self, model, obs, g, k, gen, heading, scene, mask):
        return purposive_gaussians(model, obs, g, k, heading)[0]


PURPOSIVE = register_sampler(PurposiveSampler())
