"""A user's own data end to end: a dataset folder (dataset.yaml + train/ val/ test/) trained,
evaluated (K=1, best-of-K per-agent and joint, CV baselines, saved predictions), predicted and
plotted through the CLI; dataset.yaml validation; subsampling to the model's time step."""

import dataclasses
import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from ssagcn import cli
from ssagcn.cli import main
from ssagcn.config import ConfigError, DataConfig
from ssagcn.data.datasets import FolderDataset
from ssagcn.data.windows import subsample_phases
from ssagcn.resources import DATASET_DIR
from ssagcn.io.tracks import read_tracks

ZARA1 = DATASET_DIR / "eth_ucy" / "zara1"


def write_csv(rows: np.ndarray, path, order=("x", "frame", "y", "ped")) -> None:
    """Tracks as a user's CSV: a header, columns in another order, CRLF line ends."""
    idx = {"frame": 0, "ped": 1, "x": 2, "y": 3}
    lines = [",".join(order)] + [",".join(f"{r[idx[c]]:g}" for c in order) for r in rows]
    path.write_bytes(("\r\n".join(lines) + "\r\n").encode())


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """A dataset folder made of shipped files: train/val from crowds_zara03, test from zara02's val part
    (which the zoo's zara2 models held out; zara1's chose their epoch on it, so evaluate refuses them)."""
    root = tmp_path_factory.mktemp("mydata") / "site"
    for phase, name in (("train", "train/crowds_zara03_train.txt"), ("val", "val/crowds_zara03_val.txt"),
                        ("test", "val/crowds_zara02_val.txt")):
        (root / phase).mkdir(parents=True)
        rows = read_tracks(ZARA1 / name).data
        write_csv(rows, root / phase / (name.split("/")[1].replace(".txt", ".csv")))
    (root / "dataset.yaml").write_text("units: m\nfps: 25   # ETH/UCY frame numbers step 10 at 25 fps\n")
    return root


