"""Learned purposive sampling for a trained SSAGCN (NPSN: Bae, Park and Jeon, "Non-Probability
Sampling Network for Stochastic Human Trajectory Prediction", CVPR 2022). Not part of the SSAGCN
paper: an optional second training stage, reported beside the paper's random sampling.

The Gaussians stay those of the frozen model. A small network maps each agent's observed motion and
its predicted final Gaussian to K points ``u`` in the unit square; ``z = ndtri(u)`` replaces the
random standard-normal draws of :mod:`ssagcn.sampling` and is applied, like the ``scene`` samplers,
in the agent's heading frame and shared by all predicted steps (sample k of an agent is the same
quantile of every step's Gaussian). It is trained on the train split with NPSN's loss: the
best-of-K distance (here ADE + FDE of the closest of the K trajectories, per agent) plus 0.01 times
a discrepancy term (minus the log of each point's distance to its nearest other point) that keeps
the K points apart; the epoch is chosen on val best-of-K FDE.

Differences from NPSN: the points depend on each agent alone (NPSN adds a graph attention over the
scene's agents) and on the model's predicted final Gaussian, in a rotation-invariant heading frame.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, Sequence

import lightning as L
import torch
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.loggers import CSVLogger

from .atomic import atomic_write_text
from .provenance import command, version
from .checkpoints import load_model, save_model
from .config import (CONFIG_DIR, Config, ConfigError, deep_merge, display_path, parse_override, read_yaml_layers,
                     validate)
from .data import Batch
from .metrics import MetricAccumulator, displacement_errors
from .model import SSAGCN
from .sampling import GOAL, LEARNED, PURPOSIVE, purposive_gaussians
from .training import AtomicCheckpointIO, BatchSamplerEpoch, fit_meta, rotate_scenes, weight_averaging

#: weight of the discrepancy term (NPSN's)
DISCREPANCY_WEIGHT = 0.01


def discrepancy(u: torch.Tensor) -> torch.Tensor:
    """NPSN's discrepancy term per agent (B, N): minus the mean log distance of each of the K points
    ``u`` (K, B, N, 2) to its nearest other point."""
    K = u.shape[0]
    d = (u[:, None] - u[None]).norm(dim=-1)  # (K, K, B, N)
    d = d + torch.eye(K, dtype=u.dtype, device=u.device)[:, :, None, None] * 1e6
    return -d.min(dim=1).values.clamp_min(1e-6).log().mean(0)


class SamplerStageModule(L.LightningModule):
    """What the learned-sampler stages share: the SSAGCN of ``config`` with only its sampler
    (the model attribute named ``SAMPLER``) trainable, val best-of-K ADE / FDE of
    :meth:`val_samples`, and AdamW with a cosine schedule over ``train.epochs``."""

    SAMPLER = ""

    def __init__(self, config: dict[str, Any]):
        super().__init__()
        self.save_hyperparameters({"config": config})
        self.cfg = Config.from_dict(config)
        self.model = SSAGCN(self.cfg.model, self.cfg.graph)
        if getattr(self.model, self.SAMPLER) is None:
            raise ConfigError(f"the {self.SAMPLER} stage needs a model with a {self.SAMPLER} sampler (see stage_config)")
        for name, p in self.model.named_parameters():  # only the sampler learns
            p.requires_grad_(name.startswith(self.SAMPLER + "."))
        self._val = MetricAccumulator()

    def on_train_epoch_start(self) -> None:
        self.model.eval()  # frozen: no dropout

    def val_samples(self, batch: Batch) -> torch.Tensor:
        """The K samples (K, B, P, N, 2) in world positions that val scores."""
        raise NotImplementedError

    def on_validation_epoch_start(self) -> None:
        self._val = MetricAccumulator()

    def validation_step(self, batch: Batch, batch_idx: int) -> None:
        self._val.update(None, self.val_samples(batch), batch.traj[:, self.cfg.data.obs_len :], batch.mask)

    def on_validation_epoch_end(self) -> None:
        r = self._val.compute()
        if r:
            self.log_dict({"val/min_ade": r["min_ade"], "val/min_fde": r["min_fde"]}, prog_bar=True, sync_dist=True)

    def transfer_batch_to_device(self, batch: Batch, device: torch.device, dataloader_idx: int) -> Batch:
        return batch.to(device)

    def configure_optimizers(self):
        tc = self.cfg.train
        params = getattr(self.model, self.SAMPLER).parameters()
        opt = torch.optim.AdamW(params, lr=tc.lr, weight_decay=tc.weight_decay)
        return {"optimizer": opt, "lr_scheduler": torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=tc.epochs)}


class PurposiveModule(SamplerStageModule):
    """Trains the :class:`~ssagcn.model.PurposiveSampler` of ``model`` (``model.purposive``); the rest
    of the SSAGCN is frozen (loaded from the base checkpoint by :func:`train_purposive`)."""

    SAMPLER = PURPOSIVE

    def sample(self, batch: Batch) -> tuple[torch.Tensor, torch.Tensor]:
        """The K purposive samples (K, B, P, N, 2) in world positions, and the points u (K, B, N, 2)."""
        obs = batch.traj[:, : self.cfg.data.obs_len]
        with torch.no_grad():
            g = self.model(obs, batch.mask, batch.adj, batch.scene)
            heading = self.model.to_positions(obs, g.mu)[:, -1] - obs[:, -1]
        samples, u = purposive_gaussians(self.model, obs, g, self.cfg.model.purposive_samples, heading)
        return self.model.to_positions(obs, samples), u

    def training_step(self, batch: Batch, batch_idx: int) -> torch.Tensor:
        if self.cfg.data.augment_rotate:
            batch = dataclasses.replace(batch, traj=rotate_scenes(batch.traj))
        pos, u = self.sample(batch)
        ade, fde = displacement_errors(pos, batch.traj[None, :, self.cfg.data.obs_len :])  # (K, B, N)
        dist = (ade + fde).min(0).values / self.cfg.model.input_scale  # best of K, per agent
        m = batch.mask.to(dist.dtype)
        loss = ((dist + DISCREPANCY_WEIGHT * discrepancy(u)) * m).sum() / m.sum()
        self.log("train/loss", loss, prog_bar=True, batch_size=batch.traj.shape[0])
        return loss

    def val_samples(self, batch: Batch) -> torch.Tensor:
        return self.sample(batch)[0]


#: train settings of each sampler stage (chosen on SDD val; overridable with --set)
PRESETS = {PURPOSIVE: CONFIG_DIR / "presets" / "purposive.yaml", GOAL: CONFIG_DIR / "presets" / "goal.yaml"}


def stage_config(base: Config, samples: int = 20, overrides: Sequence[str] = (), kind: str = PURPOSIVE) -> Config:
    """Config of a sampler stage (``kind``: purposive | goal): the base model's settings, the
    settings of ``configs/presets/<kind>.yaml`` and ``overrides`` (``section.key=value``), with the
    learned sampler as the default (``eval.sampler``) for ``samples`` points (a purposive sampler
    learns exactly that many; a goal sampler gives any K, ``samples`` is only the default)."""
    if kind not in PRESETS:
        raise ConfigError(f"unknown sampler stage {kind!r}; choose from {sorted(PRESETS)}")
    if samples < 2:
        raise ConfigError(f"a learned sampler needs at least 2 samples, got {samples}")
    raw = deep_merge(base.to_dict(), read_yaml_layers(PRESETS[kind]))
    for text in overrides:
        raw = deep_merge(raw, parse_override(text))
    if kind == PURPOSIVE:
        raw = deep_merge(raw, {"model": {"purposive_samples": samples}})
    raw = deep_merge(raw, {"eval": {"sampler": kind, "samples": samples}})
    cfg = Config.from_dict(raw)
    validate(cfg)
    if kind == GOAL and not cfg.model.goal_grid:
        raise ConfigError("the goal stage needs model.goal_grid > 0 (configs/presets/goal.yaml sets it)")
    return cfg


def fit_sampler_stage(
    module_type: type[SamplerStageModule],
    base_checkpoint: str | Path,
    datamodule: L.LightningDataModule,
    cfg: Config,
    out_dir: str | Path,
    export_path: str | Path | None = None,
    progress: bool = True,
    accelerator: str = "cpu",
    devices: int | str = 1,
) -> dict[str, Any]:
    """Train a learned sampler (``module_type``: :class:`PurposiveModule` or
    :class:`ssagcn.goal.GoalModule`, built from ``cfg``) on the frozen model of ``base_checkpoint``
    and export the model with its sampler (the epoch with the lowest val best-of-K FDE) to
    ``export_path``."""
    out_dir = Path(out_dir)
    base, base_cfg, base_meta = load_model(base_checkpoint)
    if base_cfg.model.purposive_samples or base_cfg.model.goal_grid:
        raise ValueError(f"{base_checkpoint}: already has a learned sampler; train one on the model without it")
    same = dataclasses.replace(cfg.model, **{f.name: getattr(base_cfg.model, f.name)
                                             for f in dataclasses.fields(cfg.model) if f.name.startswith(SAMPLER_KEYS)})
    if dataclasses.asdict(base_cfg.model) != dataclasses.asdict(same):
        raise ValueError(f"{base_checkpoint}: its model settings differ from the sampler stage's config")
    L.seed_everything(cfg.train.seed, workers=True, verbose=False)
    module = module_type(cfg.to_dict())
    missing, unexpected = module.model.load_state_dict(base.state_dict(), strict=False)
    if unexpected or any(not k.startswith(SAMPLER_KEYS) for k in missing):
        raise ValueError(f"{base_checkpoint}: weights do not fit the sampler stage's model")
    best_cb = ModelCheckpoint(dirpath=out_dir / "checkpoints", filename="best", monitor="val/min_fde", mode="min",
                              enable_version_counter=False)
    trainer = L.Trainer(max_epochs=cfg.train.epochs, accelerator=accelerator, devices=devices,
                        gradient_clip_val=cfg.train.grad_clip or None,
                        logger=CSVLogger(out_dir, name="logs", version=""),
                        callbacks=[best_cb, BatchSamplerEpoch(), *weight_averaging(cfg.train)],
                        plugins=[AtomicCheckpointIO()],
                        enable_progress_bar=progress, enable_model_summary=False, deterministic=True,
                        use_distributed_sampler=False, log_every_n_steps=10)
    trainer.fit(module, datamodule=datamodule)
    if cfg.train.select == "last":  # the module holds the last weights (their average, with weight averaging)
        epoch, score = trainer.current_epoch - 1, float(trainer.callback_metrics["val/min_fde"])
    else:
        best = torch.load(best_cb.best_model_path, map_location="cpu", weights_only=True)
        module.load_state_dict(best["state_dict"])
        epoch, score = int(best.get("epoch", -1)), float(best_cb.best_model_score)
    sampler = getattr(module.model, module.SAMPLER)
    meta = {
        **{f"base_{k}": v for k, v in base_meta.items() if k in ("best_epoch", "best_score", "command")},
        "base_checkpoint": display_path(base_checkpoint),
        "monitor": "val/min_fde",
        **fit_meta(cfg),
        "best_score": score,
        "best_epoch": epoch,
        "parameters": sum(p.numel() for p in base.parameters()),
        "sampler_parameters": sum(p.numel() for p in sampler.parameters()),
        "command": command(), "ssagcn_version": version(),
    }
    export_path = Path(export_path or out_dir / "model.pt")
    save_model(module.model, cfg, export_path, meta)
    atomic_write_text(out_dir / "summary.json", json.dumps({**meta, "model": str(export_path)}, indent=2, allow_nan=False))
    return {**meta, "model": str(export_path)}


#: state-dict prefixes and config-key prefixes of the learned samplers (all that a stage trains):
#: their SSAGCN attribute names
SAMPLER_KEYS = LEARNED


def train_purposive(
    base_checkpoint: str | Path,
    datamodule: L.LightningDataModule,
    cfg: Config,
    out_dir: str | Path,
    export_path: str | Path | None = None,
    progress: bool = True,
    accelerator: str = "cpu",
    devices: int | str = 1,
) -> dict[str, Any]:
    """Train a purposive sampler for the model in ``base_checkpoint`` (frozen) and export the model
    with its sampler (the epoch with the lowest val best-of-K FDE) to ``export_path``."""
    return fit_sampler_stage(PurposiveModule, base_checkpoint, datamodule, cfg, out_dir, export_path,
                             progress, accelerator, devices)
