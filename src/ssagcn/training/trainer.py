"""Lightning training: a LightningModule for SSAGCN, a DataModule over cached windows, atomic
checkpoints, CSV + TensorBoard logs, resume after a kill, and export of the val-selected model."""

from __future__ import annotations

import csv
import dataclasses
import json
import logging
import math
from dataclasses import dataclass
import random
from pathlib import Path
from typing import Any, Callable

import lightning as L
import numpy as np
import torch
from lightning.fabric.loggers.logger import rank_zero_experiment
from lightning.pytorch.callbacks import ModelCheckpoint, WeightAveraging
from lightning.pytorch.loggers import CSVLogger, TensorBoardLogger
from lightning.pytorch.loggers.csv_logs import ExperimentWriter
from lightning.pytorch.plugins.io import TorchCheckpointIO

from ssagcn.io.atomic import atomic_open, atomic_write_text, remove_partial_writes
from ssagcn.io.checksums import sha256_file
from ssagcn.provenance import command, version
from ssagcn.checkpoints import save_model
from ssagcn.io.torchio import atomic_torch_save, safe_torch_load
from ssagcn.config import Config, ConfigError, TrainConfig
from ssagcn.data.batches import Batch, SizeBucketSampler, WindowDataset
from ssagcn.data.datasets import Dataset, dataset_of, fit_phases
from ssagcn.data.windows import WindowSet
from ssagcn.engine import check_devices
from ssagcn.evaluation.metrics import displacement_errors, scene_nll
from ssagcn.sampling import learned_samplers
from ssagcn.models.ssagcn import SSAGCN, count_parameters, scene_parameters
from ssagcn.data.scenes import SceneBank


log = logging.getLogger("ssagcn")


def _sgd(params, cfg: TrainConfig) -> torch.optim.Optimizer:
    return torch.optim.SGD(params, lr=cfg.lr, momentum=cfg.momentum, weight_decay=cfg.weight_decay)


def _adam(params, cfg: TrainConfig) -> torch.optim.Optimizer:
    return torch.optim.Adam(params, lr=cfg.lr, weight_decay=cfg.weight_decay)


def _adamw(params, cfg: TrainConfig) -> torch.optim.Optimizer:
    return torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)


OPTIMIZERS: dict[str, Callable[[Any, TrainConfig], torch.optim.Optimizer]] = {"sgd": _sgd, "adam": _adam, "adamw": _adamw}

SCHEDULERS: dict[str, Callable[[torch.optim.Optimizer, TrainConfig], Any]] = {
    "none": lambda opt, cfg: None,
    "step": lambda opt, cfg: torch.optim.lr_scheduler.StepLR(opt, step_size=cfg.step_size, gamma=cfg.gamma),
    "cosine": lambda opt, cfg: torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=cfg.epochs),
}


def optimizers(params, cfg: TrainConfig) -> Any:
    """``train.optimizer`` over ``params`` with ``train.scheduler``, as ``configure_optimizers``
    returns them (the model and the sampler stages alike)."""
    if cfg.optimizer not in OPTIMIZERS:
        raise ValueError(f"unknown optimizer {cfg.optimizer!r}; choose from {sorted(OPTIMIZERS)}")
    if cfg.scheduler not in SCHEDULERS:
        raise ValueError(f"unknown scheduler {cfg.scheduler!r}; choose from {sorted(SCHEDULERS)}")
    opt = OPTIMIZERS[cfg.optimizer](params, cfg)
    sched = SCHEDULERS[cfg.scheduler](opt, cfg)
    return opt if sched is None else {"optimizer": opt, "lr_scheduler": sched}


def rotate_scenes(traj: torch.Tensor, gen: torch.Generator | None = None) -> torch.Tensor:
    """Rotate each scene (B, T, N, 2) by its own uniform random angle about the origin. The
    adjacency is rotation invariant, so cached graphs stay valid."""
    ang = torch.rand(traj.shape[0], generator=gen, device=traj.device, dtype=traj.dtype) * (2 * math.pi)
    c, s = torch.cos(ang)[:, None, None], torch.sin(ang)[:, None, None]
    x, y = traj[..., 0], traj[..., 1]
    return torch.stack([c * x - s * y, s * x + c * y], -1)


class NonFiniteLoss(ValueError):
    """Training diverged (NaN or infinite loss); the run stops and exports nothing."""


