"""The weighted k-means' normalised distortion on a goal model's refined heatmaps: the reference for
the learned goals' training loss (ssagcn.training.goal.placement_distortion), docs/experiments.md,
"SDD: goals placed by the network".

    OMP_NUM_THREADS=1 python experiments/scripts/kmeans_distortion.py [--model sdd_goal] [--every 10] [--batches 6]
        [--pool 1,3 --polish 0,1]

Reads every ``--every``-th of SDD train's size-sorted batches of 64 windows (``--batches`` of them),
refines the model's heatmap x3, places K=20 goals with ``weighted_kmeans`` (15 Lloyd iterations) and
prints the mean over agents of the expected squared world distance from a cell to its nearest goal
over the heatmap's variance, the quantity the learned goals are trained to lower. With ``--pool`` and
``--polish`` (comma-separated) it does so for each pooled k-means (``goal.pool``, ``goal.polish``)
and times the k-means of each (one thread, the same heatmaps).
"""

from __future__ import annotations

import argparse
import time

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
    ap.add_argument("--pool", default="1", help="goal.pool values, comma-separated")
    ap.add_argument("--polish", default="0", help="goal.polish values for pool > 1, comma-separated")
    args = ap.parse_args()
    settings = [(1, 0)] * ("1" in args.pool.split(",")) + [
        (int(a), int(b)) for a in args.pool.split(",") if a != "1" for b in args.polish.split(",")]
    torch.set_num_threads(1)
    model, cfg, _ = load_model(args.model)
    ws = load_sdd(cfg, "train")
    bank = sdd_scene_bank(ws.files, cfg)
    T = cfg.data.obs_len
    values = {st: [] for st in settings}
    seconds = dict.fromkeys(settings, 0.0)
    for chunk in size_sorted_chunks(ws, 64)[:: args.every][: args.batches]:
        b = collate(ws, chunk, T, scenes=bank)
        obs = b.traj[:, :T]
        with torch.no_grad():
            g = model(obs, b.mask, b.adj, b.scene)
            heading = model.to_positions(obs, g.mu)[:, -1] - obs[:, -1]
            logits, M, points = goal_logits(model, obs, g, heading, b.scene, mask=b.mask)
            p, cells, cz = refine_heatmap(logits, points, GOAL.head(model).z, 3)
            for pool, polish in settings:
                start = time.perf_counter()
                goals = weighted_kmeans(p, cells, cz, 20, pool=pool, polish=polish)
                seconds[pool, polish] += time.perf_counter() - start
                # world point of a goal z: obs[-1] + heading + F z (the cells' own affine map)
                origin = (obs[:, -1] + heading)[b.mask]
                world = origin[:, None] + torch.einsum("aij,akj->aki", final_factor(model, M)[b.mask], goals)
                nearest = ((cells[:, :, None] - world[:, None]) ** 2).sum(-1).min(-1).values
                mean = (p[..., None] * cells).sum(1, keepdim=True)
                variance = (p * ((cells - mean) ** 2).sum(-1)).sum(-1)
                values[pool, polish].append((p * nearest).sum(-1) / variance)
    for (pool, polish), v in values.items():
        v = torch.cat(v)
        print(f"{args.model}: k-means (pool {pool}, polish {polish}) normalised distortion on its x3 refined "
              f"heatmaps, {len(v)} train agents: mean {v.mean().item():.4f}; k-means {seconds[pool, polish]:.2f} s")


if __name__ == "__main__":
    main()
