"""Online forecasting from a tracker: call :meth:`StreamingPredictor.update` once per 0.4 s (2.5 fps)
with that frame's detections ``(id, x, y)``; each call forecasts every track detected in it that has
8 consecutive positions, all in one batched forward pass (one scene).

History lives in preallocated ring buffers (one row of 8 positions per live track), so an update
costs a few vectorised numpy operations and one forward pass, independent of how long tracks are.
A track not detected in an update is kept for ``max_missing`` further updates (default 0: it is
dropped at once and restarts with an empty history if its id comes back); if it reappears within
that time, the missed positions are linearly interpolated. Tracks missing in an update are not
forecast in it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch

from ssagcn.config import EvalConfig
from ssagcn.models.ssagcn import SSAGCN
from ssagcn.inference.predict import Predictor, forecast_scene, goal_scene_bank
from ssagcn.sampling import get_sampler
from ssagcn.io.tracks import MAX_COORDINATE
from ssagcn.data.scenes import Scene


@dataclass
class StreamForecast:
    """Forecast of one update: ``ids`` (n,) in the order they were detected, ``mean``/``sigma``
    (n, 12, 2) and ``rho`` (n, 12) of each future position, ``samples`` (n, K, 12, 2) or None."""

    frame: float
    ids: np.ndarray
    mean: np.ndarray
    sigma: np.ndarray
    rho: np.ndarray
    samples: np.ndarray | None


class StreamingPredictor:
    """Keeps the last 8 positions of each live track and forecasts on every update.

    ``model`` is a :class:`~ssagcn.predict.Predictor` (its configured sampler is the default) or a
    bare :class:`SSAGCN` (default sampler: ``EvalConfig().sampler``). ``samples`` > 0 also draws K samples per
    track, from one generator seeded with ``seed`` at construction. ``capacity`` is the initial
    number of track slots; it doubles when needed. ``scene`` (walkable mask and homography) is what
    the ``goal`` sampler reads.
    """

    def __init__(
        self,
        model: SSAGCN | Predictor,
        samples: int = 0,
        sampler: str | None = None,
        seed: int = 0,
        max_missing: int = 0,
        capacity: int = 64,
        scene: Scene | None = None,
    ):
        if isinstance(model, Predictor):
            self.model = model.model
            sampler = sampler or model.cfg.eval.sampler
        else:
            self.model = model.eval()
        if samples < 0 or max_missing < 0 or capacity < 1:
            raise ValueError("samples and max_missing must be >= 0 and capacity >= 1")
        self.samples = samples
        self.sampler = sampler or EvalConfig().sampler
        spec = get_sampler(self.sampler)  # an unknown name fails here, not at the first full history
        if samples:
            spec.check(self.model, samples)
        self._scene = goal_scene_bank(self.model, scene) if spec.needs_scene and samples else None
        if spec.needs_scene and samples and self._scene is None:  # fail here too
            raise ValueError(f"sampler {spec.name!r} reads the scene: pass scene=ssagcn.scene.Scene with a walkable "
                             "mask and homography")
        self.max_missing = max_missing
        self.gen = torch.Generator().manual_seed(seed)
        self.obs_len = self.model.cfg.obs_len
        self._ids = np.zeros(capacity, np.float64)
        self._active = np.zeros(capacity, bool)
        self._hist = np.zeros((capacity, self.obs_len, 2), np.float64)  # ring buffer per slot (float64: see forecast_scene)
        self._head = np.zeros(capacity, np.int64)  # next write position
        self._count = np.zeros(capacity, np.int64)  # valid positions (<= obs_len)
        self._last_seen = np.zeros(capacity, np.int64)  # update index of the last detection
        self._tick = -1
        self._frame: float | None = None

    @property
    def active_ids(self) -> np.ndarray:
        """Ids of the live tracks, sorted."""
        return np.sort(self._ids[self._active])

    def _grow(self, need: int) -> None:
        cap = len(self._ids)
        extra = max(cap, need)
        self._ids = np.concatenate([self._ids, np.zeros(extra)])
        self._active = np.concatenate([self._active, np.zeros(extra, bool)])
        self._hist = np.concatenate([self._hist, np.zeros((extra, self.obs_len, 2), np.float64)])
        self._head = np.concatenate([self._head, np.zeros(extra, np.int64)])
        self._count = np.concatenate([self._count, np.zeros(extra, np.int64)])
        self._last_seen = np.concatenate([self._last_seen, np.zeros(extra, np.int64)])

    def _slots(self, ids: np.ndarray) -> np.ndarray:
        """Slot of each id, allocating slots (empty history) for new ids."""
        live = np.flatnonzero(self._active)
        order = np.argsort(self._ids[live])
        sorted_ids = self._ids[live][order]
        at = np.searchsorted(sorted_ids, ids).clip(max=max(len(sorted_ids) - 1, 0))
        found = (sorted_ids[at] == ids) if len(sorted_ids) else np.zeros(len(ids), bool)
        slots = np.empty(len(ids), np.int64)
        slots[found] = live[order[at[found]]]
        new = np.flatnonzero(~found)
        free = np.flatnonzero(~self._active)
        if len(free) < len(new):
            self._grow(len(new) - len(free))
            free = np.flatnonzero(~self._active)
        fresh = free[: len(new)]
        slots[new] = fresh
        self._ids[fresh] = ids[new]
        self._active[fresh] = True
        self._head[fresh] = 0
        self._count[fresh] = 0
        self._last_seen[fresh] = self._tick - 1
        return slots

    def _fill_missed(self, slots: np.ndarray, xy: np.ndarray) -> None:
        """Interpolate the positions of updates a returning track missed (at most ``max_missing``)."""
        gap = self._tick - self._last_seen[slots] - 1
        back = gap > 0
        if not back.any():
            return
        s, g, new = slots[back], gap[back], xy[back]
        T = self.obs_len
        last = self._hist[s, (self._head[s] - 1) % T]
        first = np.maximum(1, g - T + 2)  # older interpolated points would be overwritten anyway
        n = g - first + 1
        rows = np.repeat(np.arange(len(s)), n)
        offset = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)  # 0 .. n-1 within each track
        frac = ((offset + first[rows]) / (g[rows] + 1))[:, None]  # missed update i = offset + first of g
        self._hist[s[rows], (self._head[s[rows]] + offset) % T] = last[rows] + frac * (new[rows] - last[rows])
        self._head[s] = (self._head[s] + n) % T
        self._count[s] = np.minimum(self._count[s] + n, T)

    def update(self, frame: float, detections: np.ndarray | Sequence[Sequence[float]]) -> StreamForecast:
        """Record one frame's detections ``(n, 3)`` rows of ``id, x, y`` and forecast the tracks
        detected now that have a full history. Raises ValueError on duplicate ids, NaN/inf, a bad
        shape or a frame that does not increase."""
        try:
            det = np.asarray(detections, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"detections must be (n, 3) rows of id, x, y numbers, got {type(detections).__name__}") from None
        if det.size == 0:
            det = det.reshape(0, 3)
        if det.ndim != 2 or det.shape[1] != 3:
            raise ValueError(f"detections must be (n, 3) rows of id, x, y; got shape {det.shape}")
        if not np.isfinite(det).all():
            raise ValueError("detections contain NaN or infinite values")
        ids, xy = det[:, 0], det[:, 1:]
        big = (np.abs(xy) > MAX_COORDINATE).any(axis=1)
        if big.any():
            raise ValueError(f"track {ids[big][0]:g}: coordinate {np.abs(xy[big][0]).max():.3g} is beyond the accepted "
                             f"range (|x|, |y| <= {MAX_COORDINATE:g}); nothing was recorded for this update")
        uniq, counts = np.unique(ids, return_counts=True)
        if len(uniq) != len(ids):
            raise ValueError(f"duplicate track id(s) in one update: {uniq[counts > 1].tolist()}")
        try:
            frame = float(frame)
        except (TypeError, ValueError):
            raise ValueError(f"frame must be a number, got {frame!r}") from None
        if not np.isfinite(frame) or (self._frame is not None and frame <= self._frame):
            raise ValueError(f"frame must be finite and increase between updates; got {frame} after {self._frame}")
        self._frame = float(frame)
        self._tick += 1
        slots = self._slots(ids)
        self._fill_missed(slots, xy)
        T = self.obs_len
        self._hist[slots, self._head[slots]] = xy
        self._head[slots] = (self._head[slots] + 1) % T
        self._count[slots] = np.minimum(self._count[slots] + 1, T)
        self._last_seen[slots] = self._tick
        self._active &= (self._tick - self._last_seen) <= self.max_missing
        ready = slots[self._count[slots] == T]
        obs = self._hist[ready[:, None], (self._head[ready, None] + np.arange(T)) % T]
        mean, sigma, rho, draws = forecast_scene(self.model, obs, self.samples, self.sampler, self.gen, self._scene)
        return StreamForecast(self._frame, self._ids[ready].copy(), mean, sigma, rho, draws if self.samples else None)