class SSAGCNModule(L.LightningModule):
    """Trains :class:`SSAGCN` with the Gaussian NLL (Eq. 13), averaged per scene then over scenes."""

    def __init__(self, config: dict[str, Any]):
        super().__init__()
        self.save_hyperparameters({"config": config})
        self.cfg = Config.from_dict(config)
        self.model = SSAGCN(self.cfg.model, self.cfg.graph)
        self._val: dict[str, float] = {}

    def forward(self, batch: Batch):
        return self.model(batch.traj[:, : self.cfg.data.obs_len], batch.mask, batch.adj, batch.scene)

    def loss(self, batch: Batch) -> torch.Tensor:
        obs_len = self.cfg.data.obs_len
        obs, fut = batch.traj[:, :obs_len], batch.traj[:, obs_len:]
        g = self.model(obs, batch.mask, batch.adj, batch.scene)
        return scene_nll(g, self.model.targets(obs, fut), batch.mask).mean()

    def training_step(self, batch: Batch, batch_idx: int) -> torch.Tensor:
        if self.cfg.data.augment_rotate:
            # world coordinates only: batch.scene keeps the unrotated positions for the image lookup
            batch = dataclasses.replace(batch, traj=rotate_scenes(batch.traj))
        loss = self.loss(batch)
        if not torch.isfinite(loss):
            raise NonFiniteLoss(f"the training loss became {float(loss.detach())} at epoch {self.current_epoch}, step "
                                f"{self.global_step} (train.lr={self.cfg.train.lr}); nothing was exported: lower "
                                "train.lr or check the data, then rerun with --no-resume")
        self.log("train/loss", loss, prog_bar=True, batch_size=batch.traj.shape[0])
        return loss

    def on_validation_epoch_start(self) -> None:
        self._val = {"nll": 0.0, "scenes": 0, "ade": 0.0, "fde": 0.0, "agents": 0}

    def validation_step(self, batch: Batch, batch_idx: int) -> None:
        obs_len = self.cfg.data.obs_len
        obs, fut = batch.traj[:, :obs_len], batch.traj[:, obs_len:]
        g = self.model(obs, batch.mask, batch.adj, batch.scene)
        nll = scene_nll(g, self.model.targets(obs, fut), batch.mask)
        ade, fde = displacement_errors(self.model.to_positions(obs, g.mu), fut)
        m = batch.mask.to(ade.dtype)
        self._val["nll"] += float(nll.sum())
        self._val["scenes"] += nll.shape[0]
        self._val["ade"] += float((ade * m).sum())
        self._val["fde"] += float((fde * m).sum())
        self._val["agents"] += int(batch.mask.sum())

    def on_validation_epoch_end(self) -> None:
        v = self._val
        if not v.get("scenes"):
            return
        self.log_dict(
            {"val/loss": v["nll"] / v["scenes"], "val/ade": v["ade"] / v["agents"], "val/fde": v["fde"] / v["agents"]},
            prog_bar=True, sync_dist=True,
        )

    def transfer_batch_to_device(self, batch: Batch, device: torch.device, dataloader_idx: int) -> Batch:
        return batch.to(device)

    def configure_optimizers(self):
        return optimizers(self.parameters(), self.cfg.train)


class TrajectoryDataModule(L.LightningDataModule):
    """The train and val windows of a config's dataset (``dataset``, default the one its data
    settings name: :func:`ssagcn.data.datasets.dataset_of`), with their graphs and, for a model with
    a scene branch or a goal sampler, their scenes; or given window sets ``train`` / ``val``, whose
    scenes the dataset reads."""

    def __init__(self, cfg: Config, train: WindowSet | None = None, val: WindowSet | None = None,
                 dataset: Dataset | None = None):
        super().__init__()
        self.cfg = cfg
        self.dataset = dataset
        self._given = (train, val)
        self.train_ws: WindowSet | None = None
        self.val_ws: WindowSet | None = None
        self.train_scenes: SceneBank | None = None
        self.val_scenes: SceneBank | None = None

    def setup(self, stage: str | None = None) -> None:
        if self.train_ws is not None:
            return
        ds = self.dataset or dataset_of(self.cfg.data)
        train, val = self._given
        self.train_ws, self.train_scenes = ds.fit_windows(self.cfg) if train is None else (train, ds.scenes(train.files, self.cfg))
        self.val_ws, self.val_scenes = ds.val_windows(self.cfg) if val is None else (val, ds.scenes(val.files, self.cfg))

    def _generator(self) -> torch.Generator:
        """A generator of the loader's own, so that making its iterator draws nothing from the
        global random state (which the rotations of a resumed run must find as they left it)."""
        return torch.Generator().manual_seed(self.cfg.train.seed)

    def train_dataloader(self):
        ds = WindowDataset(self.train_ws, self.cfg.data.obs_len, self.train_scenes)
        sampler = SizeBucketSampler(self.train_ws.sizes, self.cfg.train.batch_size, self.cfg.train.seed)
        if self.trainer is not None:  # a resumed run's first iterator is made before any epoch hook
            sampler.set_epoch(self.trainer.current_epoch)
        return torch.utils.data.DataLoader(ds, batch_sampler=sampler, collate_fn=ds.collate, generator=self._generator())

    def val_dataloader(self):
        ds = WindowDataset(self.val_ws, self.cfg.data.obs_len, self.val_scenes)
        return torch.utils.data.DataLoader(ds, batch_size=self.cfg.train.batch_size, collate_fn=ds.collate,
                                           generator=self._generator())


