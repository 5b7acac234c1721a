"""The model zoo: every entry loads by name, matches its recorded hash, records units and time
step, and its headline test numbers are those of the results file it cites."""

import json
import shutil
from pathlib import Path

import pytest

from ssagcn import Predictor
from ssagcn import load_model
from ssagcn.checkpoints import CheckpointError
from ssagcn.cli import main as cli_main
from ssagcn import zoo
from ssagcn.sampling import learned_samplers

REPO = Path(__file__).resolve().parents[1]
LEARNED = {s.name for s in learned_samplers()}
PROTOCOL_KEYS = {"k1": ("ade", "fde"), "per_agent": ("min_ade", "min_fde"), "joint": ("joint_ade", "joint_fde")}


@pytest.mark.parametrize("name", zoo.list_models())
def test_every_zoo_model_loads_by_name_and_records_units(name):
    entry = zoo.get_entry(name)
    entry.verify()
    model, cfg, meta = load_model(name)
    expected_units = "px" if entry.dataset == "sdd" else "m"
    assert cfg.data.units == expected_units and cfg.data.time_step == 0.4 and cfg.data.dataset == entry.dataset
    row = zoo.describe(name)
    assert row["units"] == expected_units and row["sampler"] == cfg.eval.sampler
    assert row["file"].startswith("ssagcn/assets/checkpoints/")


@pytest.mark.parametrize("name", [n for n in zoo.list_models() if zoo.describe(n)["sampler"] in LEARNED])
def test_every_learned_sampler_records_the_monitor_it_was_selected_on(name):
    """A learned-sampler file's config says what its stage chose the epoch on: its meta's monitor
    (the zoo's val.monitor for a merged file), a metric the stage logs. A config that said the base's
    val/ade (older files did) made `ssagcn merge-goal` refuse to merge it with a new run."""
    from ssagcn.training.stages import STAGE_MONITORS

    _, cfg, meta = load_model(name)
    monitor = meta.get("monitor") or zoo.get_entry(name).val["monitor"]
    assert cfg.train.monitor == monitor and monitor in STAGE_MONITORS


@pytest.mark.parametrize("name", [n for n in zoo.list_models() if zoo.get_entry(n).test])
def test_zoo_test_numbers_are_those_of_the_cited_results_file(name):
    entry = zoo.get_entry(name)
    results = json.loads((REPO / entry.source["file"]).read_text())
    mean = results["splits"][entry.source["split"]][entry.source["row"]]["mean"]
    for protocol, (a, f) in PROTOCOL_KEYS.items():
        assert entry.test[protocol] == (round(mean[a], 2), round(mean[f], 2)), protocol


def test_new_scene_model_has_no_test_or_val_number():
    row = zoo.describe("eth_ucy")
    assert zoo.list_models()[0] == "eth_ucy"
    assert row["test"] is None and row["val"] is None  # fitted on every scene's val files
    _, cfg, meta = load_model("eth_ucy")
    assert cfg.data.split == "all" and cfg.data.fit_val and cfg.train.select == "last"
    assert meta["fit"] == "train+val" and meta["best_epoch"] == cfg.train.epochs - 1


def test_unknown_name_and_modified_file(monkeypatch, tmp_path):
    with pytest.raises(ValueError, match="unknown pretrained model 'zara3'"):
        Predictor.from_pretrained("zara3")
    other = zoo.get_entry("zara1").path
    monkeypatch.setattr(zoo.ZooEntry, "path", property(lambda self: tmp_path / self.file))
    with pytest.raises(CheckpointError, match="missing"):
        Predictor.from_pretrained("hotel")
    shutil.copy(other, tmp_path / "hotel.pt")  # a valid model file, but not the one the zoo records
    with pytest.raises(CheckpointError, match="SHA-256"):
        Predictor.from_pretrained("hotel")


def test_cli_models_lists_every_entry(capsys):
    assert cli_main(["models"]) == 0
    out = capsys.readouterr().out
    for name in zoo.list_models():
        assert f"| {name} |" in out
    assert cli_main(["models", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in rows] == zoo.list_models()


def test_every_public_name_resolves_and_every_command_has_its_api():
    """``from ssagcn import NAME`` works for every name of ``ssagcn.__all__``, and each CLI command
    is a layer over one of them (the Python API has the same verbs)."""
    import ssagcn
    from ssagcn.cli import build_parser

    for name in ssagcn.__all__:
        assert getattr(ssagcn, name) is not None
    api_of = {"models": "list_models", "predict": "Predictor", "evaluate": "evaluate_dataset", "train": "train",
              "train-sampler": "train_sampler", "merge-goal": "merge_goal_models",
              "set-sampler": "with_sampler_settings", "select-cv-noise": "select_dataset_cv_noise",
              "reproduce": "reproduce", "params": "build_model", "export": "export_model", "plot": "plot_predictions"}
    commands = next(a for a in build_parser()._actions if a.dest == "command").choices
    assert set(commands) == set(api_of) and set(api_of.values()) <= set(ssagcn.__all__)
    # every name docs/usage.md's API table calls is importable from ssagcn, as the table says
    import re

    usage = (Path(__file__).parents[1] / "docs" / "usage.md").read_text()
    table = usage.split("## The Python API behind each command")[1].split("\n## ")[0]
    called = set(re.findall(r"(?<![.\w])([A-Za-z_]\w*)\(", table)) | set(re.findall(r"`([A-Z]\w+)`", table))
    assert called and called <= set(ssagcn.__all__), called - set(ssagcn.__all__)
