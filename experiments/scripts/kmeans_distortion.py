"""The weighted k-means' normalised distortion on a goal model's refined heatmaps: the reference for
the learned goals' training loss (ssagcn.training.goal.placement_distortion), docs/experiments.md,
"SDD: goals placed by the network".

    OMP_NUM_THREADS=1 python experiments/scripts/kmeans_distortion.py [--model sdd_goal] [--every 10] [--batches 6]

Reads every ``--every``-th of SDD train's size-sorted batches of 64 windows (``--batches`` of them),
refines the model's heatmap x3, places K=20 goals with ``weighted_kmeans`` (15 Lloyd iterations) and
prints the mean over agents of the expected squared world distance from a cell to its nearest goal
over the heatmap's variance, the quantity the learned goals are trained to lower.
"""

from __future__ import annotations

import argparse

import torch

from ssagcn.checkpoints import load_model
from ssagcn.data.batches import collate, size_sorted_chunks
from ssagcn.data.datasets.sdd import load_sdd, sdd_scene_bank
from ssagcn.sampling import GOAL, final_factor, goal_logits
from ssagcn.sampling.goal import refine_heatmap, weighted_kmeans


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default="sdd_goal")
    ap.add_argument("--every", type=int, default=10)
    ap.add_argument("--batches", type=int, default=6)
    args = ap.parse_args()
    torch.set_num_threads(1)
    model, cfg, _ = load_model(args.model)
    ws = load_sdd(cfg, "train")
    bank = sdd_scene_bank(ws.files, cfg)
    T = cfg.data.obs_len
    values = []
    for chunk in size_sorted_chunks(ws, 64)[:: args.every][: args.batches]:
        b = collate(ws, chunk, T, scenes=bank)
        obs = b.traj[:, :T]
        with torch.no_grad():
            g = model(obs, b.mask, b.adj, b.scene)
            heading = model.to_positions(obs, g.mu)[:, -1] - obs[:, -1]
            logits, M, points = goal_logits(model, obs, g, heading, b.scene, mask=b.mask)
            p, cells, cz = refine_heatmap(logits, points, GOAL.head(model).z, 3)
            goals = weighted_kmeans(p, cells, cz, 20)
            # world point of a goal z: obs[-1] + heading + F z (the cells' own affine map)
            origin = (obs[:, -1] + heading)[b.mask]
            world = origin[:, None] + torch.einsum("aij,akj->aki", final_factor(model, M)[b.mask], goals)
            nearest = ((cells[:, :, None] - world[:, None]) ** 2).sum(-1).min(-1).values
            mean = (p[..., None] * cells).sum(1, keepdim=True)
            variance = (p * ((cells - mean) ** 2).sum(-1)).sum(-1)
            values.append((p * nearest).sum(-1) / variance)
    v = torch.cat(values)
    print(f"{args.model}: k-means normalised distortion on its x3 refined heatmaps, {len(v)} train agents: "
          f"mean {v.mean().item():.4f}")


if __name__ == "__main__":
    main()
