"""Cost of the scene branch, one thread, all timings in the same run.

    OMP_NUM_THREADS=1 python benchmarks/bench_scene.py [--json results/bench_scene.json]

Forward time of the model over the univ test split (947 windows, up to 57 agents, batches of 128
size-sorted windows, collation excluded) without scene and with the scene attention (Eq. 8) at every
observed step (``full``) or at the last one (``last``), for ``walkable`` (the preset's: the mask itself,
no network), the trainable ``mask_cnn`` (run inside the forward, once per scene per batch) and the
frozen ``efficientnet_lite0`` (V_ph computed once per scene and cached on disk: the first and the
cached build of the scene bank are timed too). Weights are
freshly initialised: the cost does not depend on their values. Target: scene / no-scene <= 2.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import torch

from ssagcn.config import CONFIG_DIR, load_config
from ssagcn.data.batches import collate, size_sorted_chunks
from ssagcn.data.datasets import load_split
from ssagcn.models.ssagcn import SSAGCN, count_parameters, scene_parameters
from ssagcn.data.scenes import SceneBank

ENCODERS = ("walkable", "mask_cnn", "efficientnet_lite0")
REPEATS = 7


def forward_time(model: SSAGCN, batches: list) -> float:
    t = time.perf_counter()
    with torch.no_grad():
        for b in batches:
            model(b.traj[:, :8], b.mask, b.adj, b.scene)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json")
    args = ap.parse_args()
    torch.set_num_threads(1)
    base_cfg = load_config(CONFIG_DIR / "univ.yaml")
    ws = load_split(base_cfg.data, "test", base_cfg.graph)
    chunks = size_sorted_chunks(ws, 128)
    torch.manual_seed(0)
    models = {"none": (SSAGCN(base_cfg.model, base_cfg.graph).eval(), [collate(ws, c, 8) for c in chunks])}
    rows: dict[str, dict] = {}
    for enc in ENCODERS:
        for variant in ("full", "last"):
            cfg = load_config(CONFIG_DIR / "univ.yaml", [f"model.scene={variant}", f"model.scene_encoder={enc}"],
                              layers=[CONFIG_DIR / "presets" / "scene.yaml"])
            t0 = time.perf_counter()
            SceneBank.for_files(ws.files, cfg.model, cfg.data.scene_root, use_cache=False)
            t_first = time.perf_counter() - t0
            bank = SceneBank.for_files(ws.files, cfg.model, cfg.data.scene_root)  # fills the disk cache
            t0 = time.perf_counter()
            SceneBank.for_files(ws.files, cfg.model, cfg.data.scene_root)
            t_cached = time.perf_counter() - t0
            model = SSAGCN(cfg.model, cfg.graph).eval()
            models[f"{enc}/{variant}"] = (model, [collate(ws, c, 8, bank) for c in chunks])
            rows[f"{enc}/{variant}"] = {"parameters": count_parameters(model), "scene_parameters": scene_parameters(model),
                                        "bank_first_s": t_first, "bank_cached_s": t_cached}
    best = {name: math.inf for name in models}
    for _ in range(REPEATS):  # interleaved, so that load changes hit every model alike
        for name, (model, batches) in models.items():
            best[name] = min(best[name], forward_time(model, batches))
    print(f"univ test ({len(ws)} windows, {ws.num_agents} agents), forward over {len(chunks)} batches, one thread, "
          f"best of {REPEATS}")
    print(f"  no scene: {best['none'] * 1000:.1f} ms, {count_parameters(models['none'][0]):,} parameters")
    for name, row in rows.items():
        row.update(forward_s=best[name], ratio=best[name] / best["none"], target_ratio=2.0)
        print(f"  {name:24s} {best[name] * 1000:6.1f} ms  ratio {row['ratio']:.2f} (target <= 2)  "
              f"parameters {row['parameters']:,} (scene part {row['scene_parameters']:,})  "
              f"scene bank {row['bank_first_s']:.2f} s first, {row['bank_cached_s']:.3f} s cached")
    rows["none"] = {"forward_s": best["none"], "parameters": count_parameters(models["none"][0])}
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
