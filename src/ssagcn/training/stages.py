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

from pathlib import Path
from typing import Any, Sequence

import lightning as L
import torch

from ssagcn.checkpoints import build_model, load_model
from ssagcn.config import Config, ConfigError, deep_merge, display_path, parse_override, read_yaml_layers, validate
from ssagcn.data.batches import Batch
from ssagcn.evaluation.metrics import MetricAccumulator
from ssagcn.provenance import command, version
from ssagcn.resources import PRESET_DIR
from ssagcn.sampling import PURPOSIVE, Sampler
from ssagcn.training.trainer import Fitted, export_run, finished_export, fit, fit_meta, optimizers

#: the val metrics a sampler stage logs (``train.monitor`` picks one; the presets: val/min_fde)
STAGE_MONITORS = ("val/min_ade", "val/min_fde")


class SamplerStageModule(L.LightningModule):
    """What the learned-sampler stages share: the SSAGCN of ``config`` with only the head of
    ``SAMPLER`` trainable, val best-of-K ADE / FDE of :meth:`val_samples`, and ``train.optimizer``
    with ``train.scheduler`` over the head's parameters. A stage is registered for its sampler
    (:func:`register_stage`); its settings start from ``configs/presets/<sampler>.yaml``."""

    SAMPLER: Sampler

    def __init__(self, config: dict[str, Any]):
        super().__init__()
        self.save_hyperparameters({"config": config})
        self.cfg = Config.from_dict(config)
        self.model = build_model(self.cfg)
        self.head = self.SAMPLER.head(self.model)
        prefix = f"sampler_heads.{self.SAMPLER.section}."
        for name, p in self.model.named_parameters():  # only the sampler learns
            p.requires_grad_(name.startswith(prefix))
        self._val = MetricAccumulator()

    @classmethod
    def stage_settings(cls, samples: int) -> dict[str, Any]:
        """Config settings the stage derives from the number of samples (default: none)."""
        return {}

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
        return optimizers(self.head.parameters(), self.cfg.train)


#: the training stage of each learned sampler, by sampler name
STAGES: dict[str, type[SamplerStageModule]] = {}


def register_stage(cls: type[SamplerStageModule]) -> type[SamplerStageModule]:
    """Class decorator: make ``cls`` the training stage of its ``SAMPLER`` (``--kind NAME``)."""
    STAGES[cls.SAMPLER.name] = cls
    return cls


#: the data settings a sampler stage takes from its base model unchanged (what the numbers mean)
BASE_DATA = ("units", "fps", "time_step")


def stage_config(base: Config, samples: int = 20, overrides: Sequence[str] = (), kind: str = PURPOSIVE.name) -> Config:
    """Config of a sampler stage (``kind``: a registered stage, :data:`STAGES`): the base model's
    settings, those of ``configs/presets/<kind>.yaml`` and ``overrides`` (``section.key=value``),
    with the learned sampler as the default (``eval.sampler``) for ``samples`` points (a purposive
    sampler learns exactly that many; a goal sampler gives any K, ``samples`` is only the default)."""
    if kind not in STAGES:
        raise ConfigError(f"unknown sampler stage {kind!r}; choose from {', '.join(STAGES)}")
    if samples < 2:
        raise ConfigError(f"a learned sampler needs at least 2 samples, got {samples}")
    stage = STAGES[kind]
    raw = deep_merge(base.to_dict(), read_yaml_layers(PRESET_DIR / f"{kind}.yaml"))
    for text in overrides:
        change = parse_override(text)
        fixed = sorted(set(change.get("data", {})) & set(BASE_DATA))
        if fixed:
            raise ConfigError(f"--set {text}: a sampler stage reads the data as its base model does (data.{fixed[0]}: "
                              f"{raw['data'][fixed[0]]}); it cannot change data.{fixed[0]}")
        raw = deep_merge(raw, change)
    raw = deep_merge(raw, stage.stage_settings(samples))
    raw = deep_merge(raw, {"eval": {"sampler": kind, "samples": samples}})
    cfg = Config.from_dict(raw)
    validate(cfg)
    if cfg.train.monitor not in STAGE_MONITORS:
        raise ConfigError(f"train.monitor={cfg.train.monitor}: a sampler stage logs only {', '.join(STAGE_MONITORS)}")
    return cfg


def train_sampler(
    base_checkpoint: str | Path,
    datamodule: L.LightningDataModule,
    cfg: Config,
    out_dir: str | Path,
    export_path: str | Path | None = None,
    progress: bool = True,
    accelerator: str = "cpu",
    devices: int | str = 1,
    strategy: str = "auto",
    resume: bool = True,
    num_nodes: int = 1,
) -> dict[str, Any]:
    """Train the head of the learned sampler ``cfg.eval.sampler`` (a config of :func:`stage_config`)
    on the frozen model of ``base_checkpoint`` through the trainer setup of
    :func:`ssagcn.training.fit`, and export the model with its sampler (the epoch of
    ``train.select``, on ``train.monitor``) to ``export_path``."""
    out_dir = Path(out_dir)
    stage = STAGES.get(cfg.eval.sampler)
    if stage is None:
        raise ConfigError(f"eval.sampler={cfg.eval.sampler} has no training stage; choose from {', '.join(STAGES)}")
    base, base_cfg, base_meta = load_model(base_checkpoint)
    if len(base.sampler_heads):
        raise ValueError(f"{base_checkpoint}: already has a learned sampler; train one on the model without it")
    if base_cfg.model != cfg.model or base_cfg.graph != cfg.graph:
        raise ValueError(f"{base_checkpoint}: its model settings differ from the sampler stage's config")
    L.seed_everything(cfg.train.seed, workers=True, verbose=False)
    module = stage(cfg.to_dict())
    missing, unexpected = module.model.load_state_dict(base.state_dict(), strict=False)
    if unexpected or any(not k.startswith("sampler_heads.") for k in missing):
        raise ValueError(f"{base_checkpoint}: weights do not fit the sampler stage's model")
    done = fit(module, datamodule, cfg, out_dir, accelerator, devices, strategy, resume, progress, num_nodes)
    if not isinstance(done, Fitted):
        return finished_export(done, export_path)
    if not done.trainer.is_global_zero:  # as in train: global rank 0 exports and reports
        return {"global_rank": done.trainer.global_rank}
    meta = {
        **{f"base_{k}": v for k, v in base_meta.items() if k in ("best_epoch", "best_score", "command")},
        "base_checkpoint": display_path(base_checkpoint),
        "monitor": cfg.train.monitor,
        **fit_meta(cfg),
        "best_score": done.score,
        "best_epoch": done.epoch,
        "parameters": sum(p.numel() for p in base.parameters()),
        "sampler_parameters": sum(p.numel() for p in module.head.parameters()),
        "command": command(), "ssagcn_version": version(),
    }
    return export_run(module.model, cfg, out_dir, export_path, meta)
