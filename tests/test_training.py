"""Training: batching equals one scene at a time, Lightning fit + resume after a kill, weight
averaging (train.ema_decay), checkpoints (atomic, weights_only, clear errors)."""

import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

from ssagcn.checkpoints import CheckpointError, load_model, save_model
from ssagcn.config import Config, ConfigError, DataConfig, ModelConfig, TrainConfig, validate
from ssagcn.data.batches import collate
from ssagcn.data.scenes import scene_bank
from ssagcn.training.trainer import SSAGCNModule, TrajectoryDataModule, train


def _grads(module):
    return [p.grad.clone() for p in module.parameters()]


@pytest.mark.parametrize("scene", ["none", "full", "last"])
def test_batch_equals_one_by_one(tiny_windows, tiny_scenes, scene):
    model = ModelConfig() if scene == "none" else ModelConfig(scene=scene, scene_dim=8, scene_encoder="mask_cnn", scene_size=64)
    cfg = Config(model=model, data=DataConfig(scene_root=str(tiny_scenes)))
    torch.manual_seed(0)
    module = SSAGCNModule(cfg.to_dict())
    # the scene path: each window's scene features gathered by its scene id (two scenes here)
    scenes = scene_bank(tiny_windows.files, cfg)
    idx = [0, 1, 2, len(tiny_windows) - 3, len(tiny_windows) - 2, len(tiny_windows) - 1]
    sizes = tiny_windows.sizes[idx]
    assert len(set(sizes.tolist())) > 1, "fixture must give windows of different sizes (padding is exercised)"
    assert len(set(tiny_windows.file_index[idx].tolist())) == 2, "windows of both scenes"
    batch = collate(tiny_windows, idx, 8, scenes)
    module.zero_grad()
    loss = module.loss(batch)
    loss.backward()
    batched = _grads(module)
    losses, acc = [], None
    for i in idx:
        module.zero_grad()
        li = module.loss(collate(tiny_windows, [i], 8, scenes))
        li.backward()
        losses.append(li.detach())
        g = _grads(module)
        acc = g if acc is None else [a + b for a, b in zip(acc, g)]
    torch.testing.assert_close(loss.detach(), torch.stack(losses).mean(), atol=1e-5, rtol=1e-5)
    for a, b in zip(batched, acc):
        torch.testing.assert_close(a, b / len(idx), atol=1e-5, rtol=1e-4)


def test_fit_exports_val_selected_model(tiny_windows, tmp_path):
    cfg = Config(train=TrainConfig(epochs=2, batch_size=4))
    dm = TrajectoryDataModule(cfg, tiny_windows, tiny_windows)
    r = train(cfg, tmp_path / "run", progress=False, datamodule=dm)
    assert (tmp_path / "run" / "checkpoints" / "last.ckpt").is_file()
    assert (tmp_path / "run" / "logs" / "metrics.csv").is_file()
    assert any((tmp_path / "run" / "tb").rglob("events.*"))
    model, cfg2, meta = load_model(r["model"])
    assert cfg2 == cfg and meta["monitor"] == "val/ade" and meta["best_epoch"] in (0, 1)
    # the Lightning checkpoint itself loads with weights_only=True too
    torch.load(tmp_path / "run" / "checkpoints" / "last.ckpt", weights_only=True)
    load_model(tmp_path / "run" / "checkpoints" / "last.ckpt")
    # `ssagcn models FILE` tells the training checkpoint (after its second epoch) from the model file
    from ssagcn.checkpoints import describe_model

    last, exported = describe_model(tmp_path / "run" / "checkpoints" / "last.ckpt"), describe_model(r["model"])
    assert last["kind"] == "training checkpoint (Lightning)" and last["selection"]["checkpoint_epoch"] == 1
    best = describe_model(tmp_path / "run" / "checkpoints" / "best.ckpt")["selection"]
    assert best["checkpoint_score"] == pytest.approx(meta["best_score"]) and best["checkpoint_epoch"] == meta["best_epoch"]
    assert exported["kind"] == "model file" and exported["selection"]["best_epoch"] == meta["best_epoch"]
    assert exported["zoo"] is None and exported["selection"]["monitor"] == "val/ade"


