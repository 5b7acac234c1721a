"""Regression guard: a shipped checkpoint on a shipped split with a fixed seed gives these numbers.
A change that silently alters data, graphs, model, sampling or metrics fails here. If a change is
meant to alter results, retrain/re-evaluate, update results/ and these values in the same commit."""

import json
from pathlib import Path

import pytest
import torch

from ssagcn.resources import CHECKPOINT_DIR

REPO = Path(__file__).resolve().parents[1]
from ssagcn.checkpoints import load_model
from ssagcn.data.datasets import load_split
from ssagcn.data.scenes import scene_bank
from ssagcn.evaluation.evaluate import evaluate
from ssagcn.evaluation.predictors import ModelPredictor

# zara1 test split, checkpoints/zara1.pt, K=20, its configured sampler (scene_halton), seed 0
GOLDEN = {"ade": 0.4557, "fde": 1.0263, "min_ade": 0.2073, "min_fde": 0.3902, "joint_ade": 0.3775, "joint_fde": 0.8157}


def test_shipped_zara1_checkpoint_golden_values(tmp_path):
    model, cfg, meta = load_model(CHECKPOINT_DIR / "zara1.pt")
    assert cfg.eval.sampler == "scene_halton" and meta["monitor"] == "val/ade"
    ws = load_split(cfg.data, "test", cfg.graph, cache_dir=tmp_path)  # fresh cache: graphs rebuilt
    assert len(ws) == 602
    metrics, _ = evaluate(ModelPredictor(model), ws, cfg.data.obs_len, 20, cfg.eval.sampler, 0)
    for key, value in GOLDEN.items():
        assert metrics[key] == pytest.approx(value, abs=6e-4), key


def test_results_file_matches_shipped_checkpoints():
    """The committed results table was produced from the committed checkpoints."""

    results = json.loads((REPO / "results" / "eth_ucy_test.json").read_text())
    seed0 = results["splits"]["zara1"]["ssagcn"]["per_seed"][0]
    for key, value in GOLDEN.items():
        assert seed0[key] == pytest.approx(value, abs=6e-4), key


def test_shipped_purposive_zara1_matches_its_results_file(tmp_path):
    """checkpoints/purposive/zara1.pt (zara1.pt + its learned sampler): K=1 equals zara1.pt's golden
    values (the SSAGCN is untouched) and K=20 reproduces results/eth_ucy_purposive_test.json."""

    model, cfg, meta = load_model(CHECKPOINT_DIR / "purposive" / "zara1.pt")
    assert cfg.eval.sampler == "purposive" and meta["monitor"] == "val/min_fde"
    ws = load_split(cfg.data, "test", cfg.graph, cache_dir=tmp_path)
    metrics, _ = evaluate(ModelPredictor(model), ws, cfg.data.obs_len, 20, cfg.eval.sampler, 0)
    assert metrics["ade"] == pytest.approx(GOLDEN["ade"], abs=6e-4)
    assert metrics["min_fde"] < GOLDEN["min_fde"] - 0.03  # the learned points beat scene_halton here
    results = json.loads((REPO / "results" / "eth_ucy_purposive_test.json").read_text())
    seed0 = results["splits"]["zara1"]["ssagcn_purposive"]["per_seed"][0]
    for key, value in seed0.items():
        assert metrics[key] == pytest.approx(value, abs=6e-4), key


# zara1's test split, checkpoints/goal/zara1.pt (the default of split zara1: the goal sampler at
# refinement 3, K=1 toward the expected goal), K=20, seed 0, windows loaded as `ssagcn evaluate` does
# (graphs built per batch; precomputed ones differ in float rounding, which moves the k-means and
# the joint numbers by up to 0.01 m: experiments/scripts/goal_graph_rounding.py)
GOLDEN_GOAL_ZARA1 = {"ade": 0.4204, "fde": 0.9082, "min_ade": 0.1834, "min_fde": 0.3157, "joint_ade": 0.3599,
                     "joint_fde": 0.7621}


def test_shipped_goal_zara1_golden_values_and_results_file(tmp_path):
    """The default ETH/UCY model (SSAGCN + goal sampler reading the walkable mask through the
    homography) on its held-out camera: golden values, the same in results/eth_ucy_test.json, and
    its SSAGCN is the agent-frame model it was trained on (experiments/checkpoints/frame/agent), untouched."""
    model, cfg, _ = load_model(CHECKPOINT_DIR / "goal" / "zara1.pt")
    base, _, _ = load_model(REPO / "experiments" / "checkpoints" / "frame" / "agent" / "zara1.pt")
    assert (cfg.eval.sampler, cfg.eval.point, cfg.goal.refine, cfg.model.frame) == ("goal", "goal", 3, "agent")
    for k, v in base.state_dict().items():
        assert torch.equal(model.state_dict()[k], v), k
    ws = load_split(cfg.data, "test", cache_dir=tmp_path)
    metrics, _ = evaluate(ModelPredictor(model, point=cfg.eval.point), ws, cfg.data.obs_len, 20, "goal", 0,
                          scenes=scene_bank(ws.files, cfg))
    results = json.loads((REPO / "results" / "eth_ucy_test.json").read_text())
    seed0 = results["splits"]["zara1"]["ssagcn_goal"]["per_seed"][0]
    for key, value in GOLDEN_GOAL_ZARA1.items():
        assert metrics[key] == pytest.approx(value, abs=6e-4), key
        assert seed0[key] == pytest.approx(value, abs=6e-4), key
