"""Trajectory files, 8 + 12 step windows, the on-disk cache, and padded batches.

File format: one observation per line, ``frame pedestrian_id x y``, read by :mod:`ssagcn.tracks`
(the one reader of training, evaluation and prediction).

Frame gaps: windows are cut over the *sorted unique frames* of a file, so a gap in the frame numbers
(a few ETH/UCY files skip 20-420 frames) is treated as one step, as the published Social-GAN /
Social-STGCNN / SSAGCN loaders do; this reproduces the standard window counts.
"""

from __future__ import annotations

import hashlib
import math
import json
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterable, Sequence

import numpy as np
import torch

from .atomic import atomic_open
from .config import ALL_SCENES, DataConfig, GraphConfig, SPLITS
from .tracks import DataFormatError, find_duplicate, read_tracks  # noqa: F401 (re-exported)

if TYPE_CHECKING:
    from .scene import SceneBank, SceneInputs


class ChecksumError(RuntimeError):
    """A shipped data file does not match its recorded SHA-256."""


@dataclass
class WindowSet:
    """All windows of a set of files, agents stored flat.

    ``traj[offsets[w]:offsets[w+1]]`` are the ``(n_w, obs+pred, 2)`` tracks of window ``w``.
    ``graphs`` (if built) holds each window's ``(obs, n_w, n_w)`` adjacency flattened, with
    ``graph_offsets``.
    """

    traj: np.ndarray  # (M, T, 2) float64 world positions (re-centred per batch by collate(centre=True))
    offsets: np.ndarray  # (W + 1,) int64
    ped_ids: np.ndarray  # (M,) float64
    start_frames: np.ndarray  # (W,) float64
    file_index: np.ndarray  # (W,) int64
    files: list[str]
    graphs: np.ndarray | None = None
    graph_offsets: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.offsets) - 1

    @property
    def sizes(self) -> np.ndarray:
        return np.diff(self.offsets)

    @property
    def num_agents(self) -> int:
        return int(self.offsets[-1])

    def tracks(self, w: int) -> np.ndarray:
        return self.traj[self.offsets[w] : self.offsets[w + 1]]

    def graph(self, w: int, obs_len: int) -> np.ndarray:
        assert self.graphs is not None and self.graph_offsets is not None
        n = self.offsets[w + 1] - self.offsets[w]
        return self.graphs[self.graph_offsets[w] : self.graph_offsets[w + 1]].reshape(obs_len, n, n)


