"""A user's own dataset folder (``--dataset PATH``): ``dataset.yaml`` and train/ val/ test/."""

from __future__ import annotations

import dataclasses
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any


from ssagcn.config import CONFIG_DIR, UNITS, Config, ConfigError, load_config, parse_override, read_yaml_mapping
from ssagcn.data.datasets.base import PHASES, SPEC_KEYS, TRACK_SUFFIXES, Dataset, register_dataset, with_data

FOLDER_KIND = "folder"
#: a dataset's ``name``: it names the runs and results folders, so one plain path component
PLAIN_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
#: the ``data`` settings that a folder's dataset.yaml (or its location) fixes: ``--set`` may not change them
FIXED_BY_FOLDER = ("dataset", "root", "split", "units", "fps", "time_step", "scene_root")


@register_dataset(FOLDER_KIND, shipped=False)
@dataclass(frozen=True)
class FolderDataset(Dataset):
    """A user's dataset folder (see the module docstring), validated when built."""

    root: Path
    name: str
    units: str
    fps: float
    time_step: float = 0.4
    min_peds: int = 1
    #: units px: about how many pixels one metre spans (the model's ``input_scale``)
    pixels_per_metre: float | None = None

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
        if "pixels_per_metre" in spec and spec["units"] != "px":
            raise ConfigError(f"{spec_file}: pixels_per_metre applies to units: px only (here units: {spec['units']})")
        for key, kind in (("fps", float), ("time_step", float), ("min_peds", int), ("pixels_per_metre", float)):
            if key in spec:
                value = spec[key]
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < float("inf") \
                        or (kind is int and int(value) != value):
                    raise ConfigError(f"{spec_file}: {key} must be a positive {'integer' if kind is int else 'number'}, "
                                      f"got {value!r}")
                out[key] = kind(value)
        name = spec.get("name", root.name)
        if not isinstance(name, str) or not PLAIN_NAME.fullmatch(name):
            raise ConfigError(f"{spec_file}: name must be a plain name (letters, digits, '.', '_', '-'; no '/' or "
                              f"'..'), which names its runs and results, got {name!r}")
        return cls(root=root, name=name, units=spec["units"], **out)

    #: the ``data.dataset`` of a config that reads a dataset folder
    kind = FOLDER_KIND

    @staticmethod
    def phase_files(data_cfg, phase):
        return FolderDataset.from_folder(data_cfg.root).files(phase)

    @classmethod
    def from_config(cls, data_cfg):
        return cls.from_folder(data_cfg.root)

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
        stems: dict[str, Path] = {}
        for f in files:  # one recording per name: its scene (scenes/<stem>/) and its results are named by it
            if (seen := stems.setdefault(f.stem.lower(), f)) is not f:
                raise ConfigError(f"{folder}: two trajectory files of one name, {seen.name} and {f.name} (the same "
                                  "recording twice?); keep one, or rename the other")
        if nested := sorted(p.name for p in folder.iterdir() if p.is_dir()):
            warnings.warn(f"{folder}: its folder(s) {', '.join(nested)} are not read (a phase's recordings lie in "
                          "it directly)", stacklevel=2)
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
        for item in sets:  # what dataset.yaml says of the data is not a training setting
            fixed = sorted(set(parse_override(item).get("data", {})) & set(FIXED_BY_FOLDER))
            if fixed:
                raise ConfigError(f"--set {item}: {self.source} fixes data.{fixed[0]} for this dataset "
                                  f"({fixed[0]}: {self.data_overrides()[fixed[0]]}); change it there, not in --set")
        cfg = self._config(config, layers, sets)
        if self.units == "px" and cfg.model.input_scale == 1:
            raise ConfigError(f"{self.source}: a dataset in pixels needs pixels_per_metre: about how many pixels one metre "
                              "spans in its recordings (SDD: about 25), so that the network works in metre-sized units "
                              "(in raw pixels training does not get off the ground); or give --set model.input_scale=N")
        return cfg

    def split_config(self, split: str) -> Config:
        """The config the folder's windows are read with for evaluation (no training recipe needed:
        a model brings its own)."""
        return self._config(None, (), ())

    def _config(self, config, layers, sets) -> Config:
        return load_config(config or CONFIG_DIR / "base.yaml", [*self.pixel_settings(), *sets], layers=list(layers),
                           data=self.data_overrides())

    def pixel_settings(self) -> list[str]:
        """For units px: the metre-sized settings of the recipe in this folder's pixels (the network's
        ``input_scale``; the graph's 0.05 m floor on distances and the 1 mm floor on sigma), before
        any ``--set``; the neighbour radius follows ``input_scale`` (:data:`ssagcn.config.DEFAULT_RADIUS`)."""
        if self.pixels_per_metre is None:
            return []
        k = self.pixels_per_metre
        return [f"model.input_scale={k!r}", f"graph.min_distance={0.05 * k!r}", f"model.sigma_min={1e-3 * k!r}"]

    @property
    def source(self) -> str:
        return str(self.root / "dataset.yaml")

    def model_config(self, cfg, split=None):
        """A model's config reading this folder: its window and graph settings, the folder's data."""
        self.check_model(cfg)
        return with_data(cfg, dataclasses.replace(cfg.data, **self.data_overrides()))