def test_own_data_end_to_end(site, tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", "--dataset", str(site), "--set", "train.epochs=2", "--out-dir", str(run), "--no-progress"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["model"] == str(run / "model.pt")
    out, npz = tmp_path / "eval.json", tmp_path / "pred.npz"
    assert main(["evaluate", "--dataset", str(site), "--checkpoint", str(run / "model.pt"), "--seed", "0,1",
                 "--output", str(out), "--save-predictions", str(npz)]) == 0
    table = capsys.readouterr().out
    assert "| ssagcn | K=20 per-agent |" in table and "| cv_sampled | K=20 joint |" in table
    res = json.loads(out.read_text())
    split = res["splits"]["site"]
    assert res["dataset"] == "site" and res["units"] == "m" and res["seeds"] == [0, 1]
    assert split["agents"] == split["ssagcn"]["agents"] > 0 and split["cv_sampled"]["noise"]["chosen_on"] == "val"
    assert res["models"]["ssagcn"]["site"]["units"] == "m"
    # the test files were scored, not a shipped split: their agent count is that of the test folder
    from ssagcn.config import Config, DataConfig
    from ssagcn.data.datasets import load_split

    cfg = Config(data=DataConfig(**{**FolderDataset.from_folder(site).data_overrides(), "min_peds": 1}))
    assert load_split(cfg.data, "test").num_agents == split["agents"]
    with np.load(npz) as z:
        meta = json.loads(str(z["meta"]))
        assert meta["split"] == "site" and meta["units"] == "m" and z["samples"].shape[1] == 20
    tracks = sorted((site / "test").iterdir())[0]
    fc = tmp_path / "forecast.csv"
    assert main(["predict", "--checkpoint", str(run / "model.pt"), "--input", str(tracks), "--output", str(fc)]) == 0
    assert '"units": "m"' in fc.read_text().splitlines()[0]
    png = tmp_path / "window.png"
    assert main(["plot", "predictions", "--predictions", str(npz), "--window", "0", "--output", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    graph = tmp_path / "graph.svg"
    assert main(["plot", "graph", "--dataset", str(site), "--checkpoint", str(run / "model.pt"), "--window", "0",
                 "--output", str(graph)]) == 0
    assert "<svg" in graph.read_text()


def test_a_model_of_other_units_is_refused(site, capsys):
    assert main(["evaluate", "--dataset", str(site), "--pretrained", "sdd", "--seed", "0"]) == 2
    err = capsys.readouterr().err
    assert "units 'px'" in err and "dataset.yaml says 'm'" in err
    assert main(["evaluate", "--dataset", str(site)]) == 2
    assert "needs a model" in capsys.readouterr().err
    assert main(["train", "--dataset", str(site), "--split", "eth"]) == 2
    assert "--split does not apply" in capsys.readouterr().err
    # what dataset.yaml says of the data is not a --set away: a model of metres labelled pixels
    for item in ("data.units=px", "data.time_step=0.8", "data.fps=10"):
        assert main(["train", "--dataset", str(site), "--set", item, "--set", "train.epochs=1"]) == 2
        key = item.split("=")[0]
        assert f"--set {item}: {site / 'dataset.yaml'} fixes {key} for this dataset" in capsys.readouterr().err
    assert main(["train-sampler", "--kind", "purposive", "--dataset", str(site), "--pretrained", "zara1", "--set",
                 "data.units=px"]) == 2
    assert "a sampler stage reads the data as its base model does (data.units: m)" in capsys.readouterr().err


@pytest.mark.parametrize("text, message", [
    (None, "dataset.yaml: missing"),
    ("units: m\n", "missing fps"),
    ("units: feet\nfps: 25\n", "units must be one of"),
    ("units: m\nfps: -1\n", "fps must be a positive number"),
    ("units: m\nfps: 25\nframes: 3\n", "unknown key"),
    ("- m\n", "must be a mapping"),
    ("units: m\nfps: 25\nname: ../../escaped\n", "name must be a plain name"),
    ("units: m\nfps: 25\nname: a/b\n", "name must be a plain name"),
    ("units: m\nfps: 25\nname: 12\n", "name must be a plain name"),
    ("units: m\nfps: 25\npixels_per_metre: 20\n", "pixels_per_metre applies to units: px only"),
    ("units: px\nfps: 25\npixels_per_metre: 0\n", "pixels_per_metre must be a positive number"),
])
def test_dataset_yaml_is_validated(tmp_path, text, message):
    if text is not None:
        (tmp_path / "dataset.yaml").write_text(text)
    with pytest.raises(ConfigError, match=message):
        FolderDataset.from_folder(tmp_path)


def test_a_dataset_in_pixels_trains_in_metre_sized_units(site, tmp_path, capsys):
    """A units: px folder is not trained in raw pixels (input scale 1, a 5 px neighbour radius, a
    0.05 px distance floor: exit 0 and numbers in the thousands before): without pixels_per_metre
    training is refused before any work, in one line; with it, the network's input scale, the
    radius, the distance floor and the sigma floor are the metre recipe's in its pixels, and
    --set still overrides them."""
    import shutil

    root = tmp_path / "px"
    shutil.copytree(site, root)
    (root / "dataset.yaml").write_text("units: px\nfps: 25\n")
    run = tmp_path / "run"
    assert main(["train", "--dataset", str(root), "--set", "train.epochs=1", "--out-dir", str(run)]) == 2
    err = capsys.readouterr().err
    assert "ssagcn: error: " in err and "a dataset in pixels needs pixels_per_metre" in err and len(err.splitlines()) == 1
    assert not run.exists()
    # scoring a model on it needs no recipe (the model brings its own scale)
    assert main(["evaluate", "--dataset", str(root), "--pretrained", "sdd", "--samples", "0"]) == 0
    assert "| ssagcn | K=1 |" in capsys.readouterr().out
    (root / "dataset.yaml").write_text("units: px\nfps: 25\npixels_per_metre: 40\n")
    ds = FolderDataset.from_folder(root)
    cfg = ds.train_config(None, (), ["train.epochs=1"])
    assert (cfg.model.input_scale, cfg.graph.radius, cfg.graph.min_distance) == (40.0, 200.0, 2.0)
    assert cfg.model.sigma_min == pytest.approx(0.04)
    cfg = ds.train_config(None, (), ["model.input_scale=25"])
    assert (cfg.model.input_scale, cfg.graph.radius) == (25.0, 125.0)


def test_subsampling_to_the_model_time_step():
    # 0.2 s steps (frame step 5 at 25 fps): two phases of every other frame, no row lost
    rows = np.array([[f, p, 0.1 * f, p] for f in range(0, 100, 5) for p in (1, 2)], dtype=np.float64)
    phases = subsample_phases(rows, fps=25, time_step=0.4, where="x.csv")
    assert len(phases) == 2 and sum(len(p) for p in phases) == len(rows)
    assert np.all(np.diff(np.unique(phases[0][:, 0])) == 10) and np.all(np.diff(np.unique(phases[1][:, 0])) == 10)
    assert len(subsample_phases(rows, fps=12.5, time_step=0.4, where="x.csv")) == 1  # already 0.4 s
    with pytest.raises(ConfigError, match="x.csv: its time step is 0.12 s"):
        subsample_phases(rows, fps=125 / 3, time_step=0.4, where="x.csv")


def test_best_of_k_rows_are_named_by_their_k(site, tmp_path, capsys):
    """--samples K labels the best-of-K rows and protocols K (not 20); K=0 gives the K=1 rows only
    (no sampled baseline); K=1 and negative K are refused before any work."""
    out = tmp_path / "k3.json"
    assert main(["evaluate", "--dataset", str(site), "--pretrained", "zara2", "--seed", "0", "--samples", "3",
                 "--output", str(out)]) == 0
    table = capsys.readouterr().out
    assert "| ssagcn | K=3 per-agent |" in table and "| cv_sampled | K=3 joint |" in table and "K=20 " not in table
    res = json.loads(out.read_text())
    assert res["protocols"]["per_agent"].startswith("K=3 per-agent: min over 3 samples") and res["samples"] == 3
    assert res["protocols"]["per_agent"].endswith("(the paper's and Social-STGCNN's protocol, which they use with K=20).")
    for flag, value in (("--seed", "0,0"), ("--seed", "1,2,1")):  # a seed twice would count twice in mean and spread
        assert main(["evaluate", "--dataset", str(site), "--pretrained", "zara2", flag, value]) == 2
        assert "is given twice; give each once" in capsys.readouterr().err
    assert main(["evaluate", "--dataset", str(site), "--pretrained", "zara2", "--samples", "0"]) == 0
    table = capsys.readouterr().out
    assert "| ssagcn | K=1 |" in table and "per-agent" not in table and "cv_sampled" not in table
    for flag in (["--seed", "0"], ["--sampler", "halton"]):  # they apply to samples, and K=0 draws none
        assert main(["evaluate", "--dataset", str(site), "--pretrained", "zara2", "--samples", "0", *flag]) == 2
        assert f"{flag[0]} applies to the samples, and --samples 0 asks for none" in capsys.readouterr().err
    for k in ("1", "-1"):
        assert main(["evaluate", "--dataset", str(site), "--pretrained", "zara2", "--samples", k]) == 2
        assert "K of best-of-K is 0 (the K=1 rows only) or at least 2" in capsys.readouterr().err


def test_phases_without_windows_are_refused_naming_them(site, tmp_path, capsys):
    """A test/ (evaluate), val/ (the CV noise, training's epoch choice) or train/ folder whose files
    give no window of 20 steps: one line naming the phase, exit 2, and no run folder is made."""
    import shutil

    short = np.array([[10 * k, p, 0.5 * k, 2.0 * p] for k in range(15) for p in range(3)], dtype=float)
    for phase in ("test", "val", "train"):
        root = tmp_path / phase / "site"
        shutil.copytree(site, root)
        for f in (root / phase).iterdir():
            write_csv(short, f)
        if phase == "train":
            run = tmp_path / "run"
            assert main(["train", "--dataset", str(root), "--set", "train.epochs=1", "--out-dir", str(run)]) == 2
            assert not run.exists()
        else:
            assert main(["evaluate", "--dataset", str(root), "--pretrained", "zara2", "--seed", "0"]) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1, lines  # the error alone, not a per-file warning before it
        assert lines[0].startswith(f"ssagcn: error: site: its {phase} files (1) give no window of 8 + 12 "
                                   "consecutive steps"), lines
    # a graph plot of a phase without windows: the same refusal, not "windows 0..-1"
    assert main(["plot", "graph", "--dataset", str(tmp_path / "test" / "site"), "--output", str(tmp_path / "g.png")]) == 2
    assert "its test files (1) give no window of 8 + 12" in capsys.readouterr().err
    # a fixed schedule does not need val: it trains, and says once that it runs without validation
    run, shown = tmp_path / "run_last", []
    with warnings.catch_warnings(), pytest.MonkeyPatch.context() as mp:
        warnings.simplefilter("always")  # whatever PYTHONWARNINGS says: every warning the command shows
        mp.setattr(cli, "_show_warning", lambda message, *a, **k: shown.append(str(message)))
        assert main(["train", "--dataset", str(tmp_path / "val" / "site"), "--set", "train.epochs=1", "--set",
                     "train.select=last", "--out-dir", str(run), "--no-progress"]) == 0
    assert shown == ["site: its val files (1) give no window of 8 + 12 consecutive steps with at least 1 "
                     "pedestrian(s) present throughout: training runs its fixed schedule (train.select=last) "
                     "without validation"], shown
    assert (run / "model.pt").is_file()


def test_a_phase_holds_one_recording_per_name(site, tmp_path):
    """The same recording as plaza.csv and plaza.txt is refused (it would count twice, and
    scenes/<stem>/ could not tell them apart); a folder inside a phase is not read, and a warning
    says so. A plain dataset name (with '.', '_' and '-') is accepted."""
    import shutil

    root = tmp_path / "site"
    shutil.copytree(site, root)
    (root / "dataset.yaml").write_text("units: m\nfps: 25\nname: my-site_2.v1\n")
    test = root / "test"
    only = next(test.iterdir())
    ds = FolderDataset.from_folder(root)
    assert ds.name == "my-site_2.v1" and ds.files("test") == [only]
    (test / "sub").mkdir()
    with pytest.warns(UserWarning, match=r"its folder\(s\) sub are not read"):
        assert ds.files("test") == [only]
    shutil.copy(only, test / (only.stem + ".TXT"))
    with pytest.raises(ConfigError, match=rf"two trajectory files of one name, {only.stem}.TXT and {only.name}"):
        ds.files("test")


def test_a_scene_that_misses_its_tracks_is_refused_before_any_number(site, tmp_path, capsys):
    """A dataset folder's scenes/<stem>/ whose H.txt puts the tracks off its image: evaluate (and so
    any command reading the windows with their scenes) refuses it in one line naming the scene and its
    file, as predict refuses it; with fitting scenes the same command scores."""
    import shutil

    from tests.conftest import write_scene

    root = tmp_path / "site"
    shutil.copytree(site, root)
    for name in ("crowds_zara02", "crowds_zara03"):  # a file's scene: its stem without _train / _val
        write_scene(root / "scenes" / name, width=100, height=100, metres_per_pixel=1.0)
    cmd = ["evaluate", "--dataset", str(root), "--pretrained", "zara2_goal", "--samples", "0"]
    test_file = next((root / "test").iterdir())
    shown: list[str] = []
    with warnings.catch_warnings(), pytest.MonkeyPatch.context() as mp:
        warnings.simplefilter("always")
        mp.setattr(cli, "_show_warning", lambda message, *a, **k: shown.append(str(message)))
        assert main(cmd) == 0
        assert shown == []
        # the mask inverted (its obstacle band the only walkable pixels): scored, with the note a
        # forecast gives (before: silent in evaluate)
        from PIL import Image

        mask = root / "scenes" / "crowds_zara02" / "walkable.png"
        Image.fromarray((np.asarray(Image.open(mask)) == 0).astype(np.uint8)).save(mask)
        assert main(cmd) == 0
    assert len(shown) == 1 and shown[0].startswith(f"scene crowds_zara02 (of {test_file.name}): only ") \
        and "lie on walkable pixels of its mask" in shown[0], shown
    capsys.readouterr()
    H = root / "scenes" / "crowds_zara02" / "H.txt"
    np.savetxt(H, np.loadtxt(H) + np.array([[0, 0, 1000.0], [0, 0, 1000.0], [0, 0, 0]]))  # 1 km off
    assert main(cmd) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"ssagcn: error: scene crowds_zara02 (of {test_file.name}): only "
                                                   "0% of the observed positions fall inside its image"), lines


def test_a_finished_run_is_not_kept_for_other_data(site, tmp_path, capsys):
    """A run folder records the SHA-256 of the files it reads (data.json). Rerun on the same files it
    is a no-op; after a training file was edited, the rerun is refused in one line naming the file
    (before, "already finished; nothing to do" kept the old model), and --no-resume trains afresh."""
    import shutil

    root, run = tmp_path / "site", tmp_path / "run"
    shutil.copytree(site, root)
    cmd = ["train", "--dataset", str(root), "--set", "train.epochs=1", "--out-dir", str(run), "--no-progress"]
    assert main(cmd) == 0
    record = json.loads((run / "data.json").read_text())["sha256"]
    assert sorted(Path(f).parent.name for f in record) == ["train", "val"]
    model = (run / "model.pt").read_bytes()
    assert main(cmd) == 0 and (run / "model.pt").read_bytes() == model  # the same data: nothing to do
    capsys.readouterr()
    # a finished run asked for its model elsewhere writes it there (before: --output was ignored)
    other = tmp_path / "elsewhere" / "again.pt"
    assert main(cmd + ["--output", str(other)]) == 0
    assert json.loads(capsys.readouterr().out)["model"] == str(other) and other.read_bytes() == model
    # the same files in another folder: refused naming the two folders (before: "... added or removed")
    moved = tmp_path / "moved"
    shutil.copytree(root, moved)
    assert main(["train", "--dataset", str(moved), "--set", "train.epochs=1", "--out-dir", str(run), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"data.root: '{root}' -> '{moved}'" in err[0] and "added or removed" not in err[0], err
    train_file = next((root / "train").iterdir())
    with open(train_file, "ab") as fh:
        fh.write(b"\r\n")  # an edit (one more empty line)
    assert main(cmd) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"holds a run of other data ({train_file.name} changed since)" in err[0], err
    assert main(cmd + ["--no-resume"]) == 0


def test_string_ids_name_the_saved_predictions_and_the_graph_plot(site, tmp_path, monkeypatch):
    """Test files whose ids are names: `evaluate --save-predictions` stores them as `ped_labels`, and
    `plot graph` labels its nodes with them, from the dataset's window and from the saved file alike
    (not the reader's internal codes 0, 1, 2, ...)."""
    import shutil

    from ssagcn.evaluation import plots

    root = tmp_path / "site"
    shutil.copytree(site, root)
    (test,) = (root / "test").iterdir()
    rows = read_tracks(test).data
    peds = np.unique(rows[:, 1])
    name = {p: f"walker-{int(p)}" for p in peds}
    lines = ["frame,ped,x,y"] + [f"{r[0]:g},{name[r[1]]},{r[2]:g},{r[3]:g}" for r in rows]
    test.write_text("\n".join(lines) + "\n")
    npz = tmp_path / "pred.npz"
    assert main(["evaluate", "--dataset", str(root), "--pretrained", "zara2", "--seed", "0",
                 "--save-predictions", str(npz)]) == 0
    with np.load(npz) as z:
        saved = [str(t) for t in z["ped_labels"]]
    assert set(saved) <= set(name.values()) and len(set(saved)) > 1
    drawn = []
    monkeypatch.setattr(plots, "plot_graph", lambda *a, labels=None, **k: drawn.append(labels) or Path(a[2]))
    for source in (["--dataset", str(root)], ["--predictions", str(npz)]):
        assert main(["plot", "graph", *source, "--window", "3", "--output", str(tmp_path / "g.png")]) == 0
    with np.load(npz) as z:
        a, b = z["window_offsets"][3:5]
    assert drawn[0] == drawn[1] == saved[a:b] and all(t.startswith("walker-") for t in drawn[0])


def test_a_model_is_not_scored_on_data_it_has_seen(site, tmp_path, capsys):
    """evaluate refuses a model whose training or selection data hold more than 1 % of the scored
    agents (before: a normal table, e.g. hotel's model 0.44 / 0.71 on eth's test camera, which its
    train + val files hold in full). The same recording is found however its file is named, its ids
    spelled or its frames numbered; a model that held it out is scored."""
    assert main(["-q", "evaluate", "--split", "eth", "--pretrained", "hotel", "--seed", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("ssagcn: error: hotel: 100% of the test agents who move in the dataset eth_ucy split eth (biwi_eth.txt 140 of 140) lie in the "
                   "data it was trained or selected on (the dataset eth_ucy split hotel, its train+val files), so its "
                   "test score would not be held out; score it on its own split's test files (--split hotel), or score "
                   "a model that held them out (or, where the matches are coincidences, --allow-seen scores it and "
                   "records the share)")
    # --allow-seen scores it, with a warning, and the results and the table say it is not held out
    shown: list[str] = []
    with warnings.catch_warnings(), pytest.MonkeyPatch.context() as mp:
        warnings.simplefilter("always")
        mp.setattr(cli, "_show_warning", lambda message, *a, **k: shown.append(str(message)))
        assert main(["-q", "evaluate", "--split", "eth", "--pretrained", "hotel", "--samples", "0", "--allow-seen",
                     "--output", str(tmp_path / "seen.json")]) == 0
    assert [m for m in shown if "scored as asked (--allow-seen)" in m]
    assert json.loads((tmp_path / "seen.json").read_text())["models"]["ssagcn"]["eth"]["seen_share"] == 1.0
    assert "**Not held out** (--allow-seen): of its moving test agents, 100% (eth) lie" in capsys.readouterr().out
    assert main(["-q", "evaluate", "--split", "hotel", "--phase", "train", "--pretrained", "hotel", "--samples", "0",
                 "--allow-seen"]) == 2
    assert "--allow-seen (allow_seen=True) applies to val and test scores" in capsys.readouterr().err
    assert main(["-q", "evaluate", "--split", "hotel", "--pretrained", "eth_ucy", "--samples", "0"]) == 2
    assert "(the dataset eth_ucy split all, its train+val files)" in capsys.readouterr().err
    # the site's test file is zara02's val part: zara1's model selected its epoch on it, zara2's held it out
    assert main(["-q", "evaluate", "--dataset", str(site), "--pretrained", "zara1", "--samples", "0"]) == 2
    assert re.search(rf"who move in {re.escape(str(site / 'dataset.yaml'))} \(crowds_zara02_val.csv [\d,]+ of [\d,]+\) "
                     r"lie in the data it was trained or selected on \(the dataset eth_ucy split zara1",
                     capsys.readouterr().err)
    assert main(["-q", "evaluate", "--dataset", str(site), "--pretrained", "zara2", "--samples", "0"]) == 0
    # its own val files are a val score (the selection's), and its train files a train score: no refusal
    for phase in ("val", "train"):
        assert main(["-q", "evaluate", "--split", "hotel", "--phase", phase, "--pretrained", "hotel", "--samples", "0"]) == 0


def test_a_recording_copied_within_a_folder_is_found_and_a_moved_one_said(site, tmp_path, capsys):
    """In a user's folder the phases are compared too: a train/ recording copied into test/ is refused
    for the folder's own model (a published benchmark's splits are trusted); where the model's own
    folder is gone, the score is given with a warning that nothing could be checked."""
    import shutil

    folder = tmp_path / "leaky"
    shutil.copytree(site, folder)
    shutil.copy(folder / "train" / "crowds_zara03_train.csv", folder / "test" / "again.csv")
    (folder / "test" / "crowds_zara02_val.csv").unlink()
    model = tmp_path / "own.pt"
    assert main(["-q", "train", "--dataset", str(folder), "--set", "train.epochs=1", "--out-dir", str(tmp_path / "run"),
                 "--output", str(model), "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["-q", "evaluate", "--dataset", str(folder), "--checkpoint", str(model), "--samples", "0"]) == 2
    err = capsys.readouterr().err
    assert re.search(rf"who move in {re.escape(str(folder / 'dataset.yaml'))} \(again.csv [\d,]+ of [\d,]+\) lie in "
                     rf"the data it was trained or selected on \({re.escape(str(folder / 'dataset.yaml'))}, its "
                     r"train\+val files\)", err)
    moved = tmp_path / "moved"
    shutil.copytree(folder, moved)
    (moved / "test" / "again.csv").unlink()
    shutil.copy(site / "test" / "crowds_zara02_val.csv", moved / "test")
    shutil.rmtree(folder)
    shown: list[str] = []
    with warnings.catch_warnings(), pytest.MonkeyPatch.context() as mp:
        warnings.simplefilter("always")
        mp.setattr(cli, "_show_warning", lambda message, *a, **k: shown.append(str(message)))
        assert main(["-q", "evaluate", "--dataset", str(moved), "--checkpoint", str(model), "--samples", "0"]) == 0
    assert shown == [f"{model}: whether it has seen these test windows cannot be checked: its own data (folder at "
                     f"{folder}) cannot be read"]


def test_seen_share_finds_a_recording_under_other_names_ids_and_frames(site, tmp_path):
    """seen_share compares people at moments, not files: the site's test recording (written with six
    significant digits) with string ids, frames shifted by 10,000 and another file name is still
    wholly seen by zara1's model, and so is the same recording moved into UTM coordinates (+500 km,
    +5,400 km: its paths are compared wherever they lie); with its second half mirrored (positions
    and paths nobody walked) about half seen; and by zara2's model, which held it out, not at all."""
    from ssagcn.data.datasets.base import seen_share
    from ssagcn.zoo import resolve
    from ssagcn.checkpoints import load_model

    zara1 = load_model(resolve("zara1"))[1].data
    rows = read_tracks(site / "test" / "crowds_zara02_val.csv").data
    frames = np.unique(rows[:, 0])
    utm, mirrored = rows.copy(), rows.copy()
    utm[:, 2:] += (500_000.0, 5_400_000.0)
    mirrored[mirrored[:, 0] > frames[len(frames) // 2], 2] *= -1
    for name, share, kept in (("copy", 1.0, rows), ("utm", 1.0, utm), ("mirrored", 0.5, mirrored)):
        folder = tmp_path / name
        for phase in ("train", "val", "test"):
            (folder / phase).mkdir(parents=True)
        lines = ["frame,ped,x,y"] + [f"{f + 10_000:g},walker-{p:g},{float(x)!r},{float(y)!r}" for f, p, x, y in kept]
        (folder / "test" / "renamed.csv").write_text("\n".join(lines) + "\n")
        for phase in ("train", "val"):
            (folder / phase / "other.csv").write_text((site / "train" / "crowds_zara03_train.csv").read_text())
        (folder / "dataset.yaml").write_text("units: m\nfps: 25\n")
        ds = FolderDataset.from_folder(folder)
        cfg = ds.split_config(ds.name)
        ws, _ = ds.windows(cfg, "test")
        got = seen_share(zara1, ws, cfg.data, "test")
        moving = np.abs(ws.traj[:, 1] - ws.traj[:, 0]).sum(-1) > 0.05  # the agents counted
        if name == "utm":  # found by their paths: the people who go further than 1 m (94 % of them)
            share = float(np.mean((np.abs(ws.traj[:, -1] - ws.traj[:, 0]).sum(-1) > 1.0)[moving]))
        if name == "mirrored":  # found where they are: those whose first two positions come before the mirror
            first = np.repeat(ws.start_frames, ws.sizes) - 10_000
            share = float(np.mean((first + 10 <= frames[len(frames) // 2])[moving]))
        assert got == pytest.approx(share, abs=0.01 if name != "mirrored" else 0.05) and 0.2 < share <= 1
        # a copy of a file it trained on is seen, whatever phase it is scored as (not wholly: the folder
        # cuts windows of one pedestrian, which ETH/UCY's min_peds=2 never trained on)
        assert seen_share(zara1, ds.windows(cfg, "train")[0], cfg.data, "val") > 0.9
    unseen = ds.windows(cfg, "test")[0]
    assert seen_share(load_model(resolve("zara2"))[1].data, unseen, cfg.data, "test") == 0.0


def _walkers_at(starts: np.ndarray, velocity: np.ndarray, steps: int = 20) -> "WindowSet":
    """One window per walker: straight paths from ``starts`` (n, 2) at ``velocity`` (2,) per step."""
    from ssagcn.data.windows import WindowSet

    traj = starts[:, None] + velocity * np.arange(steps)[None, :, None]
    n = len(starts)
    return WindowSet(traj=traj, offsets=np.arange(n + 1), ped_ids=np.arange(n, dtype=np.float64),
                     start_frames=np.zeros(n), file_index=np.zeros(n, np.int64), files=["sim.txt"])


def test_people_who_only_walk_alike_are_not_taken_for_a_moved_copy():
    """A simulation's walkers all go straight at one speed, so their paths match wherever they
    start; a moved copy moves them all by one shift. seen_agents finds the copy (moved into UTM
    coordinates, also rounded to 2 decimals) and not walkers of the same speed elsewhere, nor a
    handful of copied walkers (fewer than SHIFT_SUPPORT share a shift)."""
    from ssagcn.data.datasets.base import SHIFT_SUPPORT, seen_agents

    rng = np.random.default_rng(0)
    velocity = np.array([0.52, 0.0])  # 1.3 m/s at 0.4 s a step
    mine = _walkers_at(rng.uniform(0, 100, (60, 2)), velocity)
    others = _walkers_at(rng.uniform(0, 100, (60, 2)), velocity)
    assert not seen_agents(mine, others).any()
    moved = _walkers_at(mine.traj[:, 0] + (500_000.0, 5_400_000.0), velocity)
    assert seen_agents(mine, moved).all()
    rounded = _walkers_at(np.round(mine.traj[:, 0] + (500_000.0, 5_400_000.0), 2), velocity)
    assert seen_agents(mine, rounded).all()
    few = _walkers_at(mine.traj[: SHIFT_SUPPORT - 1, 0] + 1000.0, velocity)
    assert not seen_agents(mine, few).any()


def _tracked_walkers(starts: np.ndarray, velocities: np.ndarray, windows: int = 10, steps: int = 20) -> "WindowSet":
    """Each walker in ``windows`` overlapping windows (one a step later than the last), straight from
    ``starts`` (n, 2) at ``velocities`` (n, 2) per step: one person, many windows, as files are cut."""
    from ssagcn.data.windows import WindowSet

    n = len(starts)
    t = np.arange(windows)[:, None, None] + np.arange(steps)[None, :, None]  # (W, T, 1)
    traj = (starts[:, None, None] + velocities[:, None, None] * t[None]).reshape(-1, steps, 2)
    return WindowSet(traj=traj, offsets=np.arange(n * windows + 1), ped_ids=np.repeat(np.arange(n, dtype=float), windows),
                     start_frames=np.tile(np.arange(windows, dtype=float), n), file_index=np.zeros(n * windows, np.int64),
                     files=["sim.txt"])


def test_one_person_or_a_crowd_walking_alike_is_not_taken_for_a_moved_copy():
    """A person's overlapping windows match one training walker's alike, so the shift rule counts
    people, not windows (probe 9: one walker parallel to a training one was refused, as were 6 of 8
    random simulations); a crowd all at one speed and heading matches everyone, at shifts spread
    over the scene, so it counts only where half of the people whose paths match share the shift. A
    moved copy of the same crowd is still found."""
    from ssagcn.data.datasets.base import seen_agents

    rng = np.random.default_rng(1)
    heading = np.array([0.52, 0.0])
    mine = _tracked_walkers(rng.uniform(0, 100, (25, 2)), np.tile(heading, (25, 1)))
    one = _tracked_walkers(rng.uniform(0, 100, (1, 2)), heading[None])
    assert not seen_agents(mine, one).any()
    crowd = _tracked_walkers(rng.uniform(0, 100, (25, 2)), np.tile(heading, (25, 1)))
    assert not seen_agents(mine, crowd).any()
    moved = dataclasses.replace(mine, traj=mine.traj + (1000.0, 0.0))
    assert seen_agents(mine, moved).all()


@pytest.mark.parametrize("how, expected", [
    ("as_is", None),
    ("millimetres", "beyond any walking pace in metres: if the files are in pixels, say units: px"),
    ("feet", "if the files are in feet"),
    ("video_frames", "give their rate as fps: in dataset.yaml"),
    ("degrees", "degrees of latitude and longitude"),
])
def test_a_folder_whose_tracks_move_at_no_walkers_pace_is_warned_about(tmp_path, how, expected, monkeypatch):
    """Files declared in metres at 0.4 s steps that are in millimetres, feet or GPS degrees, or whose
    frames are a 25 fps video's (every frame read as a 0.4 s step), give windows whose faster
    pedestrians move at no walker's pace: one warning naming the files and the fix (before: none;
    the model trained or was scored on them as they were). ETH/UCY's own files give none."""
    import ssagcn.data.windows as windows

    monkeypatch.setattr(windows, "_JUDGED_PACE", set())
    rows = read_tracks(ZARA1 / "val" / "crowds_zara02_val.txt").data.copy()
    if how == "millimetres":
        rows[:, 2:] *= 1000
    elif how == "feet":
        rows[:, 2:] /= 0.3048
    elif how == "degrees":
        rows[:, 2:] = [8.54, 47.37] + rows[:, 2:] / 111_320
    elif how == "video_frames":  # every frame of the 25 fps video (the annotation's every 10th, interpolated)
        tracks = [rows[rows[:, 1] == p] for p in np.unique(rows[:, 1])]
        frames = [np.arange(t[0, 0], t[-1, 0] + 1) for t in tracks if len(t) > 1]
        rows = np.concatenate([np.column_stack([f, np.full(len(f), t[0, 1]), np.interp(f, t[:, 0], t[:, 2]),
                                                np.interp(f, t[:, 0], t[:, 3])])
                               for f, t in zip(frames, [t for t in tracks if len(t) > 1])])
    path = tmp_path / "rec.csv"
    write_csv(rows, path)
    cfg = DataConfig(units="m", time_step=0.4)  # fps 0: each frame step is a model step
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        windows.load_windows([path], cfg, use_cache=False)
        windows.load_windows([path], cfg, use_cache=False)  # once per process
    pace = [str(w.message) for w in caught if "the faster pedestrians" in str(w.message)]
    if expected is None:
        assert pace == []
    else:
        assert len(pace) == 1 and expected in pace[0] and str(path) in pace[0], pace


@pytest.mark.parametrize("video", [False, True])
def test_a_folders_windows_never_span_lost_frames(tmp_path, video):
    """A tracker that lost 1.6 s (frames 1500-1530 of a 2.5 fps file gone), or one video frame of a
    25 fps file: no window spans the gap, so none reads 2.0 s (or 0.8 s) as one 0.4 s step; the
    windows are those of the two parts cut apart (before: 19 windows spanned it, trial 9)."""
    import ssagcn.data.windows as windows

    rows = read_tracks(ZARA1 / "val" / "crowds_zara02_val.txt").data.copy()
    frames = np.unique(rows[:, 0])
    if video:  # every frame of the video, interpolated, then one frame dropped
        tracks = [rows[rows[:, 1] == p] for p in np.unique(rows[:, 1])]
        rows = np.concatenate([np.column_stack([f, np.full(len(f), t[0, 1]), np.interp(f, t[:, 0], t[:, 2]),
                                                np.interp(f, t[:, 0], t[:, 3])])
                               for t in tracks if len(t) > 1 for f in [np.arange(t[0, 0], t[-1, 0] + 1)]])
        lost = [frames[len(frames) // 2] + 5]
    else:
        lost = frames[len(frames) // 2 : len(frames) // 2 + 4]
    kept = rows[~np.isin(rows[:, 0], lost)]
    cfg = DataConfig(units="m", time_step=0.4, fps=25)

    def cut(data, name):
        path = tmp_path / f"{name}.csv"
        write_csv(data, path)
        cutter, rule = windows.window_rule(cfg)  # a folder's rule (its fps known), as load_phases reads it
        return windows.load_windows([path], cfg, use_cache=False, cut=cutter, rule=rule)

    ws = cut(kept, "gap")
    present = set(np.unique(kept[:, 0]).tolist())
    for start in ws.start_frames:  # every window's 20 frames are 10 frame numbers (0.4 s) apart and present
        assert {start + 10 * k for k in range(20)} <= present
    if not video:
        before, after = kept[kept[:, 0] < lost[0]], kept[kept[:, 0] > lost[-1]]
        assert len(ws) == len(cut(before, "before")) + len(cut(after, "after")) > 0
    assert len(ws) < len(cut(rows, "whole"))


def test_the_pace_warning_names_the_file_at_fault(tmp_path, monkeypatch):
    """One file in feet among files in metres: the warning names that file, and only it (before: the
    pace was pooled over the phase, so it gave no warning, and a warning named the first file;
    re-check 9)."""
    import ssagcn.data.windows as windows

    monkeypatch.setattr(windows, "_JUDGED_PACE", set())
    rows = read_tracks(ZARA1 / "val" / "crowds_zara02_val.txt").data
    paths = []
    for i in range(4):
        paths.append(tmp_path / f"rec{i}.csv")
        write_csv(rows if i != 2 else np.column_stack([rows[:, :2], rows[:, 2:] / 0.3048]), paths[-1])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        windows.load_windows(paths, DataConfig(units="m", time_step=0.4), use_cache=False)
    pace = [str(w.message) for w in caught if "the faster pedestrians" in str(w.message)]
    assert len(pace) == 1 and pace[0].startswith(f"{paths[2]} (m, 0.4 s per step)") and "in feet" in pace[0]


def test_a_folder_at_ntsc_rate_is_cut_as_at_30_fps(tmp_path):
    """fps: 29.97 (every 12th frame is 0.4004 s, within windows.RATE_TOLERANCE of 0.4 s): the same
    windows as fps: 30, none lost to a run split (the runs' step is 11.988 frame numbers, the
    frames 12 apart)."""
    import ssagcn.data.windows as windows

    rows = read_tracks(ZARA1 / "val" / "crowds_zara02_val.txt").data.copy()
    rows[:, 0] = rows[:, 0] / 10 * 12  # 0.4 s steps 12 frame numbers apart
    path = tmp_path / "ntsc.csv"
    write_csv(rows, path)
    got = {}
    for fps in (30.0, 29.97):
        cfg = DataConfig(units="m", time_step=0.4, fps=fps)
        cutter, rule = windows.window_rule(cfg)
        got[fps] = windows.load_windows([path], cfg, use_cache=False, cut=cutter, rule=rule)
    assert len(got[29.97]) == len(got[30.0]) > 0
    np.testing.assert_array_equal(got[29.97].traj, got[30.0].traj)
