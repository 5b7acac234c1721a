"""Fitting the goal sampler's path to its goals (``goal.bridge=conditional``,
:func:`ssagcn.sampling.goal.goal_values`) on a model's training windows. Not part of the SSAGCN
paper. Its own module because it reads windows (:mod:`ssagcn.data`), which the sampler registry
itself must not import."""

from __future__ import annotations

import torch

from ssagcn.data.batches import collate, size_sorted_chunks
from ssagcn.data.scenes import SceneBank
from ssagcn.data.windows import WindowSet
from ssagcn.models.ssagcn import SSAGCN
from ssagcn.sampling.goal import GOAL, position_factor, set_bridge
from ssagcn.sampling.noise import heading_scale


def fit_goal_bridge(model: SSAGCN, ws: WindowSet, obs_len: int, scenes: SceneBank | None = None,
                    batch_size: int = 128) -> dict[str, int | list[float]]:
    """Fit the goal sampler's conditional bridge (``goal.bridge=conditional``,
    :func:`ssagcn.sampling.goal.goal_values`) on the windows ``ws`` (the model's training data) and
    store it in its head. For every real agent, its true future's position quantiles
    ``w_t = S_t^-1 (x_t - mean_t)`` (:func:`~ssagcn.sampling.goal.position_factor`) are regressed on
    its endpoint's, ``z = w_P``, with an intercept, by least squares in float64: ``w_t ~ z A_t + b_t``,
    the conditional mean of a jointly Gaussian path given its end. The last step is fixed to
    ``A_P = I``, ``b_P = 0`` (the path ends at its goal; the fit gives that up to rounding). Only the
    frozen SSAGCN runs (``scenes`` are passed on only if it reads them). Returns the fit's agent count
    and the diagonal of each step's ``A_t`` (along and across the heading; for the file's meta)."""
    head = GOAL.head(model)
    xtx = torch.zeros(3, 3, dtype=torch.float64)
    xty = torch.zeros(3, model.cfg.pred_len * 2, dtype=torch.float64)
    agents, device = 0, next(model.parameters()).device
    was_training = model.training
    model.eval()
    with torch.no_grad():
        for chunk in size_sorted_chunks(ws, batch_size):
            b = collate(ws, chunk, obs_len, scenes if model.scene_att is not None else None,
                        centre=model.scene_att is None).to(device)
            obs, future = b.traj[:, :obs_len], b.traj[:, obs_len:]
            g = model(obs, b.mask, b.adj, b.scene)
            mean = model.to_positions(obs, g.mu)
            S = position_factor(model, heading_scale(g, mean[:, -1] - obs[:, -1]))
            w = torch.linalg.solve(S.double(), (future - mean).double().unsqueeze(-1)).squeeze(-1)  # (B, P, N, 2)
            w = w.permute(0, 2, 1, 3)[b.mask].cpu()  # (A, P, 2)
            x = torch.cat([w[:, -1], torch.ones_like(w[:, -1, :1])], 1)  # (A, 3)
            xtx += x.T @ x
            xty += x.T @ w.reshape(len(w), -1)
            agents += len(w)
    model.train(was_training)
    if agents < 3:
        raise ValueError(f"goal.bridge=conditional: the fit needs at least 3 agents, the training data has {agents}")
    weights = torch.linalg.solve(xtx, xty).reshape(3, -1, 2).permute(1, 0, 2)  # (P, 3, 2)
    weights[-1] = torch.eye(3, 2, dtype=weights.dtype)
    set_bridge(head, weights)
    gains = weights[:, :2].diagonal(dim1=-2, dim2=-1)
    return {"agents": agents, "gain_along": [round(float(v), 4) for v in gains[:, 0]],
            "gain_across": [round(float(v), 4) for v in gains[:, 1]]}
