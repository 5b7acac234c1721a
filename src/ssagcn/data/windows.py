"""Trajectory files, 8 + 12 step windows and their on-disk cache (batches: :mod:`ssagcn.data.batches`).

File format: one observation per line, ``frame pedestrian_id x y``, read by :mod:`ssagcn.io.tracks`
(the one reader of training, evaluation and prediction).

Frame gaps: windows are cut over the *sorted unique frames* of a file, so a gap in the frame numbers
(a few ETH/UCY files skip 20-420 frames) is treated as one step, as the published Social-GAN /
Social-STGCNN / SSAGCN loaders do; this reproduces the standard window counts.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np

from ssagcn.io.atomic import atomic_open
from ssagcn.io.checksums import sha256_file, verify_checksums
from ssagcn.config import ALL_SCENES, SPLITS, ConfigError, DataConfig, GraphConfig
from ssagcn.data.pace import dataset_pace_note
from ssagcn.io.tracks import ped_label, read_tracks


@dataclass
class WindowSet:
    """All windows of a set of files, agents stored flat.

    ``traj[offsets[w]:offsets[w+1]]`` are the ``(n_w, obs+pred, 2)`` tracks of window ``w``.
    ``graphs`` (if built) holds each window's ``(obs, n_w, n_w)`` adjacency flattened, with
    ``graph_offsets``. ``labels[f]`` holds file ``f``'s string ids as given (``ped_ids`` index into
    it), or None where its ids are numbers; :meth:`agent_ids` names a window's agents with them.
    """

    traj: np.ndarray  # (M, T, 2) float64 world positions (re-centred per batch by collate(centre=True))
    offsets: np.ndarray  # (W + 1,) int64
    ped_ids: np.ndarray  # (M,) float64
    start_frames: np.ndarray  # (W,) float64
    file_index: np.ndarray  # (W,) int64
    files: list[str]
    graphs: np.ndarray | None = None
    graph_offsets: np.ndarray | None = None
    labels: list[np.ndarray | None] = field(default_factory=list)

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

    def agent_ids(self, w: int) -> list[int | float | str]:
        """Window ``w``'s pedestrians as their file names them: string ids as given, numbers as
        numbers (:func:`ssagcn.io.tracks.ped_label`)."""
        labels = self.labels[self.file_index[w]] if self.labels else None
        return [ped_label(p, labels) for p in self.ped_ids[self.offsets[w] : self.offsets[w + 1]]]

    def all_agent_ids(self) -> np.ndarray:
        """Every agent's id as text, in agent order: what a saved file names them by."""
        return np.array([str(p) for w in range(len(self)) for p in self.agent_ids(w)], dtype=np.str_)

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
    windows, with a warning naming each where other files give windows; where none does, no
    warning: the caller refuses the empty set in one line (e.g.
    :meth:`ssagcn.data.datasets.base.Dataset.no_windows`) or says what it does without it.
    ``cut(rows, file)`` replaces :func:`windows_from_tracks` for datasets with another window rule
    (e.g. :mod:`ssagcn.data.datasets.sdd`)."""
    cut = cut or (lambda rows, source: windows_from_tracks(rows, seq_len, min_peds))
    trajs, offs, ids, starts, fidx, labels = [], [np.zeros(1, np.int64)], [], [], [], []
    total = 0
    for i, f in enumerate(files):
        tracks = read_tracks(f, allow_empty=True)
        labels.append(tracks.labels)
        traj, offsets, ped_ids, start_frames = cut(tracks.data, str(f))
        trajs.append(traj)
        offs.append(offsets[1:] + total)
        total += int(offsets[-1])
        ids.append(ped_ids)
        starts.append(start_frames)
        fidx.append(np.full(len(start_frames), i, np.int64))
    ws = WindowSet(
        traj=np.concatenate(trajs) if trajs else np.zeros((0, seq_len, 2), np.float64),
        offsets=np.concatenate(offs),
        ped_ids=np.concatenate(ids) if ids else np.zeros(0),
        start_frames=np.concatenate(starts) if starts else np.zeros(0),
        file_index=np.concatenate(fidx) if fidx else np.zeros(0, np.int64),
        files=[str(f) for f in files],
        labels=labels,
    )
    warn_windowless(ws, seq_len, min_peds)
    return ws


#: the (file, window length, min_peds) that :func:`warn_windowless` has named in this process
_WARNED_WINDOWLESS: set[tuple[str, int, int]] = set()


def warn_windowless(ws: WindowSet, seq_len: int, min_peds: int) -> None:
    """A warning naming each file of ``ws`` that gives no window, where other files give some (where
    none does, the caller refuses the empty set), whether the windows were just built or read from
    the cache; once per process for each file and rule (a command may read one phase twice)."""
    counts = np.bincount(ws.file_index, minlength=len(ws.files))
    if counts.any():
        for i in np.flatnonzero(counts == 0):
            key = (ws.files[i], seq_len, min_peds)
            if key not in _WARNED_WINDOWLESS:
                _WARNED_WINDOWLESS.add(key)
                warnings.warn(f"{ws.files[i]}: no window of {seq_len} frames with >= {min_peds} pedestrians",
                              stacklevel=3)


#: the (file, units, time step) that :func:`warn_pace` has judged in this process
_JUDGED_PACE: set[tuple[str, str, float]] = set()


def warn_pace(ws: WindowSet, data_cfg: DataConfig) -> None:
    """A warning for each file of ``ws`` whose observed tracks move at no walker's pace in the declared
    units and time step (:func:`ssagcn.data.pace.dataset_pace_note`: pixels, millimetres, feet or
    degrees declared as metres, or a video's frames as 0.4 s steps); once per process for each file."""
    if data_cfg.units != "m" or len(ws) == 0:
        return
    agent_file = np.repeat(ws.file_index, np.diff(ws.offsets))
    for i, name in enumerate(ws.files):
        key = (name, data_cfg.units, data_cfg.time_step)
        if key in _JUDGED_PACE:
            continue
        _JUDGED_PACE.add(key)
        note = dataset_pace_note(ws.traj[agent_file == i, : data_cfg.obs_len], data_cfg,
                                 f"{name} ({data_cfg.units}, {data_cfg.time_step:g} s per step)")
        if note:
            warnings.warn(note, stacklevel=3)


def _pack_labels(labels: list[np.ndarray | None]) -> dict[str, np.ndarray]:
    """Per-file string ids as two plain arrays for the cache (no pickled objects): their text, and
    each file's count (-1: numeric ids)."""
    counts = np.array([-1 if lab is None else len(lab) for lab in labels], np.int64)
    text = [str(t) for lab in labels if lab is not None for t in lab]
    return {"label_counts": counts, "label_text": np.array(text, dtype=np.str_)}


def _unpack_labels(counts: np.ndarray, text: np.ndarray) -> list[np.ndarray | None]:
    out: list[np.ndarray | None] = []
    at = 0
    for n in counts.tolist():
        out.append(None if n < 0 else text[at : at + n])
        at += max(n, 0)
    return out


# ----------------------------------------------------------------------------- shipped splits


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
        "v": 4,  # 3: float64 positions; 4: string ids kept
        "seq_len": data_cfg.obs_len + data_cfg.pred_len,
        "obs_len": data_cfg.obs_len,
        "min_peds": data_cfg.min_peds,
        "graph": None if graph_cfg is None else graph_cfg.__dict__,
        **({"rule": rule} if rule else {}),
    }
    h.update(json.dumps(settings, sort_keys=True).encode())
    return h.hexdigest()[:24]


