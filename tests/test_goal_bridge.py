"""The goal sampler's path to each goal (goal.bridge, ssagcn.sampling.goal.goal_values): the
identity bridge is the quantile path, a fitted path follows z A_t + b_t by hand and ends at its
goal, the fit is the least-squares solution, set-sampler fits it and switches it off again, the
goal stage fits it, and the errors."""

import dataclasses

import numpy as np
import pytest
import torch

from ssagcn.checkpoints import build_model, load_model, save_model, with_sampler_settings
from ssagcn.io.torchio import CheckpointError
from ssagcn.config import Config, ConfigError, DataConfig, GoalConfig, ModelConfig
from ssagcn.data.batches import collate
from ssagcn.models.ssagcn import SSAGCN
from ssagcn.sampling import GOAL, goal_gaussians
from ssagcn.sampling.goal import goal_point, goal_values, position_factor, set_bridge
from ssagcn.sampling.noise import heading_scale
from ssagcn.sampling.bridge import fit_goal_bridge
from ssagcn.training.goal import merge_goal_models
from tests.test_goal import _flat_scene, _goal_run, _random_goal_case, _train_tiny_goal


def _case(target: str, bridge: str = "quantile"):
    """:func:`tests.test_goal._random_goal_case` with ``target`` and ``bridge``, and its M."""
    model, obs, g, mask, heading, _ = _random_goal_case(target=target, bridge=bridge)
    return model, obs, g, mask, heading, heading_scale(g, heading)


def _random_bridge(P: int = 12) -> torch.Tensor:
    gen = torch.Generator().manual_seed(5)
    W = torch.randn(P, 3, 2, generator=gen) * 0.5
    W[-1] = torch.eye(3, 2)
    return W


@pytest.mark.parametrize("target", ["offset", "displacement"])
def test_the_identity_bridge_is_the_quantile_path(target):
    """A = I, b = 0 at every step gives the samples and the K=1 point of goal.bridge=quantile."""
    model, obs, g, mask, heading, _ = _case(target)
    scene = _flat_scene(obs, mask)
    want = goal_gaussians(model, obs, g, 5, heading, scene, mask), goal_point(model, obs, g, heading, scene, mask)
    head = GOAL.head(model)
    head.cfg = dataclasses.replace(head.cfg, bridge="conditional")
    set_bridge(head, torch.eye(3, 2).expand(12, 3, 2))
    got = goal_gaussians(model, obs, g, 5, heading, scene, mask), goal_point(model, obs, g, heading, scene, mask)
    for w, v in zip(want, got):
        torch.testing.assert_close(v, w, atol=1e-5, rtol=0)


@pytest.mark.parametrize("target", ["offset", "displacement"])
def test_a_bridge_path_by_hand_ends_at_its_goal(target):
    """Position t of goal z is mean_t + S_t (z A_t + b_t), S_t the step's position factor (M_t, or
    M summed up to t for displacements), so the last position is the quantile path's."""
    model, obs, g, mask, heading, M = _case(target, "conditional")
    W = _random_bridge()
    set_bridge(GOAL.head(model), W)
    z = torch.tensor([[[0.7, -1.2], [0.0, 0.0], [-0.4, 2.0]]])[None]  # (K=1, B=1, N=3, 2)
    pos = model.to_positions(obs, goal_values(model, g, M, z))[0, 0]  # (P, N, 2)
    mean = model.to_positions(obs, g.mu)[0]
    S = M.cumsum(1) if target == "displacement" else M
    for n in (0, 2):
        for t in range(12):
            w = z[0, 0, n] @ W[t, :2] + W[t, 2]
            torch.testing.assert_close(pos[t, n], mean[t, n] + S[0, t, n] @ w, atol=1e-5, rtol=0)
    quantile = mean + torch.einsum("pnij,nj->pni", S[0], z[0, 0])
    torch.testing.assert_close(pos[-1], quantile[-1], atol=1e-5, rtol=0)
    assert (pos[:-1] - quantile[:-1]).abs().max() > 1e-2


