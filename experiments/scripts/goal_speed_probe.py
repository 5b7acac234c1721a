"""Cost of candidate goal-heatmap shapes before any is trained: an untrained head of each shape on
the SDD model (cost does not depend on the weights), timed as benchmarks/bench_goal.py does, every
ratio against scene_halton in the same run (one thread).

    OMP_NUM_THREADS=1 python experiments/scripts/goal_speed_probe.py

Each shape is ``hidden,grid,slots,place,iters,refine``."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from bench_goal import split_times, stream_times  # noqa: E402
from ssagcn.checkpoints import build_model, load_model, save_model  # noqa: E402

SHAPES = ["16,24,20,learned,15,1", "16,16,20,learned,15,1", "12,16,20,learned,15,1", "16,16,0,kmeans,5,1",
          "16,16,0,kmeans,3,1", "8,16,20,learned,15,1"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--shapes", default=";".join(SHAPES))
    ap.add_argument("--updates", type=int, default=60)
    args = ap.parse_args()
    torch.set_num_threads(1)
    base, cfg, _ = load_model("sdd_goal_fast")
    tmp = Path(tempfile.mkdtemp())
    ref = None
    for i, shape in enumerate(args.shapes.split(";")):
        hidden, grid, slots, place, iters, refine = shape.split(",")
        goal = dataclasses.replace(cfg.goal, hidden=int(hidden), grid=int(grid), slots=int(slots), place=place,
                                   iters=int(iters), refine=int(refine), members=1)
        c = dataclasses.replace(cfg, goal=goal)
        model = build_model(c)
        model.load_state_dict({k: v for k, v in base.state_dict().items() if not k.startswith("sampler_heads")},
                              strict=False)
        path = tmp / f"shape{i}.pt"
        save_model(model, c, path)
        rows = split_times(str(path), reference=ref is None)
        ref = rows.get("scene_halton", ref)
        stream = stream_times(str(path), args.updates, reference=i == 0)
        own = rows[f"goal, r = {refine}"] if f"goal, r = {refine}" in rows else float("nan")
        print(f"{shape}: network {rows['heatmap network only (no k-means)'] / ref:5.1f}x, goal r={refine} "
              f"{own / ref:5.1f}x, stream p50 {stream['goal']['p50_ms']:.1f} p99 {stream['goal']['p99_ms']:.1f} ms"
              + (f" (scene_halton {ref:.3f} s, p99 {stream['scene_halton']['p99_ms']:.1f} ms)" if i == 0 else ""),
              flush=True)


if __name__ == "__main__":
    main()
