"""The sampler interface and registry: every way of choosing the K futures is one registered
:class:`Sampler`, dispatched the same way by evaluation, prediction, streaming and export."""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

import torch
from torch import nn

from ssagcn.models.ssagcn import SSAGCN, Gaussian2D

if TYPE_CHECKING:
    from ssagcn.config import Config
    from ssagcn.models.scene_attention import SceneInputs


class Sampler:
    """One way of choosing the K futures.

    ``section``: the config section of the trained head it needs (None: none); the head lives in
    ``model.sampler_heads[section]`` (attached by :func:`ssagcn.checkpoints.build_model`) and is trained in
    a second stage on a frozen model (``ssagcn train-sampler --kind NAME``); ``enabling_key``: the
    setting that is non-zero exactly when a config has the head; ``needs_scene``: it reads the
    scene's walkable maps; ``heading_frame``: it draws in each agent's heading frame; ``has_point``:
    it also gives a K=1 forecast (:meth:`point`, chosen with ``eval.point``); ``deterministic``: its
    samples do not depend on the random generator (a learned sampler's fixed points)."""

    name: str = ""
    section: str | None = None
    enabling_key: str = ""
    needs_scene: bool = False
    heading_frame: bool = False
    has_point: bool = False
    deterministic: bool = False

    def has_head(self, cfg: Config) -> bool:
        """Whether ``cfg`` describes a model with this sampler's head (False for head-less samplers)."""
        return False

    def build_head(self, cfg: Config) -> nn.Module:
        """The untrained head of ``cfg``'s settings (samplers with a ``section`` only)."""
        raise TypeError(f"sampler {self.name!r} has no trained head")

    def configure(self, head: nn.Module, cfg: Config) -> None:
        """Give a built ``head`` the test-time settings of ``cfg`` (``ssagcn set-sampler``)."""
        head.cfg = getattr(cfg, self.section)

    def head(self, model: SSAGCN) -> nn.Module:
        """``model``'s head of this sampler; ValueError naming the command that trains one."""
        if self.section is None or self.section not in model.sampler_heads:
            raise ValueError(f"sampler {self.name!r} needs a model trained with it (ssagcn train-sampler "
                             f"--kind {self.name}); this one has none")
        return model.sampler_heads[self.section]

    def check(self, model: SSAGCN, k: int, scene: "SceneInputs | None" = None) -> None:
        """ValueError unless ``model`` (and ``scene``, where given) can draw ``k`` samples this way."""
        if self.section is not None:
            self.head(model)

    def sample(self, model: SSAGCN, obs: torch.Tensor, g: Gaussian2D, k: int, gen: torch.Generator,
               heading: torch.Tensor, scene: "SceneInputs | None", mask: torch.Tensor) -> torch.Tensor:
        """K samples (K, B, P, N, 2) in the Gaussians' space; ``heading`` (B, N, 2) is each agent's
        predicted final offset, ``mask`` (B, N) its real agents."""
        raise NotImplementedError

    def point(self, model: SSAGCN, obs: torch.Tensor, g: Gaussian2D, heading: torch.Tensor,
              scene: "SceneInputs | None", mask: torch.Tensor) -> torch.Tensor:
        """The K=1 forecast (B, P, N, 2) in the Gaussians' space (samplers with ``has_point`` only)."""
        raise ValueError(f"sampler {self.name!r} has no K=1 forecast; eval.point must be 'mean' or one of "
                         f"{', '.join(n for n, s in REGISTRY.items() if s.has_point)}")

    def sample_and_point(self, model: SSAGCN, obs: torch.Tensor, g: Gaussian2D, k: int, gen: torch.Generator,
                         heading: torch.Tensor, scene: "SceneInputs | None", mask: torch.Tensor
                         ) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`sample` and :meth:`point` of the same inputs (a sampler overrides it to share the work)."""
        return self.sample(model, obs, g, k, gen, heading, scene, mask), self.point(model, obs, g, heading, scene, mask)


REGISTRY: dict[str, Sampler] = {}


def register_sampler(sampler: Sampler) -> Sampler:
    """Make ``sampler`` available by its name (``--sampler``, ``eval.sampler``): a non-empty name of
    letters, digits, ``_`` and ``-``, not taken."""
    if not isinstance(sampler.name, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_-]*", sampler.name):
        raise ValueError(f"a sampler needs a name of letters, digits, '_' and '-' (its class's `name`), "
                         f"got {sampler.name!r}")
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


def nonfinite_agents(x: torch.Tensor, samples: bool) -> torch.Tensor:
    """(B, N): the agents with a NaN or inf anywhere in ``x``, K samples (K, B, P, N, 2) with
    ``samples``, else one forecast (B, P, N, 2); one pass (``isfinite`` of the sum) where all is finite."""
    if bool(torch.isfinite(x.sum())):  # a NaN or inf anywhere makes the sum one
        return torch.zeros(x.shape[1 if samples else 0], x.shape[-2], dtype=torch.bool, device=x.device)
    bad = ~torch.isfinite(x).all(-1)  # (K, B, P, N) or (B, P, N)
    return (bad.any(0) if samples else bad).any(1)


def _shaped(out: torch.Tensor, shape: tuple[int, ...], sampler: str, what: str, g: Gaussian2D,
            real: torch.Tensor) -> torch.Tensor:
    """``out`` of a sampler's :meth:`Sampler.sample` (``what="samples"``) or :meth:`Sampler.point`,
    ValueError unless it is a tensor of ``shape`` (a sampler that drew more or fewer than the K asked
    would otherwise be scored as best-of-K) that is finite for the ``real`` agents (B, N) wherever
    their Gaussians ``g`` are (non-finite Gaussians are the model's, and its callers say so)."""
    noun = "samples" if what == "samples" else "a K=1 forecast"
    if not isinstance(out, torch.Tensor) or tuple(out.shape) != shape:
        got = f"of shape {tuple(out.shape)}" if isinstance(out, torch.Tensor) else f"as a {type(out).__name__}"
        layout = f"samples (K, B, P, N, 2) for K={shape[0]}" if what == "samples" else "a K=1 forecast (B, P, N, 2)"
        raise ValueError(f"sampler {sampler!r} returned {noun} {got}; it must return {layout}, a torch.Tensor of "
                         f"shape {shape}")
    bad = nonfinite_agents(out, what == "samples") & real
    if bool(bad.any()):
        finite = (torch.isfinite(g.mu).all(-1) & torch.isfinite(g.sigma).all(-1) & torch.isfinite(g.rho)).all(1)
        if bool(finite[bad].all()):
            raise ValueError(f"sampler {sampler!r} returned NaN or inf in {noun} of {int(bad.sum())} pedestrian(s) "
                             "whose Gaussians are finite: the sampler is at fault")
    return out


def sample_positions(
    model: SSAGCN, obs: torch.Tensor, g: Gaussian2D, mean: torch.Tensor, k: int, sampler: str, gen: torch.Generator,
    scene: "SceneInputs | None" = None, mask: torch.Tensor | None = None,
) -> torch.Tensor:
    """K samples (K, B, P, N, 2) in world positions; heading-frame samplers (and the learned ones)
    orient each agent along its predicted final offset ``mean[:, -1] - obs[:, -1]``. ``goal`` reads
    the batch's ``scene`` inputs and computes only the real agents of ``mask`` (B, N; default all)."""
    heading = mean[:, -1] - obs[:, -1]
    real = torch.ones(obs.shape[0], obs.shape[2], dtype=torch.bool, device=obs.device) if mask is None else mask
    draws = get_sampler(sampler).sample(model, obs, g, k, gen, heading, scene, real)
    return model.to_positions(obs, _shaped(draws, (k, *mean.shape), sampler, "samples", g, real))


def forecast_positions(
    model: SSAGCN, obs: torch.Tensor, g: Gaussian2D, mean: torch.Tensor, k: int, sampler: str, point: str,
    gen: torch.Generator, scene: "SceneInputs | None" = None, mask: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """The K=1 forecast (:func:`point_positions`) and, for ``k`` > 0, K samples
    (:func:`sample_positions`), in world positions; when both come from the same sampler it computes
    what they share once (:meth:`Sampler.sample_and_point`)."""
    if k <= 0 or point != sampler:
        samples = sample_positions(model, obs, g, mean, k, sampler, gen, scene, mask) if k > 0 else None
        return point_positions(model, obs, g, mean, point, scene, mask), samples
    heading = mean[:, -1] - obs[:, -1]
    real = torch.ones(obs.shape[0], obs.shape[2], dtype=torch.bool, device=obs.device) if mask is None else mask
    samples, best = get_sampler(sampler).sample_and_point(model, obs, g, k, gen, heading, scene, real)
    return (model.to_positions(obs, _shaped(best, tuple(mean.shape), sampler, "point", g, real)),
            model.to_positions(obs, _shaped(samples, (k, *mean.shape), sampler, "samples", g, real)))


def point_positions(
    model: SSAGCN, obs: torch.Tensor, g: Gaussian2D, mean: torch.Tensor, point: str,
    scene: "SceneInputs | None" = None, mask: torch.Tensor | None = None,
) -> torch.Tensor:
    """The K=1 forecast (B, P, N, 2) in world positions: ``mean`` (the Gaussians' means in world
    positions) for ``point="mean"``, else the sampler ``point``'s (:meth:`Sampler.point`), oriented
    like its samples along the predicted final offset."""
    if point == "mean":
        return mean
    heading = mean[:, -1] - obs[:, -1]
    real = torch.ones(obs.shape[0], obs.shape[2], dtype=torch.bool, device=obs.device) if mask is None else mask
    best = get_sampler(point).point(model, obs, g, heading, scene, real)
    return model.to_positions(obs, _shaped(best, tuple(mean.shape), point, "point", g, real))


def learned_samplers() -> list[Sampler]:
    """The registered samplers with a trained head."""
    return [s for s in REGISTRY.values() if s.section is not None]
