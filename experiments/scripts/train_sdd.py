#!/usr/bin/env python
"""Train SSAGCN on the Stanford Drone Dataset (pixels): train on datasets/sdd/train, select the
checkpoint on datasets/sdd/val only, export the selected model.

    OMP_NUM_THREADS=1 python experiments/scripts/train_sdd.py --out runs/sdd --export sdd.pt
    python experiments/scripts/train_sdd.py --set train.epochs=5 --out runs/sdd_quick
    # the scene model (scene attention over each video's reference frame, radius 75 px):
    OMP_NUM_THREADS=1 python experiments/scripts/train_sdd.py --config src/ssagcn/assets/configs/sdd_scene.yaml --out runs/sdd_scene \
        --export sdd_scene.pt

Same as ``ssagcn train --dataset sdd``. Re-running with the same --out resumes.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from ssagcn.config import CONFIG_DIR, load_config
from ssagcn.data.datasets.sdd import SDD_CONFIG, train_sdd


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", default=str(SDD_CONFIG), help="YAML config (default configs/sdd.yaml)")
    ap.add_argument("--preset", action="append", default=[], help="overlay configs/presets/NAME.yaml")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    ap.add_argument("--out", default="runs/sdd", help="run folder (resumes from OUT/checkpoints/last.ckpt)")
    ap.add_argument("--export", default=None, help="model file to write (default OUT/model.pt)")
    ap.add_argument("--accelerator", default="cpu")
    ap.add_argument("--no-resume", action="store_true")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    if "OMP_NUM_THREADS" not in os.environ:
        import torch

        torch.set_num_threads(1)
    cfg = load_config(args.config, args.set, layers=[CONFIG_DIR / "presets" / f"{p}.yaml" for p in args.preset])
    r = train_sdd(cfg, args.out, export_path=args.export, accelerator=args.accelerator,
                  resume=not args.no_resume, progress=not args.no_progress)
    print(json.dumps({k: v for k, v in r.items() if k != "trainer"}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