class BatchSamplerEpoch(L.Callback):
    """Tell the training batch sampler the epoch (Lightning calls ``set_epoch`` on a loader's
    ``sampler``, not on its ``batch_sampler``), so each epoch has its own batches and a rerun epoch
    the same ones (:class:`SizeBucketSampler` is seeded by the seed and the epoch)."""

    def on_train_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        sampler = getattr(trainer.train_dataloader, "batch_sampler", None)
        if callable(getattr(sampler, "set_epoch", None)):
            sampler.set_epoch(trainer.current_epoch)


class SaveLast(L.Callback):
    """Write ``last.ckpt`` after every epoch (validation included), so a killed run resumes from
    its latest epoch; Lightning's ``save_last`` only writes when the monitored metric improves.
    The logs are flushed first, so the checkpoint never holds an epoch whose rows are not on disk."""

    def __init__(self, path: Path):
        self.path = path

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        for logger in trainer.loggers:
            logger.save()
        trainer.save_checkpoint(self.path, weights_only=False)  # full state, for resuming


class RandomState(L.Callback):
    """The global torch (CPU and CUDA), numpy and python random states, saved in every checkpoint
    and restored when training starts from one, so a resumed run draws what an uninterrupted run
    draws (the rotations of ``data.augment_rotate``). They are restored at ``on_train_start``,
    after Lightning's sanity check, which draws from them in both runs alike."""

    def __init__(self) -> None:
        self._loaded: dict[str, Any] | None = None

    def state_dict(self) -> dict[str, Any]:
        _, keys, pos, has_gauss, gauss = np.random.get_state()
        state = {"torch": torch.get_rng_state(), "python": random.getstate(),
                 "numpy": [torch.from_numpy(keys.astype(np.int64)), int(pos), int(has_gauss), float(gauss)]}
        if torch.cuda.is_available() and torch.cuda.is_initialized():
            state["cuda"] = torch.cuda.get_rng_state_all()
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self._loaded = state_dict

    def on_train_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        state, self._loaded = self._loaded, None
        if state is None:
            return
        torch.set_rng_state(state["torch"])
        keys, pos, has_gauss, gauss = state["numpy"]
        np.random.set_state(("MT19937", keys.numpy().astype(np.uint32), pos, has_gauss, gauss))
        kind, internal, gauss_next = state["python"]
        random.setstate((kind, tuple(internal), gauss_next))
        if "cuda" in state and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(state["cuda"])


class _RunCSVWriter(ExperimentWriter):
    """Lightning's CSV writer, except that the rows of a resumed run's finished epochs are kept
    (Lightning deletes ``metrics.csv`` when the folder exists) and every save rewrites the whole
    file atomically."""

    def __init__(self, log_dir: str, keep_through: int | None):
        super().__init__(log_dir)
        self.rows = [] if keep_through is None else _rows_through(Path(self.metrics_file_path), keep_through)

    def _check_log_dir_exists(self) -> None:
        """Keep an earlier ``metrics.csv``: :meth:`save` replaces it whole."""

    def save(self) -> None:
        if not self.metrics:
            return
        self.rows += self.metrics
        self.metrics = []
        keys = sorted(set().union(*self.rows))
        with atomic_open(self.metrics_file_path, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=keys)
            writer.writeheader()
            writer.writerows(self.rows)


def _rows_through(path: Path, epoch: int) -> list[dict[str, str]]:
    """The rows of ``path`` (a ``metrics.csv``) logged in epochs ``<= epoch``; none if it is missing."""
    if not path.is_file():
        return []
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    return [r for r in rows if r.get("epoch") not in (None, "") and int(float(r["epoch"])) <= epoch]


