"""Speed of the core pipeline, one thread, with references measured in the same run.

    OMP_NUM_THREADS=1 python benchmarks/bench_core.py [--json results/bench_core.json]

1. Windows + adjacency of the univ test split (947 windows, up to 57 agents), no cache, versus a
   per-window, per-step, per-pair Python loop like Social-STGCNN's loader (timed on a subset and
   scaled by the number of (step, pair) entries, which is how its cost grows).
2. K=20 evaluation of the univ test split (forward, sampling, all metrics) batched, versus the same
   model evaluated one window at a time.
3. One training epoch (zara1 train) batched (64 scenes per step, size-bucketed as in training) versus
   one scene per step.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import torch

from timing import best_of

from ssagcn.resources import CHECKPOINT_DIR
from ssagcn.checkpoints import load_model
from ssagcn.config import CONFIG_DIR, load_config
from ssagcn.data.batches import SizeBucketSampler, collate
from ssagcn.data.datasets import load_split
from ssagcn.evaluation.evaluate import evaluate
from ssagcn.models.graph import NORMALISATIONS
from ssagcn.evaluation.metrics import MetricAccumulator
from ssagcn.evaluation.predictors import ModelPredictor
from ssagcn.training.trainer import SSAGCNModule


def loop_adjacency(traj: np.ndarray, obs_len: int, theta: float) -> np.ndarray:
    """Reference: Eq. 5 and the public normalisation with Python loops over steps and pairs."""
    n = traj.shape[0]
    out = np.zeros((obs_len, n, n))
    for t in range(obs_len):
        a = np.zeros((n, n))
        for i in range(n):
            for j in range(n):
                if i == j:
                    continue
                ui = traj[i, t] - traj[i, t - 1] if t > 0 else np.zeros(2)
                uj = traj[j, t] - traj[j, t - 1] if t > 0 else np.zeros(2)
                d = traj[j, t] - traj[i, t]
                l = math.hypot(d[0], d[1])
                if l == 0:
                    continue
                a[i, j] = max(0.0, ((ui - uj) @ d) / (l * max(l, 0.05)))
        out[t] = NORMALISATIONS["public"](torch.from_numpy(a)[None, None], torch.ones(1, n, dtype=torch.bool), theta)[0, 0].numpy()
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json")
    args = ap.parse_args()
    torch.set_num_threads(1)
    rows = {}

    cfg = load_config(CONFIG_DIR / "univ.yaml")
    t_ours = best_of(lambda: load_split(cfg.data, "test", cfg.graph, use_cache=False))
    ws = load_split(cfg.data, "test", cfg.graph, use_cache=False)
    subset = np.arange(0, len(ws), 20)
    t_sub = best_of(lambda: [loop_adjacency(ws.tracks(w), cfg.data.obs_len, cfg.graph.theta) for w in subset], repeat=1)
    cost = lambda ids: float((ws.sizes[ids].astype(float) ** 2).sum())  # noqa: E731
    t_loop = t_sub * cost(np.arange(len(ws))) / cost(subset)
    rows["build_univ_test"] = {"ours_s": t_ours, "loop_reference_s": t_loop, "ratio": t_loop / t_ours, "target_s": 1.0}
    print(f"windows + adjacency, univ test: {t_ours:.3f} s (target <= 1 s); Python loop reference ~{t_loop:.1f} s "
          f"(timed on {len(subset)} windows, scaled); ratio {t_loop / t_ours:.0f}x")

    model, mcfg, _ = load_model(CHECKPOINT_DIR / "univ.pt")
    pred = ModelPredictor(model)
    t_eval = best_of(lambda: evaluate(pred, ws, 8, 20, mcfg.eval.sampler, 0))

    def one_by_one() -> None:
        gen = torch.Generator().manual_seed(0)
        acc = MetricAccumulator()
        for w in range(len(ws)):
            b = collate(ws, [w], 8)
            point, samples, _ = pred.predict(b, 8, 20, mcfg.eval.sampler, gen)
            acc.update(point, samples, b.traj[:, 8:], b.mask)

    t_single = best_of(one_by_one, repeat=1)
    rows["eval_univ_k20"] = {"ours_s": t_eval, "one_window_at_a_time_s": t_single, "ratio": t_single / t_eval, "target_s": 2.0}
    print(f"K=20 evaluation, univ test: {t_eval:.3f} s (target <= 2 s); one window at a time {t_single:.2f} s; "
          f"ratio {t_single / t_eval:.1f}x")

    tcfg = load_config(CONFIG_DIR / "zara1.yaml")
    train_ws = load_split(tcfg.data, "train", tcfg.graph)
    module = SSAGCNModule(tcfg.to_dict())
    opt = torch.optim.AdamW(module.parameters(), lr=1e-3)

    def epoch(batches) -> None:
        for idx in batches:
            opt.zero_grad()
            module.loss(collate(train_ws, idx, 8)).backward()
            opt.step()

    # the training path: 64 scenes per step, batches of similar size (SizeBucketSampler)
    t_batched = best_of(lambda: epoch(SizeBucketSampler(train_ws.sizes, 64)), repeat=1)
    t_scene = best_of(lambda: epoch([[i] for i in np.random.default_rng(0).permutation(len(train_ws))]), repeat=1)
    rows["train_epoch_zara1"] = {"batched_s": t_batched, "one_scene_per_step_s": t_scene, "ratio": t_scene / t_batched, "target_ratio": 10}
    print(f"training epoch, zara1 train ({len(train_ws)} scenes): batched {t_batched:.2f} s, one scene per step "
          f"{t_scene:.2f} s; ratio {t_scene / t_batched:.1f}x (target >= 10x)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
