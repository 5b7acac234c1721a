"""Shared fixtures: small synthetic trajectory files and window sets."""

from pathlib import Path

import numpy as np
import pytest

from ssagcn.config import DataConfig, GraphConfig
from ssagcn.data import load_windows


def write_tracks(path: Path, n_frames: int = 40, n_peds: int = 6, seed: int = 0) -> Path:
    """Pedestrians walking straight with noise; they enter at staggered frames so window sizes vary."""
    rng = np.random.default_rng(seed)
    rows = []
    for p in range(n_peds):
        start = rng.integers(0, 8)
        pos = rng.normal(0, 4, 2)
        vel = rng.normal(0, 0.4, 2)
        for f in range(start, n_frames):
            xy = pos + vel * (f - start) + rng.normal(0, 0.03, 2)
            rows.append(f"{f * 10}\t{p + 1}.0\t{xy[0]:.3f}\t{xy[1]:.3f}")
    rows.sort(key=lambda r: float(r.split("\t")[0]))
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.fixture
def tiny_windows(tmp_path):
    files = [write_tracks(tmp_path / f"scene{i}.txt", seed=i) for i in range(2)]
    return load_windows(files, DataConfig(), GraphConfig(), use_cache=False)