def _model_weights(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {k[len("model."):]: v for k, v in state.items() if k.startswith("model.")}


@pytest.mark.parametrize("decay", [0.9, 1e-9])
def test_ema_weights_are_validated_and_exported(tiny_windows, tmp_path, decay):
    """With train.ema_decay the selection checkpoint holds the moving average ("state_dict") beside
    the weights themselves ("current_model_state"), and the exported model is the average: apart
    from the weights for decay 0.9, equal to them for a decay near 0 (the average is the last step)."""
    cfg = Config(train=TrainConfig(epochs=1, batch_size=4, lr=0.05, ema_decay=decay))
    r = train(cfg, tmp_path / "run", progress=False, datamodule=TrajectoryDataModule(cfg, tiny_windows, tiny_windows))
    best = torch.load(tmp_path / "run" / "checkpoints" / "best.ckpt", weights_only=True)
    average, current = _model_weights(best["state_dict"]), _model_weights(best["current_model_state"])
    exported = load_model(r["model"])[0].state_dict()
    for k, v in average.items():
        torch.testing.assert_close(exported[k], v, atol=0, rtol=0)
    gap = max((average[k] - current[k]).abs().max().item() for k in average)
    assert (gap > 1e-3) if decay == 0.9 else (gap < 1e-6)


def test_ema_decay_must_be_below_one():
    for bad in (1.0, -0.1):
        with pytest.raises(ConfigError, match="ema_decay"):
            validate(Config(train=TrainConfig(ema_decay=bad)))


def test_select_last_exports_the_end_of_the_schedule(tiny_windows, tmp_path):
    cfg = Config(train=TrainConfig(epochs=3, batch_size=4, select="last"))
    r = train(cfg, tmp_path / "run", progress=False, datamodule=TrajectoryDataModule(cfg, tiny_windows, tiny_windows))
    model, _, meta = load_model(r["model"])
    assert meta["best_epoch"] == 2 and meta["select"] == "last" and meta["fit"] == "train"
    last = torch.load(tmp_path / "run" / "checkpoints" / "last.ckpt", weights_only=True)
    for k, v in _model_weights(last["state_dict"]).items():
        torch.testing.assert_close(model.state_dict()[k], v, atol=0, rtol=0)
    with pytest.raises(ConfigError, match="train.select"):
        validate(Config(train=TrainConfig(select="median")))


def test_fit_val_fits_on_the_val_files_too(tmp_path):
    """data.fit_val: the training windows are those of the train and val files together; it refuses
    to pick the epoch on val (train.select must be last)."""
    from tests.conftest import write_tracks

    for phase, seeds in (("train", (0, 1)), ("val", (2,))):
        (tmp_path / "data" / "toy" / phase).mkdir(parents=True)
        for s in seeds:
            write_tracks(tmp_path / "data" / "toy" / phase / f"{phase}{s}.txt", seed=s)
    data = dict(root=str(tmp_path / "data"), split="toy")
    plain = Config(data=DataConfig(**data))
    refit = Config(data=DataConfig(**data, fit_val=True), train=TrainConfig(select="last"))
    validate(refit)
    dm_plain, dm_refit = TrajectoryDataModule(plain), TrajectoryDataModule(refit)
    dm_plain.setup(), dm_refit.setup()
    assert [Path(f).name for f in dm_plain.train_ws.files] == ["train0.txt", "train1.txt"]
    assert [Path(f).name for f in dm_refit.train_ws.files] == ["train0.txt", "train1.txt", "val2.txt"]
    assert dm_refit.train_ws.num_agents == dm_plain.train_ws.num_agents + dm_refit.val_ws.num_agents
    with pytest.raises(ConfigError, match="fit_val"):
        validate(Config(data=DataConfig(fit_val=True)))


def test_checkpoints_without_scene_keys_load_unchanged(tiny_windows, tmp_path):
    """Model files written before the scene branch (no model.scene* / data.scene_root keys) load into
    the same network and give the same outputs."""
    cfg = Config()
    torch.manual_seed(0)
    module = SSAGCNModule(cfg.to_dict())
    path = tmp_path / "old.pt"
    save_model(module.model, cfg, path)
    obj = torch.load(path, weights_only=True)
    for key in [k for k in obj["config"]["model"] if k.startswith("scene") and k != "scene_dim"]:
        del obj["config"]["model"][key]
    del obj["config"]["data"]["scene_root"]
    del obj["package_paths"]  # nor the package-relative data folders: the absolute root as written then
    obj["config"]["data"]["root"] = cfg.data.root
    torch.save(obj, path)
    model, cfg2, _ = load_model(path)
    assert cfg2 == cfg and model.scene_att is None and set(model.state_dict()) == set(module.model.state_dict())
    batch = collate(tiny_windows, [0, 1, 2], 8)
    with torch.no_grad():
        torch.testing.assert_close(model(batch.traj[:, :8], batch.mask, batch.adj).mu,
                                   module.model.eval()(batch.traj[:, :8], batch.mask, batch.adj).mu, atol=0, rtol=0)


def test_checkpoint_errors(tmp_path):
    cfg = Config()
    module = SSAGCNModule(cfg.to_dict())
    good = tmp_path / "m.pt"
    save_model(module.model, cfg, good, {"note": "x"})
    model, cfg2, meta = load_model(good)
    assert meta == {"note": "x"}
    with pytest.raises(CheckpointError, match="not found"):
        load_model(tmp_path / "missing.pt")
    bad = tmp_path / "corrupt.pt"
    bad.write_bytes(good.read_bytes()[:100])
    with pytest.raises(CheckpointError, match=r"not a readable checkpoint \(truncated or corrupt: .*\); give a model "
                                              r"file written by ssagcn train or train-sampler \(model.pt\)"):
        load_model(bad)
    text = tmp_path / "text.pt"
    text.write_text("hello world\n")
    with pytest.raises(CheckpointError, match=r"\(not a torch file: not the zip archive that torch.save writes\)"):
        load_model(text)
    script = tmp_path / "exported.pt"
    torch.jit.save(torch.jit.script(torch.nn.Linear(2, 2)), script)
    with pytest.raises(CheckpointError, match=r"an exported TorchScript file \(ssagcn export\): load it with torch.jit"):
        load_model(script)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    with pytest.raises(CheckpointError, match="not an ssagcn checkpoint"):
        load_model(foreign)
    obj = torch.load(good, weights_only=True)
    obj["config"]["model"]["hidden"] = 7  # config no longer matches the weights
    mismatched = tmp_path / "mismatch.pt"
    torch.save(obj, mismatched)
    with pytest.raises(CheckpointError, match="do not match"):
        load_model(mismatched)
    obj = torch.load(good, weights_only=True)
    obj["state_dict"]["embed.weight"][0, 0] = float("nan")
    torch.save(obj, mismatched)
    with pytest.raises(CheckpointError, match="NaN"):
        load_model(mismatched)
    obj = torch.load(good, weights_only=True)
    obj["config"]["model"]["no_such_key"] = 1
    torch.save(obj, mismatched)
    with pytest.raises(CheckpointError, match="config is invalid"):
        load_model(mismatched)

    obj = torch.load(good, weights_only=True)
    obj["package_paths"] = ["split"]
    torch.save(obj, mismatched)
    with pytest.raises(CheckpointError, match="unexpected package path 'split'"):
        load_model(mismatched)


def test_data_folders_inside_the_package_travel_with_it(tmp_path, monkeypatch):
    """save_model stores data folders inside the package relative to it, and load_model puts them
    under the package root it runs from (a clone elsewhere); folders outside stay as given; no
    shipped model file names an absolute data folder."""
    import glob

    from ssagcn import checkpoints
    from ssagcn.config import DataConfig
    from ssagcn.resources import ASSETS

    own = tmp_path / "my_scenes"
    cfg = Config(data=DataConfig(root=str(ASSETS / "datasets" / "eth_ucy"), scene_root=str(own)))
    save_model(SSAGCNModule(cfg.to_dict()).model, cfg, tmp_path / "m.pt")
    raw = torch.load(tmp_path / "m.pt", weights_only=True)
    assert raw["config"]["data"]["root"] == "datasets/eth_ucy" and raw["package_paths"] == ["root"]
    assert load_model(tmp_path / "m.pt")[1].data.root == str(ASSETS / "datasets" / "eth_ucy")
    monkeypatch.setattr(checkpoints, "ASSETS", tmp_path / "clone")
    _, moved, _ = load_model(tmp_path / "m.pt")
    assert moved.data.root == str(tmp_path / "clone" / "datasets" / "eth_ucy") and moved.data.scene_root == str(own)
    for f in glob.glob(str(ASSETS / "checkpoints" / "**" / "*.pt"), recursive=True):
        data = torch.load(f, weights_only=True)["config"]["data"]
        assert not any(Path(data.get(k, "")).is_absolute() for k in ("root", "scene_root")), f


def test_size_bucket_sampler_covers_each_window_once_and_buckets_sizes():
    from ssagcn.data.batches import SizeBucketSampler

    rng = np.random.default_rng(0)
    sizes = rng.integers(2, 60, size=1000)
    s = SizeBucketSampler(sizes, 32, seed=1, pool=10)
    batches = list(s)
    assert len(batches) == len(s) == 32
    flat = np.concatenate(batches)
    assert sorted(flat.tolist()) == list(range(1000))
    # within a batch sizes are close: far less padding than random batches
    pad_bucket = np.mean([sizes[b].max() - sizes[b].mean() for b in batches])
    perm = rng.permutation(1000)
    pad_random = np.mean([sizes[perm[i:i + 32]].max() - sizes[perm[i:i + 32]].mean() for i in range(0, 1000, 32)])
    assert pad_bucket < pad_random / 3
    assert [b.tolist() if hasattr(b, "tolist") else b for b in SizeBucketSampler(sizes, 32, seed=1, pool=10)] == batches
    s.set_epoch(1)
    assert list(s) != batches


def test_rerunning_a_finished_run_changes_nothing(tiny_windows, tmp_path):
    cfg = Config(train=TrainConfig(epochs=2, batch_size=4))
    run = tmp_path / "run"
    first = train(cfg, run, progress=False, datamodule=TrajectoryDataModule(cfg, tiny_windows, tiny_windows))
    files = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in run.rglob("*") if p.is_file()}
    again = train(cfg, run, progress=False, datamodule=TrajectoryDataModule(cfg, tiny_windows, tiny_windows))
    assert again["trainer"] is None and again["best_score"] == first["best_score"]
    assert again["best_epoch"] == first["best_epoch"]
    assert {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in run.rglob("*") if p.is_file()} == files


