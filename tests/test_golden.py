"""Regression guard: a shipped checkpoint on a shipped split with a fixed seed gives these numbers.
A change that silently alters data, graphs, model, sampling or metrics fails here. If a change is
meant to alter results, retrain/re-evaluate, update results/ and these values in the same commit."""

import json
from pathlib import Path

import pytest

from ssagcn.resources import CHECKPOINT_DIR

REPO = Path(__file__).resolve().parents[1]
from ssagcn.checkpoints import load_model
from ssagcn.data.datasets import load_split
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