def test_the_fit_is_the_least_squares_bridge(tiny_windows):
    """fit_goal_bridge equals numpy's least squares of each step's true position quantile on the
    endpoint's (with an intercept) over every real agent, and its paths from the true endpoints fit
    the true positions better, in squared quantile, than the quantile path does."""
    torch.manual_seed(0)
    cfg = Config(model=ModelConfig(target="displacement"), goal=GoalConfig(grid=6, hidden=4, bridge="conditional"))
    model = build_model(cfg).eval()
    fitted = fit_goal_bridge(model, tiny_windows, 8, batch_size=3)
    W = GOAL.head(model).bridge
    assert fitted["agents"] == int(tiny_windows.sizes.sum()) and torch.isfinite(W).all()
    b = collate(tiny_windows, list(range(len(tiny_windows))), 8)
    obs, future = b.traj[:, :8], b.traj[:, 8:]
    with torch.no_grad():
        g = model(obs, b.mask, b.adj)
    mean = model.to_positions(obs, g.mu)
    S = position_factor(model, heading_scale(g, mean[:, -1] - obs[:, -1])).double()
    w = torch.linalg.solve(S, (future - mean).double().unsqueeze(-1)).squeeze(-1).permute(0, 2, 1, 3)[b.mask].numpy()
    X = np.concatenate([w[:, -1], np.ones((len(w), 1))], 1)
    ref = np.linalg.lstsq(X, w.reshape(len(w), -1), rcond=None)[0].reshape(3, -1, 2).transpose(1, 0, 2)
    np.testing.assert_allclose(W[:-1].numpy(), ref[:-1], atol=1e-4)
    np.testing.assert_allclose(W[-1].numpy(), np.eye(3, 2), atol=0)
    bridged = np.einsum("ai,pij->apj", X[:, :2], ref[:, :2]) + ref[:, 2]
    assert ((bridged - w) ** 2).sum() < ((w[:, -1:] - w) ** 2).sum()


def test_set_sampler_fits_the_bridge_and_switches_it_off(tmp_path, capsys):
    """`ssagcn set-sampler --set goal.bridge=conditional` fits the bridge on the file's training
    data (finite, recorded in the meta) and changes no network weight; the endpoints stay; setting
    goal.bridge=quantile on that file removes it and gives the first file's samples again."""
    from ssagcn.cli import main

    cfg = Config(data=DataConfig(split="zara1"), goal=GoalConfig(grid=6, box=2.0, hidden=4))
    base = SSAGCN(cfg.model, cfg.graph)
    _goal_run(tmp_path / "a.pt", base, cfg, 1, 0)
    assert main(["set-sampler", "--checkpoint", str(tmp_path / "a.pt"), "--set", "goal.bridge=conditional",
                 "--output", str(tmp_path / "b.pt")]) == 0
    assert main(["set-sampler", "--checkpoint", str(tmp_path / "b.pt"), "--set", "goal.bridge=quantile",
                 "--output", str(tmp_path / "c.pt")]) == 0
    (a, _, _), (b, bcfg, bmeta), (c, ccfg, _) = (load_model(tmp_path / f"{n}.pt") for n in "abc")
    assert bcfg.goal.bridge == "conditional" and ccfg.goal.bridge == "quantile"
    assert torch.isfinite(GOAL.head(b).bridge).all() and bmeta["goal_bridge"]["agents"] > 1000
    assert bmeta["sampler_settings"]["set"]["goal.bridge"] == {"from": "quantile", "to": "conditional"}
    assert "bridge" not in dict(GOAL.head(c).named_buffers()) and "goal_bridge" not in load_model(tmp_path / "c.pt")[2]
    kept, _, kmeta = with_sampler_settings(tmp_path / "b.pt", ["goal.refine=2"])  # no refit, the fit kept
    assert kmeta["goal_bridge"] == bmeta["goal_bridge"]
    torch.testing.assert_close(GOAL.head(kept).bridge, GOAL.head(b).bridge, atol=0, rtol=0)
    for k, v in a.state_dict().items():
        torch.testing.assert_close(b.state_dict()[k], v, atol=0, rtol=0)
    gen = torch.Generator().manual_seed(3)
    obs = torch.cumsum(torch.randn(1, 8, 3, 2, generator=gen) * 0.3 + 0.4, 1)
    mask = torch.ones(1, 3, dtype=torch.bool)
    scene = _flat_scene(obs, mask)
    with torch.no_grad():
        g = a(obs, mask, torch.ones(1, 8, 3, 3))
    heading = a.to_positions(obs, g.mu)[:, -1] - obs[:, -1]
    sa, sb, sc = (m.to_positions(obs, goal_gaussians(m, obs, g, 4, heading, scene, mask)) for m in (a, b, c))
    torch.testing.assert_close(sb[:, :, -1], sa[:, :, -1], atol=1e-5, rtol=0)
    assert (sb[:, :, :-1] - sa[:, :, :-1]).abs().max() > 1e-3
    torch.testing.assert_close(sc, sa, atol=0, rtol=0)


