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

#: the public API: name -> the module that defines it
_API = {"Forecast": "inference.predict", "Predictor": "inference.predict", "StreamingPredictor": "inference.streaming",
        "Scene": "data.scenes", "load_model": "checkpoints", "save_model": "checkpoints"}

__all__ = ["Forecast", "Predictor", "Scene", "StreamingPredictor", "__version__", "load_model", "save_model"]

if TYPE_CHECKING:
    from ssagcn.checkpoints import load_model, save_model
    from ssagcn.inference.predict import Forecast, Predictor
    from ssagcn.data.scenes import Scene
    from ssagcn.inference.streaming import StreamingPredictor


def __getattr__(name: str) -> Any:
    if name in _API:
        return getattr(import_module(f".{_API[name]}", __name__), name)
    raise AttributeError(f"module 'ssagcn' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