def test_resuming_with_other_settings_is_refused(tiny_windows, tmp_path):
    cfg = Config(train=TrainConfig(epochs=2, batch_size=4))
    run = tmp_path / "run"
    train(cfg, run, progress=False, datamodule=TrajectoryDataModule(cfg, tiny_windows, tiny_windows))
    for other in (TrainConfig(epochs=4, batch_size=4), TrainConfig(epochs=1, batch_size=4)):
        longer = Config(train=other)
        with pytest.raises(ConfigError, match=r"train\.epochs: 2 -> .*--no-resume"):
            train(longer, run, progress=False, datamodule=TrajectoryDataModule(longer, tiny_windows, tiny_windows))
    (run / "checkpoints" / "last.ckpt").write_bytes(b"truncated")
    with pytest.raises(ConfigError, match=r"last\.ckpt: unreadable checkpoint"):
        train(cfg, run, progress=False, datamodule=TrajectoryDataModule(cfg, tiny_windows, tiny_windows))


def test_a_non_finite_loss_stops_the_run_and_exports_nothing(tiny_windows, tmp_path, monkeypatch):
    from ssagcn.training.trainer import NonFiniteLoss

    cfg = Config(train=TrainConfig(epochs=2, batch_size=4))
    monkeypatch.setattr(SSAGCNModule, "loss", lambda self, batch: torch.tensor(float("nan"), requires_grad=True))
    with pytest.raises(NonFiniteLoss, match=r"became nan at epoch 0, step 0 .*nothing was exported"), \
            warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        train(cfg, tmp_path / "run", progress=False, datamodule=TrajectoryDataModule(cfg, tiny_windows, tiny_windows))
    assert not [w for w in caught if "requires_grad" in str(w.message)]  # the error alone, no torch warning
    assert not (tmp_path / "run" / "model.pt").exists() and not (tmp_path / "run" / "summary.json").exists()
