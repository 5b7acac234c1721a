"""``torch.no_grad`` against ``torch.inference_mode`` for the forecast (docs/speed.md, "Goal sampler"):
two ``StreamingPredictor`` streams of the same walkers, one forecasting as before (``forecast_scene``
under ``no_grad``) and one as now (``inference_mode``), updated alternately (which goes first
alternates too), one thread; prints p50 / p99 of each, the median per-update ratio and the largest
difference of their forecasts.

    OMP_NUM_THREADS=1 python experiments/scripts/inference_mode_ab.py [--updates 300] [--model sdd_goal_rt]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from bench_streaming import walkers  # noqa: E402

import ssagcn.inference.streaming as streaming  # noqa: E402
from ssagcn.data.datasets.sdd import DEFAULT_SDD_ROOT, sdd_scene  # noqa: E402
from ssagcn.inference.predict import Predictor, forecast_scene  # noqa: E402


def no_grad_forecast(*args, **kwargs):
    """``forecast_scene`` as it was: its body under ``torch.no_grad``."""
    with torch.no_grad():
        return forecast_scene.__wrapped__(*args, **kwargs)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--updates", type=int, default=300)
    ap.add_argument("--model", default="sdd_goal_rt", help="a zoo goal model of SDD")
    args = ap.parse_args()
    torch.set_num_threads(1)
    pred = Predictor.from_pretrained(args.model)
    plain = Predictor(pred.model, dataclasses.replace(pred.cfg, eval=dataclasses.replace(pred.cfg.eval, point="mean")),
                      pred.meta, pred.name)
    scene = sdd_scene(DEFAULT_SDD_ROOT, "coupa_1", image=False)
    w, h = scene.size
    warmup = 12
    traj = walkers(50, warmup + args.updates) * 20.0 + np.array([w / 2 - 300, h / 2 - 300])
    ids = np.arange(50, dtype=np.float64)
    for label, make in (("goal", lambda: streaming.StreamingPredictor(pred, samples=20, sampler="goal", scene=scene)),
                        ("scene_halton", lambda: streaming.StreamingPredictor(plain, samples=20, sampler="scene_halton"))):
        streams = {"no_grad": make(), "inference_mode": make()}
        times = {k: [] for k in streams}
        last = {}
        for t in range(len(traj)):
            for mode in list(streams)[:: 1 if t % 2 else -1]:
                streaming.forecast_scene = no_grad_forecast if mode == "no_grad" else forecast_scene
                t0 = time.perf_counter()
                last[mode] = streams[mode].update(t, np.column_stack([ids, traj[t]]))
                if t >= warmup:
                    times[mode].append((time.perf_counter() - t0) * 1e3)
        streaming.forecast_scene = forecast_scene
        a, b = np.array(times["no_grad"]), np.array(times["inference_mode"])
        diff = max(float(np.abs(last["no_grad"].mean - last["inference_mode"].mean).max()),
                   float(np.abs(last["no_grad"].samples - last["inference_mode"].samples).max()))
        print(f"{args.model}, {label}, 50 pedestrians, K=20, {args.updates} updates: no_grad p50 {np.median(a):.2f} "
              f"p99 {np.percentile(a, 99):.2f} ms | inference_mode p50 {np.median(b):.2f} p99 {np.percentile(b, 99):.2f} ms"
              f" | median ratio {np.median(b / a):.3f} | largest forecast difference {diff:.3g} px")


if __name__ == "__main__":
    main()