class RunCSVLogger(CSVLogger):
    """``OUT_DIR/logs/metrics.csv`` that survives a resume: ``keep_through`` (the last finished epoch
    of the checkpoint resumed from, None for a fresh run) keeps the rows of that epoch and earlier;
    the rows of the epoch the kill interrupted are dropped, since that epoch is trained again."""

    def __init__(self, save_dir: str | Path, keep_through: int | None = None):
        super().__init__(save_dir, name="logs", version="")
        self._keep_through = keep_through

    @property
    @rank_zero_experiment
    def experiment(self) -> _RunCSVWriter:
        if self._experiment is None:
            self._fs.makedirs(self.root_dir, exist_ok=True)
            self._experiment = _RunCSVWriter(self.log_dir, self._keep_through)
        return self._experiment


def fit_meta(cfg: Config) -> dict[str, str]:
    """What a trained file was fitted on and how its epoch was chosen, for its meta: ``fit``
    ("train" or "train+val", data.fit_val) and ``select`` (train.select)."""
    return {"fit": "+".join(fit_phases(cfg.data)), "select": cfg.train.select}


def weight_averaging(cfg: TrainConfig) -> list[L.Callback]:
    """The weight-averaging callback of ``cfg.ema_decay`` (none for 0): after every optimizer step
    ``average <- lerp(average, weights, 1 - decay)``; validation, checkpoints and the end of training
    see the average. The lerp leaves a weight that does not change (a frozen SSAGCN under a sampler
    stage) bit for bit as it is, where ``decay * a + (1 - decay) * a`` would round it."""
    if cfg.ema_decay == 0:
        return []
    step = 1 - cfg.ema_decay
    return [WeightAveraging(avg_fn=lambda average, weights, _n: torch.lerp(average, weights, step))]


class AtomicCheckpointIO(TorchCheckpointIO):
    """Lightning checkpoints written to a temporary file and renamed, so a kill never leaves a
    truncated ``last.ckpt``."""

    def save_checkpoint(self, checkpoint: dict[str, Any], path, storage_options=None) -> None:
        atomic_torch_save(checkpoint, path)


def resume_epoch(last: Path, cfg: Config) -> int:
    """The last finished epoch of the run in ``last`` (a Lightning ``last.ckpt``), after checking that
    it can be resumed with ``cfg``: a readable file of the same config (another schedule or setting
    would silently train something else, e.g. a cosine schedule over the old epoch count)."""
    hint = "start afresh with --no-resume or another --out-dir"
    try:
        obj = safe_torch_load(last, ConfigError, "no checkpoint", "unreadable checkpoint")
    except ConfigError:
        raise ConfigError(f"{last}: unreadable checkpoint (truncated, or not written by ssagcn train); {hint}") from None
    try:
        saved = Config.from_dict(obj["hyper_parameters"]["config"]).to_dict()
        epoch = int(obj["epoch"])
    except (KeyError, TypeError, ValueError) as err:
        raise ConfigError(f"{last}: not a resumable ssagcn run ({err}); {hint}") from None
    now = cfg.to_dict()
    changed = [f"{sec}.{key}: {saved[sec][key]!r} -> {now[sec][key]!r}" for sec in now for key in now[sec]
               if saved.get(sec, {}).get(key) != now[sec][key]]
    if changed:
        raise ConfigError(f"{last.parent.parent}: holds a run of other settings ({'; '.join(changed[:3])}); resuming "
                          f"would mix them; {hint}")
    return epoch


#: the file in a run folder that records the SHA-256 of each file the run reads (train and val)
RUN_DATA = "data.json"