def windows_from_tracks(
    data: np.ndarray, seq_len: int, min_peds: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Cut every stride-1 window of ``seq_len`` unique frames; keep pedestrians present in all of
    them and windows with at least ``min_peds`` such pedestrians. Vectorised over frames x peds."""
    empty = (np.zeros((0, seq_len, 2), np.float64), np.zeros(1, np.int64), np.zeros(0), np.zeros(0))
    if len(data) == 0:
        return empty
    frames, f_idx = np.unique(data[:, 0], return_inverse=True)
    peds, p_idx = np.unique(data[:, 1], return_inverse=True)
    n_frames = len(frames)
    if n_frames < seq_len:
        return empty
    present = np.zeros((n_frames, len(peds)), dtype=np.int32)
    present[f_idx, p_idx] = 1
    pos = np.zeros((n_frames, len(peds), 2), dtype=np.float64)
    pos[f_idx, p_idx] = data[:, 2:4]
    csum = np.concatenate([np.zeros((1, len(peds)), np.int32), np.cumsum(present, axis=0)])
    full = (csum[seq_len:] - csum[:-seq_len]) == seq_len  # (S, P): present in all frames of window s
    keep = full.sum(axis=1) >= min_peds
    full &= keep[:, None]
    s_idx, ped = np.nonzero(full)  # sorted by window start, then pedestrian
    steps = s_idx[:, None] + np.arange(seq_len)
    traj = pos[steps, ped[:, None]]  # float64: float32 would round large coordinates (e.g. UTM) to decimetres
    starts = np.nonzero(keep)[0]
    counts = full[starts].sum(axis=1)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return traj, offsets, peds[ped], frames[starts]


WindowCutter = Callable[[np.ndarray, str], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]


def build_windows(
    files: Sequence[str | Path], seq_len: int, min_peds: int, cut: WindowCutter | None = None
) -> WindowSet:
    """Windows of all ``files`` (windows never span two files). Empty or short files give zero
    windows with a warning. ``cut(rows, file)`` replaces :func:`windows_from_tracks` for datasets
    with another window rule (e.g. :mod:`ssagcn.sdd`)."""
    cut = cut or (lambda rows, source: windows_from_tracks(rows, seq_len, min_peds))
    trajs, offs, ids, starts, fidx = [], [np.zeros(1, np.int64)], [], [], []
    total = 0
    for i, f in enumerate(files):
        traj, offsets, ped_ids, start_frames = cut(read_tracks(f, allow_empty=True).data, str(f))
        if len(start_frames) == 0:
            warnings.warn(f"{f}: no window of {seq_len} frames with >= {min_peds} pedestrians", stacklevel=2)
        trajs.append(traj)
        offs.append(offsets[1:] + total)
        total += int(offsets[-1])
        ids.append(ped_ids)
        starts.append(start_frames)
        fidx.append(np.full(len(start_frames), i, np.int64))
    return WindowSet(
        traj=np.concatenate(trajs) if trajs else np.zeros((0, seq_len, 2), np.float64),
        offsets=np.concatenate(offs),
        ped_ids=np.concatenate(ids) if ids else np.zeros(0),
        start_frames=np.concatenate(starts) if starts else np.zeros(0),
        file_index=np.concatenate(fidx) if fidx else np.zeros(0, np.int64),
        files=[str(f) for f in files],
    )


# ----------------------------------------------------------------------------- shipped splits


def sha256_file(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def read_checksums(root: Path) -> dict[str, str]:
    """``root/SHA256SUMS`` as {relative path: digest} (empty when there is none)."""
    sums = root / "SHA256SUMS"
    if not sums.is_file():
        return {}
    out = {}
    for line in sums.read_text().splitlines():
        if line.strip():
            digest, name = line.split(maxsplit=1)
            out[os.path.normpath(name.strip())] = digest
    return out


def split_files(root: str | Path, split: str, phase: str, verify: bool = True) -> list[Path]:
    """The ``.txt`` files of ``root/split/phase``; verified against ``root/SHA256SUMS`` when listed."""
    root = Path(root)
    if phase not in ("train", "val", "test"):
        raise ValueError(f"phase must be train, val or test, got {phase!r}")
    if split == ALL_SCENES:
        return all_scenes_files(root, phase, verify)
    folder = root / split / phase
    if not folder.is_dir():
        known = ", ".join((*SPLITS, ALL_SCENES))
        raise FileNotFoundError(f"no data folder {folder} (known ETH/UCY splits: {known})")
    return trajectory_files(folder, root, verify)


def all_scenes_files(root: Path, phase: str, verify: bool = True) -> list[Path]:
    """Split ``all``: the distinct ``phase`` files (by name) of the five leave-one-out splits, i.e.
    the train (or val) part of every recording. It has no test phase: no scene is held out."""
    if phase == "test":
        raise ValueError(f"split '{ALL_SCENES}' trains on every ETH/UCY scene, so it has no held-out test files; "
                         f"evaluate a leave-one-out split ({', '.join(SPLITS)}) instead")
    by_name: dict[str, Path] = {}
    for split in SPLITS:
        for f in split_files(root, split, phase, verify):
            by_name.setdefault(f.name, f)
    return [by_name[name] for name in sorted(by_name)]


def trajectory_files(folder: Path, root: Path, verify: bool = True) -> list[Path]:
    """The sorted ``.txt`` files of ``folder``, checked against ``root/SHA256SUMS`` with ``verify``."""
    files = sorted(folder.glob("*.txt"))
    if not files:
        raise FileNotFoundError(f"{folder} holds no .txt trajectory files")
    if verify:
        verify_checksums(root, files)
    return files


def verify_checksums(root: Path, files: Iterable[Path]) -> None:
    """Check each file listed in ``root/SHA256SUMS`` against its recorded digest."""
    sums = read_checksums(root)
    for f in files:
        expected = sums.get(os.path.normpath(str(f.relative_to(root))))
        if expected is not None and sha256_file(f) != expected:
            raise ChecksumError(f"{f}: SHA-256 does not match {root / 'SHA256SUMS'}; the file was modified")


# ----------------------------------------------------------------------------- cache


def default_cache_dir() -> Path:
    """``$SSAGCN_CACHE``, or ``~/.cache/ssagcn`` when it is unset or empty (an empty value would
    otherwise mean the current folder)."""
    return Path(os.environ.get("SSAGCN_CACHE", "").strip() or Path.home() / ".cache" / "ssagcn")


def cache_key(
    files: Iterable[str | Path], data_cfg: DataConfig, graph_cfg: GraphConfig | None, rule: dict | None = None
) -> str:
    """Key of the files' contents, the window and graph settings, and any dataset ``rule``."""
    h = hashlib.sha256()
    for f in files:
        h.update(sha256_file(f).encode())
    settings = {
        "v": 3,  # 3: float64 positions
        "seq_len": data_cfg.obs_len + data_cfg.pred_len,
        "obs_len": data_cfg.obs_len,
        "min_peds": data_cfg.min_peds,
        "graph": None if graph_cfg is None else graph_cfg.__dict__,
        **({"rule": rule} if rule else {}),
    }
    h.update(json.dumps(settings, sort_keys=True).encode())
    return h.hexdigest()[:24]


def atomic_savez(path: Path, **arrays: np.ndarray) -> None:
    with atomic_open(path, "wb") as fh:
        np.savez(fh, **arrays)


def load_windows(
    files: Sequence[str | Path],
    data_cfg: DataConfig,
    graph_cfg: GraphConfig | None = None,
    cache_dir: str | Path | None = None,
    use_cache: bool = True,
    cut: WindowCutter | None = None,
    rule: dict | None = None,
) -> WindowSet:
    """Windows (and, with ``graph_cfg``, their adjacency) for ``files``, built once and cached on
    disk under a key of the files' contents and every setting that shapes them. ``cut`` and
    ``rule`` (its settings, part of the key) give another dataset's window rule (see
    :func:`build_windows`)."""
    from .graph import build_graphs  # local import: graph depends on torch only

    path = None
    if use_cache:
        path = Path(cache_dir or default_cache_dir()) / f"windows-{cache_key(files, data_cfg, graph_cfg, rule)}.npz"
        if path.is_file():
            try:
                with np.load(path) as z:
                    ws = WindowSet(
                        traj=z["traj"], offsets=z["offsets"], ped_ids=z["ped_ids"],
                        start_frames=z["start_frames"], file_index=z["file_index"],
                        files=[str(f) for f in files],
                        graphs=z["graphs"] if "graphs" in z else None,
                        graph_offsets=z["graph_offsets"] if "graph_offsets" in z else None,
                    )
                return ws
            except Exception:  # truncated / foreign file: rebuild (zipfile, EOF, key and value errors)
                warnings.warn(f"cache file {path} is unreadable; rebuilding", stacklevel=2)
    ws = build_windows(files, data_cfg.obs_len + data_cfg.pred_len, data_cfg.min_peds, cut)
    if graph_cfg is not None:
        ws.graphs, ws.graph_offsets = build_graphs(ws, data_cfg.obs_len, graph_cfg)
    if path is not None:
        arrays = dict(traj=ws.traj, offsets=ws.offsets, ped_ids=ws.ped_ids,
                      start_frames=ws.start_frames, file_index=ws.file_index)
        if ws.graphs is not None:
            arrays.update(graphs=ws.graphs, graph_offsets=ws.graph_offsets)
        atomic_savez(path, **arrays)
    return ws


def phase_files(data_cfg: DataConfig, phase: str) -> list[Path]:
    """The files of one phase of the dataset the config names (``data.dataset``, ``data.root``), as
    its class in :mod:`ssagcn.datasets` lays them out."""
    from .datasets import dataset_class

    return dataset_class(data_cfg.dataset).phase_files(data_cfg, phase)


def window_rule(data_cfg: DataConfig) -> tuple[WindowCutter | None, dict | None]:
    """How the config's files are cut into windows: the standard stride-1 rule, after subsampling a
    recording faster than the model's time step (``data.fps``; :func:`ssagcn.datasets.subsample_phases`)."""
    if data_cfg.fps <= 0:
        return None, None
    from .datasets import subsample_phases

    seq_len = data_cfg.obs_len + data_cfg.pred_len

    def cut(rows: np.ndarray, source: str):
        parts = [windows_from_tracks(p, seq_len, data_cfg.min_peds)
                 for p in subsample_phases(rows, data_cfg.fps, data_cfg.time_step, source)]
        traj = np.concatenate([p[0] for p in parts])
        sizes = np.concatenate([np.diff(p[1]) for p in parts])
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        return traj, offsets, np.concatenate([p[2] for p in parts]), np.concatenate([p[3] for p in parts])

    return cut, {"fps": data_cfg.fps, "time_step": data_cfg.time_step}


def load_split(
    data_cfg: DataConfig, phase: str, graph_cfg: GraphConfig | None = None, **kwargs
) -> WindowSet:
    """The windows of one phase of the config's dataset (see :func:`phase_files`)."""
    return load_phases(data_cfg, (phase,), graph_cfg, **kwargs)


def load_phases(
    data_cfg: DataConfig, phases: Sequence[str], graph_cfg: GraphConfig | None = None, **kwargs
) -> WindowSet:
    """The windows of the files of several phases together (e.g. train + val for a final refit)."""
    cut, rule = window_rule(data_cfg)
    files = [f for phase in phases for f in phase_files(data_cfg, phase)]
    return load_windows(files, data_cfg, graph_cfg, cut=cut, rule=rule, **kwargs)


# ----------------------------------------------------------------------------- batches


@dataclass
class Batch:
    """Padded scenes: ``traj`` (B, T, N, 2) world positions, ``mask`` (B, N) real agents,
    ``adj`` (B, obs, N, N) or None, ``index`` the window ids, ``scene`` what the scene branch reads
    (:class:`~ssagcn.scene.SceneInputs`: each window's scene and its own copy of the observed
    world positions, which augmentation of ``traj`` leaves unchanged) or None. ``origin`` (B, 2)
    float64, when the batch was re-centred (``collate(centre=True)``): ``traj`` then holds
    positions relative to it, and ``traj + origin`` (in float64) are the world positions."""

    traj: torch.Tensor
    mask: torch.Tensor
    adj: torch.Tensor | None
    index: torch.Tensor
    scene: SceneInputs | None = None
    origin: torch.Tensor | None = None

    def to(self, device: torch.device | str) -> "Batch":
        return Batch(
            self.traj.to(device), self.mask.to(device),
            None if self.adj is None else self.adj.to(device), self.index.to(device),
            None if self.scene is None else self.scene.to(device), self.origin,
        )

    def world(self, positions: torch.Tensor) -> np.ndarray:
        """``positions`` (..., B, P, N, 2) of this batch's frame as float64 world positions."""
        out = positions.detach().cpu().numpy().astype(np.float64)
        return out if self.origin is None else out + self.origin.numpy()[:, None, None, :]


def collate(ws: WindowSet, indices: Sequence[int], obs_len: int, scenes: SceneBank | None = None,
            centre: bool = False) -> Batch:
    """Pad the windows ``indices`` to the largest agent count among them; with ``scenes`` (built for
    ``ws.files``) attach each window's scene inputs. With ``centre`` (and no ``scenes``) each
    window is re-centred on the mean last observed position of its agents, in float64 before the
    float32 batch exists (``Batch.origin``), so that large world coordinates lose no precision; the
    model is translation invariant. A batch with scenes stays in their world frame: the scene
    branch and the goal sampler look positions up in the scene's image."""
    indices = np.asarray(indices, dtype=np.int64)
    sizes = ws.offsets[indices + 1] - ws.offsets[indices]
    n_max = int(sizes.max()) if len(sizes) else 0
    seq_len = ws.traj.shape[1]
    traj = np.zeros((len(indices), n_max, seq_len, 2), np.float32)
    mask = np.arange(n_max)[None, :] < sizes[:, None]
    agent_rows = np.concatenate([np.arange(ws.offsets[w], ws.offsets[w + 1]) for w in indices]) if len(indices) else np.zeros(0, np.int64)
    rows = np.asarray(ws.traj[agent_rows], np.float64)
    origin = None
    if centre and scenes is None and len(indices):
        first = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        origin = np.add.reduceat(rows[:, obs_len - 1], first, axis=0) / sizes[:, None]
        traj[mask] = rows - np.repeat(origin, sizes, axis=0)[:, None]
    else:
        traj[mask] = rows
    adj = None
    if ws.graphs is not None:
        adj = np.zeros((len(indices), obs_len, n_max, n_max), np.float32)
        for b, w in enumerate(indices):
            n = sizes[b]
            adj[b, :, :n, :n] = ws.graph(int(w), obs_len)
    traj_t = torch.from_numpy(traj).permute(0, 2, 1, 3).contiguous()
    mask_t = torch.from_numpy(mask)
    scene = None
    if scenes is not None:
        if scenes.files != ws.files:
            raise ValueError("the SceneBank was built for other files than this window set's")
        scene = scenes.inputs(ws.file_index[indices], traj_t[:, :obs_len].clone(), mask_t)
    return Batch(
        traj=traj_t,
        mask=mask_t,
        adj=None if adj is None else torch.from_numpy(adj),
        index=torch.from_numpy(indices),
        scene=scene,
        origin=None if origin is None else torch.from_numpy(origin),
    )


class WindowDataset(torch.utils.data.Dataset):
    """Map-style dataset of window indices; batches are padded by :func:`collate`."""

    def __init__(self, ws: WindowSet, obs_len: int, scenes: SceneBank | None = None):
        self.ws = ws
        self.obs_len = obs_len
        self.scenes = scenes

    def __len__(self) -> int:
        return len(self.ws)

    def __getitem__(self, i: int) -> int:
        return i

    def collate(self, indices: list[int]) -> Batch:
        return collate(self.ws, indices, self.obs_len, self.scenes, centre=True)


def size_sorted_chunks(ws: WindowSet, batch_size: int) -> list[np.ndarray]:
    """Window indices sorted by agent count and chunked, so that evaluation pads little."""
    order = np.argsort(ws.sizes, kind="stable")
    return [order[i : i + batch_size] for i in range(0, len(order), batch_size)]


class SizeBucketSampler(torch.utils.data.Sampler):
    """Training batches of windows with similar agent counts, so padding stays small.

    Each epoch: shuffle, cut into pools of ``pool`` batches, sort each pool by agent count, cut it
    into batches, shuffle the batch order. Seeded by ``seed`` and the epoch (Lightning calls
    :meth:`set_epoch`), so a resumed run sees the same batches. Under ``torch.distributed`` each rank
    takes every ``world_size``-th batch (the remainder is dropped so ranks stay in step)."""

    def __init__(self, sizes: np.ndarray, batch_size: int, seed: int = 0, pool: int = 50):
        self.sizes = np.asarray(sizes)
        self.batch_size = batch_size
        self.seed = seed
        self.pool = pool
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def _world(self) -> tuple[int, int]:
        dist = torch.distributed
        if dist.is_available() and dist.is_initialized():
            return dist.get_rank(), dist.get_world_size()
        return 0, 1

    def _batches(self) -> list[np.ndarray]:
        rng = np.random.default_rng([self.seed, self.epoch])
        order = rng.permutation(len(self.sizes))
        span = self.batch_size * self.pool
        batches = []
        for start in range(0, len(order), span):
            chunk = order[start : start + span]
            chunk = chunk[np.argsort(self.sizes[chunk], kind="stable")]
            batches += [chunk[i : i + self.batch_size] for i in range(0, len(chunk), self.batch_size)]
        return [batches[i] for i in rng.permutation(len(batches))]

    def __iter__(self):
        rank, world = self._world()
        batches = self._batches()
        usable = len(batches) // world * world if world > 1 else len(batches)
        for b in batches[rank:usable:world]:
            yield b.tolist()

    def __len__(self) -> int:
        n = math.ceil(len(self.sizes) / self.batch_size)
        rank, world = self._world()
        return n // world if world > 1 else n
