"""How the K samples are drawn from the per-step Gaussians (selectable, chosen on val).

Each sampler returns standard-normal noise ``z`` of shape (K, B, P, N, 2); a sample is
``mu + L z`` with ``L`` the Cholesky factor of each step's covariance.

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
- ``purposive``: K points per agent chosen by a learned network (NPSN-style, :mod:`ssagcn.purposive`;
  only for a model trained with one), applied like ``shared`` in the agent's heading frame.
- ``goal``: K points per agent from a learned, scene-aware heatmap over its final Gaussian, reduced
  to K by weighted k-means (:mod:`ssagcn.goal`; only for a model trained with one, and it needs the
  scene's walkable mask), applied like ``purposive``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable

import torch
import torch.nn.functional as F
from scipy.stats import qmc

from .graph import velocities
from .model import SSAGCN, Gaussian2D

if TYPE_CHECKING:
    from .scene import SceneInputs

Shape = tuple[int, int, int, int]  # K, B, P, N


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


def halton_noise(shape: Shape, gen: torch.Generator, device: torch.device) -> torch.Tensor:
    base = torch.from_numpy(qmc.Halton(d=2, scramble=False).random(shape[0])).float()
    return _qmc_noise(base, shape, gen, device)


def scene_noise(shape: Shape, gen: torch.Generator, device: torch.device) -> torch.Tensor:
    K, B, P, N = shape
    return torch.randn(K, B, 1, 1, 2, generator=gen, device=device).expand(K, B, P, N, 2)


def scene_halton_noise(shape: Shape, gen: torch.Generator, device: torch.device) -> torch.Tensor:
    K, B, P, N = shape
    return halton_noise((K, B, P, 1), gen, device).expand(K, B, P, N, 2)


SAMPLERS: dict[str, Callable[[Shape, torch.Generator, torch.device], torch.Tensor]] = {
    "independent": independent_noise,
    "shared": shared_noise,
    "sobol": sobol_noise,
    "halton": halton_noise,
    "scene": scene_noise,
    "scene_halton": scene_halton_noise,
}
HEADING_FRAME = {"scene", "scene_halton"}
#: the learned sampler's name (needs a model with ``model.purposive``)
PURPOSIVE = "purposive"
#: the goal sampler's name (needs a model with ``model.goal`` and the batch's walkable maps)
GOAL = "goal"
#: the learned samplers, each named after the SSAGCN attribute that holds it
LEARNED = (PURPOSIVE, GOAL)
#: every sampler name, for messages and checks
SAMPLER_NAMES = sorted(SAMPLERS) + list(LEARNED)


def heading_scale(g: Gaussian2D, heading: torch.Tensor) -> torch.Tensor:
    """``M`` (B, P, N, 2, 2) with ``M M^T = Sigma`` whose second column is perpendicular to ``heading``
    (B, N, 2): the second noise coordinate moves an agent only across its path.

    ``M = R C`` with ``R`` the heading frame and ``C`` the lower-triangular factor of ``R^T Sigma R``,
    computed in closed form from ``A = R^T L`` (a 2x2 rotation of ``A``'s columns zeroes ``A[0, 1]``),
    which stays exact when ``|rho|`` is close to 1 (a Cholesky of the rotated covariance may not)."""
    R = heading_frame(heading)[:, None]  # (B, 1, N, 2, 2), columns e1, e2
    A = R.transpose(-1, -2) @ g.scale_tril()
    a, b, c, d = A[..., 0, 0], A[..., 0, 1], A[..., 1, 0], A[..., 1, 1]
    r = torch.sqrt(a**2 + b**2)  # > 0: sigma >= sigma_min
    C = torch.stack([torch.stack([r, torch.zeros_like(r)], -1),
                     torch.stack([(c * a + d * b) / r, (a * d - b * c).abs() / r], -1)], -2)
    return R @ C


def sample_gaussians(
    g: Gaussian2D, k: int, sampler: str, gen: torch.Generator, heading: torch.Tensor | None = None
) -> torch.Tensor:
    """K samples (K, B, P, N, 2) in the Gaussians' space. ``heading`` (B, N, 2) orients the
    heading-frame samplers (default: each agent's mean at the last step)."""
    if sampler not in SAMPLERS:
        raise ValueError(f"unknown sampler {sampler!r}; choose from {SAMPLER_NAMES}")
    B, P, N, _ = g.mu.shape
    z = SAMPLERS[sampler]((k, B, P, N), gen, g.mu.device).to(g.mu.dtype)
    if sampler in HEADING_FRAME:
        L = heading_scale(g, g.mu[:, -1] if heading is None else heading)
    else:
        L = g.scale_tril()
    return g.mu.unsqueeze(0) + torch.einsum("bpnij,kbpnj->kbpni", L, z)


def heading_frame(heading: torch.Tensor) -> torch.Tensor:
    """Rotation (..., 2, 2) with columns e1 (along ``heading`` (..., 2); the x axis where it is
    zero) and e2 (e1 turned by +90 degrees)."""
    norm = heading.norm(dim=-1, keepdim=True)
    e1 = torch.where(norm > 1e-6, heading / norm.clamp_min(1e-6), torch.tensor([1.0, 0.0], dtype=heading.dtype))
    return torch.stack([e1, torch.stack([-e1[..., 1], e1[..., 0]], -1)], -1)


def purposive_features(
    model: SSAGCN, obs: torch.Tensor, g: Gaussian2D, M: torch.Tensor, heading: torch.Tensor
) -> torch.Tensor:
    """Input of :class:`~ssagcn.model.PurposiveSampler` (B, N, 2 * (obs_len - 1) + 4), in network
    units (over ``model.input_scale``) and in each agent's heading frame, so rotation invariant: the
    observed displacements, the length of ``heading`` (the predicted final offset, as
    :func:`ssagcn.predictors.sample_positions` passes it), and the three entries of the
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


def check_purposive(model: SSAGCN, k: int) -> None:
    """ValueError unless ``model`` has a learned sampler of ``k`` points."""
    if model.purposive is None:
        raise ValueError(f"sampler {PURPOSIVE!r} needs a model trained with a purposive sampler "
                         "(ssagcn train-sampler); this one has none")
    if k != model.purposive.samples:
        raise ValueError(f"this model's purposive sampler draws {model.purposive.samples} samples, not {k}")


def purposive_gaussians(
    model: SSAGCN, obs: torch.Tensor, g: Gaussian2D, k: int, heading: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """K samples (K, B, P, N, 2) in the Gaussians' space from the model's learned sampler, and its
    points ``u`` (K, B, N, 2); sample k of an agent is the same heading-frame quantile at every step.
    ``heading`` (B, N, 2): the predicted final offset."""
    check_purposive(model, k)
    M = heading_scale(g, heading)
    u = model.purposive(purposive_features(model, obs, g, M, heading))
    z = torch.special.ndtri(u)[:, :, None]  # (K, B, 1, N, 2): shared by all steps
    return g.mu.unsqueeze(0) + torch.einsum("bpnij,kbpnj->kbpni", M, z), u


def final_factor(model: SSAGCN, M: torch.Tensor) -> torch.Tensor:
    """(B, N, 2, 2): the final position's offset from its mean under a shared draw z is ``F z``
    (``M`` summed over steps for displacement targets, its last step for offsets)."""
    return M.sum(1) if model.cfg.target == "displacement" else M[:, -1]


def check_goal(model: SSAGCN, scene: "SceneInputs | None") -> None:
    """ValueError unless ``model`` has a goal sampler and ``scene`` carries its walkable maps."""
    if model.goal is None:
        raise ValueError(f"sampler {GOAL!r} needs a model trained with a goal sampler "
                         "(ssagcn train-sampler --kind goal); this one has none")
    if scene is None or scene.walkable is None:
        raise ValueError(f"sampler {GOAL!r} reads the scene's walkable mask; pass the batch's scene inputs "
                         "(built from the model's config, e.g. ssagcn.scene.scene_bank or ssagcn.sdd.sdd_scene_bank)")
    want = model.goal.map_channels
    if scene.walkable.shape[1] != want:
        raise ValueError(f"sampler {GOAL!r}: the scene inputs carry {scene.walkable.shape[1]} map channels but the "
                         f"model reads {want} (model.goal_classes={list(model.cfg.goal_classes)}); build them from "
                         "this model's config")


def goal_logits(
    model: SSAGCN, obs: torch.Tensor, g: Gaussian2D, heading: torch.Tensor, scene: "SceneInputs",
    per_member: bool = False,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The goal heatmap's logits (B, N, Q) over the cells z_q of ``model.goal.z`` (Q, 2) (with
    ``per_member``: each ensemble member's, (E, B, N, Q)), the heading-frame factors ``M``
    (B, P, N, 2, 2) and the cells' world points (B, N, Q, 2): cell q is the final position
    ``obs[:, -1] + heading + F z_q`` (``heading`` the predicted final offset, ``F`` from
    :func:`final_factor`), whose walkable-mask values the heatmap reads (with ``model.goal.path``
    = n > 0 also at the points ``obs[:, -1] + i / (n + 1) (point - obs[:, -1])``, i = 1 .. n)."""
    M = heading_scale(g, heading)
    points = (obs[:, -1] + heading)[:, :, None] + torch.einsum("bnij,qj->bnqi", final_factor(model, M), model.goal.z)
    n = model.goal.path
    last = obs[:, -1][:, :, None]
    maps = torch.cat([scene.walkable_at(points)] + [scene.walkable_at(last + i / (n + 1) * (points - last))
                                                    for i in range(1, n + 1)], 2)
    inputs = (purposive_features(model, obs, g, M, heading), maps)
    return (model.goal.member_logits(*inputs) if per_member else model.goal(*inputs)), M, points


def weighted_kmeans(p: torch.Tensor, points: torch.Tensor, z: torch.Tensor, k: int, iters: int = 15) -> torch.Tensor:
    """K centres per agent, as noise z (A, K, 2), of the cells ``z`` (Q, 2) weighted by ``p`` (A, Q),
    clustered by the distance of their world ``points`` (A, Q, 2): farthest-first initialisation
    from the most likely cell (deterministic), then Lloyd iterations; the centres are sorted by
    their probability mass, largest first. Since ``points`` are an affine map of ``z`` per agent, a
    centre's mean cell maps to its mean world point. Batched for speed: the points are centred per
    agent, the nearest centre is the argmin of ``|c|^2 - 2 x.c`` (one batched matrix product) and the
    sums are ``scatter_add`` over the cells' assignments (chosen on SDD val, docs/experiments.md)."""
    A, Q = p.shape
    rows = torch.arange(A, device=p.device)
    j = p.argmax(1)
    chosen = [j]
    d = ((points - points[rows, j][:, None]) ** 2).sum(-1)
    for _ in range(1, k):
        j = (p * d).argmax(1)
        chosen.append(j)
        d = torch.minimum(d, ((points - points[rows, j][:, None]) ** 2).sum(-1))
    idx = torch.stack(chosen, 1)[..., None].expand(-1, -1, 2)  # (A, K, 2)
    zz = z.expand(A, -1, -1)
    centre = points.mean(1, keepdim=True)
    x = points - centre  # centred world points: small numbers for the expanded distance
    cw = torch.gather(points, 1, idx) - centre
    cz = torch.gather(zz, 1, idx)
    px, pz = p[..., None] * x, p[..., None] * zz
    mass = p.new_zeros(A, k)
    for _ in range(iters):
        assign = torch.baddbmm((cw**2).sum(-1)[:, None], x, cw.transpose(1, 2), alpha=-2).argmin(-1)  # (A, Q)
        at = assign[..., None].expand(-1, -1, 2)
        mass = p.new_zeros(A, k).scatter_add_(1, assign, p)
        keep = mass[..., None] > 1e-12
        safe = mass[..., None].clamp_min(1e-12)
        cw = torch.where(keep, p.new_zeros(A, k, 2).scatter_add_(1, at, px) / safe, cw)
        cz = torch.where(keep, p.new_zeros(A, k, 2).scatter_add_(1, at, pz) / safe, cz)
    order = mass.argsort(1, descending=True)
    return torch.gather(cz, 1, order[..., None].expand(-1, -1, 2))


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


def goal_gaussians(
    model: SSAGCN, obs: torch.Tensor, g: Gaussian2D, k: int, heading: torch.Tensor, scene: "SceneInputs | None",
    mask: torch.Tensor,
) -> torch.Tensor:
    """K samples (K, B, P, N, 2) in the Gaussians' space from the model's goal sampler: the K
    weighted k-means centres (:func:`weighted_kmeans`) of its heatmap, sharpened by
    ``model.cfg.goal_temperature`` and refined ``model.cfg.goal_refine`` times
    (:func:`refine_heatmap`), each the same heading-frame quantile at every step; sample k is an
    agent's k-th most likely goal. Padded agents (``mask`` (B, N) False) get z = 0."""
    check_goal(model, scene)
    logits, M, points = goal_logits(model, obs, g, heading, scene)
    B, N, _ = logits.shape
    tempered = logits[mask] / model.cfg.goal_temperature  # (A, Q), real agents only
    p, cells, cz = refine_heatmap(tempered, points[mask], model.goal.z, model.cfg.goal_refine)
    z = torch.zeros(B, N, k, 2, dtype=g.mu.dtype, device=g.mu.device)
    z[mask] = weighted_kmeans(p, cells, cz, k)
    return g.mu.unsqueeze(0) + torch.einsum("bpnij,kbpnj->kbpni", M, z.permute(2, 0, 1, 3)[:, :, None])


# ----------------------------------------------------------------------------- the sampler registry


class Sampler:
    """One way of choosing the K futures, as evaluate, predict, streaming and export dispatch it.

    ``head``: the attribute of :class:`SSAGCN` holding the trained network it needs (None: none);
    ``needs_scene``: it reads the scene's walkable maps; ``config_key``: the model-config field that
    is non-zero when a model has the head (checked when a config is validated)."""

    name: str = ""
    head: str | None = None
    needs_scene: bool = False
    config_key: str | None = None

    def check(self, model: SSAGCN, k: int, scene: "SceneInputs | None" = None) -> None:
        """ValueError unless ``model`` (and ``scene``) can draw ``k`` samples this way."""
        if self.head is not None and getattr(model, self.head, None) is None:
            raise ValueError(f"sampler {self.name!r} needs a model trained with it (ssagcn train-sampler "
                             f"--kind {self.name}); this one has none")

    def sample(self, model: SSAGCN, obs: torch.Tensor, g: Gaussian2D, k: int, gen: torch.Generator,
               heading: torch.Tensor, scene: "SceneInputs | None", mask: torch.Tensor) -> torch.Tensor:
        """K samples (K, B, P, N, 2) in the Gaussians' space; ``heading`` (B, N, 2) is each agent's
        predicted final offset."""
        raise NotImplementedError


class NoiseSampler(Sampler):
    """Gaussian samples from a noise generator (:data:`SAMPLERS`), in the heading frame or not."""

    def __init__(self, name: str):
        self.name = name

    def sample(self, model, obs, g, k, gen, heading, scene, mask):
        return sample_gaussians(g, k, self.name, gen, heading)


class PurposiveSampler(Sampler):
    """The learned purposive sampler (NPSN-style, :mod:`ssagcn.purposive`): K fixed points."""

    name, head, config_key = PURPOSIVE, "purposive", "purposive_samples"

    def check(self, model, k, scene=None):
        check_purposive(model, k)

    def sample(self, model, obs, g, k, gen, heading, scene, mask):
        return purposive_gaussians(model, obs, g, k, heading)[0]


class GoalSampler(Sampler):
    """The scene-aware goal sampler (:mod:`ssagcn.goal`): K goals of a heatmap read with the mask."""

    name, head, needs_scene, config_key = GOAL, "goal", True, "goal_grid"

    def check(self, model, k, scene=None):
        if model.goal is None:
            super().check(model, k)
        if scene is not None:
            check_goal(model, scene)

    def sample(self, model, obs, g, k, gen, heading, scene, mask):
        return goal_gaussians(model, obs, g, k, heading, scene, mask)


REGISTRY: dict[str, Sampler] = {}


def register_sampler(sampler: Sampler) -> Sampler:
    """Make ``sampler`` available by its name (``--sampler``, ``eval.sampler``)."""
    if sampler.name in REGISTRY:
        raise ValueError(f"a sampler {sampler.name!r} is registered already")
    REGISTRY[sampler.name] = sampler
    return sampler


def get_sampler(name: str) -> Sampler:
    if name not in REGISTRY:
        raise ValueError(f"unknown sampler {name!r}; choose from {', '.join(REGISTRY)}")
    return REGISTRY[name]


def list_samplers() -> list[str]:
    return list(REGISTRY)


for _name in sorted(SAMPLERS):
    register_sampler(NoiseSampler(_name))
register_sampler(PurposiveSampler())
register_sampler(GoalSampler())