def check_run_data(out_dir: Path, datamodule: L.LightningDataModule, resume: bool) -> None:
    """Record in ``out_dir/data.json`` the SHA-256 of every file ``datamodule`` reads (its train and
    val windows' files); where a resumed run's record differs (a file edited, added or removed
    since), ConfigError naming it: resuming, or keeping a finished run, would mix two data sets.
    The same contents at other paths (a moved or copied dataset folder) are the same data: the
    run's settings check then names the folder it was trained on against the one given."""
    files = {str(f) for ws in (getattr(datamodule, "train_ws", None), getattr(datamodule, "val_ws", None))
             if ws is not None for f in ws.files}
    now = {f: sha256_file(f) for f in sorted(files) if Path(f).is_file()}
    record = out_dir / RUN_DATA
    if resume and record.is_file() and (out_dir / "checkpoints" / "last.ckpt").is_file():
        try:
            before = json.loads(record.read_text())["sha256"]
        except (OSError, ValueError, KeyError, TypeError):
            before = None
        same_files = isinstance(before, dict) and sorted(before.values()) == sorted(now.values())
        if same_files and before != now:
            return  # the record stays as it was: the settings check decides
        if before is not None and before != now:
            changed = sorted(set(before) ^ set(now)) or sorted(f for f in now if before.get(f) != now[f])
            raise ConfigError(f"{out_dir}: holds a run of other data ({Path(changed[0]).name} "
                              f"{'changed' if changed[0] in before and changed[0] in now else 'added or removed'} since); "
                              "resuming would mix them; start afresh with --no-resume or another --out-dir")
    text = json.dumps({"sha256": now}, indent=1)
    if not record.is_file() or record.read_text() != text:  # a rerun of a finished run changes no file
        out_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(record, text)


def _finished_run(out_dir: Path, epoch: int, cfg: Config) -> dict[str, Any] | None:
    """The summary of a run that finished its schedule and exported its model, else None."""
    summary = out_dir / "summary.json"
    if epoch < cfg.train.epochs - 1 or not summary.is_file():
        return None
    try:
        done = json.loads(summary.read_text())
    except (OSError, ValueError):
        return None
    return done if Path(done.get("model", "")).is_file() else None


@dataclass
class Fitted:
    """What :func:`fit` returns: the trainer, the exported epoch's checkpoint (loaded into the
    module), its epoch and its ``train.monitor`` score."""

    trainer: L.Trainer | None
    epoch: int
    score: float | None


def fit(
    module: L.LightningModule,
    datamodule: L.LightningDataModule,
    cfg: Config,
    out_dir: Path,
    accelerator: str = "cpu",
    devices: int | str = 1,
    strategy: str = "auto",
    resume: bool = True,
    progress: bool = True,
    num_nodes: int = 1,
) -> Fitted | dict[str, Any]:
    """Fit ``module`` (the model or a sampler stage) with one trainer setup: CSV and TensorBoard logs
    under ``out_dir``, the val-best checkpoint on ``train.monitor``, ``last.ckpt`` after every epoch
    (a rerun resumes from it; a finished run returns its ``summary.json`` unchanged), atomic
    checkpoint writes, deterministic ops. The exported epoch (``train.select``: best or last) is
    loaded into ``module``. Seed with ``train.seed`` before building ``module`` (its initial weights).
    ``accelerator``, ``devices``, ``strategy`` and ``num_nodes`` are Lightning's (e.g. ``strategy="ddp"``)."""
    check_devices(accelerator, devices, strategy, num_nodes)  # before the run's folder gets a file
    ckpt_dir = out_dir / "checkpoints"
    datamodule.setup("fit")  # read (or refuse) the data before the trainer makes the run's folders
    check_run_data(out_dir, datamodule, resume)
    best_cb = ModelCheckpoint(dirpath=ckpt_dir, filename="best", monitor=cfg.train.monitor, mode="min",
                              enable_version_counter=False)
    last = ckpt_dir / "last.ckpt"
    ckpt_path = str(last) if resume and last.is_file() else None
    start = None
    if ckpt_path:
        start = resume_epoch(last, cfg)
        finished = _finished_run(out_dir, start, cfg)
        if finished is not None:
            log.info("%s: this run already finished (epoch %d of %d); nothing to do (--no-resume trains it again)",
                     out_dir, start + 1, cfg.train.epochs)
            return finished
        for folder in (out_dir, ckpt_dir, out_dir / "logs"):
            remove_partial_writes(folder)
        log.info("resuming from %s (epoch %d of %d)", last, start + 1, cfg.train.epochs)
    elif any(ckpt_dir.glob("*.ckpt")):
        log.info("%s: starting afresh (no resume): the checkpoints of the run there are replaced as this one goes",
                 ckpt_dir)
    # no val windows (allowed with train.select=last, Dataset.val_windows): no val loop and no
    # val-best checkpoint, rather than Lightning's warnings about an empty loader and a missing metric
    validates = datamodule.val_ws is None or len(datamodule.val_ws) > 0
    trainer = L.Trainer(
        max_epochs=cfg.train.epochs,
        accelerator=accelerator,
        devices=devices,
        strategy=strategy,
        num_nodes=num_nodes,
        gradient_clip_val=cfg.train.grad_clip or None,
        logger=[RunCSVLogger(out_dir, keep_through=start), TensorBoardLogger(out_dir, name="tb", version="")],
        callbacks=[*([best_cb] if validates else []), SaveLast(last), RandomState(), BatchSamplerEpoch(),
                   *weight_averaging(cfg.train)],
        limit_val_batches=None if validates else 0,
        num_sanity_val_steps=None if validates else 0,
        plugins=[AtomicCheckpointIO()],
        enable_progress_bar=progress,
        enable_model_summary=False,
        deterministic=True,
        use_distributed_sampler=False,  # SizeBucketSampler shards batches across ranks itself
        log_every_n_steps=10,
    )
    trainer.fit(module, datamodule=datamodule, ckpt_path=ckpt_path, weights_only=True)
    last_epoch = cfg.train.select == "last"
    best = torch.load(last if last_epoch else best_cb.best_model_path or last, map_location="cpu", weights_only=True)
    module.load_state_dict(best["state_dict"])
    score = trainer.callback_metrics.get(cfg.train.monitor) if last_epoch else best_cb.best_model_score
    return Fitted(trainer, int(best.get("epoch", -1)), None if score is None else float(score))