def test_set_sampler_fits_the_bridge_on_data_that_moved(tmp_path, capsys):
    """The model's training data gone from where it was trained: set-sampler's bridge fit is refused
    in one line that says to give --dataset; with --dataset where the data lies now it fits the
    same bridge; --dataset where no bridge is fitted is refused as a flag that does not apply."""
    import shutil

    from ssagcn.cli import main
    from ssagcn.resources import DATASET_DIR

    moved = tmp_path / "eth_ucy"
    shutil.copytree(DATASET_DIR / "eth_ucy" / "zara1", moved / "zara1")
    shutil.copy(DATASET_DIR / "eth_ucy" / "SHA256SUMS", moved / "SHA256SUMS")
    cfg = Config(data=DataConfig(split="zara1", root=str(moved)), goal=GoalConfig(grid=6, box=2.0, hidden=4))
    _goal_run(tmp_path / "a.pt", SSAGCN(cfg.model, cfg.graph), cfg, 1, 0)
    assert main(["set-sampler", "--checkpoint", str(tmp_path / "a.pt"), "--set", "goal.bridge=conditional",
                 "--output", str(tmp_path / "b.pt")]) == 0
    shutil.rmtree(moved)
    cmd = ["set-sampler", "--checkpoint", str(tmp_path / "a.pt"), "--set", "goal.bridge=conditional",
           "--output", str(tmp_path / "c.pt")]
    capsys.readouterr()
    assert main(cmd) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot be read" in err[0] and "give --dataset NAME|PATH where it lies now" in err[0], err
    assert main(cmd + ["--dataset", "eth_ucy"]) == 0  # the shipped copy of the same files
    assert load_model(tmp_path / "c.pt")[2]["goal_bridge"] == load_model(tmp_path / "b.pt")[2]["goal_bridge"]
    assert main(["set-sampler", "--checkpoint", str(tmp_path / "c.pt"), "--set", "goal.refine=2", "--dataset",
                 "eth_ucy", "--output", str(tmp_path / "d.pt")]) == 2
    assert "--dataset applies where set-sampler fits the goal bridge" in capsys.readouterr().err


def test_the_goal_stage_fits_the_bridge(tiny_windows, tiny_scenes, tmp_path):
    """train-sampler with goal.bridge=conditional exports the bridge of fit_goal_bridge on its
    training windows (the frozen SSAGCN's, so the same before and after the heatmap trains)."""
    base, r = _train_tiny_goal(tiny_windows, tiny_scenes, tmp_path, ["train.epochs=1", "goal.bridge=conditional"])
    model, cfg, _ = load_model(r["model"])
    twin = build_model(cfg)
    twin.load_state_dict(base.state_dict(), strict=False)
    fit_goal_bridge(twin, tiny_windows, 8)
    torch.testing.assert_close(GOAL.head(model).bridge, GOAL.head(twin).bridge, atol=1e-6, rtol=0)


def test_bridge_errors(tmp_path):
    """An unfitted bridge, an unknown value, loading a file saved with an unfitted bridge and
    merging a file with a bridge are refused with what to do."""
    cfg = Config(goal=GoalConfig(grid=6, box=2.0, hidden=4))
    base = SSAGCN(cfg.model, cfg.graph)
    model = _goal_run(tmp_path / "a.pt", base, cfg, 1, 0)
    bridged = dataclasses.replace(cfg, goal=dataclasses.replace(cfg.goal, bridge="conditional"))
    GOAL.configure(GOAL.head(model), bridged)  # the setting without its fit
    obs = torch.cumsum(torch.ones(1, 8, 2, 2) * 0.4, 1)
    mask = torch.ones(1, 2, dtype=torch.bool)
    with torch.no_grad():
        g = model(obs, mask, torch.ones(1, 8, 2, 2))
    heading = model.to_positions(obs, g.mu)[:, -1] - obs[:, -1]
    with pytest.raises(ValueError, match="not fitted.*set-sampler --set goal.bridge=conditional"):
        goal_gaussians(model, obs, g, 3, heading, _flat_scene(obs, mask), mask)
    with pytest.raises(ConfigError, match="goal.bridge must be one of"):
        with_sampler_settings(tmp_path / "a.pt", ["goal.bridge=linear"])
    save_model(model, bridged, tmp_path / "b.pt")
    with pytest.raises(CheckpointError, match="NaN.*unfitted goal bridge: ssagcn set-sampler"):
        load_model(tmp_path / "b.pt")
    set_bridge(GOAL.head(model), torch.eye(3, 2).expand(12, 3, 2))
    save_model(model, bridged, tmp_path / "b.pt", {"best_epoch": 1, "best_score": 1.0, "fit": "train", "select": "best"})
    _goal_run(tmp_path / "c.pt", base, cfg, 1, 2)
    with pytest.raises(ValueError, match="goal.bridge=conditional; merge files with goal.bridge=quantile"):
        merge_goal_models([tmp_path / "c.pt", tmp_path / "b.pt"])


def test_set_sampler_needs_no_train_extra(tmp_path):
    """set-sampler, the bridge's fit included, runs where Lightning is not installed (a plain
    ``pip install .``), on a shipped file."""
    import subprocess
    import sys

    out = tmp_path / "b.pt"
    code = ("import sys; sys.modules['lightning'] = None; from ssagcn.cli import main; "
            f"sys.exit(main(['-q', 'set-sampler', '--pretrained', 'zara1_goal', '--set', 'goal.bridge=conditional', "
            f"'--output', {str(out)!r}]))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    model, cfg, meta = load_model(out)
    assert cfg.goal.bridge == "conditional" and meta["goal_bridge"]["agents"] > 1000
    assert torch.isfinite(GOAL.head(model).bridge).all()
