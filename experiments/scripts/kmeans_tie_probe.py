#!/usr/bin/env python
"""How stable the goal sampler's weighted k-means is under float rounding of its inputs
(docs/samplers.md, "The k-means is sensitive to float rounding"): the heatmaps of the shipped
``zara1_goal`` on the first batches of zara1's val split are clustered into K=20 goals once as
they are and once with their world points moved rigidly (rotated by 0.7 rad about the origin,
rotated and shifted by (100, -50) m, or shifted by 1 mm), in float32 as the sampler computes. In exact
arithmetic the goals' z would not change. Reported: the share of agents whose goal set moves by
more than 1 mm (the K goals matched one to one by least world distance) and by more than 1 cm,
the largest such move, and the share whose goals are renumbered (same set, other order); then
the time of the k-means on these heatmaps with and without the tie rule (best of 3, one thread).

    OMP_NUM_THREADS=1 python experiments/scripts/kmeans_tie_probe.py [--batches 4]
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time

import numpy as np
import torch
from scipy.optimize import linear_sum_assignment

import ssagcn.sampling.goal as goal
from ssagcn.checkpoints import load_model
from ssagcn.data.datasets import load_split
from ssagcn.data.scenes import scene_bank
from ssagcn.evaluation.evaluate import evaluate
from ssagcn.evaluation.predictors import ModelPredictor
from ssagcn.resources import CHECKPOINT_DIR


def captured_heatmaps(batches: int) -> list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]]:
    """(p, world points, cells' z) of every weighted_kmeans call while zara1_goal scores the first
    ``batches`` batches of zara1's val split."""
    model, cfg, _ = load_model(CHECKPOINT_DIR / "goal" / "zara1.pt")
    seen: list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]] = []
    original = goal.weighted_kmeans

    class Enough(Exception):
        pass

    def capture(p, points, z, k, *args, **kwargs):
        seen.append((p.clone(), points.clone(), z.clone()))
        if len(seen) == batches:
            raise Enough
        return original(p, points, z, k, *args, **kwargs)

    goal.weighted_kmeans = capture
    try:
        with tempfile.TemporaryDirectory() as cache:
            ws = load_split(cfg.data, "val", cache_dir=cache)
            evaluate(ModelPredictor(model, point=cfg.eval.point), ws, cfg.data.obs_len, 20, "goal", 0,
                     scenes=scene_bank(ws.files, cfg))
    except Enough:
        pass
    finally:
        goal.weighted_kmeans = original
    return seen


def moves(a: torch.Tensor, b: torch.Tensor, points: torch.Tensor, z: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    """Per agent: the largest world distance between goals of ``a`` and ``b`` (A, K, 2) matched one to
    one (least total distance), and whether the numbering differs from that matching."""
    # a cell's world point is affine in its z: fit the map per agent from three cells
    Z = torch.cat([z, torch.ones(len(z), 1)], 1).double()
    sol = torch.linalg.lstsq(Z[None].expand(len(points), -1, -1), points.double()).solution  # (A, 3, 2)
    wa = torch.cat([a.double(), torch.ones(*a.shape[:2], 1, dtype=torch.float64)], -1) @ sol
    wb = torch.cat([b.double(), torch.ones(*b.shape[:2], 1, dtype=torch.float64)], -1) @ sol
    worst, renumbered = [], []
    for x, y in zip(wa.numpy(), wb.numpy()):
        d = np.linalg.norm(x[:, None] - y[None], axis=-1)
        r, c = linear_sum_assignment(d)
        worst.append(d[r, c].max())
        renumbered.append(bool((c != np.arange(len(c))).any()))
    return np.array(worst), np.array(renumbered)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batches", type=int, default=4)
    args = ap.parse_args()
    torch.set_num_threads(1)
    heatmaps = captured_heatmaps(args.batches)
    c, s = math.cos(0.7), math.sin(0.7)
    R = torch.tensor([[c, -s], [s, c]])
    perturb = {"rotated 0.7 rad": lambda x: x @ R.T,
               "rotated 0.7 rad, shifted (100, -50) m": lambda x: x @ R.T + torch.tensor([100.0, -50.0]),
               "shifted 1 mm": lambda x: x + torch.tensor([1e-3, 0.0])}
    agents = sum(len(p) for p, _, _ in heatmaps)
    print(f"zara1_goal, zara1 val, {agents} agents in {len(heatmaps)} batches, K=20, "
          f"{heatmaps[0][2].shape[0]} refined cells")
    for name, move in perturb.items():
        worst, renum = [], []
        for p, points, z in heatmaps:
            a = goal.weighted_kmeans(p, points, z, 20)
            b = goal.weighted_kmeans(p, move(points), z, 20)
            w, r = moves(a, b, points, z)
            worst.append(w)
            renum.append(r)
        w, r = np.concatenate(worst), np.concatenate(renum)
        print(f"{name}: goal set moved > 1 mm for {np.mean(w > 1e-3):.1%} of agents, > 1 cm for "
              f"{np.mean(w > 1e-2):.1%} (largest {w.max():.3f} m); renumbered {np.mean(r):.1%}")
    shipped = goal.KMEANS_TIE_BIAS
    for bias in (shipped, 0.0):
        goal.KMEANS_TIE_BIAS = bias
        best = math.inf
        for _ in range(3):
            start = time.perf_counter()
            for p, points, z in heatmaps:
                goal.weighted_kmeans(p, points, z, 20)
            best = min(best, time.perf_counter() - start)
        print(f"k-means time, KMEANS_TIE_BIAS={bias:g}: {best:.3f} s")
    goal.KMEANS_TIE_BIAS = shipped


if __name__ == "__main__":
    main()
