"""Where the files that ship inside the package live: configs, datasets, trained models and the
val-chosen baseline settings, all under ``ssagcn/assets`` (package data, found through
:mod:`importlib.resources`, so an installed wheel works from any folder)."""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

#: the package's data folder (inside an installed wheel, or ``src/ssagcn/assets`` in a checkout)
ASSETS = Path(str(files(__package__) / "assets"))
CONFIG_DIR = ASSETS / "configs"
PRESET_DIR = CONFIG_DIR / "presets"
DATASET_DIR = ASSETS / "datasets"
CHECKPOINT_DIR = ASSETS / "checkpoints"
BASELINE_DIR = ASSETS / "baselines"


def display_path(path: str | Path) -> str:
    """How results files name a file: ``ssagcn/assets/...`` for one shipped inside the package,
    relative to the current folder for one below it, else absolute, so that a results file does
    not depend on where the package or the checkout lies."""
    p = Path(path).resolve()
    if p.is_relative_to(ASSETS):
        return (Path("ssagcn") / "assets" / p.relative_to(ASSETS)).as_posix()
    cwd = Path(os.getcwd()).resolve()
    return p.relative_to(cwd).as_posix() if p.is_relative_to(cwd) else str(p)
