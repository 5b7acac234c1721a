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


@pytest.mark.parametrize("name", zoo.list_models())
def test_models_file_describes_every_zoo_model_as_it_loads(name, capsys):
    """``ssagcn models NAME|FILE`` reads each shipped file as :func:`load_model` does: its zoo entry
    by SHA-256, units, sampler, K=1 forecast, whether it reads the scene and its parameters (the
    network's and each learned head's add up to the model's)."""
    from ssagcn.checkpoints import describe_model
    from ssagcn.data.scenes import needs_scenes
    from ssagcn.models.ssagcn import count_parameters

    model, cfg, _ = load_model(name)
    entry = zoo.get_entry(name)
    d = describe_model(name)
    assert d["zoo"]["name"] == name and d["sha256"] == entry.sha256 and d["file"] == f"ssagcn/assets/checkpoints/{entry.file}"
    assert d["data"]["units"] == cfg.data.units and d["data"]["dataset"] == entry.dataset
    assert (d["sampler"]["name"], d["sampler"]["point"]) == (cfg.eval.sampler, cfg.eval.point)
    assert d["network"]["parameters"] + sum(d["sampler"]["heads"].values()) == count_parameters(model)
    assert d["reads_scene"] == needs_scenes(cfg) and d["zoo"]["test"] == entry.test
    assert cli_main(["models", name]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"ssagcn/assets/checkpoints/{entry.file}  (zoo model {name}; model file,")
    assert f"in {cfg.data.units}," in out
    # K only where a learned sampler's stage chose its epoch on best-of-K; nothing reads it otherwise
    trained_k = f" (its stage chose its epoch on best-of-{cfg.eval.samples})" if d["sampler"]["heads"] else ";"
    assert f"  sampler             {cfg.eval.sampler}{trained_k}" in out
    assert (d["sampler"]["samples"] is None) == (not d["sampler"]["heads"])


def test_models_file_names_a_copy_a_changed_model_and_refuses_what_is_no_model(tmp_path, capsys):
    """A copy of a shipped file elsewhere is still its zoo model; after set-sampler it is not, and
    its card gives the change and says its val score was measured before it. The paper model has
    the documented 2,672 parameters and no learned head. A name that is no model, or bytes that are
    no checkpoint: one line, exit 2."""
    from ssagcn.checkpoints import describe_model

    mine = tmp_path / "mine.pt"
    shutil.copy(zoo.get_entry("zara1_goal").path, mine)
    assert describe_model(mine)["zoo"]["name"] == "zara1_goal"
    changed = tmp_path / "refine1.pt"
    assert cli_main(["-q", "set-sampler", "--checkpoint", str(mine), "--set", "goal.refine=1", "--output", str(changed)]) == 0
    capsys.readouterr()
    d = describe_model(changed)
    assert d["zoo"] is None and d["sampler"]["settings"]["goal.refine"] == 1 and d["sampler"]["heads"]["goal"] > 0
    assert d["provenance"]["sampler_settings"]["set"]["goal.refine"] == {"from": 3, "to": 1}
    assert cli_main(["models", str(changed)]) == 0
    out = capsys.readouterr().out
    assert "goal.refine 3 -> 1" in out and "measured before set-sampler" in out and "zoo model" not in out
    paper = describe_model("eth_ucy")
    assert paper["network"]["parameters"] == 2672 and paper["sampler"]["heads"] == {} and not paper["reads_scene"]
    assert cli_main(["models", "--json", str(changed), "eth_ucy"]) == 0
    cards = json.loads(capsys.readouterr().out)
    assert [c["zoo"] and c["zoo"]["name"] for c in cards] == [None, "eth_ucy"]
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"\x00" * 64)
    for ref, says in (("zara3", "neither a model file nor a zoo model name"), (str(junk), str(junk))):
        assert cli_main(["models", ref]) == 2
        err = capsys.readouterr().err
        assert says in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
