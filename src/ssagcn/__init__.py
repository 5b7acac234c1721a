"""SSAGCN: the Social Soft Attention Graph Convolution Network for pedestrian trajectory prediction.

>>> from ssagcn import Predictor
>>> forecast = Predictor.from_pretrained("eth_ucy").predict("tracks.csv")   # doctest: +SKIP
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("ssagcn")
except PackageNotFoundError:  # imported from a source tree that was never installed
    __version__ = "0+unknown"

from .checkpoints import load_model, save_model
from .predict import Forecast, Predictor
from .scene import Scene
from .streaming import StreamingPredictor

__all__ = ["Forecast", "Predictor", "Scene", "StreamingPredictor", "__version__", "load_model", "save_model"]
