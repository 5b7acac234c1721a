"""How the K samples are drawn from the per-step Gaussians: one registry of :class:`Sampler`
classes (:func:`list_samplers`; an unknown ``--sampler`` lists them), chosen on val.

- :mod:`.noise`: ``independent``, ``shared``, ``sobol``, ``halton``, ``scene``, ``scene_halton``
  (standard-normal noise, the last two in each agent's heading frame);
- :mod:`.purposive`: ``purposive``, K points per agent from a learned network (NPSN-style);
- :mod:`.goal`: ``goal``, K goals of a learned heatmap read with the scene's walkable mask (and a
  K=1 forecast toward one goal, ``eval.point=goal``).

A learned sampler's head is configured by its own config section (``purposive.*``, ``goal.*``),
lives in ``model.sampler_heads`` and is trained in a second stage on a frozen model.
"""

from ssagcn.sampling.base import (REGISTRY, Sampler, forecast_positions, get_sampler, learned_samplers, list_samplers,
                                  point_positions, register_sampler, sample_positions)
from ssagcn.sampling.goal import (GOAL, GoalEnsemble, GoalHeatmap, final_factor, goal_gaussians, goal_heatmap, goal_logits,
                                  goal_point)
from ssagcn.sampling.noise import SAMPLERS, NoiseSampler, heading_frame, heading_scale, sample_gaussians
from ssagcn.sampling.purposive import PURPOSIVE, PurposiveHead, purposive_features, purposive_gaussians

__all__ = [
    "GOAL", "PURPOSIVE", "REGISTRY", "SAMPLERS", "GoalEnsemble", "GoalHeatmap", "NoiseSampler", "PurposiveHead",
    "Sampler", "final_factor", "forecast_positions", "get_sampler", "goal_gaussians", "goal_heatmap", "goal_logits",
    "goal_point", "heading_frame", "heading_scale", "learned_samplers", "list_samplers", "point_positions",
    "purposive_features", "purposive_gaussians", "register_sampler", "sample_gaussians", "sample_positions",
]
