"""Stanford Drone Dataset (SDD), TrajNet split, in pixels: files, windows, scenes, training and
evaluation (GitHub issue #5). See ``datasets/sdd/README.md`` for provenance, license and layout.

Layout (``data.root``, default ``datasets/sdd``)::

    train/<video>.txt  val/<video>.txt  test/<video>.txt     space-separated ``frame agent x y``
    masks/<video>_mask.png              semantic classes 1-5 (see MASK_CLASSES)
    reference/<video>_reference.jpg     a frame of the video
    H_SDD.txt  LICENSE-SDD.txt  SHA256SUMS  README.md

``<video>`` is ``<scene>_<n>`` (``gates_3``). Coordinates are image pixels (x = column, y = row);
no homography is applied anywhere (the scene of a video uses the identity), so every metric is in
pixels, as in the benchmark's Table 3.

Windows. In this split every agent id is exactly one trajectory of 20 frames (8 observed + 12
predicted) with frame step 12 (0.4 s). The neighbours of a target agent are the other agents of the
same video present in all 20 of its frames; since every trajectory is exactly 20 frames on the same
frame grid, those are exactly the agents with the same start frame. So "the window of target a"
is the same set for every member of a (video, start frame) group, and the window set holds one
window per group, in which *every* agent is a target. Each trajectory therefore appears in exactly
one window, and the standard metrics (:class:`ssagcn.evaluation.metrics.MetricAccumulator`, which averages
over all real agents of all windows) count each of the 2,829 test trajectories exactly once; no
per-agent "evaluate this agent" flag is needed. The joint protocol picks one sample index per group.
Agents whose trajectories only partly overlap the target's in time are not neighbours (they are not
present in all 20 frames); about half of all agents are alone in their window (42 % of train, 52 % of
test trajectories). For training only, ``data.sdd_train_stride`` = s > 0 joins the chunks of each
track again (:func:`stitch_sdd_chunks`) and cuts the tracks every s steps, ETH/UCY style
(:func:`windows_from_stitched_sdd`); val and test always keep the release's chunks.

Units: everything stays in pixels (files, windows, graphs, metrics, checkpoints). The network
itself works in units of ``model.input_scale`` = 25 px (about 1 m), divided and multiplied back
inside :class:`ssagcn.models.ssagcn.SSAGCN`, so a checkpoint takes and returns pixels; ``graph.min_distance``
(1 px) and ``model.sigma_min`` (0.025 px) are in pixels (``configs/sdd.yaml``).

Validation: the TrajNet release has no val split. ``val/`` holds 5 of the 30 train videos, moved
out of ``train/`` (one per train scene except coupa, which has a single train video), 1,578 of
8,494 train trajectories (18.6 %): :data:`VAL_VIDEOS`. The test split is never used for selection.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
import yaml

from ssagcn.resources import ASSETS, BASELINE_DIR, CHECKPOINT_DIR, DATASET_DIR
from ssagcn.config import CONFIG_DIR, Config, DataConfig, GraphConfig, load_config
from ssagcn.data.datasets.base import Dataset, fit_phases, register_dataset
from ssagcn.io.tracks import DataFormatError
from ssagcn.data.windows import WindowSet, build_windows, load_windows, trajectory_files, windows_from_tracks

DEFAULT_SDD_ROOT = DATASET_DIR / "sdd"
SDD_CONFIG = CONFIG_DIR / "sdd.yaml"
SDD_CHECKPOINT = CHECKPOINT_DIR / "sdd.pt"
#: the scene model (configs/sdd_scene.yaml: scene attention over the reference frame, radius in px)
SDD_SCENE_CONFIG = CONFIG_DIR / "sdd_scene.yaml"
SDD_SCENE_CHECKPOINT = CHECKPOINT_DIR / "sdd_scene.pt"
#: checkpoints/sdd.pt with a learned purposive sampler (NPSN-style; ``ssagcn train-sampler``, not in the paper)
SDD_PURPOSIVE_CHECKPOINT = CHECKPOINT_DIR / "sdd_purposive.pt"
#: checkpoints/sdd.pt with a scene-aware goal sampler (``ssagcn train-sampler --kind goal``, not in the paper)
SDD_GOAL_CHECKPOINT = CHECKPOINT_DIR / "sdd_goal.pt"
#: how checkpoints/sdd_goal.pt is made from sdd.pt: configs/recipes/sdd_goal.yaml
SDD_GOAL_RECIPE = CONFIG_DIR / "recipes" / "sdd_goal.yaml"
_recipe = yaml.safe_load(SDD_GOAL_RECIPE.read_text())
#: the goal stage's SDD training settings (stitched train tracks, cut every 4 steps; batch; epochs)
SDD_GOAL_TRAIN_SETTINGS = tuple(_recipe["set"])
#: one goal-stage run per seed, merged into one ensemble (``ssagcn merge-goal``)
SDD_GOAL_SEEDS = tuple(int(s) for s in _recipe["seeds"])
#: test-time settings given to the merged file (``ssagcn set-sampler``)
SDD_GOAL_SAMPLER_SETTINGS = tuple(_recipe["sampler_settings"])
SDD_CV_NOISE_FILE = BASELINE_DIR / "sdd_cv_noise.json"
PHASES = ("train", "val", "test")
#: frame numbers advance by 12 per step (30 fps video sampled every 0.4 s)
FRAME_STEP = 12
#: the train videos moved to ``val/`` (the fixed, documented carve-out)
VAL_VIDEOS = ("bookstore_2", "deathCircle_3", "gates_3", "hyang_6", "nexus_4")
#: semantic classes of ``masks/*_mask.png`` (names as commonly given for these masks)
MASK_CLASSES = {1: "pavement", 2: "road", 3: "structure", 4: "terrain", 5: "tree"}
#: classes counted as walkable when a binary walkable map is made (62 % of trajectory points lie on
#: class 1, 21 % on class 2); configurable as ``data.walkable_classes`` (compared on val, docs/experiments.md)
DEFAULT_WALKABLE = DataConfig().walkable_classes
#: the largest jump (px) between the end of a chunk and the start of the next one of the same track
#: when the training chunks are stitched (data.sdd_train_stride > 0; stitch_sdd_chunks)
STITCH_MAX_GAP = 50.0
#: bumped when the window construction changes, so stale caches are not reused
CACHE_VERSION = 1

#: paper Table 3 (SDD, pixels, K=20 best-of-20 per agent): ADE / FDE
PAPER_TABLE3 = {
    "SGAN": (27.25, 41.44),
    "PECNet": (9.96, 15.88),
    "Y-Net": (7.85, 11.85),
    "SSAGCN (paper)": (10.36, 11.80),
}


# ----------------------------------------------------------------------------- files


def sdd_root(data_cfg: DataConfig | str | Path | None = None) -> Path:
    """The SDD folder: ``data.root`` (a relative path is taken relative to the package assets folder, so
    ``datasets/sdd`` works from any working directory), or the shipped ``datasets/sdd``."""
    root = data_cfg.root if isinstance(data_cfg, DataConfig) else data_cfg
    if root is None:
        return DEFAULT_SDD_ROOT
    root = Path(root)
    return root if root.is_absolute() else ASSETS / root


def video_name(path: str | Path) -> str:
    """``.../test/gates_2.txt`` -> ``gates_2``."""
    return Path(path).stem


def scene_of_video(video: str) -> str:
    """``deathCircle_3`` -> ``deathCircle``."""
    return video.rsplit("_", 1)[0]


def sdd_files(root: str | Path, phase: str, verify: bool = True) -> list[Path]:
    """The trajectory files of ``root/phase`` (train | val | test), checked against
    ``root/SHA256SUMS`` where it lists them."""
    root = Path(root)
    if phase not in PHASES:
        raise ValueError(f"phase must be one of {PHASES}, got {phase!r}")
    folder = root / phase
    if not folder.is_dir():
        raise FileNotFoundError(f"no SDD folder {folder} (expected {root}/{{train,val,test}}/<video>.txt; "
                                "see datasets/sdd/README.md)")
    return trajectory_files(folder, root, verify)


def scene_paths(root: str | Path, video: str) -> dict[str, Path]:
    """Where a video's scene lives: ``mask`` (semantic, classes 1-5) and ``reference`` (RGB frame)."""
    root = Path(root)
    return {"mask": root / "masks" / f"{video}_mask.png", "reference": root / "reference" / f"{video}_reference.jpg"}