def save_cache_file(path: Path, **arrays: np.ndarray) -> None:
    """Write one cache file atomically. The cache only saves time: where its folder cannot be written
    (a read-only home, a full disk) the work goes on uncached, with a warning saying how to fix it."""
    try:
        with atomic_open(path, "wb") as fh:
            np.savez(fh, **arrays)
    except OSError as err:
        why = os.strerror(err.errno) if err.errno else str(err)
        warnings.warn(f"cache folder {path.parent} cannot be written ({why}); going on without "
                      "caching: set SSAGCN_CACHE to a writable folder", stacklevel=2)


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
    from ssagcn.models.graph import build_graphs  # local import: graph depends on torch only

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
                        labels=_unpack_labels(z["label_counts"], z["label_text"]),
                    )
                warn_windowless(ws, data_cfg.obs_len + data_cfg.pred_len, data_cfg.min_peds)
                warn_pace(ws, data_cfg)
                return ws
            except Exception:  # truncated / foreign file: rebuild (zipfile, EOF, key and value errors)
                warnings.warn(f"cache file {path} is unreadable; rebuilding", stacklevel=2)
    ws = build_windows(files, data_cfg.obs_len + data_cfg.pred_len, data_cfg.min_peds, cut)
    if graph_cfg is not None:
        ws.graphs, ws.graph_offsets = build_graphs(ws, data_cfg.obs_len, graph_cfg)
    if path is not None:
        arrays = dict(traj=ws.traj, offsets=ws.offsets, ped_ids=ws.ped_ids,
                      start_frames=ws.start_frames, file_index=ws.file_index, **_pack_labels(ws.labels))
        if ws.graphs is not None:
            arrays.update(graphs=ws.graphs, graph_offsets=ws.graph_offsets)
        save_cache_file(path, **arrays)
    warn_pace(ws, data_cfg)
    return ws


