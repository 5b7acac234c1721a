"""Samplers that draw standard-normal noise ``z`` (K, B, P, N, 2); a sample is ``mu + L z`` with
``L`` the Cholesky factor of each step's covariance, or its heading-frame factor
(:func:`heading_scale`).

- ``independent``: a fresh draw for every agent, step and sample (the paper's and Social-STGCNN's way).
- ``shared``: one draw per agent and sample, reused at all P steps: smooth trajectories whose
  marginal at each step is still the predicted Gaussian.
- ``sobol`` / ``halton``: like ``shared``, but the K draws of an agent are a randomly shifted
  (Cranley-Patterson) quasi-Monte Carlo point set mapped through the normal inverse CDF, which
  covers the distribution more evenly than K random draws (as NPSN did for this model family).
- ``scene`` / ``scene_halton``: like ``shared`` / ``halton``, but one draw per window and sample,
  shared by all its agents, applied in each agent's heading frame (first axis along its predicted
  final offset): sample k moves every agent to the same quantile along and across its own path
  ("everyone a little slower and to the left"). Every agent's marginal is still exactly its
  predicted Gaussian; only the coupling between agents differs, which matters for the joint protocol.
"""

from __future__ import annotations

import functools
from typing import Callable

import numpy as np
import torch

from ssagcn.models.graph import heading_frame
from ssagcn.models.ssagcn import Gaussian2D
from ssagcn.sampling.base import REGISTRY, Sampler, register_sampler

Shape = tuple[int, int, int, int]  # K, B, P, N
NoiseFn = Callable[[Shape, torch.Generator, torch.device], torch.Tensor]


def independent_noise(shape: Shape, gen: torch.Generator, device: torch.device) -> torch.Tensor:
    return torch.randn(*shape, 2, generator=gen, device=device)


def shared_noise(shape: Shape, gen: torch.Generator, device: torch.device) -> torch.Tensor:
    K, B, P, N = shape
    return torch.randn(K, B, 1, N, 2, generator=gen, device=device).expand(K, B, P, N, 2)


def _qmc_noise(base: torch.Tensor, shape: Shape, gen: torch.Generator, device: torch.device) -> torch.Tensor:
    K, B, P, N = shape
    shift = torch.rand(1, B, 1, N, 2, generator=gen, device=device)
    u = torch.remainder(base.to(device)[:, None, None, None, :] + shift, 1.0)
    u = u.clamp(1e-6, 1 - 1e-6)
    z = torch.special.ndtri(u)
    return z.expand(K, B, P, N, 2)


def sobol_noise(shape: Shape, gen: torch.Generator, device: torch.device) -> torch.Tensor:
    base = torch.quasirandom.SobolEngine(2, scramble=False).draw(shape[0])
    return _qmc_noise(base, shape, gen, device)


def radical_inverse(k: int, base: int) -> np.ndarray:
    """The van der Corput sequence in ``base``: point i (i = 0 .. k - 1) is i's base-``base``
    digits mirrored about the radix point (i = sum d_j b^j -> sum d_j b^(-j-1)), in float64."""
    i = np.arange(k, dtype=np.int64)
    out = np.zeros(k)
    scale = 1.0 / base
    while i.any():
        i, digit = np.divmod(i, base)
        out += digit * scale
        scale /= base
    return out


@functools.lru_cache(maxsize=16)
def _halton_points(k: int) -> torch.Tensor:
    """The first ``k`` points (k, 2) of the unscrambled 2-D Halton sequence, the radical inverses
    in bases 2 and 3, starting at (0, 0) as scipy's ``qmc.Halton(d=2, scramble=False)`` does (fixed,
    so built once per K). Read only; an ordinary tensor even when first asked for under
    ``torch.inference_mode`` (the forecast's), so that autograd may read it later."""
    with torch.inference_mode(False):
        return torch.from_numpy(np.stack([radical_inverse(k, 2), radical_inverse(k, 3)], -1)).float()


def halton_noise(shape: Shape, gen: torch.Generator, device: torch.device) -> torch.Tensor:
    return _qmc_noise(_halton_points(shape[0]), shape, gen, device)


def scene_noise(shape: Shape, gen: torch.Generator, device: torch.device) -> torch.Tensor:
    K, B, P, N = shape
    return torch.randn(K, B, 1, 1, 2, generator=gen, device=device).expand(K, B, P, N, 2)


