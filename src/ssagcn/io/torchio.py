"""Torch file I/O shared by checkpoints and encoder weights: atomic writes, checked reads."""

from __future__ import annotations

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
    if not path.is_file():
        raise error(f"{missing}: {path}")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises several types for truncated / foreign files
        raise error(f"{path}: {unreadable} ({type(err).__name__}: {err})") from None


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """A model file or training checkpoint as its dict; CheckpointError naming the file otherwise."""
    obj = safe_torch_load(path, CheckpointError, "checkpoint not found", "not a readable checkpoint")
    if not isinstance(obj, dict):
        raise CheckpointError(f"{path}: unexpected checkpoint content ({type(obj).__name__})")
    return obj
