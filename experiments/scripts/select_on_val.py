"""Model selection on the val split only: train short runs of several variants and score them on val.

    python experiments/scripts/select_on_val.py --split zara1 --epochs 40 --out experiments/results/selection/zara1.json \
        --variant base= --variant offset=model.target=offset ...

Each --variant is NAME=override[,override...]. Writes, per variant, K=1 and K=20 (per-agent and
joint, every sampler) on val, and the same on "rotated val": every val window rotated by a random
angle (seeded), which stands in for the unseen camera orientation of a held-out scene. The test
split is never loaded.
"""

from __future__ import annotations

import argparse
import copy
import json
import time
from pathlib import Path

import numpy as np
import torch

from ssagcn.config import CONFIG_DIR, load_config
from ssagcn.data.windows import WindowSet
from ssagcn.data.datasets import load_split
from ssagcn.evaluation.evaluate import evaluate
from ssagcn.evaluation.predictors import ModelPredictor
from ssagcn.sampling import SAMPLERS
from ssagcn.training.trainer import train


def rotate_windows(ws: WindowSet, seed: int = 0) -> WindowSet:
    """A copy of ``ws`` with each window rotated about the origin by its own random angle."""
    out = copy.copy(ws)
    ang = np.repeat(np.random.default_rng(seed).uniform(0, 2 * np.pi, len(ws)), ws.sizes)[:, None]
    x, y = ws.traj[..., 0], ws.traj[..., 1]
    out.traj = np.stack([np.cos(ang) * x - np.sin(ang) * y, np.sin(ang) * x + np.cos(ang) * y], -1).astype(np.float32)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--split", default="zara1")
    ap.add_argument("--epochs", type=int, default=40)
    ap.add_argument("--config", default=str(CONFIG_DIR / "base.yaml"))
    ap.add_argument("--variant", action="append", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--workdir", default="runs/selection")
    args = ap.parse_args()
    torch.set_num_threads(1)
    out = Path(args.out)
    results = json.loads(out.read_text()) if out.is_file() else {}
    for spec in args.variant:
        name, _, ov = spec.partition("=")
        overrides = [o for o in ov.split(",") if o] + [f"train.epochs={args.epochs}"]
        cfg = load_config(args.config, overrides, split=args.split)
        t0 = time.time()
        r = train(cfg, Path(args.workdir) / args.split / name, progress=False, resume=False)
        from ssagcn.checkpoints import load_model

        model, cfg, meta = load_model(r["model"])
        val = load_split(cfg.data, "val", cfg.graph)
        pred = ModelPredictor(model)
        scores = {}
        for tag, ws in (("", val), ("rotated/", rotate_windows(val))):
            for s in SAMPLERS:
                scores[tag + s] = evaluate(pred, ws, cfg.data.obs_len, 20, s, 0)[0]
        results[name] = {"overrides": overrides, "best_epoch": meta["best_epoch"], "best_score": meta["best_score"],
                         "seconds": round(time.time() - t0, 1), "val": scores}
        print(name, json.dumps({k: {m: round(v, 3) for m, v in d.items()} for k, d in scores.items()}), flush=True)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
