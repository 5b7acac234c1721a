"""Cost of the scene-aware goal sampler, one thread, every ratio against a reference timed in the same run.

    OMP_NUM_THREADS=1 python benchmarks/bench_goal.py [--updates 60] [--json results/bench_goal.json]

1. Evaluating a split: K=20 samples for every agent of SDD val (1,578 trajectories, batches of 128
   size-sorted windows, collation excluded) from the zoo model ``sdd_goal``: the model's forward plus
   the sampler, for the random ``scene_halton`` sampler (the reference), the goal sampler with the
   heatmap refined r = 1 and r = 3 times (``goal.refine``; the shipped file uses 3), and the
   heatmap network alone (forward + ``goal_logits``, no k-means: the floor of any k-means
   replacement). Best of 3; target: goal at most 10x ``scene_halton``.
2. Streaming: ``StreamingPredictor.update`` with K=20 samples at 50 pedestrians (synthetic walkers
   of bench_streaming.py, 20 px per metre, inside coupa_1's image, whose mask the sampler reads),
   p50 / p99 over ``--updates`` updates after a warm-up of 8 + 4, for the goal sampler (r = 3) and,
   in the same run, ``scene_halton`` (the reference). Target: goal p99 <= 20 ms.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np
import torch

from bench_streaming import walkers
from ssagcn.checkpoints import load_model
from ssagcn.data.batches import collate, size_sorted_chunks
from ssagcn.inference.predict import Predictor
from ssagcn.sampling import GOAL, goal_logits, sample_positions
from ssagcn.data.datasets.sdd import (DEFAULT_SDD_ROOT, SDD_GOAL_CHECKPOINT, load_sdd, sdd_scene, sdd_scene_bank)
from ssagcn.inference.streaming import StreamingPredictor
from timing import best_of

REPEATS = 3
SPLIT_TARGET = 10.0  # x scene_halton
STREAM_TARGET_MS = 20.0  # p99 at 50 pedestrians
PEDESTRIANS = 50
PX_PER_M = 20.0


def split_times() -> dict[str, float]:
    """Seconds to sample SDD val per sampler (see the module docstring)."""
    model, cfg, _ = load_model(SDD_GOAL_CHECKPOINT)
    ws = load_sdd(cfg, "val")
    bank = sdd_scene_bank(ws.files, cfg)
    T = cfg.data.obs_len
    batches = [collate(ws, c, T, scenes=bank) for c in size_sorted_chunks(ws, 128)]

    def run(sampler: str | None) -> None:
        with torch.no_grad():
            for b in batches:
                obs = b.traj[:, :T]
                g = model(obs, b.mask, b.adj, b.scene)
                mean = model.to_positions(obs, g.mu)
                if sampler is None:
                    goal_logits(model, obs, g, mean[:, -1] - obs[:, -1], b.scene)
                else:
                    sample_positions(model, obs, g, mean, 20, sampler, torch.Generator().manual_seed(0), b.scene,
                                     b.mask)

    rows = {"scene_halton": best_of(lambda: run("scene_halton"), REPEATS),
            "heatmap network only (no k-means)": best_of(lambda: run(None), REPEATS)}
    for r in (1, 3):
        GOAL.head(model).cfg = dataclasses.replace(cfg.goal, refine=r)
        rows[f"goal, r = {r}"] = best_of(lambda: run("goal"), REPEATS)
    return rows


def stream_times(updates: int) -> dict[str, dict[str, float]]:
    """p50 / p99 ms of one update at 50 pedestrians, goal (r = 3) and scene_halton, K=20."""
    pred = Predictor.from_checkpoint(SDD_GOAL_CHECKPOINT)
    scene = sdd_scene(DEFAULT_SDD_ROOT, "coupa_1", image=False)
    w, h = scene.size
    warmup = 12
    traj = walkers(PEDESTRIANS, warmup + updates) * PX_PER_M + np.array([w / 2 - 15 * PX_PER_M, h / 2 - 15 * PX_PER_M])
    ids = np.arange(PEDESTRIANS, dtype=np.float64)
    out = {}
    for sampler in ("scene_halton", "goal"):
        stream = StreamingPredictor(pred, samples=20, sampler=sampler, scene=scene)
        times = []
        for t in range(len(traj)):
            t0 = time.perf_counter()
            stream.update(t, np.column_stack([ids, traj[t]]))
            if t >= warmup:
                times.append((time.perf_counter() - t0) * 1e3)
        out[sampler] = {"p50_ms": float(np.percentile(times, 50)), "p99_ms": float(np.percentile(times, 99)),
                        "updates": updates}
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--updates", type=int, default=60, help="timed streaming updates per sampler")
    ap.add_argument("--json")
    args = ap.parse_args()
    torch.set_num_threads(1)
    rows = split_times()
    ref = rows["scene_halton"]
    print(f"SDD val, K=20, one thread, best of {REPEATS}")
    for name, t in rows.items():
        print(f"  {name:34s} {t:7.3f} s   {t / ref:7.1f} x scene_halton")
    ratio = rows["goal, r = 3"] / ref
    print(f"target goal <= {SPLIT_TARGET:g}x scene_halton: {ratio:.1f}x ({'met' if ratio <= SPLIT_TARGET else 'NOT met'})")
    stream = stream_times(args.updates)
    print(f"StreamingPredictor.update, {PEDESTRIANS} pedestrians, K=20, {args.updates} updates, one thread")
    for name, s in stream.items():
        print(f"  {name:14s} p50 {s['p50_ms']:8.2f} ms   p99 {s['p99_ms']:8.2f} ms")
    p99 = stream["goal"]["p99_ms"]
    print(f"target goal p99 <= {STREAM_TARGET_MS:g} ms: {p99:.1f} ms ({'met' if p99 <= STREAM_TARGET_MS else 'NOT met'}); "
          f"{p99 / stream['scene_halton']['p99_ms']:.1f}x scene_halton's p99")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"seconds": rows, "ratio_to_scene_halton": {k: v / ref for k, v in rows.items()},
                       "split_target_ratio": SPLIT_TARGET, "streaming_50": stream,
                       "streaming_target_p99_ms": STREAM_TARGET_MS}, f, indent=1)


if __name__ == "__main__":
    main()
