"""Training: the SSAGCN (:func:`train`) and the learned samplers' second stages
(:func:`stage_config`, :func:`train_sampler`), one trainer setup (:func:`fit`) for both.

Needs the ``train`` extra (Lightning)."""

from ssagcn.training import goal as _goal, purposive as _purposive  # noqa: F401 (register their stages)
from ssagcn.training.stages import STAGES, SamplerStageModule, register_stage, stage_config, train_sampler
from ssagcn.training.trainer import SSAGCNModule, TrajectoryDataModule, fit, train

__all__ = ["STAGES", "SSAGCNModule", "SamplerStageModule", "TrajectoryDataModule", "fit", "register_stage",
           "stage_config", "train", "train_sampler"]
