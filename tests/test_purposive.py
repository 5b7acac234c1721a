"""Learned purposive sampler (NPSN-style, ssagcn.training.purposive): hand-computed sample geometry,
rotation invariance of its inputs, the discrepancy term, errors, and a tiny end-to-end stage
(base weights frozen, export loads, evaluation through the same predictor)."""

import math

import pytest
import torch

from ssagcn.checkpoints import build_model, load_model, save_model
from ssagcn.config import Config, ConfigError, GraphConfig, ModelConfig, PurposiveConfig, TrainConfig
from ssagcn.data.batches import collate
from ssagcn.evaluation.evaluate import evaluate
from ssagcn.models.ssagcn import SSAGCN, Gaussian2D
from ssagcn.evaluation.predictors import ModelPredictor
from ssagcn.training.purposive import discrepancy
from ssagcn.training import TrajectoryDataModule, stage_config, train_sampler
from ssagcn.sampling import PURPOSIVE, purposive_features, purposive_gaussians


def _model(target: str = "displacement", samples: int = 4) -> SSAGCN:
    torch.manual_seed(0)
    return build_model(Config(model=ModelConfig(target=target), purposive=PurposiveConfig(samples=samples, hidden=8)))


def _gaussian(B: int = 2, P: int = 12, N: int = 3, seed: int = 0) -> tuple[torch.Tensor, Gaussian2D]:
    gen = torch.Generator().manual_seed(seed)
    obs = torch.cumsum(torch.randn(B, 8, N, 2, generator=gen) * 0.3 + torch.tensor([0.4, 0.1]), 1)
    mu = torch.randn(B, P, N, 2, generator=gen) * 0.1 + torch.tensor([0.4, 0.1])
    sigma = torch.rand(B, P, N, 2, generator=gen) * 0.5 + 0.05
    rho = torch.rand(B, P, N, generator=gen) * 1.6 - 0.8
    return obs, Gaussian2D(mu, sigma, rho)


