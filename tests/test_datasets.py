"""Every registered dataset (and a dataset folder) through the one interface the CLI uses: its
training config, val windows with their units, and saved predictions."""

import dataclasses
import json

import numpy as np
import pytest

from ssagcn.checkpoints import load_model
from ssagcn.cli import main
from ssagcn.data.datasets import Dataset, build_dataset, list_datasets
from ssagcn.config import ConfigError

DEFAULT_MODEL = {"eth_ucy": "zara1", "sdd": "sdd"}
UNITS = {"eth_ucy": "m", "sdd": "px"}


@pytest.mark.parametrize("name", list_datasets())
def test_registered_dataset_interface(name):
    ds = build_dataset(name)
    assert isinstance(ds, Dataset) and ds.name == name
    cfg = ds.train_config(None, [], ["train.epochs=3"], "zara1" if ds.has_splits else None)
    assert cfg.train.epochs == 3 and cfg.data.units == UNITS[name]
    _, mcfg, _ = load_model(DEFAULT_MODEL[name])
    ws, _ = ds.windows(ds.model_config(mcfg), "val")
    assert len(ws) > 0 and ws.traj.shape[1] == mcfg.data.obs_len + mcfg.data.pred_len
    assert ds.splits_of(None) == (["eth", "hotel", "univ", "zara1", "zara2"] if ds.has_splits else [name])
    assert (ds.units, ds.time_step) == (mcfg.data.units, mcfg.data.time_step)
    # a model of other units or another time step is refused by every dataset, not scored
    for change in ({"units": "px" if ds.units == "m" else "m"}, {"time_step": 0.5}):
        other = dataclasses.replace(mcfg, data=dataclasses.replace(mcfg.data, **change))
        with pytest.raises(ConfigError, match="the model works in"):
            ds.model_config(other, ds.default_split)
    for ref in ds.default_models.values():  # the shipped defaults exist and read this dataset
        _, dcfg, _ = load_model(ref.format(split=ds.default_split))
        ds.check_model(dcfg)
    # the paper-faithful model is always a default row, and has no learned sampler
    assert ds.paper_model in ds.default_models.values()
    _, pcfg, _ = load_model(ds.paper_model.format(split=ds.default_split))
    assert pcfg.goal.grid == pcfg.purposive.samples == 0 and pcfg.eval.point == "mean"


def test_a_dataset_registered_outside_the_package_trains_and_evaluates(monkeypatch, tmp_path):
    """One class registered from user code (as docs/datasets.md describes) is a dataset like the
    shipped ones: its config names it, the registry (not a fixed list) resolves it, its windows are
    read and a zoo model is evaluated on it; an unknown kind is refused in one line naming the kinds."""
    from pathlib import Path

    from ssagcn.config import CONFIG_DIR, load_config
    from ssagcn.data.datasets import base
    from ssagcn.data.datasets import dataset_of
    from ssagcn.evaluation.benchmark import evaluate_dataset
    from ssagcn.resources import DATASET_DIR

    monkeypatch.setattr(base, "KINDS", dict(base.KINDS))
    monkeypatch.setattr(base, "DATASETS", dict(base.DATASETS))
    import ssagcn.data.datasets as datasets_pkg

    monkeypatch.setattr(datasets_pkg, "DATASETS", base.DATASETS)
    root = DATASET_DIR / "eth_ucy" / "zara1"

    @base.register_dataset("zara1_only")
    class Zara1Only(Dataset):
        name, units, time_step = "zara1_only", "m", 0.4
        default_models = {"ssagcn": "zara1"}
        paper_model = "zara1"

        @staticmethod
        def phase_files(data_cfg, phase):
            return sorted((Path(data_cfg.root) / phase).glob("*.txt"))

        def train_config(self, config, layers, sets, split=None):
            return load_config(config or CONFIG_DIR / "base.yaml", list(sets), layers=list(layers),
                               data={"dataset": "zara1_only", "root": str(root), "split": "zara1_only",
                                     "units": "m", "fps": 0.0})

    ds = build_dataset("zara1_only")
    cfg = ds.train_config(None, (), ["train.epochs=1"])
    assert isinstance(dataset_of(cfg.data), Zara1Only)
    ws, _ = ds.windows(cfg, "test")
    assert ws.files == [str(f) for f in sorted((root / "test").glob("*.txt"))] and len(ws) > 0
    res = evaluate_dataset(ds, {"ssagcn": "zara1"}, ["zara1_only"], "test", (0,), 0, None)
    assert res["splits"]["zara1_only"]["agents"] == ws.num_agents
    assert res["splits"]["zara1_only"]["ssagcn"]["mean"]["ade"] > 0
    with pytest.raises(ConfigError, match=r"data.dataset='kitti': not a dataset kind \(eth_ucy, folder, sdd, zara1_only\); a dataset registered in your own code"):
        dataset_of(dataclasses.replace(cfg.data, dataset="kitti"))
    with pytest.raises(ConfigError, match="data.dataset must be a dataset kind's name"):
        load_config(CONFIG_DIR / "base.yaml", ["data.dataset=a/b"])


def test_unknown_dataset_is_an_error(capsys):
    with pytest.raises(ConfigError, match="not a registered dataset"):
        build_dataset("kitti")
    assert main(["evaluate", "--dataset", "kitti"]) == 2
    assert "eth_ucy, sdd" in capsys.readouterr().err


def test_sdd_saves_predictions(tmp_path, capsys):
    """--save-predictions works on every dataset (on SDD it used to write nothing, with exit 0)."""
    npz = tmp_path / "sdd_val.npz"
    assert main(["evaluate", "--dataset", "sdd", "--pretrained", "sdd", "--phase", "val", "--seed", "0",
                 "--save-predictions", str(npz)]) == 0
    with np.load(npz) as z:
        meta = json.loads(str(z["meta"]))
        assert meta["units"] == "px" and meta["checkpoint"] == "sdd" and z["mean"].shape[0] == z["obs"].shape[0] > 0
