"""Faithful resume: a training process killed with SIGKILL at any point (mid-epoch, between two
epochs, while it writes a checkpoint or the metrics) and run again ends with the weights, the
``metrics.csv`` rows, the selected checkpoint and the summary of a run that was never interrupted,
bit for bit on CPU."""

import json
import logging
import multiprocessing
import os
import signal
from pathlib import Path

import pytest
import torch

import ssagcn.training.trainer as T
from conftest import write_tracks
from ssagcn.config import Config, TrainConfig
from ssagcn.data.windows import load_windows
from ssagcn.io.atomic import atomic_open


def _train(kill_at: str) -> None:
    """Train 3 epochs on tiny data in the current folder, logging to ``log.txt``; ``kill_at``
    makes the process SIGKILL itself at one point of epoch 1. Runs in a forked child only: its
    patches die with it."""
    logging.getLogger("ssagcn").addHandler(logging.FileHandler("log.txt"))
    logging.getLogger("ssagcn").setLevel(logging.INFO)

    def die():
        os.kill(os.getpid(), signal.SIGKILL)

    if kill_at == "mid-epoch":
        step = T.SSAGCNModule.training_step

        def training_step(self, batch, batch_idx):
            if self.current_epoch == 1 and batch_idx == 2:
                die()
            return step(self, batch, batch_idx)
        T.SSAGCNModule.training_step = training_step
    elif kill_at == "between-epochs":
        end = T.SaveLast.on_train_epoch_end

        def on_train_epoch_end(self, trainer, module):
            end(self, trainer, module)
            if trainer.current_epoch == 1:
                die()
        T.SaveLast.on_train_epoch_end = on_train_epoch_end
    elif kill_at == "checkpoint-write":
        save = T.atomic_torch_save

        def atomic_torch_save(obj, path):
            if Path(path).name == "last.ckpt" and obj["epoch"] == 1:
                with atomic_open(path, "wb") as fh:
                    fh.write(b"half a checkpoint")
                    fh.flush()
                    die()
            save(obj, path)
        T.atomic_torch_save = atomic_torch_save
    elif kill_at == "metrics-write":
        save_rows = T._RunCSVWriter.save

        def save_metrics(self):
            if any(float(r.get("epoch", 0)) == 1 for r in self.metrics):
                with atomic_open(self.metrics_file_path, "w") as fh:
                    fh.write("epoch,st")
                    fh.flush()
                    die()
            save_rows(self)
        T._RunCSVWriter.save = save_metrics
    data = Path("data")
    data.mkdir(exist_ok=True)
    files = [write_tracks(data / f"s{i}.txt", n_frames=30, n_peds=4, seed=i) for i in range(2)]
    ws = load_windows(files, Config().data, Config().graph, use_cache=False)
    cfg = Config(train=TrainConfig(epochs=3, batch_size=4))
    T.train(cfg, "run", progress=False, datamodule=T.TrajectoryDataModule(cfg, ws, ws))


def _in_folder(folder: Path, kill_at: str) -> None:
    os.chdir(folder)
    _train(kill_at)


def _run(folder: Path, kill_at: str = "") -> tuple[int, str]:
    """The exit code (negative: killed by that signal) and the log of a training process in
    ``folder``: a fork of this one, which has torch and Lightning imported already (a fresh
    interpreter spends most of such a run importing them), so the kill ends a real process."""
    folder.mkdir(parents=True, exist_ok=True)
    child = multiprocessing.get_context("fork").Process(target=_in_folder, args=(folder, kill_at))
    child.start()
    child.join(300)
    if child.is_alive():
        child.kill()
        pytest.fail(f"the training process in {folder} ran past 300 s")
    log = folder / "log.txt"
    return child.exitcode, log.read_text() if log.exists() else ""


def _outputs(run: Path) -> dict:
    """What must not depend on a kill: weights, optimizer state, metrics rows, selection, summary."""
    last = torch.load(run / "checkpoints" / "last.ckpt", weights_only=True)
    best = torch.load(run / "checkpoints" / "best.ckpt", weights_only=True)
    return {
        "model": torch.load(run / "model.pt", weights_only=True)["state_dict"],
        "last": last["state_dict"], "optimizer": last["optimizer_states"][0]["state"],
        "best": best["state_dict"], "best_epoch": best["epoch"],
        "metrics": (run / "logs" / "metrics.csv").read_text(),
        "summary": json.loads((run / "summary.json").read_text()),
        "files": sorted(p.relative_to(run).as_posix() for p in run.rglob("*") if p.is_file() and "tb" not in p.parts),
    }


def _same_tensors(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        _same_tensors(a[k], b[k]) if isinstance(a[k], dict) else torch.equal(a[k], b[k]) for k in a)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("resume")
    code, log = _run(root / "plain")
    assert code == 0, log
    return _outputs(root / "plain" / "run")


#: where the kill happens, and the epochs last.ckpt then holds (what the rerun resumes from)
KILLS = [("mid-epoch", 1), ("between-epochs", 2), ("checkpoint-write", 1), ("metrics-write", 1)]


@pytest.mark.parametrize("kill_at, finished", KILLS)
def test_a_killed_and_resumed_run_ends_as_an_uninterrupted_one(uninterrupted, tmp_path, kill_at, finished):
    folder = tmp_path / kill_at
    code, log = _run(folder, kill_at)
    assert code == -signal.SIGKILL, log
    assert not (folder / "run" / "model.pt").exists()
    code, log = _run(folder)
    assert code == 0 and (folder / "run" / "model.pt").is_file(), log
    assert "resuming from" in log and f"(epoch {finished} of 3)" in log, log
    got = _outputs(folder / "run")
    for key in ("model", "last", "best", "optimizer"):
        assert _same_tensors(got[key], uninterrupted[key]), key
    assert got["metrics"] == uninterrupted["metrics"]
    assert got["best_epoch"] == uninterrupted["best_epoch"]
    assert got["summary"] == uninterrupted["summary"]
    assert got["files"] == uninterrupted["files"]  # no partial temporary file left behind


def test_each_epoch_has_its_own_batches(tiny_windows, tmp_path, monkeypatch):
    """Lightning calls set_epoch on a loader's sampler, not its batch_sampler: without
    BatchSamplerEpoch every epoch trained on the same batches in the same order."""
    from ssagcn.config import Config, TrainConfig
    from ssagcn.training.trainer import SSAGCNModule, TrajectoryDataModule, train

    seen: dict[int, list[list[int]]] = {}
    step = SSAGCNModule.training_step

    def training_step(self, batch, batch_idx):
        seen.setdefault(self.current_epoch, []).append(batch.index.tolist())
        return step(self, batch, batch_idx)

    monkeypatch.setattr(SSAGCNModule, "training_step", training_step)
    cfg = Config(train=TrainConfig(epochs=3, batch_size=4))
    train(cfg, tmp_path / "run", progress=False, datamodule=TrajectoryDataModule(cfg, tiny_windows, tiny_windows))
    assert sorted(seen) == [0, 1, 2]
    assert all(sorted(i for b in seen[e] for i in b) == list(range(len(tiny_windows))) for e in seen)
    assert seen[0] != seen[1] != seen[2] != seen[0]
