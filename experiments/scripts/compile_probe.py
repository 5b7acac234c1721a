"""``torch.compile`` (Inductor, CPU) for a streaming update of the goal sampler (docs/speed.md,
"Goal sampler"): three ``StreamingPredictor`` streams of the same walkers at 50 pedestrians, K=20,
updated in turn (the order rotates), one thread:

- ``eager``: as shipped;
- ``networks``: the SSAGCN's forward (``nn.Module.compile``) and the goal heatmap network
  (``GoalHeatmap.forward_all``) compiled, ``dynamic=True`` (one graph for any number of agents);
- ``all``: the SSAGCN's forward and the whole sampler (``forecast_positions``: the heatmap's inputs,
  network, goals and paths) compiled, ``dynamic=True``.

Prints the warm-up seconds (the compilations), p50 / p99 of each, the median per-update ratio to
``eager`` and the largest difference of their forecasts.

    OMP_NUM_THREADS=1 python experiments/scripts/compile_probe.py [--updates 200] [--model sdd_goal_rt]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from bench_streaming import walkers  # noqa: E402

import ssagcn.inference.predict as predict  # noqa: E402
from ssagcn.data.datasets.sdd import DEFAULT_SDD_ROOT, sdd_scene  # noqa: E402
from ssagcn.inference.predict import Predictor  # noqa: E402
from ssagcn.inference.streaming import StreamingPredictor  # noqa: E402
from ssagcn.sampling import GOAL  # noqa: E402

EAGER_POSITIONS = predict.forecast_positions


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--updates", type=int, default=200)
    ap.add_argument("--model", default="sdd_goal_rt", help="a zoo goal model of SDD")
    args = ap.parse_args()
    torch.set_num_threads(1)
    scene = sdd_scene(DEFAULT_SDD_ROOT, "coupa_1", image=False)
    w, h = scene.size
    warmup = 12
    traj = walkers(50, warmup + args.updates) * 20.0 + np.array([w / 2 - 300, h / 2 - 300])
    ids = np.arange(50, dtype=np.float64)
    compiled_positions = torch.compile(EAGER_POSITIONS, dynamic=True)
    streams, positions = {}, {}
    for mode in ("eager", "networks", "all"):
        pred = Predictor.from_pretrained(args.model)  # its own model, so that compiling it touches no other stream
        if mode != "eager":
            pred.model.compile(dynamic=True)
        if mode == "networks":
            head = GOAL.head(pred.model)
            head.forward_all = torch.compile(head.forward_all, dynamic=True)
        streams[mode] = StreamingPredictor(pred, samples=20, sampler="goal", scene=scene)
        positions[mode] = compiled_positions if mode == "all" else EAGER_POSITIONS
    times: dict[str, list[float]] = {k: [] for k in streams}
    warm = dict.fromkeys(streams, 0.0)
    last = {}
    for t in range(len(traj)):
        order = list(streams)[t % 3:] + list(streams)[: t % 3]
        for mode in order:
            predict.forecast_positions = positions[mode]
            t0 = time.perf_counter()
            last[mode] = streams[mode].update(t, np.column_stack([ids, traj[t]]))
            dt = time.perf_counter() - t0
            if t >= warmup:
                times[mode].append(dt * 1e3)
            else:
                warm[mode] += dt
    predict.forecast_positions = EAGER_POSITIONS
    ref = np.array(times["eager"])
    for mode, v in times.items():
        v = np.array(v)
        diff = max(float(np.abs(last[mode].mean - last["eager"].mean).max()),
                   float(np.abs(last[mode].samples - last["eager"].samples).max()))
        print(f"{args.model}, {mode:8s} 50 pedestrians, K=20, {args.updates} updates: warm-up {warm[mode]:6.1f} s | "
              f"p50 {np.median(v):6.2f} p99 {np.percentile(v, 99):6.2f} ms | median ratio to eager "
              f"{np.median(v / ref):.3f} | largest forecast difference {diff:.3g} px")


if __name__ == "__main__":
    main()
