#!/usr/bin/env python
"""How far the ETH/UCY goal heatmaps can reach, on val only (issue 21, item 4; the test split is
never loaded): per split, for boxes |z| <= b of the heading-frame noise of the shipped SSAGCN's
final Gaussian (the heatmap covers b = goal.box = 2.6), the share of true val endpoints outside
the box and the floor they put under best-of-K FDE (mean distance in metres from each endpoint to
the box over all agents, which no goal inside it can beat). The same measure as SDD's
(experiments/scripts/sdd_goal_probes.py).

    OMP_NUM_THREADS=1 python experiments/scripts/eth_ucy_goal_box.py --out experiments/results/selection/eth_ucy_goal_box
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from sdd_goal_probes import BOXES, box_coverage
from ssagcn.checkpoints import load_model
from ssagcn.config import SPLITS
from ssagcn.data.datasets import load_split
from ssagcn.io.atomic import atomic_write_text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="output stem: writes STEM.json and STEM.md")
    args = ap.parse_args()
    res = {}
    with torch.no_grad():
        for split in SPLITS:
            model, cfg, _ = load_model(f"{split}_goal")
            ws = load_split(cfg.data, "val", cfg.graph)
            res[split] = {"box": cfg.goal.box, "coverage": box_coverage(model, ws, cfg.data.obs_len)}
            print(split, json.dumps(res[split]["coverage"]))
    lines = ["# ETH/UCY val: true endpoints outside the goal heatmap's box", "",
             "`" + " ".join(["python experiments/scripts/eth_ucy_goal_box.py --out", args.out]) + "`", "",
             "Share of val endpoints with max(|z_1|, |z_2|) > b under the shipped `{split}_goal` SSAGCN's final "
             "Gaussian, and the floor they put under best-of-K FDE (metres, mean over all agents). The heatmap "
             "covers b = 2.6.", "",
             "| split | " + " | ".join(f"b = {b}" for b in BOXES) + " |", "|---|" + "---|" * len(BOXES)]
    for split, r in res.items():
        cells = [f"{100 * r['coverage'][str(b)]['outside']:.1f} % / {r['coverage'][str(b)]['fde_floor']:.3f}"
                 for b in BOXES]
        lines.append(f"| {split} | " + " | ".join(cells) + " |")
    out = Path(args.out)
    atomic_write_text(out.with_suffix(".json"), json.dumps(res, indent=1) + "\n")
    atomic_write_text(out.with_suffix(".md"), "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
