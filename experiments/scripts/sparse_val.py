"""Sparse neighbourhoods (issue 20) against the dense graph on the val phase of the five ETH/UCY splits.

    OMP_NUM_THREADS=1 python experiments/scripts/sparse_val.py --radius 2 3 5 10 --json results/sparse_val.json

Each shipped leave-one-out model (zoo names eth ... zara2) is evaluated at K=1 on its split's val
windows with ``graph.neighbours=dense`` and with ``graph.neighbours=radius`` at each radius (the
model builds the graph itself, so the sparse edge-list path runs; no cached graphs). Recorded per
split and radius: ADE / FDE and their difference from dense (target: |difference| <= 0.002 m),
and how many of the pairs with a positive social soft attention (a_ij > 0, Eq. 5) the radius cuts.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import torch

from ssagcn.checkpoints import load_model
from ssagcn.config import SPLITS, GraphConfig
from ssagcn.data.batches import collate, size_sorted_chunks
from ssagcn.data.windows import load_split
from ssagcn.evaluation.evaluate import evaluate
from ssagcn.models.graph import ssa_weights
from ssagcn.evaluation.predictors import ModelPredictor

TARGET_M = 0.002


def cut_fraction(ws, obs_len: int, cfg: GraphConfig, radius: float) -> float:
    """Fraction of the pairs with a_ij > 0 (all windows and steps) that lie beyond ``radius``."""
    cut = total = 0
    for chunk in size_sorted_chunks(ws, 128):
        batch = collate(ws, chunk, obs_len)
        pos = batch.traj[:, :obs_len].double()
        a = ssa_weights(pos, batch.mask, cfg)
        dist = (pos[..., None, :, :] - pos[..., :, None, :]).norm(dim=-1)
        live = a > 0
        total += int(live.sum())
        cut += int((live & (dist > radius)).sum())
    return cut / max(total, 1)


def k1(model, ws, obs_len: int, graph: GraphConfig) -> dict[str, float]:
    model.graph_cfg = graph
    metrics, _ = evaluate(ModelPredictor(model), ws, obs_len, 1, "independent", 0)
    return {"ade": metrics["ade"], "fde": metrics["fde"]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--radius", type=float, nargs="+", default=[2.0, 3.0, 5.0, 10.0])
    ap.add_argument("--split", nargs="+", default=list(SPLITS))
    ap.add_argument("--json")
    args = ap.parse_args()
    torch.set_num_threads(1)
    rows = []
    for split in args.split:
        model, cfg, _ = load_model(split)
        ws = load_split(cfg.data, "val")
        obs_len = cfg.data.obs_len
        dense = k1(model, ws, obs_len, dataclasses.replace(cfg.graph, neighbours="dense"))
        for r in args.radius:
            sparse = k1(model, ws, obs_len, dataclasses.replace(cfg.graph, neighbours="radius", radius=r))
            rows.append({"split": split, "radius": r, "windows": len(ws), "max_agents": int(ws.sizes.max()),
                         "dense_ade": dense["ade"], "dense_fde": dense["fde"],
                         "sparse_ade": sparse["ade"], "sparse_fde": sparse["fde"],
                         "diff_ade": sparse["ade"] - dense["ade"], "diff_fde": sparse["fde"] - dense["fde"],
                         "cut_positive_pairs": cut_fraction(ws, obs_len, cfg.graph, r)})
    print(f"K=1 on val, sparse radius graph minus dense (target |diff| <= {TARGET_M} m)")
    print("| split | radius m | windows | max agents | dense ADE / FDE | sparse ADE / FDE | diff ADE / FDE | a>0 pairs cut |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['split']} | {r['radius']:g} | {r['windows']} | {r['max_agents']} | {r['dense_ade']:.4f} / "
              f"{r['dense_fde']:.4f} | {r['sparse_ade']:.4f} / {r['sparse_fde']:.4f} | {r['diff_ade']:+.5f} / "
              f"{r['diff_fde']:+.5f} | {100 * r['cut_positive_pairs']:.1f} % |")
    for r in args.radius:
        worst = max(max(abs(x["diff_ade"]), abs(x["diff_fde"])) for x in rows if x["radius"] == r)
        print(f"radius {r:g} m: largest |diff| {worst:.5f} m ({'within' if worst <= TARGET_M else 'NOT within'} {TARGET_M} m)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"target_m": TARGET_M, "protocol": "K=1 val, shipped leave-one-out models", "rows": rows}, fh,
                      indent=1)


if __name__ == "__main__":
    main()
