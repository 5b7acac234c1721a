"""SSAGCN: the Social Soft Attention Graph Convolution Network for pedestrian trajectory prediction.

>>> from ssagcn import Predictor
>>> forecast = Predictor.from_pretrained("eth_ucy").predict("tracks.csv")   # doctest: +SKIP

The public API is imported on first use, so that ``import ssagcn.models`` (the network alone)
loads no image or file I/O.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

from ssagcn.provenance import VERSION as __version__

#: the public API: name -> the module that defines it; each command of the ``ssagcn`` CLI is a thin
#: layer over one of these (docs/usage.md, "The Python API behind each command")
_API = {
    "Forecast": "inference.predict", "Predictor": "inference.predict", "StreamingPredictor": "inference.streaming",
    "Scene": "data.scenes", "read_scene": "inference.predict", "load_model": "checkpoints", "save_model": "checkpoints", "build_model": "checkpoints",
    "describe_model": "checkpoints", "with_sampler_settings": "checkpoints", "list_models": "zoo", "list_samplers": "sampling",
    "build_dataset": "data.datasets", "list_datasets": "data.datasets",
    "evaluate_dataset": "evaluation.benchmark", "select_dataset_cv_noise": "evaluation.benchmark",
    "results_markdown": "evaluation.benchmark", "reproduce": "evaluation.reproduce",
    "train": "training", "stage_config": "training", "train_sampler": "training", "TrajectoryDataModule": "training",
    "merge_goal_models": "training.goal", "export_model": "inference.export",
    "plot_predictions": "evaluation.plots", "plot_graph": "evaluation.plots", "plot_curves": "evaluation.plots",
}

__all__ = [
    "__version__",
    "Forecast", "Predictor", "Scene", "StreamingPredictor", "TrajectoryDataModule", "build_dataset", "build_model",
    "describe_model", "evaluate_dataset", "export_model", "list_datasets", "list_models", "list_samplers", "load_model", "merge_goal_models",
    "plot_curves", "plot_graph", "plot_predictions", "read_scene", "reproduce", "results_markdown", "save_model",
    "select_dataset_cv_noise", "stage_config", "train", "train_sampler", "with_sampler_settings",
]

if TYPE_CHECKING:
    from ssagcn.checkpoints import build_model, describe_model, load_model, save_model, with_sampler_settings
    from ssagcn.data.datasets import build_dataset, list_datasets
    from ssagcn.data.scenes import Scene
    from ssagcn.evaluation.benchmark import evaluate_dataset, results_markdown, select_dataset_cv_noise
    from ssagcn.evaluation.plots import plot_curves, plot_graph, plot_predictions
    from ssagcn.evaluation.reproduce import reproduce
    from ssagcn.inference.export import export_model
    from ssagcn.inference.predict import Forecast, Predictor, read_scene
    from ssagcn.inference.streaming import StreamingPredictor
    from ssagcn.sampling import list_samplers
    from ssagcn.training import TrajectoryDataModule, stage_config, train, train_sampler
    from ssagcn.training.goal import merge_goal_models
    from ssagcn.zoo import list_models


def __getattr__(name: str) -> Any:
    if name in _API:
        return getattr(import_module(f".{_API[name]}", __name__), name)
    raise AttributeError(f"module 'ssagcn' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
