"""Does Python's garbage collector make the streaming goal update's tail? A measurement, no choice.

    cd benchmarks && OMP_NUM_THREADS=1 python ../experiments/scripts/gc_probe.py [--updates 400]

The stream of ``bench_goal.py`` (``sdd_goal_rt``, 50 pedestrians, K=20, coupa_1's mask) updated
``--updates`` times after a warm-up; ``gc.callbacks`` time every collection. Prints the update's
p50 / p99, the collections per generation and their time, and the p99 of the updates in which no
collection ran: if the tail is the collector's, that p99 is far below the overall one.
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from bench_goal import DEFAULT_SDD_ROOT, PEDESTRIANS, PX_PER_M, Predictor, sdd_scene, walkers  # noqa: E402
from ssagcn.inference.streaming import StreamingPredictor  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--updates", type=int, default=400)
    ap.add_argument("--checkpoint", default="../src/ssagcn/assets/checkpoints/sdd_goal_rt.pt")
    args = ap.parse_args()
    pred = Predictor.from_checkpoint(args.checkpoint)
    scene = sdd_scene(DEFAULT_SDD_ROOT, "coupa_1", image=False)
    w, h = scene.size
    warmup = 12
    traj = walkers(PEDESTRIANS, warmup + args.updates) * PX_PER_M + np.array([w / 2 - 15 * PX_PER_M,
                                                                             h / 2 - 15 * PX_PER_M])
    ids = np.arange(PEDESTRIANS, dtype=np.float64)
    stream = StreamingPredictor(pred, samples=20, sampler="goal", scene=scene)
    runs: list[tuple[int, float]] = []  # (generation, ms) of each collection in the current update
    started = [0.0]

    def on_gc(phase: str, info: dict) -> None:
        if phase == "start":
            started[0] = time.perf_counter()
        else:
            runs.append((info["generation"], (time.perf_counter() - started[0]) * 1e3))

    gc.callbacks.append(on_gc)
    wall, collected = [], []
    for t in range(len(traj)):
        runs.clear()
        t0 = time.perf_counter()
        stream.update(t, np.column_stack([ids, traj[t]]))
        if t >= warmup:
            wall.append((time.perf_counter() - t0) * 1e3)
            collected.append(list(runs))
    gc.callbacks.remove(on_gc)
    wall_a = np.array(wall)
    p50, p99 = np.percentile(wall_a, [50, 99])
    print(f"{args.updates} updates, 50 pedestrians, K=20, one thread; {len(gc.get_objects())} objects tracked")
    print(f"  all updates           p50 {p50:7.2f} ms   p99 {p99:7.2f} ms")
    clean = np.array([w for w, c in zip(wall, collected) if not c])
    if len(clean):
        print(f"  without a collection  p50 {np.percentile(clean, 50):7.2f} ms   p99 {np.percentile(clean, 99):7.2f} ms"
              f"   ({len(clean)} updates)")
    for g in (0, 1, 2):
        ms = [m for c in collected for gen, m in c if gen == g]
        if ms:
            print(f"  generation {g}: {len(ms)} collections, median {np.median(ms):.3f} ms, max {max(ms):.3f} ms")
    top = np.argsort(wall_a)[-max(1, len(wall_a) // 50):]
    with_gc = sum(1 for i in top if collected[i])
    print(f"  slowest 2 % ({len(top)} updates): {with_gc} had a collection; their times "
          + ", ".join(f"{wall_a[i]:.1f}" for i in sorted(top, key=lambda i: wall_a[i])))


if __name__ == "__main__":
    main()
