"""Torch file I/O shared by checkpoints and encoder weights: atomic writes, checked reads."""

from __future__ import annotations

import pickle
import warnings
import zipfile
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


def safe_torch_load(path: str | Path, error: type[Exception], missing: str, unreadable: str, advice: str = "") -> Any:
    """``torch.load(weights_only=True)`` on CPU; a missing or unreadable file raises ``error`` with
    ``"{missing}: {path}"`` / ``"{path}: {unreadable} (...)"``, then ``advice`` (what to give instead)."""
    path = Path(path)
    if path.is_dir():
        inside = sorted(p.name for p in path.iterdir() if p.suffix in (".pt", ".ckpt"))
        example = f"one of {', '.join(inside[:4])}" if inside else "a model file"
        raise error(f"{path}: is a folder, not a file (give {example} inside it)")
    if not path.is_file():
        raise error(f"{missing}: {path}")
    try:
        with warnings.catch_warnings():  # e.g. "Detected pickle protocol 4": the error below says it all
            warnings.simplefilter("ignore")
            return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises several types for truncated / foreign files
        raise error(f"{path}: {unreadable} ({_load_failure(err, path)}){'; ' + advice if advice else ''}") from None


#: the first bytes of a zip archive: every file ``torch.save`` writes (and ``torch.jit.save``)
ZIP_MAGIC = b"PK\x03\x04"


def _load_failure(err: Exception, path: Path) -> str:
    """One line on why ``torch.load(weights_only=True)`` failed on ``path``, without torch's advice
    to load with ``weights_only=False`` (that would run whatever code a foreign file holds)."""
    if path.suffix.lower() == ".onnx":
        return "an exported ONNX file (ssagcn export): run it with onnxruntime"
    with open(path, "rb") as fh:
        head = fh.read(len(ZIP_MAGIC))
    if head != ZIP_MAGIC:
        return "not a torch file: not the zip archive that torch.save writes"
    try:
        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()
    except (zipfile.BadZipFile, OSError):
        names = []
    if any(n.endswith("/constants.pkl") or "/code/" in n for n in names):
        return "an exported TorchScript file (ssagcn export): load it with torch.jit.load"
    text = str(err)
    if isinstance(err, pickle.UnpicklingError) or "weights_only" in text:
        return "not a torch file of plain tensors: truncated, corrupt, or holding pickled objects, which are never loaded"
    first = text.strip().splitlines()[0].split(". ")[0].rstrip(".") if text.strip() else ""
    why = f"{type(err).__name__}: {first}" if first else type(err).__name__
    # a cut-off or overwritten file fails inside torch's zip reader with an OS-level message
    return f"truncated or corrupt: {why}" if isinstance(err, (OSError, EOFError, RuntimeError)) else why


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """A model file or training checkpoint as its dict; CheckpointError naming the file otherwise."""
    obj = safe_torch_load(path, CheckpointError, "checkpoint not found", "not a readable checkpoint",
                          "give a model file written by ssagcn train or train-sampler (model.pt), or a shipped "
                          "model by name (ssagcn models lists them)")
    if not isinstance(obj, dict):
        raise CheckpointError(f"{path}: unexpected checkpoint content ({type(obj).__name__})")
    return obj
