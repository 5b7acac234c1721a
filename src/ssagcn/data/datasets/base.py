"""The dataset interface (:class:`Dataset`) and its registry (:func:`register_dataset`)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence


from ssagcn.config import Config

if TYPE_CHECKING:
    from ssagcn.data.windows import WindowSet
    from ssagcn.data.scenes import SceneBank
#: the trajectory file endings a dataset folder's phase folders may hold
TRACK_SUFFIXES = (".txt", ".csv", ".tsv")
PHASES = ("train", "val", "test")
#: dataset.yaml keys and whether each is required
SPEC_KEYS = {"units": True, "fps": True, "time_step": False, "min_peds": False, "name": False}


class Dataset(ABC):
    """What every dataset provides to training, evaluation and the command line."""

    #: how runs and results name it
    name: str
    #: whether ``--split`` chooses among its splits (ETH/UCY's leave-one-out)
    has_splits: bool = False

    @abstractmethod
    def train_config(self, config: str | Path | None, layers: Sequence[Path], sets: Sequence[str],
                     split: str | None = None) -> Config:
        """The training config: ``config`` (default: the dataset's own), preset ``layers``, ``--set``s."""

    @staticmethod
    @abstractmethod
    def phase_files(data_cfg: Any, phase: str) -> list[Path]:
        """The files of one phase of a config of this dataset (``data.root``, ``data.split``)."""

    def model_config(self, cfg: Config) -> Config:
        """A trained model's config made to read this dataset's files (default: as it is)."""
        return cfg

    def datamodule(self, cfg: Config) -> Any:
        """A :class:`ssagcn.training.TrajectoryDataModule` of the train (+ val) and val windows
        (default: the files of :func:`ssagcn.data.phase_files`)."""
        from ssagcn.training.trainer import TrajectoryDataModule

        return TrajectoryDataModule(cfg)

    def windows(self, cfg: Config, phase: str) -> tuple[WindowSet, SceneBank | None]:
        """The ``phase`` windows that ``cfg`` (a model's config, see :meth:`model_config`) reads, and
        their scenes for a model with a scene branch (default: :func:`ssagcn.data.load_split`)."""
        from ssagcn.data.windows import load_split
        from ssagcn.data.scenes import scene_bank

        ws = load_split(cfg.data, phase)
        return ws, scene_bank(ws.files, cfg)

    @abstractmethod
    def evaluate(self, models: dict[str, str] | None, splits: Sequence[str] | None, phase: str,
                 seeds: Sequence[int], samples: int, sampler: str | None) -> tuple[dict[str, Any], str]:
        """Results (the layout of :func:`ssagcn.benchmark.evaluate_benchmark`) and a Markdown table of
        ``models`` (row name -> zoo name or file; default: the dataset's shipped model) with the
        constant-velocity baselines."""

    @abstractmethod
    def select_cv_noise(self, splits: Sequence[str] | None) -> dict[str, Any]:
        """The sampled constant-velocity noise chosen on val, per split name."""

    def splits_of(self, splits: Sequence[str] | None) -> list[str]:
        """The split names a command runs over (one for a dataset without splits)."""
        return [self.name]


DATASETS: dict[str, Callable[[], Dataset]] = {}


def register_dataset(name: str) -> Callable[[type], type]:
    """Class decorator: make a :class:`Dataset` available as ``--dataset NAME``."""

    def add(cls: type) -> type:
        DATASETS[name] = cls
        return cls

    return add


def list_datasets() -> list[str]:
    return list(DATASETS)


def _evaluated(models: dict[str, str], splits: Sequence[str], seeds: Sequence[int], phase: str, samples: int,
               sampler: str | None) -> tuple[dict[str, Any], str]:
    from ssagcn.evaluation.benchmark import evaluate_benchmark, markdown_table

    results = evaluate_benchmark(splits, seeds, phase, samples, sampler, models=models)
    return results, markdown_table(results)


