"""Datasets behind one interface (:class:`Dataset`) and one registry: the shipped ``eth_ucy``
(leave-one-out splits) and ``sdd``, registered by name (:func:`register_dataset`), and a user's own
folder, given as a path wherever ``--dataset`` is read (:func:`build_dataset`). The command line,
the trainer and the evaluator only call the interface; adding a dataset is one class here.

A dataset folder holds ``dataset.yaml`` and ``train/``, ``val/``, ``test/`` sub-folders of
trajectory files (``.txt`` / ``.csv`` / ``.tsv``, any layout :mod:`ssagcn.tracks` reads), and
optionally ``scenes/<file stem>/`` (an image and/or a walkable mask with ``H.txt``, see
:class:`ssagcn.scene.Scene`). ``dataset.yaml``:

.. code-block:: yaml

    units: m          # required: m (metres) or px (image pixels)
    fps: 25           # required: frame numbers per second (ETH/UCY files step 10 frames at 25 fps)
    time_step: 0.4    # optional: seconds per model step (default 0.4, 2.5 fps); a recording with a
                      # shorter step that divides it is subsampled, every phase of it kept
    min_peds: 1       # optional: windows need at least this many pedestrians (default 1)
    name: my_site     # optional: how results name it (default: the folder's name)
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np

from .config import CONFIG_DIR, SPLITS, UNITS, Config, ConfigError, load_config, read_yaml_mapping

if TYPE_CHECKING:
    from .data import WindowSet
    from .scene import SceneBank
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
        from .training import TrajectoryDataModule

        return TrajectoryDataModule(cfg)

    def windows(self, cfg: Config, phase: str) -> tuple[WindowSet, SceneBank | None]:
        """The ``phase`` windows that ``cfg`` (a model's config, see :meth:`model_config`) reads, and
        their scenes for a model with a scene branch (default: :func:`ssagcn.data.load_split`)."""
        from .data import load_split
        from .scene import scene_bank

        ws = load_split(cfg.data, phase)
        return ws, scene_bank(ws.files, cfg.model, cfg.data.scene_root)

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


def dataset_class(kind: str) -> type[Dataset]:
    """The class of a config's ``data.dataset`` (a registered name, or "folder")."""
    return FolderDataset if kind == FolderDataset.kind else DATASETS[kind]  # type: ignore[return-value]


def list_datasets() -> list[str]:
    return list(DATASETS)


def build_dataset(text: str) -> Dataset:
    """``--dataset``: a registered dataset's name, or a dataset folder (anything else is an error)."""
    if text in DATASETS:
        return DATASETS[text]()
    path = Path(text)
    if path.exists() or any(sep in text for sep in ("/", "\\")) or text.startswith("."):
        return FolderDataset.from_folder(path)
    raise ConfigError(f"--dataset {text!r}: not a shipped dataset ({', '.join(DATASETS)}) and no such folder")


def _evaluated(models: dict[str, str], splits: Sequence[str], seeds: Sequence[int], phase: str, samples: int,
               sampler: str | None) -> tuple[dict[str, Any], str]:
    from .benchmark import evaluate_benchmark, markdown_table

    results = evaluate_benchmark(splits, seeds, phase, samples, sampler, models=models)
    return results, markdown_table(results)


@register_dataset("eth_ucy")
class EthUcy(Dataset):
    """ETH/UCY, five leave-one-out splits (``--split``), metres, 0.4 s (:mod:`ssagcn.data`)."""

    name = "eth_ucy"
    has_splits = True

    @staticmethod
    def phase_files(data_cfg, phase):
        from .data import split_files

        return split_files(data_cfg.root, data_cfg.split, phase)

    def train_config(self, config, layers, sets, split=None):
        if config:
            return load_config(config, list(sets), split=split, layers=list(layers))
        return load_config(CONFIG_DIR / f"{split or 'zara1'}.yaml", list(sets), layers=list(layers))

    def splits_of(self, splits):
        return list(splits or SPLITS)

    def evaluate(self, models, splits, phase, seeds, samples, sampler):
        splits = self.splits_of(splits)
        for ref in (models or {}).values():
            if len(splits) != 1 and "{split}" not in ref:
                raise ConfigError(f"{ref}: with several --split values, a model must contain '{{split}}' "
                                  "(e.g. --pretrained '{split}_purposive' or --checkpoint 'runs/{split}/model.pt')")
        return _evaluated(models or {"ssagcn": "{split}"}, splits, seeds, phase, samples, sampler)

    def select_cv_noise(self, splits):
        from .benchmark import select_cv_noise
        from .data import load_split
        from .progress import progress

        out = {}
        for split in progress(self.splits_of(splits), "select-cv-noise"):
            cfg = load_config(CONFIG_DIR / f"{split}.yaml")
            out[split] = select_cv_noise(load_split(cfg.data, "val"), cfg.data.obs_len, cfg.data.pred_len)
        return out


@register_dataset("sdd")
class StanfordDrone(Dataset):
    """The Stanford Drone Dataset (TrajNet split), pixels, 0.4 s (:mod:`ssagcn.sdd`)."""

    name = "sdd"

    @staticmethod
    def phase_files(data_cfg, phase):
        from .sdd import sdd_files, sdd_root

        return sdd_files(sdd_root(data_cfg), phase)

    def train_config(self, config, layers, sets, split=None):
        from .sdd import SDD_CONFIG

        return load_config(config or SDD_CONFIG, list(sets), layers=list(layers))

    def datamodule(self, cfg):
        from .sdd import sdd_datamodule

        return sdd_datamodule(cfg)

    def windows(self, cfg, phase):
        from .sdd import load_sdd, sdd_root, sdd_scene_bank

        ws = load_sdd(cfg, phase, graphs=False)
        return ws, sdd_scene_bank(ws.files, cfg.model, sdd_root(cfg.data), cfg.data.walkable_classes)

    def evaluate(self, models, splits, phase, seeds, samples, sampler):
        from .sdd import evaluate_sdd, sdd_markdown

        results = evaluate_sdd(phase=phase, seeds=seeds, samples=samples, sampler=sampler,
                               models=models or {"ssagcn": "sdd"})
        return results, sdd_markdown(results)

    def select_cv_noise(self, splits):
        from .sdd import SDD_CONFIG, select_sdd_cv_noise

        return {"sdd": select_sdd_cv_noise(load_config(SDD_CONFIG))}


@dataclass(frozen=True)
class FolderDataset(Dataset):
    """A user's dataset folder (see the module docstring), validated when built."""

    root: Path
    name: str
    units: str
    fps: float
    time_step: float = 0.4
    min_peds: int = 1

    @classmethod
    def from_folder(cls, folder: str | Path) -> "FolderDataset":
        root = Path(folder).expanduser().resolve()
        spec_file = root / "dataset.yaml"
        if not root.is_dir():
            raise FileNotFoundError(f"--dataset {folder}: no such folder (a dataset is 'eth_ucy', 'sdd' or a folder "
                                    "holding dataset.yaml and train/ val/ test/)")
        if not spec_file.is_file():
            raise ConfigError(f"{spec_file}: missing; a dataset folder needs a dataset.yaml with at least "
                              "'units: m|px' and 'fps: <frame numbers per second>'")
        spec = read_yaml_mapping(spec_file, f"must be a mapping of keys {', '.join(SPEC_KEYS)}")
        unknown = sorted(set(spec) - set(SPEC_KEYS))
        if unknown:
            raise ConfigError(f"{spec_file}: unknown key(s) {unknown}; expected {', '.join(SPEC_KEYS)}")
        missing = [k for k, required in SPEC_KEYS.items() if required and k not in spec]
        if missing:
            raise ConfigError(f"{spec_file}: missing {', '.join(missing)} (units: m or px; fps: frame numbers per second)")
        if spec["units"] not in UNITS:
            raise ConfigError(f"{spec_file}: units must be one of {', '.join(UNITS)}, got {spec['units']!r}")
        out = {}
        for key, kind in (("fps", float), ("time_step", float), ("min_peds", int)):
            if key in spec:
                value = spec[key]
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < float("inf") \
                        or (kind is int and int(value) != value):
                    raise ConfigError(f"{spec_file}: {key} must be a positive {'integer' if kind is int else 'number'}, "
                                      f"got {value!r}")
                out[key] = kind(value)
        return cls(root=root, name=str(spec.get("name") or root.name), units=spec["units"], **out)

    #: the ``data.dataset`` of a config that reads a dataset folder
    kind = "folder"

    @staticmethod
    def phase_files(data_cfg, phase):
        return FolderDataset.from_folder(data_cfg.root).files(phase)

    def files(self, phase: str) -> list[Path]:
        """The sorted trajectory files of ``root/phase``."""
        if phase not in PHASES:
            raise ValueError(f"phase must be one of {PHASES}, got {phase!r}")
        folder = self.root / phase
        if not folder.is_dir():
            raise FileNotFoundError(f"{folder}: missing; a dataset folder holds train/, val/ and test/")
        files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in TRACK_SUFFIXES)
        if not files:
            raise FileNotFoundError(f"{folder} holds no trajectory files ({', '.join(TRACK_SUFFIXES)})")
        return files

    @property
    def scene_root(self) -> Path:
        return self.root / "scenes"

    def data_overrides(self) -> dict[str, Any]:
        """The ``data`` settings of a config that reads this folder."""
        return {"dataset": self.kind, "root": str(self.root), "split": self.name, "units": self.units,
                "fps": self.fps, "time_step": self.time_step, "min_peds": self.min_peds,
                "scene_root": str(self.scene_root)}

    def train_config(self, config, layers, sets, split=None):
        return load_config(config or CONFIG_DIR / "base.yaml", list(sets), layers=list(layers),
                           data=self.data_overrides())

    def model_config(self, cfg):
        from .benchmark import folder_data_config

        return folder_data_config(self, cfg)

    def evaluate(self, models, splits, phase, seeds, samples, sampler):
        from .benchmark import evaluate_folder, markdown_table

        results = evaluate_folder(self, models or {}, seeds, phase, samples, sampler)
        return results, markdown_table(results)

    def select_cv_noise(self, splits):
        from .benchmark import select_cv_noise
        from .data import load_split

        data = self.train_config(None, (), ()).data
        return {self.name: select_cv_noise(load_split(data, "val"), data.obs_len, data.pred_len)}