# ----------------------------------------------------------------------------- windows


def _chunks(data: np.ndarray, seq_len: int, frame_step: int, where: str
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Agent ids (A,), frames (A, seq_len) and positions (A, seq_len, 2) of ``frame agent x y`` rows
    in which every agent is one chunk of exactly ``seq_len`` rows on consecutive frames
    ``frame_step`` apart (:class:`DataFormatError` naming the agent otherwise)."""
    order = np.lexsort((data[:, 0], data[:, 1]))  # by agent, then frame
    data = data[order]
    ids, first, counts = np.unique(data[:, 1], return_index=True, return_counts=True)
    bad = np.nonzero(counts != seq_len)[0]
    if len(bad):
        a = bad[0]
        raise DataFormatError(f"{where}: agent {ids[a]:g} has {counts[a]} rows; every SDD (TrajNet) agent "
                              f"is one trajectory of exactly {seq_len} frames")
    frames = data[:, 0].reshape(len(ids), seq_len)
    steps = np.diff(frames, axis=1)
    gap = np.nonzero((steps != frame_step).any(axis=1))[0]
    if len(gap):
        a = gap[0]
        raise DataFormatError(f"{where}: agent {ids[a]:g} has frames {frames[a].astype(int).tolist()}; expected "
                              f"{seq_len} consecutive frames {frame_step} apart")
    return ids, frames, data[:, 2:4].reshape(len(ids), seq_len, 2)


def windows_from_sdd_tracks(
    data: np.ndarray, seq_len: int, frame_step: int = FRAME_STEP, where: str = "", min_peds: int = 1
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``frame agent x y`` rows of one video -> one window per start frame (see the module doc):
    ``traj`` (M, seq_len, 2) float32 grouped by window (start frame, then agent id), ``offsets``
    (W + 1,), agent ids (M,), start frames (W,). Every agent must have exactly ``seq_len`` rows on
    consecutive frames ``frame_step`` apart (:class:`DataFormatError` otherwise). Windows with
    fewer than ``min_peds`` agents are dropped (SDD uses 1: every trajectory is a target)."""
    empty = (np.zeros((0, seq_len, 2), np.float32), np.zeros(1, np.int64), np.zeros(0), np.zeros(0))
    if len(data) == 0:
        return empty
    ids, frames, pos = _chunks(data, seq_len, frame_step, where)
    start = frames[:, 0]
    grp = np.lexsort((ids, start))  # windows by start frame, agents by id inside
    starts, sizes = np.unique(start[grp], return_counts=True)
    keep = sizes >= min_peds
    agent_keep = np.repeat(keep, sizes)
    grp = grp[agent_keep]
    offsets = np.concatenate([[0], np.cumsum(sizes[keep])]).astype(np.int64)
    return pos[grp].astype(np.float32), offsets, ids[grp], starts[keep]


def stitch_sdd_chunks(data: np.ndarray, seq_len: int, frame_step: int = FRAME_STEP, where: str = "",
                      max_gap: float = STITCH_MAX_GAP) -> np.ndarray:
    """The ``frame agent x y`` rows of one video with each track the release cut into chunks joined
    again under one id (that of its first chunk). The release numbers the chunks of a track
    consecutively: chunk ``a + 1`` continues chunk ``a`` when it starts one step (``frame_step``)
    after ``a`` ends and its first point lies within ``max_gap`` px of ``a``'s last point (one
    ordinary step is 0-25 px; 5,077 of the 6,916 train chunks have a successor one step later, 5,072
    of them within 50 px, which leaves 1,844 tracks). Rows are returned sorted by track, then frame."""
    if len(data) == 0:
        return data
    ids, frames, pos = _chunks(data, seq_len, frame_step, where)
    successor = ((ids[1:] == ids[:-1] + 1) & (frames[1:, 0] == frames[:-1, -1] + frame_step)
                 & (np.linalg.norm(pos[1:, 0] - pos[:-1, -1], axis=-1) <= max_gap))
    starts = np.concatenate([[True], ~successor])  # chunk begins a track
    track = ids[np.nonzero(starts)[0]][np.cumsum(starts) - 1]
    return np.column_stack([frames.reshape(-1), np.repeat(track, seq_len), pos.reshape(-1, 2)])


def windows_from_stitched_sdd(
    data: np.ndarray, seq_len: int, stride: int, frame_step: int = FRAME_STEP, where: str = "", min_peds: int = 1
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Training windows of one video from its stitched tracks (:func:`stitch_sdd_chunks`): every
    ``stride``-th window of ``seq_len`` consecutive steps (start frames a multiple of ``stride *
    frame_step``), each with the tracks present in all its frames, as ETH/UCY windows
    (:func:`ssagcn.data.windows_from_tracks`); the layout of :func:`windows_from_sdd_tracks`."""
    traj, offsets, ids, starts = windows_from_tracks(stitch_sdd_chunks(data, seq_len, frame_step, where),
                                                     seq_len, min_peds)
    keep = (starts // frame_step) % stride == 0
    sizes = np.diff(offsets)
    rows = np.repeat(keep, sizes)  # the agents of the kept windows
    # float32 like the release's chunks (pixel coordinates lose nothing; the shipped SDD numbers stay as they are)
    return traj[rows].astype(np.float32), np.concatenate([[0], np.cumsum(sizes[keep])]).astype(np.int64), ids[rows], \
        starts[keep]


def _cutter(seq_len: int, min_peds: int, frame_step: int, stride: int = 0):
    if stride:
        return lambda rows, source: windows_from_stitched_sdd(rows, seq_len, stride, frame_step, source, min_peds)
    return lambda rows, source: windows_from_sdd_tracks(rows, seq_len, frame_step, source, min_peds)


def build_sdd_windows(files: Sequence[str | Path], seq_len: int, min_peds: int = 1,
                      frame_step: int = FRAME_STEP, stride: int = 0) -> WindowSet:
    """The :class:`WindowSet` of SDD video files (windows never span two videos): the release's
    chunks, or with ``stride`` > 0 strided windows of the stitched tracks (training only)."""
    return build_windows(files, seq_len, min_peds, cut=_cutter(seq_len, min_peds, frame_step, stride))


def load_sdd_windows(
    files: Sequence[str | Path], data_cfg: DataConfig, graph_cfg: GraphConfig | None = None,
    cache_dir: str | Path | None = None, use_cache: bool = True, stride: int = 0,
) -> WindowSet:
    """SDD windows (and, with ``graph_cfg``, their adjacency) of ``files``, cached on disk by
    :func:`ssagcn.data.windows.load_windows` with the SDD window rule in the key; ``stride`` > 0 cuts the
    stitched tracks instead of the release's chunks (:func:`windows_from_stitched_sdd`)."""
    seq_len = data_cfg.obs_len + data_cfg.pred_len
    rule = {"sdd": CACHE_VERSION, "frame_step": FRAME_STEP}
    if stride:
        rule.update(stride=stride, max_gap=STITCH_MAX_GAP)
    return load_windows(files, data_cfg, graph_cfg, cache_dir, use_cache,
                        cut=_cutter(seq_len, data_cfg.min_peds, FRAME_STEP, stride), rule=rule)


def load_sdd(cfg: Config, phase: str, graphs: bool = True, **kwargs) -> WindowSet:
    """Windows of one SDD phase (train | val | test) under ``cfg.data.root``, with cached graphs."""
    files = sdd_files(sdd_root(cfg.data), phase)
    return load_sdd_windows(files, cfg.data, cfg.graph if graphs else None, **kwargs)


def window_videos(ws: WindowSet) -> list[str]:
    """The video of every window of an SDD window set."""
    names = [video_name(f) for f in ws.files]
    return [names[i] for i in ws.file_index]


# ----------------------------------------------------------------------------- scenes


def read_semantic_mask(path: str | Path) -> np.ndarray:
    """(h, w) uint8 class map with values in MASK_CLASSES."""
    from ssagcn.data.scenes import SceneError, open_picture

    with open_picture(path) as im:
        a = np.asarray(im)
    if a.ndim != 2:
        raise SceneError(f"{path}: a semantic mask has one channel, got shape {a.shape}")
    bad = set(np.unique(a).tolist()) - set(MASK_CLASSES)
    if bad:
        raise SceneError(f"{path}: unknown mask classes {sorted(bad)[:6]} (expected {sorted(MASK_CLASSES)})")
    return a.astype(np.uint8)


def walkable_map(classes: np.ndarray, walkable: Sequence[int] = DEFAULT_WALKABLE) -> np.ndarray:
    """Binary walkable map (True = walkable) from a semantic class map."""
    unknown = set(walkable) - set(MASK_CLASSES)
    if unknown:
        raise ValueError(f"walkable classes {sorted(unknown)} are not SDD mask classes {MASK_CLASSES}")
    return np.isin(classes, np.asarray(list(walkable)))


def sdd_scene(root: str | Path, video: str, walkable: Sequence[int] = DEFAULT_WALKABLE,
              image: bool = True, mask: bool = True):
    """A :class:`ssagcn.data.scenes.Scene` of one video: identity homography (the data are pixels), the
    reference frame and/or the binary walkable map of the ``walkable`` mask classes, with the
    semantic class map itself as ``Scene.classes``."""
    from ssagcn.data.scenes import Scene, read_image

    p = scene_paths(root, video)
    img = read_image(p["reference"]) if image else None
    classes = read_semantic_mask(p["mask"]) if mask else None
    m = walkable_map(classes, walkable) if mask else None
    return Scene(np.eye(3), img, m, name=video, classes=classes)


def sdd_scene_bank(files: Sequence[str | Path], cfg: Config, cache_dir: str | Path | None = None):
    """The :class:`ssagcn.data.scenes.SceneBank` of SDD video files for a model of ``cfg`` with a scene
    branch or a goal sampler (None without either): one scene per video, read from ``root/masks``
    and ``root/reference`` of the config's SDD root, walkable where ``data.walkable_classes`` (the
    mask only for a goal sampler on a model without a scene branch)."""
    from ssagcn.data.scenes import SceneBank, needs_scenes

    if not needs_scenes(cfg):
        return None
    root, walkable = sdd_root(cfg.data), cfg.data.walkable_classes
    scenes = [sdd_scene(root, video_name(f), walkable, image=bool(cfg.model.scene_dim)) for f in files]
    return SceneBank.from_scenes(files, scenes, list(range(len(files))), cfg.model, cache_dir, goal=cfg.goal)


# ----------------------------------------------------------------------------- training


@register_dataset("sdd")
class StanfordDrone(Dataset):
    """The Stanford Drone Dataset (TrajNet split), pixels, 0.4 s: fixed 20-step chunks per video
    (:func:`windows_from_sdd_tracks`), one scene per video (:func:`sdd_scene`)."""

    name = "sdd"
    units, time_step = "px", 0.4
    disjoint_phases = True  # TrajNet's train / val / test videos
    #: the val-chosen best family (docs/experiments.md, "The best model as the default"), then the
    #: paper-faithful model
    default_models = {"ssagcn_goal": "sdd_goal", "ssagcn": "sdd"}
    paper_model = "sdd"
    #: the released masks are coarse: on some videos few annotated tracks lie on their walkable
    #: pixels (hyang_9 0 %, hyang_3 7 %, hyang_4 21 %, nexus_0 39 % of a sample), a fact of the data
    #: noted here rather than in a warning at every read
    note_walkable = False
    cv_noise_file = SDD_CV_NOISE_FILE
    #: base.CV_*_GRID widened: on SDD val the best per-agent point of the ETH/UCY grid lies on its edge
    cv_grid = ((0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6), (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8))
    paper_k20 = PAPER_TABLE3
    paper_row = "SSAGCN (paper)"

    @staticmethod
    def phase_files(data_cfg, phase):
        return sdd_files(sdd_root(data_cfg), phase)

    def train_config(self, config, layers, sets, split=None):
        return load_config(config or SDD_CONFIG, list(sets), layers=list(layers))

    def scenes(self, files, cfg):
        return sdd_scene_bank(files, cfg)

    @classmethod
    def scene_names(cls, cfg):
        masks = sdd_root(cfg.data) / "masks"
        return sorted(f.name.removesuffix("_mask.png") for f in masks.glob("*_mask.png")) if masks.is_dir() else []

    @classmethod
    def scene(cls, name, cfg):
        return sdd_scene(sdd_root(cfg.data), name, cfg.data.walkable_classes, image=bool(cfg.model.scene_dim))

    def windows(self, cfg, phase):
        ws = load_sdd(cfg, phase)  # the model's own data and graph settings (cached graphs)
        return ws, self.fitting_scenes(ws, cfg)

    def fit_windows(self, cfg):
        """The train (and with ``data.fit_val`` val) videos; with ``data.sdd_train_stride`` > 0
        strided windows of their stitched tracks (val keeps the release's chunks)."""
        files = [f for phase in fit_phases(cfg.data) for f in sdd_files(sdd_root(cfg.data), phase)]
        ws = load_sdd_windows(files, cfg.data, cfg.graph, stride=cfg.data.sdd_train_stride)
        return ws, self.fitting_scenes(ws, cfg)

    def val_windows(self, cfg):
        return self.windows(cfg, "val")