def scene_halton_noise(shape: Shape, gen: torch.Generator, device: torch.device) -> torch.Tensor:
    K, B, P, N = shape
    return halton_noise((K, B, P, 1), gen, device).expand(K, B, P, N, 2)


#: the noise of each noise sampler
SAMPLERS: dict[str, NoiseFn] = {
    "independent": independent_noise,
    "shared": shared_noise,
    "sobol": sobol_noise,
    "halton": halton_noise,
    "scene": scene_noise,
    "scene_halton": scene_halton_noise,
}
#: the noise samplers that draw in each agent's heading frame
HEADING_FRAME = ("scene", "scene_halton")


def heading_scale(g: Gaussian2D, heading: torch.Tensor) -> torch.Tensor:
    """``M`` (B, P, N, 2, 2) with ``M M^T = Sigma`` whose second column is perpendicular to ``heading``
    (B, N, 2): the second noise coordinate moves an agent only across its path.

    ``M = L Q`` with ``L`` the lower-triangular factor of ``Sigma`` and ``Q`` the rotation that turns
    ``e1^T L = (a, b)`` (``e1`` the unit heading) onto ``(r, 0)``: then ``e1 . M[:, 1] = 0``,
    ``e1 . M[:, 0] = r > 0`` and, since ``det M = det L > 0``, ``e2 . M[:, 1] > 0``, so ``R^T M`` is the
    lower-triangular factor of ``R^T Sigma R`` (``R`` the heading frame), in closed form, exact when
    ``|rho|`` is close to 1 (a Cholesky of the rotated covariance may not be)."""
    # elementwise over (B, P, N): e1 = (c, s), L = [[sx, 0], [rho sy, sqrt(1 - rho^2) sy]]
    e1 = heading_frame(heading)[:, None, :, :, 0]  # (B, 1, N, 2)
    c, s = e1[..., 0], e1[..., 1]
    sx, sy, rho = g.sigma[..., 0], g.sigma[..., 1], g.rho
    l21, l22 = rho * sy, sy * torch.sqrt(1 - rho**2)
    a, b = c * sx + s * l21, s * l22
    r = torch.hypot(a, b)  # > 0: sigma >= sigma_min
    ca, cb = a / r, b / r  # Q = [[ca, -cb], [cb, ca]]
    return torch.stack([torch.stack([sx * ca, -sx * cb], -1),
                        torch.stack([l21 * ca + l22 * cb, l22 * ca - l21 * cb], -1)], -2)


class NoiseSampler(Sampler):
    """Gaussian samples from a noise generator (:data:`SAMPLERS`), in the heading frame or not."""

    def __init__(self, name: str, noise: NoiseFn, heading_frame: bool):
        self.name, self.noise, self.heading_frame = name, noise, heading_frame

    def draw(self, g: Gaussian2D, k: int, gen: torch.Generator, heading: torch.Tensor | None = None) -> torch.Tensor:
        """K samples (K, B, P, N, 2) in the Gaussians' space. ``heading`` (B, N, 2) orients a
        heading-frame sampler (default: each agent's mean at the last step)."""
        B, P, N, _ = g.mu.shape
        z = self.noise((k, B, P, N), gen, g.mu.device).to(g.mu.dtype)
        L = heading_scale(g, g.mu[:, -1] if heading is None else heading) if self.heading_frame else g.scale_tril()
        # mu + L z per sample, elementwise over the two columns of L (a product over an inner
        # dimension of 2 runs at a fraction of the CPU's speed)
        return g.mu + L[..., 0] * z[..., :1] + L[..., 1] * z[..., 1:]

    def sample(self, model, obs, g, k, gen, heading, scene, mask):
        return self.draw(g, k, gen, heading)


def sample_gaussians(
    g: Gaussian2D, k: int, sampler: str, gen: torch.Generator, heading: torch.Tensor | None = None
) -> torch.Tensor:
    """K samples (K, B, P, N, 2) of the noise sampler named ``sampler`` (see :meth:`NoiseSampler.draw`)."""
    spec = REGISTRY.get(sampler)
    if not isinstance(spec, NoiseSampler):
        raise ValueError(f"unknown noise sampler {sampler!r}; choose from {', '.join(SAMPLERS)}")
    return spec.draw(g, k, gen, heading)


for _name in sorted(SAMPLERS):
    register_sampler(NoiseSampler(_name, SAMPLERS[_name], _name in HEADING_FRAME))
