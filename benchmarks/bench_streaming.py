"""Latency of one StreamingPredictor.update, one thread, with a reference measured in the same run.

    OMP_NUM_THREADS=1 python benchmarks/bench_streaming.py [--checkpoint zara1] [--json FILE]

Synthetic walkers (constant velocity with a slow turn and noise, 0.4 s per update) for 10, 50 and
200 pedestrians; after a warm-up of 8 + 20 updates, ``--updates`` updates are timed one by one
(p50 / p99 in ms). Reference: the same forecasts rebuilt from scratch each update by passing the
last 8 frames' rows to ``Predictor.predict`` (the offline API); the two are checked to agree.
Target: p99 < 5 ms at 50 pedestrians.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from ssagcn.inference.predict import Predictor
from ssagcn.inference.streaming import StreamingPredictor

TARGET_MS = 5.0


def walkers(n: int, steps: int, seed: int = 0, side: float = 30.0) -> np.ndarray:
    """Positions (steps, n, 2): pedestrians in a ``side`` m square at 1.3 m/s, turning slowly."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, side, (n, 2))
    heading = rng.uniform(0, 2 * np.pi, n)
    turn = rng.normal(0, 0.05, n)
    out = np.empty((steps, n, 2))
    for t in range(steps):
        heading = heading + turn
        pos = pos + 0.4 * 1.3 * np.stack([np.cos(heading), np.sin(heading)], -1) + rng.normal(0, 0.02, (n, 2))
        out[t] = pos
    return out


def run(pred: Predictor, n: int, updates: int, samples: int, warmup: int = 28) -> dict[str, float]:
    traj = walkers(n, warmup + updates)
    ids = np.arange(n, dtype=np.float64)
    stream = StreamingPredictor(pred, samples=samples)
    t_stream, t_ref, max_diff = [], [], 0.0
    for t in range(len(traj)):
        det = np.column_stack([ids, traj[t]])
        t0 = time.perf_counter()
        out = stream.update(t, det)
        t1 = time.perf_counter()
        if t >= warmup:
            t_stream.append(t1 - t0)
            rows = np.concatenate([np.column_stack([np.full(n, s), ids, traj[s]]) for s in range(t - 7, t + 1)])
            t0 = time.perf_counter()
            ref = pred.predict(rows, samples=samples)
            t_ref.append(time.perf_counter() - t0)
            max_diff = max(max_diff, float(np.abs(ref.mean - out.mean).max()))
    s, r = np.array(t_stream) * 1e3, np.array(t_ref) * 1e3
    return {"pedestrians": n, "updates": updates, "stream_p50_ms": float(np.percentile(s, 50)),
            "stream_p99_ms": float(np.percentile(s, 99)), "predict_p50_ms": float(np.percentile(r, 50)),
            "predict_p99_ms": float(np.percentile(r, 99)), "ratio_p50": float(np.percentile(r, 50) / np.percentile(s, 50)),
            "max_mean_diff": max_diff}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default="zara1", help="zoo name or model file")
    ap.add_argument("--updates", type=int, default=300)
    ap.add_argument("--samples", type=int, default=0, help="samples per track drawn in each update")
    ap.add_argument("--pedestrians", type=int, nargs="+", default=[10, 50, 200])
    ap.add_argument("--json")
    args = ap.parse_args()
    torch.set_num_threads(1)
    pred = Predictor.from_checkpoint(args.checkpoint)
    rows = [run(pred, n, args.updates, args.samples) for n in args.pedestrians]
    print(f"StreamingPredictor.update, {args.updates} updates after warm-up, 1 thread, K={args.samples} samples, "
          f"model {args.checkpoint}")
    print("| pedestrians | update p50 ms | update p99 ms | Predictor.predict p50 ms | p99 ms | ratio (p50) | max |mean diff| |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['pedestrians']} | {r['stream_p50_ms']:.2f} | {r['stream_p99_ms']:.2f} | {r['predict_p50_ms']:.2f} | "
              f"{r['predict_p99_ms']:.2f} | {r['ratio_p50']:.1f}x | {r['max_mean_diff']:.1e} |")
    at50 = [r for r in rows if r["pedestrians"] == 50]
    if at50:
        ok = at50[0]["stream_p99_ms"] < TARGET_MS
        print(f"target p99 < {TARGET_MS:g} ms at 50 pedestrians: {at50[0]['stream_p99_ms']:.2f} ms ({'met' if ok else 'NOT met'})")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"target_p99_ms_at_50": TARGET_MS, "samples": args.samples, "rows": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
