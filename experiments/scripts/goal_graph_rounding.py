#!/usr/bin/env python
"""How much the goal sampler's numbers move with float rounding alone (docs/samplers.md): the
shipped ``zara1_goal`` on zara1's test split, K=20, seed 0, once with the adjacency matrices
precomputed when the windows are loaded (``load_split(..., graph_cfg)``) and once built per batch
as ``ssagcn evaluate`` does. The two differ only in float rounding; the weighted k-means can end
in another local optimum, which moves the joint numbers most.

    OMP_NUM_THREADS=1 python experiments/scripts/goal_graph_rounding.py
"""

from __future__ import annotations

import tempfile

import torch

from ssagcn.checkpoints import load_model
from ssagcn.data.datasets import load_split
from ssagcn.data.scenes import scene_bank
from ssagcn.evaluation.evaluate import evaluate
from ssagcn.evaluation.predictors import ModelPredictor
from ssagcn.resources import CHECKPOINT_DIR


def main() -> None:
    torch.set_num_threads(1)
    model, cfg, _ = load_model(CHECKPOINT_DIR / "goal" / "zara1.pt")
    predictor = ModelPredictor(model, point=cfg.eval.point)
    for name, graph_cfg in (("precomputed graphs", cfg.graph), ("graphs per batch (ssagcn evaluate)", None)):
        with tempfile.TemporaryDirectory() as cache:
            ws = load_split(cfg.data, "test", graph_cfg, cache_dir=cache)
            metrics, _ = evaluate(predictor, ws, cfg.data.obs_len, 20, "goal", 0, scenes=scene_bank(ws.files, cfg))
        print(f"{name}: " + ", ".join(f"{k} {v:.4f}" for k, v in metrics.items()))


if __name__ == "__main__":
    main()
