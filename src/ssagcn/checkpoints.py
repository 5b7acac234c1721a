"""Shipped model files: ``{"format", "config", "state_dict", "meta"}`` saved atomically and loaded
with ``torch.load(weights_only=True)`` (plain tensors and builtins only, no pickled objects)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import torch

from .config import Config, ConfigError
from .model import SSAGCN

FORMAT = "ssagcn-model-v1"


class CheckpointError(RuntimeError):
    """A checkpoint is missing, corrupt, or does not match the model it is loaded into."""


def atomic_torch_save(obj: Any, path: str | Path) -> None:
    """Write to a temporary file in the same folder, fsync, then rename over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            torch.save(obj, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def save_model(model: SSAGCN, cfg: Config, path: str | Path, meta: dict[str, Any] | None = None) -> None:
    state = {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}
    atomic_torch_save({"format": FORMAT, "config": cfg.to_dict(), "state_dict": state, "meta": meta or {}}, path)


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint not found: {path}")
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises several types for truncated / foreign files
        raise CheckpointError(f"{path}: not a readable checkpoint ({type(err).__name__}: {err})") from None
    if not isinstance(obj, dict):
        raise CheckpointError(f"{path}: unexpected checkpoint content ({type(obj).__name__})")
    return obj


def _from_lightning(obj: dict[str, Any], path: Path) -> tuple[Config, dict[str, torch.Tensor], dict[str, Any]]:
    hp = obj.get("hyper_parameters", {})
    if "config" not in hp:
        raise CheckpointError(f"{path}: Lightning checkpoint without an ssagcn config in hyper_parameters")
    state = {k.removeprefix("model."): v for k, v in obj["state_dict"].items() if k.startswith("model.")}
    return Config.from_dict(hp["config"]), state, {"epoch": obj.get("epoch"), "global_step": obj.get("global_step")}


def load_model(path: str | Path) -> tuple[SSAGCN, Config, dict[str, Any]]:
    """Load a shipped model file or a Lightning training checkpoint; clear errors on mismatch."""
    path = Path(path)
    obj = read_checkpoint(path)
    try:
        if obj.get("format") == FORMAT:
            cfg, state, meta = Config.from_dict(obj["config"]), obj["state_dict"], obj.get("meta", {})
        elif "state_dict" in obj and "hyper_parameters" in obj:
            cfg, state, meta = _from_lightning(obj, path)
        else:
            raise CheckpointError(f"{path}: not an ssagcn checkpoint (no '{FORMAT}' format tag)")
    except (ConfigError, TypeError, KeyError) as err:
        raise CheckpointError(f"{path}: checkpoint config is invalid: {err}") from None
    model = SSAGCN(cfg.model, cfg.graph)
    expected = model.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    shapes = [k for k in expected if k in state and tuple(state[k].shape) != tuple(expected[k].shape)]
    if missing or unexpected or shapes:
        raise CheckpointError(
            f"{path}: weights do not match the model its config describes "
            f"(missing {missing[:5]}, unexpected {unexpected[:5]}, wrong shape {shapes[:5]})"
        )
    bad = [k for k, v in state.items() if v.is_floating_point() and not torch.isfinite(v).all()]
    if bad:
        raise CheckpointError(f"{path}: weights contain NaN/inf ({bad[:5]})")
    model.load_state_dict(state)
    return model.eval(), cfg, meta