def _set_points(model: SSAGCN, u: tuple[float, float]) -> None:
    """Make the sampler output the same point ``u`` for every sample and agent."""
    last = PURPOSIVE.head(model).net[-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.copy_(torch.logit(torch.tensor(u)).repeat(PURPOSIVE.head(model).samples))


@pytest.mark.parametrize("target", ["displacement", "offset"])
def test_first_noise_axis_by_hand(target):
    """u = (Phi(1), 1/2) is z = (1, 0): with M = R C (R the heading frame, C lower triangular), the
    sample is mu + R C[:, 0] = mu + Sigma e1 / sqrt(e1' Sigma e1) at every step, e1 the heading (the
    predicted final offset): one standard deviation along the heading, plus the regression of the
    cross-heading coordinate on it."""
    model = _model(target)
    obs, g = _gaussian()
    _set_points(model, (0.5 * (1 + math.erf(1 / math.sqrt(2))), 0.5))
    heading = model.to_positions(obs, g.mu)[:, -1] - obs[:, -1]
    samples, u = purposive_gaussians(model, obs, g, 4, heading)
    assert samples.shape == (4, 2, 12, 3, 2) and u.shape == (4, 2, 3, 2)
    e1 = heading / heading.norm(dim=-1, keepdim=True)
    L = g.scale_tril()
    cov = L @ L.transpose(-1, -2)
    std_along = torch.sqrt(torch.einsum("bni,bpnij,bnj->bpn", e1, cov, e1))
    expected = g.mu + torch.einsum("bpnij,bnj->bpni", cov, e1) / std_along[..., None]
    for k in range(4):
        torch.testing.assert_close(samples[k], expected, atol=1e-4, rtol=1e-4)


def test_centre_point_gives_the_mean():
    model = _model()
    obs, g = _gaussian()
    _set_points(model, (0.5, 0.5))
    samples, _ = purposive_gaussians(model, obs, g, 4, g.mu[:, -1])
    torch.testing.assert_close(samples, g.mu.expand_as(samples), atol=1e-5, rtol=0)


def _rotate_gaussian(g: Gaussian2D, R: torch.Tensor) -> Gaussian2D:
    L = g.scale_tril()
    cov = R @ (L @ L.transpose(-1, -2)) @ R.T
    sx, sy = cov[..., 0, 0].sqrt(), cov[..., 1, 1].sqrt()
    return Gaussian2D(g.mu @ R.T, torch.stack([sx, sy], -1), cov[..., 0, 1] / (sx * sy))


@pytest.mark.parametrize("target", ["displacement", "offset"])
def test_features_are_rotation_invariant(target):
    model = _model(target)
    obs, g = _gaussian(seed=3)
    from ssagcn.sampling import heading_scale

    def feats(o, gg):
        heading = model.to_positions(o, gg.mu)[:, -1] - o[:, -1]
        return purposive_features(model, o, gg, heading_scale(gg, heading), heading)

    a = 0.9
    R = torch.tensor([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    torch.testing.assert_close(feats(obs @ R.T, _rotate_gaussian(g, R)), feats(obs, g), atol=1e-4, rtol=1e-4)


def test_discrepancy_by_hand():
    # two points 0.3 apart: each one's nearest other point is 0.3 away -> -log 0.3
    u = torch.tensor([[0.2, 0.5], [0.5, 0.5]])[:, None, None, :]  # (K=2, B=1, N=1, 2)
    torch.testing.assert_close(discrepancy(u), torch.full((1, 1), -math.log(0.3)))
    # K=3 on a line at 0, 0.1, 0.4: nearest distances 0.1, 0.1, 0.3
    u = torch.tensor([[0.0, 0.0], [0.1, 0.0], [0.4, 0.0]])[:, None, None, :]
    expected = -(2 * math.log(0.1) + math.log(0.3)) / 3
    torch.testing.assert_close(discrepancy(u), torch.full((1, 1), expected))


def test_clear_errors():
    obs, g = _gaussian()
    with pytest.raises(ValueError, match="needs a model trained with it"):
        purposive_gaussians(SSAGCN(ModelConfig(), GraphConfig()), obs, g, 20, g.mu[:, -1])
    with pytest.raises(ValueError, match="draws 4 samples, not 20"):
        purposive_gaussians(_model(), obs, g, 20, g.mu[:, -1])
    with pytest.raises(ConfigError, match="at least 2 samples"):
        stage_config(Config(), 1)


def test_stage_config_keeps_the_base_model_and_makes_purposive_the_default():
    cfg = stage_config(Config(model=ModelConfig(hidden=5)), 20, ["train.epochs=3"])
    assert cfg.purposive.samples == 20 and cfg.eval.sampler == "purposive" and cfg.eval.samples == 20
    assert cfg.train.epochs == 3 and cfg.train.lr == 0.003  # override, then configs/presets/purposive.yaml
    assert cfg.purposive.hidden == 128 and cfg.model.hidden == 5


def test_stage_trains_only_the_sampler_and_exports_a_loadable_model(tiny_windows, tmp_path):
    torch.manual_seed(0)
    base_cfg = Config(train=TrainConfig(epochs=1, batch_size=4))
    base = SSAGCN(base_cfg.model, base_cfg.graph)
    save_model(base, base_cfg, tmp_path / "base.pt")
    cfg = stage_config(base_cfg, 5, ["train.epochs=2", "train.batch_size=4"])
    dm = TrajectoryDataModule(cfg, tiny_windows, tiny_windows)
    r = train_sampler(tmp_path / "base.pt", dm, cfg, tmp_path / "run", progress=False)
    assert r["sampler_parameters"] > 0 and r["monitor"] == "val/min_fde" and r["best_epoch"] in (0, 1)
    model, mcfg, meta = load_model(r["model"])
    assert mcfg.eval.sampler == "purposive" and PURPOSIVE.head(model) is not None
    # the SSAGCN weights are the base model's, untouched
    for k, v in base.state_dict().items():
        torch.testing.assert_close(model.state_dict()[k], v, atol=0, rtol=0)
    # evaluation through the shared predictor: deterministic (no random draws) and the val score
    m1, _ = evaluate(ModelPredictor(model), tiny_windows, 8, 5, "purposive", seed=0)
    m2, _ = evaluate(ModelPredictor(model), tiny_windows, 8, 5, "purposive", seed=1)
    assert m1 == m2
    assert m1["min_fde"] == pytest.approx(meta["best_score"], rel=1e-4)
    batch = collate(tiny_windows, [0, 1], 8)
    with pytest.raises(ValueError, match="draws 5 samples, not 20"):
        ModelPredictor(model).predict(batch, 8, 20, "purposive", torch.Generator())


def test_stage_refuses_a_base_with_other_model_settings(tiny_windows, tmp_path):
    base_cfg = Config()
    save_model(SSAGCN(base_cfg.model, base_cfg.graph), base_cfg, tmp_path / "base.pt")
    other = stage_config(Config(model=ModelConfig(hidden=8)), 5)
    with pytest.raises(ValueError, match="model settings differ"):
        train_sampler(tmp_path / "base.pt", TrajectoryDataModule(other, tiny_windows, tiny_windows), other,
                        tmp_path / "run", progress=False)


def test_cli_train_sampler_on_a_split(tmp_path, capsys):
    """`ssagcn train-sampler` reads the data settings from the base checkpoint's config."""
    from ssagcn.cli import main
    from ssagcn.config import CONFIG_DIR, load_config

    cfg = load_config(CONFIG_DIR / "zara1.yaml")
    torch.manual_seed(0)
    save_model(SSAGCN(cfg.model, cfg.graph), cfg, tmp_path / "base.pt")
    out = tmp_path / "with_sampler.pt"
    assert main(["train-sampler", "--checkpoint", str(tmp_path / "base.pt"), "--samples", "6", "--set", "train.epochs=1",
                 "--out-dir", str(tmp_path / "run"), "--output", str(out), "--no-progress"]) == 0
    model, mcfg, meta = load_model(out)
    assert PURPOSIVE.head(model).samples == 6 and mcfg.data.split == "zara1" and meta["best_epoch"] == 0
    assert "val/min_fde" in capsys.readouterr().out
    assert main(["train-sampler", "--checkpoint", str(out), "--set", "train.epochs=1",
                 "--out-dir", str(tmp_path / "run2"), "--no-progress"]) == 2
    assert "already has a learned sampler" in capsys.readouterr().err


def test_predict_api_uses_the_shipped_sdd_sampler():
    """Predictor on checkpoints/sdd_purposive.pt: its configured sampler is the learned one (the
    same samples for every seed); a K other than the sampler's is a clear error."""
    import numpy as np

    from ssagcn.inference.predict import Predictor
    from ssagcn.data.datasets.sdd import SDD_PURPOSIVE_CHECKPOINT

    rows = [[12 * f, p, 100.0 + 10 * f + 30 * p, 200.0 + 3 * f * p] for p in (1, 2) for f in range(8)]
    predictor = Predictor.from_checkpoint(SDD_PURPOSIVE_CHECKPOINT)
    a = predictor.predict(np.array(rows), samples=20, seed=0)
    b = predictor.predict(np.array(rows), samples=20, seed=1)
    assert a.sampler == "purposive" and a.samples.shape[:2] == (2, 20)
    np.testing.assert_array_equal(a.samples, b.samples)
    assert np.isfinite(a.samples).all()
    with pytest.raises(ValueError, match=r"draws 20 samples, not 5: ask for 20 \(--samples 20\), or .*--sampler scene_halton"):
        predictor.predict(np.array(rows), samples=5)
    assert predictor.predict(np.array(rows), samples=5, sampler="scene_halton").samples.shape[1] == 5  # the fix works
