"""Cost of the scene-aware goal sampler, one thread, every ratio against a reference timed in the same run.

    OMP_NUM_THREADS=1 python benchmarks/bench_goal.py [--updates 60] [--checkpoint F,...] [--json results/bench_goal.json]

``--checkpoint`` names the goal-sampler files (default the zoo models ``sdd_goal``, ``sdd_goal_fast`` and ``sdd_goal_rt``),
each timed against the same ``scene_halton`` reference, timed once per run with the first file's SSAGCN.

1. Evaluating a split: K=20 samples for every agent of SDD val (1,578 trajectories, batches of 128
   size-sorted windows, collation excluded) from the zoo model ``sdd_goal``: the model's forward plus
   the sampler, for the random ``scene_halton`` sampler (the reference), the goal sampler with the
   heatmap refined r = 1 and r = 3 times (``goal.refine``; the shipped file uses 3), and the
   heatmap network alone (forward + ``goal_logits``, no k-means: the floor of any k-means
   replacement). Best of 3; target: goal at most 10x ``scene_halton``.
2. Streaming: ``StreamingPredictor.update`` with K=20 samples at 50 pedestrians (synthetic walkers
   of bench_streaming.py, 20 px per metre, inside coupa_1's image, whose mask the sampler reads),
   p50 / p99 over ``--updates`` updates after a warm-up of 8 + 4, for the goal sampler (its own
   settings, K=1 toward the goal as the file says) and ``scene_halton`` with the Gaussians' mean as
   K=1 (the reference), the two updated alternately, so that the median per-update ratio holds on
   a shared machine. Target: goal p99 <= 20 ms. Each update's CPU time (``time.process_time``) is
   recorded too: on a shared machine the wall clock also counts the time other processes hold the
   core, the CPU time only this process's own work.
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
from ssagcn.resources import display_path
from ssagcn.data.batches import collate, size_sorted_chunks
from ssagcn.inference.predict import Predictor
from ssagcn.sampling import GOAL, goal_logits, sample_positions
from ssagcn.data.datasets.sdd import (DEFAULT_SDD_ROOT, SDD_GOAL_CHECKPOINT, load_sdd, sdd_scene, sdd_scene_bank)
from ssagcn.inference.streaming import StreamingPredictor
from ssagcn.zoo import resolve
from timing import best_of

REPEATS = 3
SPLIT_TARGET = 10.0  # x scene_halton
STREAM_TARGET_MS = 20.0  # p99 at 50 pedestrians
PEDESTRIANS = 50
PX_PER_M = 20.0


def split_times(path: str, reference: bool = True) -> dict[str, float]:
    """Seconds to sample SDD val per sampler with the goal file ``path`` (see the module docstring);
    ``reference``: also ``scene_halton``."""
    model, cfg, _ = load_model(path)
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
                    goal_logits(model, obs, g, mean[:, -1] - obs[:, -1], b.scene, mask=b.mask)
                else:
                    sample_positions(model, obs, g, mean, 20, sampler, torch.Generator().manual_seed(0), b.scene,
                                     b.mask)

    rows = {"scene_halton": best_of(lambda: run("scene_halton"), REPEATS)} if reference else {}
    rows["heatmap network only (no k-means)"] = best_of(lambda: run(None), REPEATS)
    for r in (1, 3):
        GOAL.head(model).cfg = dataclasses.replace(cfg.goal, refine=r)
        rows[f"goal, r = {r}"] = best_of(lambda: run("goal"), REPEATS)
    return rows


def stream_times(path: str, updates: int, reference: bool = True) -> dict[str, dict[str, float]]:
    """p50 / p99 ms of one update at 50 pedestrians, K=20: the goal sampler of ``path`` (its own
    refinement) and, with ``reference``, scene_halton, the two streams updated alternately (which
    goes first alternates too), so that a drift of the machine's speed falls on both alike; with
    the reference also ``ratio_p50``, the median over updates of goal / reference. ``cpu_p99_ms``:
    the p99 of each update's CPU time."""
    pred = Predictor.from_checkpoint(path)
    # the reference forecasts like the paper: scene_halton draws and the Gaussians' mean as K=1
    # (the file's own eval.point=goal would run the heatmap network for the reference too)
    plain = Predictor(pred.model, dataclasses.replace(pred.cfg, eval=dataclasses.replace(pred.cfg.eval, point="mean")),
                      pred.meta, pred.name)
    scene = sdd_scene(DEFAULT_SDD_ROOT, "coupa_1", image=False)
    w, h = scene.size
    warmup = 12
    traj = walkers(PEDESTRIANS, warmup + updates) * PX_PER_M + np.array([w / 2 - 15 * PX_PER_M, h / 2 - 15 * PX_PER_M])
    ids = np.arange(PEDESTRIANS, dtype=np.float64)
    # a scene nothing reads is refused (ssagcn.inference.predict): the reference gets none
    streams = {"goal": StreamingPredictor(pred, samples=20, sampler="goal", scene=scene)}
    if reference:
        streams = {"scene_halton": StreamingPredictor(plain, samples=20, sampler="scene_halton"), **streams}
    times: dict[str, list[float]] = {name: [] for name in streams}
    cpu: dict[str, list[float]] = {name: [] for name in streams}
    for t in range(len(traj)):
        for name in list(streams)[:: 1 if t % 2 else -1]:
            t0, c0 = time.perf_counter(), time.process_time()
            streams[name].update(t, np.column_stack([ids, traj[t]]))
            if t >= warmup:
                times[name].append((time.perf_counter() - t0) * 1e3)
                cpu[name].append((time.process_time() - c0) * 1e3)
    out: dict[str, dict[str, float]] = {
        name: {"p50_ms": float(np.percentile(v, 50)), "p99_ms": float(np.percentile(v, 99)),
               "cpu_p99_ms": float(np.percentile(cpu[name], 99)), "updates": updates}
        for name, v in times.items()}
    if reference:
        out["goal"]["ratio_p50"] = float(np.median(np.array(times["goal"]) / np.array(times["scene_halton"])))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--updates", type=int, default=60, help="timed streaming updates per sampler")
    ap.add_argument("--checkpoint", default=f"{SDD_GOAL_CHECKPOINT},{resolve('sdd_goal_fast')},{resolve('sdd_goal_rt')}",
                    help="goal-sampler model files, comma-separated (default: the zoo's sdd_goal, sdd_goal_fast and "
                         "sdd_goal_rt)")
    ap.add_argument("--json")
    args = ap.parse_args()
    torch.set_num_threads(1)
    files = args.checkpoint.split(",")
    report = {}
    for i, path in enumerate(files):
        rows = split_times(path, reference=i == 0)
        if i == 0:
            ref = rows["scene_halton"]
        print(f"{display_path(path)}: SDD val, K=20, one thread, best of {REPEATS}")
        for name, t in rows.items():
            print(f"  {name:34s} {t:7.3f} s   {t / ref:7.1f} x scene_halton")
        own = load_model(path)[1].goal.refine
        ratio = rows[f"goal, r = {own}"] / ref if f"goal, r = {own}" in rows else float("nan")
        print(f"target goal <= {SPLIT_TARGET:g}x scene_halton (its r = {own}): {ratio:.1f}x "
              f"({'met' if ratio <= SPLIT_TARGET else 'NOT met'})")
        stream = stream_times(path, args.updates)
        print(f"StreamingPredictor.update, {PEDESTRIANS} pedestrians, K=20, {args.updates} updates, one thread, "
              "goal and scene_halton alternating")
        for name, st in stream.items():
            print(f"  {name:14s} p50 {st['p50_ms']:8.2f} ms   p99 {st['p99_ms']:8.2f} ms   "
                  f"(p99 of CPU time {st['cpu_p99_ms']:8.2f} ms)")
        p99 = stream["goal"]["p99_ms"]
        print(f"target goal p99 <= {STREAM_TARGET_MS:g} ms: {p99:.1f} ms ({'met' if p99 <= STREAM_TARGET_MS else 'NOT met'}); "
              f"{stream['goal']['ratio_p50']:.2f}x scene_halton per update (median)")
        report[display_path(path)] = {"seconds": rows, "ratio_to_scene_halton": {k: v / ref for k, v in rows.items()},
                        "refine": own, "streaming_50": stream}
    if args.json:
        first = report[display_path(files[0])]
        with open(args.json, "w") as f:
            json.dump({**first, "split_target_ratio": SPLIT_TARGET, "streaming_target_p99_ms": STREAM_TARGET_MS,
                       "models": report}, f, indent=1)


if __name__ == "__main__":
    main()