def finished_export(done: dict[str, Any], export_path: str | Path | None) -> dict[str, Any]:
    """A finished run's summary ``done``, its model also written to ``export_path`` where one is
    asked for elsewhere (the same file, byte for byte: a rerun with ``--output`` is not ignored)."""
    if export_path is None or Path(export_path).resolve() == Path(done["model"]).resolve():
        return done
    with atomic_open(export_path, "wb") as fh:
        fh.write(Path(done["model"]).read_bytes())
    log.info("its model %s written to %s", done["model"], export_path)
    return {**done, "model": str(export_path)}


def export_run(model: SSAGCN, cfg: Config, out_dir: Path, export_path: str | Path | None,
               meta: dict[str, Any]) -> dict[str, Any]:
    """Save ``model`` to ``export_path`` (default ``out_dir/model.pt``) with ``meta`` and the run's
    ``summary.json``; returns the summary."""
    export_path = Path(export_path or out_dir / "model.pt")
    save_model(model, cfg, export_path, meta)
    summary = {**meta, "model": str(export_path)}
    atomic_write_text(out_dir / "summary.json", json.dumps(summary, indent=2, allow_nan=False))
    return summary


def train(
    cfg: Config,
    out_dir: str | Path,
    accelerator: str = "cpu",
    devices: int | str = 1,
    strategy: str = "auto",
    resume: bool = True,
    progress: bool = True,
    datamodule: TrajectoryDataModule | None = None,
    export_path: str | Path | None = None,
    num_nodes: int = 1,
) -> dict[str, Any]:
    """Fit on train, select on ``cfg.train.monitor`` over val, and export the selected model.

    Re-running with the same ``out_dir`` resumes from ``out_dir/checkpoints/last.ckpt``. In a
    multi-process run (``strategy="ddp"``) global rank 0 exports and returns the summary; the other
    ranks write nothing and return ``{"global_rank": k, "trainer": ...}``."""
    out_dir = Path(out_dir)
    heads = [s.enabling_key for s in learned_samplers() if s.has_head(cfg)]
    if heads:
        raise ConfigError(f"{', '.join(heads)} > 0: a learned sampler is trained on a trained model with "
                          "`ssagcn train-sampler`, not by `ssagcn train` (set it to 0 here)")
    L.seed_everything(cfg.train.seed, workers=True, verbose=False)
    module = SSAGCNModule(cfg.to_dict())
    done = fit(module, datamodule or TrajectoryDataModule(cfg), cfg, out_dir, accelerator, devices, strategy, resume,
               progress, num_nodes)
    if not isinstance(done, Fitted):
        return {**finished_export(done, export_path), "trainer": None}
    if not done.trainer.is_global_zero:
        return {"global_rank": done.trainer.global_rank, "trainer": done.trainer}
    meta = {
        "monitor": cfg.train.monitor,
        **fit_meta(cfg),
        "best_score": done.score,
        "best_epoch": done.epoch,
        "parameters": count_parameters(module.model),
        "scene_parameters": scene_parameters(module.model),
        "command": command(), "ssagcn_version": version(),
    }
    return {**export_run(module.model, cfg, out_dir, export_path, meta), "trainer": done.trainer}