#: how far a recording's time step may be from 1 / r of the model's and still be read every r-th frame
#: (its steps then taken as the model's): 0.5 %, which takes NTSC video (29.97 fps: every 12th frame
#: is 0.4004 s, 0.1 % off) and no common rate that is not one (24 fps: 9.6 frames a step)
RATE_TOLERANCE = 0.005


def window_rule(data_cfg: DataConfig) -> tuple[WindowCutter | None, dict | None]:
    """How the config's files are cut into windows where their frame rate is known (``data.fps``: a
    dataset folder): the standard stride-1 rule, after subsampling a recording faster than the
    model's time step (:func:`subsample_phases`), within each run of frames one model step apart
    (:func:`contiguous_runs`: no window spans a gap in the frames, a tracker's lost frames). The
    shipped benchmarks (no ``fps``) keep the published loaders' rule, in which consecutive frames of
    a file are one step apart whatever their numbers."""
    if data_cfg.fps <= 0:
        return None, None
    seq_len = data_cfg.obs_len + data_cfg.pred_len
    step = data_cfg.time_step * data_cfg.fps  # frame numbers per model step

    def cut(rows: np.ndarray, source: str):
        parts = [windows_from_tracks(run, seq_len, data_cfg.min_peds)
                 for p in subsample_phases(rows, data_cfg.fps, data_cfg.time_step, source)
                 for run in contiguous_runs(p, step)]
        traj = np.concatenate([p[0] for p in parts])
        sizes = np.concatenate([np.diff(p[1]) for p in parts])
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        return traj, offsets, np.concatenate([p[2] for p in parts]), np.concatenate([p[3] for p in parts])

    return cut, {"fps": data_cfg.fps, "time_step": data_cfg.time_step, "gaps": "split"}


def contiguous_runs(rows: np.ndarray, step: float) -> list[np.ndarray]:
    """``rows`` split where two consecutive frames (of any pedestrian) lie more than ``step`` frame
    numbers apart (within :data:`RATE_TOLERANCE` of a step): each run's frames are one step apart,
    so no window cut from it spans lost frames."""
    if len(rows) == 0:
        return [rows]
    frames = np.unique(rows[:, 0])
    starts = frames[1:][np.diff(frames) > step * (1 + RATE_TOLERANCE)]  # the first frame of each later run
    if not len(starts):
        return [rows]
    run = np.searchsorted(starts, rows[:, 0], side="right")
    return [rows[run == i] for i in range(len(starts) + 1)]


def subsample_phases(rows: np.ndarray, fps: float, time_step: float, where: str) -> list[np.ndarray]:
    """Rows of one recording at the model's ``time_step``: the recording's own step is its most
    common frame increment over ``fps``; if ``time_step`` is r > 1 times that, the rows are split
    into the r phases of every r-th frame (each cut into windows on its own, so no row is wasted);
    a step that does not divide ``time_step`` is an error naming the file."""
    if len(rows) == 0:
        return [rows]
    frames = np.unique(rows[:, 0])
    if len(frames) < 2:
        return [rows]
    diffs = np.round(np.diff(frames), 9)
    values, counts = np.unique(diffs, return_counts=True)
    step = float(values[np.argmax(counts)])
    dt = step / fps
    ratio = time_step / dt
    r = round(ratio)
    if r < 1 or abs(ratio - r) > RATE_TOLERANCE * ratio:
        raise ConfigError(f"{where}: its time step is {dt:.4g} s (frame step {step:g} at {fps:g} fps), which does not "
                          f"divide the model's {time_step:g} s; resample the file, or fix fps in dataset.yaml")
    if r == 1:
        return [rows]
    k = np.rint((rows[:, 0] - frames[0]) / step).astype(np.int64)
    return [rows[k % r == phase] for phase in range(r)]
