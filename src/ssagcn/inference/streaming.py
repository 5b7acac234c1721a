"""Online forecasting from a tracker: call :meth:`StreamingPredictor.update` once per 0.4 s (2.5 fps)
with that frame's detections ``(id, x, y)``; each call forecasts every track detected in it that has
8 consecutive positions, all in one batched forward pass (one scene).

History lives in preallocated ring buffers (one row of 8 positions per live track), so an update
costs a few vectorised numpy operations and one forward pass, independent of how long tracks are.
A track not detected in an update is kept for ``max_missing`` further updates (default 0: it is
dropped at once and restarts with an empty history if its id comes back); if it reappears within
that time, the missed positions are linearly interpolated. Tracks missing in an update are not
forecast in it. The frame numbers say when updates were missed: each update comes a whole number
k of model steps after the last (``frame_step`` frame units per step, within a third of a step;
by default learned: the first two updates' difference, then the mean step since the first, with an
update missed between the first two found at the third; give ``frame_step`` for a jittery clock),
and k - 1 updates count as missed.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import torch

from ssagcn.config import Config, EvalConfig, check_compatible, check_seed, positive_number, whole_number
from ssagcn.models.ssagcn import SSAGCN
from ssagcn.data.datasets import dataset_class
from ssagcn.data.pace import frame_rate_note, speed_note
from ssagcn.inference.predict import (MAX_EXTENT, MODEL_DT, STEP_TOLERANCE, Predictor, check_scene_fit, forecast_scene,
                                      jump_limit, jump_reason, reading_scene_bank, scene_files, scene_reader)
from ssagcn.sampling import get_sampler
from ssagcn.io.tracks import MAX_COORDINATE, beyond_exact
from ssagcn.data.scenes import Scene

log = logging.getLogger("ssagcn")
#: how the frame-rate note (:func:`frame_rate_note`) ends for a stream, whose updates are its model steps
RATE_FIX = ("call update once per 0.4 s (every 10th frame at 25 frames a second), and give frame_step= (e.g. 10) "
            "where updates may be missed")
#: the arrays and counters that make up a predictor's state (restored when an update fails)
_STATE = ("_ids", "_active", "_hist", "_head", "_count", "_last_seen", "_tick", "_frame", "_labels", "_code",
          "_id_kind", "_integer_ids", "_step", "_origin", "_checked")


def _copied(value: Any) -> Any:
    """``value`` as a state snapshot holds it: arrays, lists and dicts copied, the rest as they are."""
    return value.copy() if isinstance(value, (np.ndarray, list, dict)) else value


@dataclass
class StreamForecast:
    """Forecast of one update: ``ids`` (n,) in the order they were detected (numbers, or strings as
    given), ``mean``/``sigma`` (n, 12, 2) and ``rho`` (n, 12) of each future position's Gaussian,
    ``samples`` (n, K, 12, 2) or None."""

    frame: float
    ids: np.ndarray
    mean: np.ndarray
    sigma: np.ndarray
    rho: np.ndarray
    samples: np.ndarray | None
    #: the model's K=1 forecast (n, 12, 2) where it is not ``mean`` (a Predictor's ``eval.point``)
    point: np.ndarray | None = None
    #: tracks not forecast at this update because their history was dropped or restarted, and why
    #: (keyed by id as ``ids`` gives them)
    dropped: dict[Any, str] = field(default_factory=dict)
    #: frame units per model step (given as ``frame_step=``, or learned from the updates so far;
    #: None before the second)
    frame_step: float | None = None

    @property
    def frames(self) -> np.ndarray:
        """The frame of each future step (12,): ``frame + s * frame_step`` for s = 1..12."""
        if self.frame_step is None:
            raise ValueError("the stream's frame step is not known before its second update (or give frame_step=)")
        return self.frame + self.frame_step * np.arange(1, self.mean.shape[1] + 1)


class StreamingPredictor:
    """Keeps the last 8 positions of each live track and forecasts on every update.

    ``model`` is a :class:`~ssagcn.inference.predict.Predictor` (its configured sampler is the default) or a
    bare :class:`SSAGCN` (default sampler: ``EvalConfig().sampler``). ``samples`` > 0 also draws K samples per
    track, from one generator seeded with ``seed`` (default 0) at construction; ``sampler`` and ``seed``
    with ``samples=0`` are errors, as in :meth:`Predictor.predict`. ``capacity`` is the initial
    number of track slots; it doubles when needed. ``scene`` (walkable mask and homography) is what
    the ``goal`` sampler reads. ``units`` ("m" or "px") and ``time_step`` (seconds between
    updates), if given, must be the model's (a Predictor knows them; a bare SSAGCN does not) unless
    ``allow_mismatch``. ``frame_step``: the frame units of one model step (default: learned from the
    updates, :meth:`_steps_since`); an update k steps after the last counts k - 1 missed updates.
    """

    def __init__(
        self,
        model: SSAGCN | Predictor,
        samples: int = 0,
        sampler: str | None = None,
        seed: int | None = None,
        max_missing: int = 0,
        capacity: int = 64,
        scene: Scene | None = None,
        units: str | None = None,
        time_step: float | None = None,
        allow_mismatch: bool = False,
        frame_step: float | None = None,
    ):
        point, self.units, self.time_step = "mean", "units", MODEL_DT
        #: the model's config (None for a bare SSAGCN), for the first forecast's notes: on the units where
        #: ``units`` was not given, on a video tracker's rate where ``frame_step`` was not, on the mask
        #: where the model's dataset notes it (not SDD's coarse masks)
        self._cfg: Config | None = None
        self._note_units = self._note_rate = self._note_walkable = False
        if sampler is not None and (not isinstance(sampler, str) or not sampler):
            raise TypeError(f"sampler must be a sampler name (or None for the model's own), got {sampler!r}")
        given = {"sampler": sampler, "seed": seed}
        if isinstance(model, Predictor):
            self.model = model.model
            sampler = sampler or model.cfg.eval.sampler
            point = model.cfg.eval.point
            check_compatible(model.cfg.data, units, time_step, "the stream", "allow_mismatch=True", allow_mismatch)
            self.units, self.time_step = model.cfg.data.units, model.cfg.data.time_step
            self._cfg, self._note_units, self._note_rate = model.cfg, units is None, frame_step is None
            self._note_walkable = dataset_class(model.cfg.data.dataset).note_walkable
        elif isinstance(model, SSAGCN):
            self.model = model.eval()
            self._note_walkable = True  # its dataset unknown
        else:
            raise TypeError(f"model must be a ssagcn Predictor or SSAGCN, got {type(model).__name__}")
        samples, seed = whole_number(samples, "samples", 0), check_seed(0 if seed is None else seed)
        max_missing, capacity = whole_number(max_missing, "max_missing", 0), whole_number(capacity, "capacity", 1)
        if scene is not None and not isinstance(scene, Scene):
            raise TypeError(f"scene must be a ssagcn.data.scenes.Scene, got {type(scene).__name__}")
        self.samples = samples
        self.sampler = sampler or EvalConfig().sampler
        spec = get_sampler(self.sampler)  # an unknown name fails here, not at the first full history
        for what, value in given.items():  # as Predictor.predict: neither applies where no sample is drawn
            if value is not None and samples == 0:
                raise ValueError(f"{what}={value!r} applies to the samples, and samples=0 asks for none: drop it, "
                                 "or give samples > 0")
        if samples:
            spec.check(self.model, samples)
        self.point = point
        self._scene = reading_scene_bank(self.model, scene, self.sampler, samples, point)
        what = scene_reader(self.model, self.sampler, samples, point)
        if what and self._scene is None:  # fail here too
            raise ValueError(f"{what} reads the scene: pass scene=ssagcn.Scene.from_folder(FOLDER) "
                             f"({scene_files(self.model)}) or scene=ssagcn.read_scene(NAME, cfg) for a shipped scene")
        self.max_missing = max_missing
        #: a track whose step changes by more than this between updates restarts (predict.MAX_ACCELERATION)
        self.jump_limit = jump_limit(self.time_step, self.model.cfg.input_scale)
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
        #: frame units per model step: given, or learned (:meth:`_steps_since`)
        self._step: float | None = None if frame_step is None else positive_number(frame_step, "frame_step")
        #: the first update's frame, from which a learned step is the mean step
        self._origin: float | None = None
        #: whether the first forecast's checks were made: the scene against the tracks
        #: (:func:`check_scene_fit`), their units (:func:`speed_note`) and frame rate (:func:`frame_rate_note`)
        self._checked = False
        #: string track ids: each label's number (``_code``) and the labels in that order; None until
        #: the first update with ids says whether they are numbers or strings (one kind per stream)
        self._labels: list[str] | None = None
        self._code: dict[str, int] = {}
        self._id_kind: str | None = None
        #: numeric ids given as integers (an integer array, or Python / numpy ints) in every update so
        #: far: they come back as int64 rather than as the float64 slots they are kept in
        self._integer_ids: bool | None = None
        # what reset() returns to; its _step is the frame_step given, if any
        self._fresh, self._fresh_generator = self._snapshot(), self.gen.get_state()

    @property
    def active_ids(self) -> np.ndarray:
        """Ids of the live tracks, sorted (strings where the stream's ids are strings)."""
        return np.sort(self._as_given(self._ids[self._active]))

    def _as_given(self, ids: np.ndarray) -> np.ndarray:
        """Track numbers as the caller gave them: the numbers, or the string labels (object array)."""
        if self._labels:
            return np.array([self._labels[int(i)] for i in ids], dtype=object)
        return ids.astype(np.int64) if self._integer_ids else ids

    def _name(self, track: float) -> str:
        """How messages name a track."""
        return repr(self._labels[int(track)]) if self._labels else f"{track:g}"

    def _numbered(self, detections: Any) -> Any:
        """``detections`` with string ids replaced by their numbers (a new label gets the next one;
        restored with the rest of the state if the update fails). One kind of id per stream."""
        rows = None
        if hasattr(detections, "columns") and hasattr(detections, "to_numpy"):  # iterating one gives its column names
            raise ValueError("detections must be (n, 3) rows of id, x, y; from a DataFrame pass "
                             "df[['id', 'x', 'y']].to_numpy() (or .values.tolist() for string ids)")
        if isinstance(detections, np.ndarray) and detections.size == 0:
            return detections  # says nothing of the ids' kind (an empty float array is no float id)
        if isinstance(detections, np.ndarray) and detections.dtype.kind == "b":
            raise ValueError("detections must be (n, 3) rows of id, x, y numbers, got a bool array")
        if isinstance(detections, np.ndarray) and detections.dtype.kind in "fiu":
            kind, integer = "number", detections.dtype.kind in "iu"
        else:
            try:
                rows = [list(r) for r in detections]
            except TypeError:
                return detections  # not rows: np.asarray's check names the problem
            for i, r in enumerate(rows):  # True is no track 1, nor "1.5" a coordinate (np.asarray would take both)
                if len(r) and isinstance(r[0], (bool, np.bool_)):
                    raise ValueError(f"detection row {i}: track id {r[0]!r} is a bool; ids are numbers or strings")
                if any(v is None or isinstance(v, (str, bytes, bool, np.bool_)) for v in r[1:]):
                    hint = ("; a numpy array of string ids and numbers holds them all as text: pass a list of "
                            "(id, x, y) tuples" if isinstance(detections, np.ndarray) else "")
                    raise ValueError(f"detection row {i}: x, y must be numbers, got {[*r[1:]]!r}{hint}")
            kinds = {isinstance(r[0], str) for r in rows if len(r)}
            if len(kinds) > 1:
                raise ValueError("track ids must be all numbers or all strings; this update has both")
            if not kinds:
                return detections
            kind = "string" if kinds.pop() else "number"
            integer = all(isinstance(r[0], (int, np.integer)) and not isinstance(r[0], bool) for r in rows if len(r))
        if self._id_kind is not None and self._id_kind != kind:
            raise ValueError(f"track ids must be of one kind in every update: this stream's are {self._id_kind}s, "
                             f"this update's {kind}s")
        self._id_kind = kind
        if kind == "number":
            big = beyond_exact(detections if rows is None else rows, column=0) if integer else None
            if big is not None:
                raise ValueError(f"detection row {big[0]}: track id {big[1]} is beyond 2^53, which float64 cannot hold "
                                 "exactly (nearby ids would merge); pass the ids as strings")
            self._integer_ids = integer if self._integer_ids is None else self._integer_ids and integer
        if rows is None or kind == "number":
            return detections
        self._labels = self._labels or []
        for r in rows:
            if r and r[0] not in self._code:
                self._code[r[0]] = len(self._labels)
                self._labels.append(r[0])
            if r:
                r[0] = self._code[r[0]]
        return rows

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

    def update(self, frame: float, detections: np.ndarray | Sequence[Sequence[Any]]) -> StreamForecast:
        """Record one frame's detections ``(n, 3)`` rows of ``id, x, y`` (ids numbers, or strings
        such as a tracker's "ped-3": one kind per stream, kept in every output) and forecast the tracks
        detected now that have a full history. Raises ValueError (naming the track) on duplicate
        ids, NaN/inf, a coordinate out of range, a bad shape or a frame that does not increase; a
        rejected or failed update leaves the predictor as it was. A track whose history became
        unusable is dropped (``StreamForecast.dropped``, and a logged warning); the others are
        still forecast."""
        saved = self._snapshot()
        try:
            return self._update(frame, detections)
        except BaseException:  # a rejected update, or e.g. a scene too large for the memory limit: as if never called
            for k, v in saved.items():
                setattr(self, k, v)
            raise

    def _snapshot(self) -> dict[str, Any]:
        """A copy of the stream's state (:data:`_STATE`)."""
        return {k: _copied(getattr(self, k)) for k in _STATE}

    def reset(self) -> None:
        """Forget every track, the frame step learned from the first updates and the draws made so
        far: the stream is as just built, with the same model, settings and seed (e.g. after a
        camera re-initialisation or a jump of the localisation; cheaper than a new one only in that
        the scene and the model are kept)."""
        for k, v in self._fresh.items():
            setattr(self, k, _copied(v))
        self.gen.set_state(self._fresh_generator)

    def _update(self, frame: float, detections: Any) -> StreamForecast:
        """Validate and record one update (see :meth:`update`)."""
        detections = self._numbered(detections)
        try:
            det = np.asarray(detections, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"detections must be (n, 3) rows of id, x, y numbers, got {type(detections).__name__}") from None
        if det.size == 0:
            det = det.reshape(0, 3)
        if det.ndim != 2 or det.shape[1] != 3:
            raise ValueError(f"detections must be (n, 3) rows of id, x, y; got shape {det.shape}")
        bad = ~np.isfinite(det).all(axis=1)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            name = f"track {self._name(det[row, 0])}" if np.isfinite(det[row, 0]) else f"detection row {row} (its id)"
            raise ValueError(f"{name}: NaN or infinite value in {det[row].tolist()}; detections contain NaN or "
                             "infinite values; nothing was recorded for this update")
        ids, xy = det[:, 0], det[:, 1:]
        big = (np.abs(xy) > MAX_COORDINATE).any(axis=1)
        if big.any():
            raise ValueError(f"track {self._name(ids[big][0])}: coordinate {np.abs(xy[big][0]).max():.3g} is beyond the accepted "
                             f"range (|x|, |y| <= {MAX_COORDINATE:g}); nothing was recorded for this update")
        uniq, counts = np.unique(ids, return_counts=True)
        if len(uniq) != len(ids):
            raise ValueError(f"duplicate track id(s) in one update: {self._as_given(uniq[counts > 1]).tolist()}")
        try:
            if isinstance(frame, (str, bytes, bool, np.bool_)):  # float("0") and float(True) would take them
                raise TypeError
            frame = float(frame)
        except (TypeError, ValueError):
            raise ValueError(f"frame must be a number, got {frame!r}") from None
        if not np.isfinite(frame) or (self._frame is not None and frame <= self._frame):
            raise ValueError(f"frame must be finite and increase between updates; got {frame} after {self._frame}")
        return self._record(frame, ids, xy, self._steps_since(frame))

    def _steps_since(self, frame: float) -> int:
        """How many model steps ``frame`` comes after the last update (1 for the first update). Unless
        ``frame_step`` was given, the step is learned: the first two updates' difference, then the
        mean step since the first update (so a jittery clock's first difference is not kept). If the
        third update comes a whole fraction 1/m of the first difference later, the first two were m
        steps apart (an update missed at start-up): the step is learned again and the first update's
        positions are forgotten (:meth:`_relearn`), rather than every later update being refused."""
        if self._frame is None:
            self._origin = frame
            return 1
        diff = frame - self._frame
        learned = self._fresh["_step"] is None
        if self._step is None:
            self._step = diff
        r = diff / self._step
        if learned and self._tick == 1 and r < 1 - STEP_TOLERANCE and abs(round(1 / r) * r - 1) <= STEP_TOLERANCE:
            self._relearn(round(1 / r), diff)
            r = 1.0
        k = round(r)
        if k < 1 or abs(r - k) > STEP_TOLERANCE:
            fix = ("the step given as frame_step=" if not learned else
                   "a step learned from the updates so far; give frame_step= (the nominal step) if they were not "
                   "one step apart")
            raise ValueError(f"frame {frame:.12g} comes {r:.3g} model steps of {self._step:.12g} frame units after frame "
                             f"{self._frame:.12g}; updates come a whole number of steps apart (within "
                             f"{STEP_TOLERANCE:g} of a step), and {self._step:.12g} is {fix}")
        if learned:
            self._step = (frame - self._origin) / (self._tick + k)
        return k

    def _relearn(self, m: int, step: float) -> None:
        """The first two updates were ``m`` model steps of ``step`` apart, not one: the second update
        becomes step m (a track seen only in the first is then m steps old, and ``max_missing``
        applies to it as if each missed update had been made), and each track seen in the second
        keeps only that position (its first was recorded one step back, not m)."""
        log.info("frame %g: the stream's frame step is %g, not %g: its first two updates were %d steps apart",
                 self._frame, step, self._step, m)
        seen = self._active & (self._last_seen == self._tick)
        self._count[seen] = np.minimum(self._count[seen], 1)
        self._tick += m - 1
        self._last_seen[seen] = self._tick
        self._step = step

    def _record(self, frame: float, ids: np.ndarray, xy: np.ndarray, steps: int = 1) -> StreamForecast:
        """Add one validated update ``steps`` model steps after the last (``steps - 1`` missed) and
        forecast (see :meth:`update`)."""
        self._frame = float(frame)
        self._tick += steps
        # tracks unseen for more than max_missing updates end, as they would had each missed update been made
        self._active &= (self._tick - self._last_seen - 1) <= self.max_missing
        slots = self._slots(ids)
        jumped, restarted = self._jumps(slots, xy)
        self._fill_missed(slots, xy)
        T = self.obs_len
        self._hist[slots, self._head[slots]] = xy
        self._head[slots] = (self._head[slots] + 1) % T
        self._count[slots] = np.minimum(self._count[slots] + 1, T)
        self._last_seen[slots] = self._tick
        self._active &= (self._tick - self._last_seen) <= self.max_missing
        self._count[slots[jumped]] = 1  # only the latest position is this track's
        ready = slots[self._count[slots] == T]
        obs = self._hist[ready[:, None], (self._head[ready, None] + np.arange(T)) % T]
        ready, obs, dropped = self._drop_unusable(ready, obs)
        dropped = {**restarted, **dropped}
        if not self._checked and len(obs):  # once, at the first forecast: a wrong scene or rate is wrong from the start
            cfg = self._cfg
            units = speed_note(obs, cfg.data, cfg.model.input_scale) if cfg is not None and self._note_units else ""
            rate = (frame_rate_note(obs, cfg.data, self._step, RATE_FIX)  # units explain a crawl first
                    if cfg is not None and self._note_rate and not units else "")
            for note in (check_scene_fit(self._scene, obs, self.model.cfg.input_scale, self._note_walkable), units, rate):
                if note:
                    log.warning("%s", note)
            self._checked = True
        mean, sigma, rho, draws, best = forecast_scene(self.model, obs, self.samples, self.sampler, self.gen,
                                                       self._scene, self.point)
        dropped = dict(zip(self._as_given(np.array(list(dropped), np.float64)).tolist(), dropped.values()))
        return StreamForecast(self._frame, self._as_given(self._ids[ready].copy()), mean, sigma, rho,
                              draws if self.samples else None, None if self.point == "mean" else best, dropped,
                              self._step)

    def _jumps(self, slots: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, dict[float, str]]:
        """Which tracks of ``slots``, about to record ``xy``, change their step by more than
        :attr:`jump_limit` with it (after missed updates, the interpolated step): their history is
        most likely another person's (an id switch or reuse), which a forecast would follow off at
        the jump's speed. The mask, and the reasons by track id (each logged)."""
        T = self.obs_len
        head = self._head[slots]
        prev, before = self._hist[slots, (head - 1) % T], self._hist[slots, (head - 2) % T]
        steps = np.maximum(self._tick - self._last_seen[slots], 1)[:, None]  # 1 + the updates missed since
        d = (xy - prev) / steps - (prev - before)
        change = np.sqrt((d * d).sum(axis=1))
        jumped = (self._count[slots] >= 2) & (change > self.jump_limit)
        if not jumped.any():
            return jumped, {}
        reasons = {float(self._ids[k]): jump_reason(c, self.jump_limit, self.units, self.time_step)
                   + " It restarts from its latest position." for k, c in zip(slots[jumped], change[jumped])}
        for track, why in reasons.items():
            log.warning("frame %g: track %s: %s", self._frame, self._name(track), why)
        return jumped, reasons

    def _drop_unusable(self, ready: np.ndarray, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[float, str]]:
        """Drop the tracks that one scene cannot compute exactly in float32: first those whose own
        history spans more than ``MAX_EXTENT / 2`` (an id that jumped across the world), then those
        lying more than ``MAX_EXTENT / 2`` from the median last position of the others (far from
        everyone else), so that one glitching track never takes a healthy one with it. The others
        are forecast; the dropped ones restart with an empty history, noted in the forecast and logged."""
        if len(ready) == 0:
            return ready, obs, {}
        limit = MAX_EXTENT / 2
        span = np.abs(obs - obs[:, -1:]).max(axis=(1, 2))
        jumped = span > limit
        centre = np.median(obs[~jumped, -1], axis=0) if (~jumped).any() else np.zeros(2)
        off = np.abs(obs - centre).max(axis=(1, 2))
        far = jumped | (off > limit)
        if not far.any():
            return ready, obs, {}
        dropped = {float(self._ids[s]): (f"history spans {span[i]:.3g} units (more than {limit:g}: it jumped)" if jumped[i]
                                         else f"history lies up to {off[i]:.3g} units from the other tracks (more "
                                              f"than {limit:g})") + ": dropped, it restarts with an empty history"
                   for i, s in zip(np.flatnonzero(far), ready[far])}
        for track, why in dropped.items():
            log.warning("frame %g: track %s: %s", self._frame, self._name(track), why)
        self._active[ready[far]] = False
        return ready[~far], obs[~far], dropped
