"""Shared fixtures: small synthetic trajectory files and window sets."""

from pathlib import Path

import numpy as np
import pytest

from ssagcn.config import DataConfig, GraphConfig
from ssagcn.data.windows import load_windows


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


def write_scene(folder: Path, width: int = 64, height: int = 48, metres_per_pixel: float = 0.5, seed: int = 0) -> Path:
    """A scene folder: random RGB image, walkable mask with an obstacle band (columns 40-47), and
    H mapping pixel [u, v] to world (0.5 u - 16, 0.5 v - 12): the image covers [-16, 16] x [-12, 12] m."""
    from PIL import Image

    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    Image.fromarray(rng.integers(0, 256, (height, width, 3), dtype=np.uint8)).save(folder / "reference.png")
    mask = np.ones((height, width), np.uint8)
    mask[:, 40:48] = 0
    Image.fromarray(mask).save(folder / "walkable.png")
    s = metres_per_pixel
    np.savetxt(folder / "H.txt", [[s, 0, -s * width / 2], [0, s, -s * height / 2], [0, 0, 1]])
    return folder


@pytest.fixture
def tiny_scenes(tmp_path):
    """Scene folders for the files of ``tiny_windows`` (scene0.txt, scene1.txt)."""
    root = tmp_path / "scenes"
    for i in range(2):
        write_scene(root / f"scene{i}", seed=i)
    return root
