"""Torch file I/O shared by checkpoints and encoder weights: atomic writes, checked reads."""

from __future__ import annotations

import pickle
import warnings
from pathlib import Path
from typing import Any

import torch

from ssagcn.io.atomic import atomic_open


class CheckpointError(RuntimeError):
    """A checkpoint is missing, corrupt, or does not match the model it is loaded into."""


def atomic_torch_save(obj: Any, path: str | Path) -> None:
    """Write to a temporary file in the same folder, fsync, then rename over ``path``."""
    with atomic_open(path, "wb") as fh:
        torch.save(obj, fh)


def safe_torch_load(path: str | Path, error: type[Exception], missing: str, unreadable: str) -> Any:
    """``torch.load(weights_only=True)`` on CPU; a missing or unreadable file raises ``error`` with
    ``"{missing}: {path}"`` / ``"{path}: {unreadable} (...)"``."""
    path = Path(path)
    if path.is_dir():
        raise error(f"{path}: is a folder, not a file (give the .pt inside it, e.g. {path / 'model.pt'})")
    if not path.is_file():
        raise error(f"{missing}: {path}")
    try:
        with warnings.catch_warnings():  # e.g. "Detected pickle protocol 4": the error below says it all
            warnings.simplefilter("ignore")
            return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises several types for truncated / foreign files
        raise error(f"{path}: {unreadable} ({_load_failure(err)})") from None


def _load_failure(err: Exception) -> str:
    """One line on why ``torch.load(weights_only=True)`` failed, without torch's advice to load
    with ``weights_only=False`` (that would run whatever code a foreign file holds)."""
    text = str(err)
    if isinstance(err, pickle.UnpicklingError) or "weights_only" in text:
        return "not a torch file of plain tensors: truncated, corrupt, or holding pickled objects, which are never loaded"
    first = text.strip().splitlines()[0] if text.strip() else ""
    why = f"{type(err).__name__}: {first[:200]}" if first else type(err).__name__
    # a cut-off or overwritten file fails inside torch's zip reader with an OS-level message
    return f"truncated or corrupt: {why}" if isinstance(err, (OSError, EOFError, RuntimeError)) else why


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """A model file or training checkpoint as its dict; CheckpointError naming the file otherwise."""
    obj = safe_torch_load(path, CheckpointError, "checkpoint not found", "not a readable checkpoint")
    if not isinstance(obj, dict):
        raise CheckpointError(f"{path}: unexpected checkpoint content ({type(obj).__name__})")
    return obj
