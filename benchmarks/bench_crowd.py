"""Crowd scaling (issue 20): dense vs sparse neighbourhoods at N = 10, 100, 1,000, 10,000, one thread.

    OMP_NUM_THREADS=1 python benchmarks/bench_crowd.py [--checkpoint zara1] [--json results/bench_crowd.json]

Synthetic walkers at a constant density (0.22 pedestrians per square metre, the density of
bench_streaming.py's 200 pedestrians in a 30 m square; 1.3 m/s, turning slowly, 0.4 s per step),
so a radius neighbourhood holds about the same number of agents at every N. For each N and graph
(``dense``: graph.neighbours=dense; ``sparse``: graph.neighbours=radius at the model's graph.radius):

- ``StreamingPredictor.update`` latency (p50 / p99 over ``--updates`` timed updates after 8 + 4
  warm-up updates, fewer at N = 10,000), no samples, as wall clock and as the process's CPU time
  (``time.process_time``: on a shared machine the wall p99 also counts time other processes held
  the core);
- ``Predictor.predict`` on the last 8 frames with K=20 samples: wall time and the peak resident
  memory of a fresh subprocess (``resource.getrusage``), and its peak before the call. Linux
  carries a parent's peak into a child's ``ru_maxrss`` across fork and exec, so all the predict
  subprocesses run first, from the small parent (before any streaming run grows it).

The reference is the dense graph at the same N, in the same run: ratios are dense / sparse. Dense
at N = 10,000 is not run (one (8, N, N) float32 matrix is 3.2 GB and the forward holds several; it
used 11 GB and died before this change): its numbers are extrapolated as N^2 from the largest dense
N run (1,000) and marked ``estimated``. Targets: streaming p99 <= 25 ms at 1,000 and <= 250 ms at 10,000, predict at
10,000 within 2 GB resident, cost linear in N.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

from bench_streaming import walkers

from ssagcn.inference.predict import Predictor
from ssagcn.inference.streaming import StreamingPredictor

DENSITY = 200 / 30**2  #: pedestrians per square metre
SIZES = (10, 100, 1000, 10000)
TARGETS = {"stream_p99_ms": {1000: 25.0, 10000: 250.0}, "stream_cpu_p99_ms": {1000: 25.0, 10000: 250.0},
           "predict_peak_mb": {10000: 2048.0}}

PREDICT_SCRIPT = """
import json, resource, sys, time, dataclasses
import numpy as np, torch
sys.path.insert(0, {bench!r})
from bench_crowd import crowd
from ssagcn.inference.predict import Predictor
torch.set_num_threads(1)
n, mode, checkpoint = int(sys.argv[1]), sys.argv[2], sys.argv[3]
pred = Predictor.from_checkpoint(checkpoint)
pred.model.graph_cfg = dataclasses.replace(pred.model.graph_cfg, neighbours=mode)
traj = crowd(n, 8)
rows = np.concatenate([np.column_stack([np.full(n, t), np.arange(n), traj[t]]) for t in range(8)])
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
t0 = time.perf_counter()
fc = pred.predict(rows, samples=20)
seconds = time.perf_counter() - t0
assert fc.mean.shape == (n, 12, 2)
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({{"seconds": seconds, "peak_mb": peak, "before_mb": before}}))
"""


def crowd(n: int, steps: int, seed: int = 0) -> np.ndarray:
    """Positions (steps, n, 2) of ``n`` walkers (:func:`bench_streaming.walkers`) at :data:`DENSITY`."""
    return walkers(n, steps, seed, side=float(np.sqrt(n / DENSITY)))


def stream(pred: Predictor, n: int, updates: int, warmup: int = 12) -> dict[str, float]:
    """p50 / p99 (ms) of ``updates`` timed StreamingPredictor updates: wall clock and the process's
    CPU time (which leaves out the time other processes held the core)."""
    traj = crowd(n, warmup + updates, seed=1)
    ids = np.arange(n, dtype=np.float64)
    sp = StreamingPredictor(pred, samples=0)
    wall, cpu = [], []
    for t in range(len(traj)):
        det = np.column_stack([ids, traj[t]])
        t0, c0 = time.perf_counter(), time.process_time()
        out = sp.update(t, det)
        if t >= warmup:
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            assert len(out.ids) == n
    ms, cpu_ms = np.array(wall) * 1e3, np.array(cpu) * 1e3
    return {"stream_p50_ms": float(np.percentile(ms, 50)), "stream_p99_ms": float(np.percentile(ms, 99)),
            "stream_cpu_p50_ms": float(np.percentile(cpu_ms, 50)), "stream_cpu_p99_ms": float(np.percentile(cpu_ms, 99)),
            "updates": updates}


def predict(n: int, mode: str, checkpoint: str) -> dict[str, float]:
    """Predictor.predict in a fresh subprocess: seconds, peak and before-call resident MB."""
    script = PREDICT_SCRIPT.format(bench=str(Path(__file__).resolve().parent))
    out = subprocess.run([sys.executable, "-c", script, str(n), mode, checkpoint], capture_output=True, text=True,
                         check=True)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    return {"predict_s": res["seconds"], "predict_peak_mb": res["peak_mb"], "predict_before_mb": res["before_mb"]}


def estimate_dense(at: dict[str, float], n_from: int, n_to: int) -> dict[str, float]:
    """Dense numbers at ``n_to`` from those at ``n_from``, scaled as N^2 (memory above the baseline)."""
    f = (n_to / n_from) ** 2
    base = at["predict_before_mb"]
    return {"stream_p50_ms": at["stream_p50_ms"] * f, "stream_p99_ms": at["stream_p99_ms"] * f,
            "stream_cpu_p50_ms": at["stream_cpu_p50_ms"] * f, "stream_cpu_p99_ms": at["stream_cpu_p99_ms"] * f,
            "predict_s": at["predict_s"] * f, "predict_peak_mb": base + (at["predict_peak_mb"] - base) * f,
            "predict_before_mb": base, "updates": 0, "estimated": True}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default="zara1", help="zoo name or model file")
    ap.add_argument("--updates", type=int, default=100, help="timed updates per N (a third of it at N = 10,000)")
    ap.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    ap.add_argument("--json")
    args = ap.parse_args()
    torch.set_num_threads(1)
    pred = Predictor.from_checkpoint(args.checkpoint)
    base = pred.model.graph_cfg
    runs = [(n, mode) for n in args.sizes for mode in ("dense", "radius") if mode == "radius" or n <= 3000]
    predicted = {run: predict(*run, args.checkpoint) for run in runs}  # first: see the module doc
    rows: list[dict] = []
    for n in args.sizes:
        for mode in ("dense", "radius"):
            row = {"pedestrians": n, "graph": "dense" if mode == "dense" else "sparse", "radius": base.radius}
            if (n, mode) not in predicted:
                ref = max((r for r in rows if r["graph"] == "dense" and not r["estimated"]), key=lambda r: r["pedestrians"])
                row.update(estimate_dense(ref, ref["pedestrians"], n))
            else:
                pred.model.graph_cfg = dataclasses.replace(base, neighbours=mode)
                row.update(stream(pred, n, args.updates if n < 10000 else max(args.updates // 3, 10)))
                row.update(predicted[n, mode])
                row["estimated"] = False
            rows.append(row)
            print(f"N={n} {row['graph']}: update p50 {row['stream_p50_ms']:.2f} ms p99 {row['stream_p99_ms']:.2f} ms, "
                  f"predict {row['predict_s']:.3f} s peak {row['predict_peak_mb']:.0f} MB"
                  + (" (estimated)" if row["estimated"] else ""), flush=True)
    pred.model.graph_cfg = base
    print(f"\nmodel {args.checkpoint}, one thread, {DENSITY:.2f} pedestrians/m^2, sparse = graph.neighbours=radius, "
          f"radius {base.radius:g} m; ratio = dense / sparse at the same N, same run")
    print("| N | graph | update p50 ms | update p99 ms | CPU p50 ms | CPU p99 ms | predict s | predict peak MB | "
          "ratio p99 | ratio predict s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        dense = next(x for x in rows if x["pedestrians"] == r["pedestrians"] and x["graph"] == "dense")
        est = " (est.)" if r["estimated"] else ""
        print(f"| {r['pedestrians']:,} | {r['graph']}{est} | {r['stream_p50_ms']:.2f} | {r['stream_p99_ms']:.2f} | "
              f"{r['stream_cpu_p50_ms']:.2f} | {r['stream_cpu_p99_ms']:.2f} | {r['predict_s']:.3f} | {r['predict_peak_mb']:.0f} | {dense['stream_p99_ms'] / r['stream_p99_ms']:.2f}x | "
              f"{dense['predict_s'] / r['predict_s']:.2f}x |")
    sparse = {r["pedestrians"]: r for r in rows if r["graph"] == "sparse"}
    checks = []
    for key, goals in TARGETS.items():
        for n, goal in goals.items():
            if n in sparse:
                got = sparse[n][key]
                checks.append({"what": f"sparse {key} at N={n}", "target": goal, "got": got, "met": got <= goal})
    if 1000 in sparse and 10000 in sparse:
        growth = sparse[10000]["stream_p50_ms"] / sparse[1000]["stream_p50_ms"]
        checks.append({"what": "sparse update p50 growth 1,000 -> 10,000 (linear: 10)", "target": 10.0 * 1.5,
                       "got": growth, "met": growth <= 15.0})
    for c in checks:
        print(f"target {c['what']} <= {c['target']:g}: {c['got']:.2f} ({'met' if c['met'] else 'NOT met'})")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"checkpoint": args.checkpoint, "density_per_m2": DENSITY, "radius_m": base.radius,
                       "threads": 1, "rows": rows, "targets": checks}, fh, indent=1)


if __name__ == "__main__":
    main()
