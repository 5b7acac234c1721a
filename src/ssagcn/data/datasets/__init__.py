"""Datasets behind one interface (:class:`Dataset`) and one registry: the shipped ``eth_ucy``
(leave-one-out splits) and ``sdd``, registered by name (:func:`register_dataset`), and a user's own
folder, given as a path wherever ``--dataset`` is read (:func:`build_dataset`). The command line,
the trainer and the evaluator only call the interface; adding a dataset is one class here.

A dataset folder holds ``dataset.yaml`` and ``train/``, ``val/``, ``test/`` sub-folders of
trajectory files (``.txt`` / ``.csv`` / ``.tsv``, any layout :mod:`ssagcn.io.tracks` reads), and
optionally ``scenes/<file stem>/`` (an image and/or a walkable mask with ``H.txt``, see
:class:`ssagcn.data.scenes.Scene`). ``dataset.yaml``:

.. code-block:: yaml

    units: m          # required: m (metres) or px (image pixels)
    fps: 25           # required: frame numbers per second (ETH/UCY files step 10 frames at 25 fps)
    time_step: 0.4    # optional: seconds per model step (default 0.4, 2.5 fps); a recording with a
                      # shorter step that divides it is subsampled, every phase of it kept
    min_peds: 1       # optional: windows need at least this many pedestrians (default 1)
    name: my_site     # optional: how results name it (default: the folder's name)
    pixels_per_metre: 25  # units px only, required to train: about how many pixels one metre spans
"""

from __future__ import annotations

from pathlib import Path

from ssagcn.config import ConfigError
from ssagcn.data.datasets.base import (DATASETS, PHASES, Dataset, dataset_class, dataset_of, fit_phases, list_datasets,
                                       load_phases, load_split, phase_files, register_dataset)
from ssagcn.data.datasets.eth_ucy import EthUcy
from ssagcn.data.datasets.folder import FolderDataset
from ssagcn.data.datasets.sdd import StanfordDrone

#: the dataset a command reads when ``--dataset`` is not given
DEFAULT_DATASET = "eth_ucy"

__all__ = ["DATASETS", "DEFAULT_DATASET", "PHASES", "Dataset", "EthUcy", "FolderDataset", "StanfordDrone", "build_dataset",
           "dataset_class", "dataset_of", "fit_phases", "list_datasets", "load_phases", "load_split", "phase_files",
           "register_dataset"]


def build_dataset(text: str) -> Dataset:
    """``--dataset``: a registered dataset's name, or a dataset folder (anything else is an error)."""
    if text in DATASETS:
        return DATASETS[text]()
    path = Path(text)
    if path.exists() or any(sep in text for sep in ("/", "\\")) or text.startswith("."):
        return FolderDataset.from_folder(path)
    raise ConfigError(f"--dataset {text!r}: not a registered dataset ({', '.join(DATASETS)}) and no such folder")
