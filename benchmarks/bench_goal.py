"""Cost of the scene-aware goal sampler, one thread, all timings in the same run.

    OMP_NUM_THREADS=1 python benchmarks/bench_goal.py [--json results/bench_goal.json]

K=20 samples for every agent of SDD val (1,578 trajectories, batches of 128 size-sorted windows,
collation excluded) from the zoo model ``sdd_goal``: the model's forward plus the sampler, for the
random ``scene_halton`` sampler (the reference), and the goal sampler with the heatmap refined
r = 1 and r = 3 times (``goal.refine``; the shipped file uses 3). Printed as seconds and as
ratios to ``scene_halton`` measured in this run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import torch

from ssagcn.checkpoints import load_model
from ssagcn.sampling import GOAL
from ssagcn.data.batches import collate, size_sorted_chunks
from ssagcn.sampling import sample_positions
from ssagcn.data.datasets.sdd import SDD_GOAL_CHECKPOINT, load_sdd, sdd_scene_bank
from timing import best_of

REPEATS = 3


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json")
    args = ap.parse_args()
    torch.set_num_threads(1)
    model, cfg, _ = load_model(SDD_GOAL_CHECKPOINT)
    ws = load_sdd(cfg, "val")
    bank = sdd_scene_bank(ws.files, cfg)
    T = cfg.data.obs_len
    batches = [collate(ws, c, T, scenes=bank) for c in size_sorted_chunks(ws, 128)]

    def run(sampler: str) -> None:
        with torch.no_grad():
            for b in batches:
                obs = b.traj[:, :T]
                g = model(obs, b.mask, b.adj, b.scene)
                mean = model.to_positions(obs, g.mu)
                sample_positions(model, obs, g, mean, 20, sampler, torch.Generator().manual_seed(0), b.scene, b.mask)

    rows = {"scene_halton": best_of(lambda: run("scene_halton"), REPEATS)}
    for r in (1, 3):
        GOAL.head(model).cfg = dataclasses.replace(cfg.goal, refine=r)
        rows[f"goal, r = {r}"] = best_of(lambda: run("goal"), REPEATS)
    ref = rows["scene_halton"]
    print(f"SDD val, {len(batches)} batches, K=20, one thread, best of {REPEATS}")
    for name, t in rows.items():
        print(f"  {name:14s} {t:7.3f} s   {t / ref:5.2f} x scene_halton")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"seconds": rows, "ratio_to_scene_halton": {k: v / ref for k, v in rows.items()}}, f, indent=1)


if __name__ == "__main__":
    main()
