"""Padded batches of windows: :class:`Batch`, :func:`collate`, the Dataset / size-bucketed
sampler the trainer reads, and size-sorted chunks for evaluation."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np
import torch

from ssagcn.data.windows import WindowSet

if TYPE_CHECKING:
    from ssagcn.data.scenes import SceneBank
    from ssagcn.models.scene_attention import SceneInputs

@dataclass
class Batch:
    """Padded scenes: ``traj`` (B, T, N, 2) world positions, ``mask`` (B, N) real agents,
    ``adj`` (B, obs, N, N) or None, ``index`` the window ids, ``scene`` what the scene branch reads
    (:class:`~ssagcn.models.scene_attention.SceneInputs`: each window's scene and its own copy of the observed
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


def size_sorted_chunks(ws: WindowSet, batch_size: int, split_above: int | None = None) -> list[np.ndarray]:
    """Window indices sorted by agent count and chunked, so that evaluation pads little; with
    ``split_above`` (:func:`ssagcn.models.graph.sparse_switch`) no chunk holds windows of at most
    and of more than that many agents, so padding never moves a window across the graph's switch."""
    order = np.argsort(ws.sizes, kind="stable")
    cut = len(order) if split_above is None else int(np.searchsorted(ws.sizes[order], split_above, side="right"))
    return [part[i : i + batch_size] for part in (order[:cut], order[cut:]) for i in range(0, len(part), batch_size)]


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
