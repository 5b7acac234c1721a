"""Many recordings in one run (``predict --out-dir``): one output per input, resume, failures; the
same job on 2 DDP processes (Lightning, CPU) gives the same bytes as one process; DDP training
prints its summary once."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from ssagcn.checkpoints import save_model
from ssagcn.cli import main
from ssagcn.config import CONFIG_DIR, ConfigError, load_config
from ssagcn.inference.batch import MANIFEST, PredictSettings, expand_inputs, predict_many
from ssagcn.inference.predict import Predictor
from ssagcn.io.checksums import sha256_file
from ssagcn.io.tracks import read_tracks
from ssagcn.models.ssagcn import SSAGCN
from ssagcn.resources import DATASET_DIR

ZARA1 = DATASET_DIR / "eth_ucy" / "zara1"
SETTINGS = PredictSettings(samples=3, seed=1)


def cut(rows: np.ndarray, start: float, frames: int = 12, step: float = 10) -> np.ndarray:
    """The rows of ``frames`` frame steps from ``start``."""
    return rows[(rows[:, 0] >= start) & (rows[:, 0] < start + frames * step)]


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    torch.manual_seed(0)
    cfg = load_config(CONFIG_DIR / "zara1.yaml")
    path = tmp_path_factory.mktemp("model") / "model.pt"
    save_model(SSAGCN(cfg.model, cfg.graph), cfg, path)
    return path


@pytest.fixture
def recordings(tmp_path):
    """Three recordings of 12 frames cut from the shipped crowds_zara01, at frames 0, 2000 and 4000."""
    rows = read_tracks(ZARA1 / "test" / "crowds_zara01.txt").data
    folder = tmp_path / "rec"
    folder.mkdir()
    for i in range(3):
        np.savetxt(folder / f"r{i}.txt", cut(rows, rows[0, 0] + 2000 * i), fmt="%g", delimiter="\t")
    return folder


def test_one_output_per_input_resumed_and_failures_reported(model, recordings, tmp_path):
    pred = Predictor.from_checkpoint(model)
    (recordings / "r3_bad.txt").write_text("0 1 2\n")
    inputs = expand_inputs(recordings)
    out = tmp_path / "out"
    report = predict_many(pred, inputs, out, "csv", SETTINGS)
    assert report.written == [out / f"r{i}.csv" for i in range(3)]
    assert list(report.failed) == [recordings / "r3_bad.txt"] and "expected 4 columns" in report.failed[inputs[3]]
    assert report.summary() == "4 input(s): 3 written, 0 skipped (already done), 1 failed"
    for i in range(3):  # each output is that input's forecast, as one `predict` writes it
        fc = pred.predict(recordings / f"r{i}.txt", samples=3, seed=1)
        assert len(fc.ped_ids) > 0
        fc.input_sha256 = sha256_file(recordings / f"r{i}.txt")  # what lets a resumed run see a changed input
        assert (out / f"r{i}.csv").read_bytes() == fc.to_csv(tmp_path / "one.csv").read_bytes()
    # a rerun skips the finished inputs and writes the missing one only
    (out / "r1.csv").unlink()
    before = (out / "r0.csv").stat().st_mtime_ns
    again = predict_many(pred, inputs, out, "csv", SETTINGS)
    assert again.written == [out / "r1.csv"] and again.skipped == [out / "r0.csv", out / "r2.csv"]
    assert list(again.failed) == [recordings / "r3_bad.txt"]
    assert (out / "r0.csv").stat().st_mtime_ns == before
    # other settings are refused in that folder, unless resume=False (which replaces every output)
    with pytest.raises(ConfigError, match="changed: settings.samples"):
        predict_many(pred, inputs[:3], out, "csv", PredictSettings(samples=2, seed=1))
    fresh = predict_many(pred, inputs[:3], out, "csv", PredictSettings(samples=2, seed=1), resume=False)
    assert len(fresh.written) == 3 and not fresh.skipped
    assert json.loads((out / MANIFEST).read_text())["settings"]["samples"] == 2


def test_a_scene_folder_is_the_same_scene_however_its_path_is_written(model, recordings, tmp_path, monkeypatch):
    """The manifest knows a scene folder by its files' SHA-256: the same folder given with a trailing
    slash, as an absolute or a relative path, resumes the run; an edited scene file is refused."""
    from ssagcn.inference.batch import plan

    pred = Predictor.from_checkpoint(model)
    scene = tmp_path / "scenes" / "cam"
    scene.mkdir(parents=True)
    (scene / "H.txt").write_text("1 0 0\n0 1 0\n0 0 1\n")
    inputs, out = expand_inputs(recordings), tmp_path / "out"
    plan(pred, inputs, out, "csv", PredictSettings(scene=str(scene)))
    monkeypatch.chdir(tmp_path)
    for spelling in (str(scene) + "/", "scenes/cam", "./scenes/cam/"):
        plan(pred, inputs, out, "csv", PredictSettings(scene=spelling))
    (scene / "H.txt").write_text("2 0 0\n0 2 0\n0 0 1\n")
    with pytest.raises(ConfigError, match=r"changed: scene_sha256\)"):
        plan(pred, inputs, out, "csv", PredictSettings(scene="scenes/cam"))


def test_cli_folder_glob_json_and_flag_errors(model, recordings, tmp_path, capsys):
    ck = ["--checkpoint", str(model), "--samples", "2"]
    out = tmp_path / "out"
    assert main(["predict", "--input", str(recordings / "*.txt"), *ck, "--out-dir", str(out), "--format", "json"]) == 0
    assert capsys.readouterr().out.strip() == "3 input(s): 3 written, 0 skipped (already done), 0 failed"
    assert sorted(p.name for p in out.iterdir()) == ["r0.json", "r1.json", "r2.json", MANIFEST]
    assert json.loads((out / "r0.json").read_text())["num_samples"] == 2
    (recordings / "zz.csv").write_text("frame,ped,x\n0,1,2\n")
    assert main(["predict", "--input", str(recordings), *ck, "--out-dir", str(out), "--format", "json"]) == 1
    cap = capsys.readouterr()
    assert cap.out.strip() == "4 input(s): 0 written, 3 skipped (already done), 1 failed"
    assert f"failed: {recordings / 'zz.csv'}" in cap.err
    (recordings / "zz.txt").write_text("0 1 0 0\n")
    (tmp_path / "ssagcn_predict.csv").write_text("0 1 0 0\n")
    errors = [
        (["--input", str(recordings), "--output", str(tmp_path / "a.csv")], "is a folder of recordings: write them with --out-dir"),
        (["--input", str(recordings / "r0.txt"), "--output", str(tmp_path / "a.csv"), "--format", "json"],
         "--format applies with --out-dir"),
        (["--input", str(recordings / "r0.txt"), "--output", str(tmp_path / "a.csv"), "--devices", "2"],
         "--devices applies with --out-dir"),
        (["--input", str(recordings)], "give --output FILE (one input) or --out-dir FOLDER"),
        (["--input", str(recordings), "--out-dir", str(tmp_path / "o")], "zz.csv and "),
        (["--input", str(tmp_path / "none" / "*.txt"), "--out-dir", str(tmp_path / "o")], "no file matches"),
        (["--input", str(tmp_path / "ssagcn_predict.csv"), "--out-dir", str(out), "--format", "json"],
         "the folder's manifest"),
        (["--input", str(recordings / "r*.txt"), "--out-dir", str(out), "--format", "json", "--samples", "5"],
         "changed: settings.samples"),
    ]
    (tmp_path / "o2").mkdir()
    (tmp_path / "o2" / "r0.csv").write_text("not ours\n")
    errors.append((["--input", str(recordings / "r0.txt"), "--out-dir", str(tmp_path / "o2")], f"no {MANIFEST}"))
    (tmp_path / "o3").mkdir()
    (tmp_path / "o3" / MANIFEST).write_text("{cut off")
    errors.append((["--input", str(recordings / "r0.txt"), "--out-dir", str(tmp_path / "o3")], f"{MANIFEST} is not JSON"))
    for argv, message in errors:
        argv = ["predict", "--checkpoint", str(model), *argv]
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, (argv, err)


def _cli(args: list[str], cwd) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", "ssagcn", *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=300)


def test_two_ddp_processes_write_what_one_process_writes(model, recordings, tmp_path):
    # zz_bad.txt is the 4th input: rank 1 takes it (every 2nd input from the 2nd), rank 0 reports it
    (recordings / "zz_bad.txt").write_text("0 1 2\n")
    one = predict_many(Predictor.from_checkpoint(model), expand_inputs(recordings), tmp_path / "one", "csv", SETTINGS)
    r = _cli(["predict", "--input", str(recordings), "--checkpoint", str(model), "--samples", "3", "--seed", "1",
              "--out-dir", "two", "--devices", "2", "--strategy", "ddp"], tmp_path)
    assert r.returncode == 1, r.stderr
    assert r.stdout == "4 input(s): 3 written, 0 skipped (already done), 1 failed\n"
    assert "on 2 process(es)" in r.stderr and r.stderr.count("zz_bad.txt") == 1
    assert [p.name for p in one.written] == sorted(p.name for p in (tmp_path / "two").glob("*.csv"))
    for path in one.written:
        assert (tmp_path / "two" / path.name).read_bytes() == path.read_bytes()
    again = _cli(["predict", "--input", str(recordings / "r*.txt"), "--checkpoint", str(model), "--samples", "3",
                  "--seed", "1", "--out-dir", "two", "--devices", "2", "--strategy", "ddp"], tmp_path)
    assert again.returncode == 0 and again.stdout == "3 input(s): 0 written, 3 skipped (already done), 0 failed\n"


def test_ddp_training_writes_one_model_and_prints_its_summary_once(tmp_path):
    site = tmp_path / "site"
    for phase, name in (("train", "train/crowds_zara03_train.txt"), ("val", "val/crowds_zara03_val.txt"),
                        ("test", "val/crowds_zara02_val.txt")):
        rows = read_tracks(ZARA1 / name).data
        (site / phase).mkdir(parents=True)
        np.savetxt(site / phase / name.split("/")[1], cut(rows, rows[0, 0], 40), fmt="%g", delimiter="\t")
    (site / "dataset.yaml").write_text("units: m\nfps: 25\n")
    r = _cli(["train", "--dataset", str(site), "--set", "train.epochs=1", "--set", "train.batch_size=4",
              "--out-dir", "run", "--no-progress", "--devices", "2", "--strategy", "ddp", "--accelerator", "cpu"],
             tmp_path)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)  # one JSON document: printed once, by rank 0
    assert summary["model"] == "run/model.pt" and summary["best_epoch"] == 0
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == ["checkpoints", "data.json", "logs", "model.pt",
                                                                     "summary.json", "tb"]
    assert json.loads((tmp_path / "run" / "summary.json").read_text()) == summary


@pytest.mark.parametrize("flags, reason", [
    (["--accelerator", "gpu"], "No supported gpu backend found"),
    (["--devices", "0"], "devices=0"),
    (["--devices", "abc"], "should be an int > 0"),
    (["--strategy", "deepspeed"], "DeepSpeed"),
])
def test_device_settings_lightning_refuses_are_one_line_before_any_file(model, recordings, tmp_path, capsys, flags,
                                                                         reason):
    """``--accelerator gpu`` on a CPU-only machine, ``--devices 0``, a strategy whose package is
    missing: exit 2, one line naming the settings and what the machine offers, and no file written
    (before: Lightning's traceback, exit 1, and the run's data.json or the batch's manifest left)."""
    if "gpu" in flags and torch.cuda.is_available():
        pytest.skip("this machine has a GPU")
    for args, out in ((["train", "--split", "zara1", "--set", "train.epochs=1"], tmp_path / "run"),
                      (["predict", "--input", str(recordings), "--checkpoint", str(model)], tmp_path / "out")):
        if args[0] == "predict" and flags[0] == "--accelerator":
            continue  # predict --out-dir computes on CPU and has no --accelerator
        assert main([*args, "--out-dir", str(out), *flags]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("ssagcn: error: Lightning cannot run") and reason in err[0]
        assert "This machine offers: cpu" in err[0] and not out.exists()


def test_batch_settings_refuse_a_seed_without_samples(model, recordings, tmp_path, capsys):
    """PredictSettings as Predictor.predict: a seed or a sampler is for samples, so with samples=0 it
    is an error (the default seed 0 is no choice), and the CLI refuses --sampler with --samples 0
    before any file (before: every input failed, and the manifest kept the sampler; re-check 8)."""
    with pytest.raises(ConfigError, match="seed=3 fixes the samples, and samples=0 asks for none"):
        PredictSettings(samples=0, seed=3)
    with pytest.raises(ConfigError, match="sampler 'halton' draws samples, and samples=0 asks for none"):
        PredictSettings(samples=0, sampler="halton")
    assert PredictSettings(samples=0).seed == 0
    out = tmp_path / "out"
    assert main(["predict", "--input", str(recordings), "--checkpoint", str(model), "--samples", "0", "--sampler",
                 "halton", "--out-dir", str(out)]) == 2
    assert "--sampler halton draws samples, and --samples 0 asks for none" in capsys.readouterr().err
    assert not out.exists()
    assert main(["predict", "--input", str(recordings), "--checkpoint", str(model), "--out-dir", str(out),
                 "--devices", "2", "--strategy", "ddp_spawn"]) == 2
    assert "give --strategy ddp" in capsys.readouterr().err and not out.exists()


def test_ctrl_c_is_one_line_and_exit_130_and_the_rerun_resumes(model, recordings, tmp_path, capsys, monkeypatch):
    """Ctrl-C in the middle of a batch: one line (no traceback) and exit 130; the outputs written
    before it are complete, and the rerun skips them and writes the rest (before: a traceback and
    death by the signal). With --debug the traceback comes first and the code stays 130."""
    ck = ["--checkpoint", str(model), "--samples", "2"]
    out = tmp_path / "out"
    real, calls = Predictor.predict, []

    def interrupted(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Predictor, "predict", interrupted)
    assert main(["predict", "--input", str(recordings), *ck, "--out-dir", str(out)]) == 130
    err = capsys.readouterr().err
    assert err.startswith("ssagcn: interrupted;") and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in out.iterdir()) == ["r0.csv", MANIFEST]
    calls.clear()
    monkeypatch.setattr(Predictor, "predict", real)
    assert main(["predict", "--input", str(recordings), *ck, "--out-dir", str(out)]) == 0
    assert capsys.readouterr().out.strip() == "3 input(s): 2 written, 1 skipped (already done), 0 failed"
    monkeypatch.setattr(Predictor, "predict", lambda *a, **k: (_ for _ in ()).throw(KeyboardInterrupt))
    assert main(["--debug", "predict", "--input", str(recordings / "r0.txt"), *ck, "--output", str(tmp_path / "f.csv")]) == 130
    err = capsys.readouterr().err
    assert "Traceback" in err and "KeyboardInterrupt" in err and err.strip().splitlines()[-1].startswith("ssagcn: interrupted")