def subsample_phases(rows: np.ndarray, fps: float, time_step: float, where: str) -> list[np.ndarray]:
    """Rows of one recording at the model's ``time_step``: the recording's own step is its most
    common frame increment over ``fps``; if ``time_step`` is r > 1 times that, the rows are split
    into the r phases of every r-th frame (each cut into windows on its own, so no row is wasted);
    a step that does not divide ``time_step`` is an error naming the file."""
    if len(rows) == 0:
        return [rows]
    frames = np.unique(rows[:, 0])
    if len(frames) < 2:
        return [rows]
    diffs = np.round(np.diff(frames), 9)
    values, counts = np.unique(diffs, return_counts=True)
    step = float(values[np.argmax(counts)])
    dt = step / fps
    ratio = time_step / dt
    r = round(ratio)
    if r < 1 or abs(ratio - r) > 1e-6 * ratio:
        raise ConfigError(f"{where}: its time step is {dt:.4g} s (frame step {step:g} at {fps:g} fps), which does not "
                          f"divide the model's {time_step:g} s; resample the file, or fix fps in dataset.yaml")
    if r == 1:
        return [rows]
    k = np.rint((rows[:, 0] - frames[0]) / step).astype(np.int64)
    return [rows[k % r == phase] for phase in range(r)]
