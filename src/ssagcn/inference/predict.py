"""Python API for forecasting from raw tracks: ``Predictor.from_pretrained("zara1").predict(tracks)``.

Tracks are ``frame ped x y`` rows (an ``(M, 4)`` array, a list of rows, or a ``.txt``/``.csv``
file). The forecast is made at the last frame of the data for every pedestrian seen in each of the
8 most recent frame steps; positions, means and samples are in the input's units (the shipped
models were trained in metres).

Time: the model steps 0.4 s (2.5 fps). The frame step (frame-number increment between two
observations) is the most common positive difference of the sorted unique frames, or given. With
``fps`` (frame numbers per second, e.g. 25 for ETH/UCY files that step by 10), the data's time step
is ``frame_step / fps``; if that is 0.4 s / r for an integer r >= 2, every r-th frame (counted back
from the last frame) is used; any other time step is rejected. Without ``fps`` one frame step is
taken to be one model step. Observations lie on the grid of model steps counted back from the last
frame; with ``frame_step`` given (the nominal step of a jittery clock) those within
:data:`STEP_TOLERANCE` of a step of it are read on it, as the stream reads its updates.
"""

from __future__ import annotations

import csv
import json
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np
import torch

from ssagcn.checkpoints import load_model
from ssagcn.config import Config, ConfigError, check_compatible, check_seed, positive_number, whole_number
from ssagcn.io.atomic import atomic_open
from ssagcn.provenance import version
from ssagcn.resources import display_path
from ssagcn.zoo import get_entry, list_models, resolve
from ssagcn.data.pace import frame_rate_note, speed_note
from ssagcn.data.windows import RATE_TOLERANCE
from ssagcn.io.tracks import TIME_ALIASES, Tracks, TrackSource, as_number, ped_label, read_tracks
from ssagcn.models.ssagcn import SSAGCN, Gaussian2D
from ssagcn.limits import check_memory, forecast_bytes
from ssagcn.models.encoders import ENCODERS
from ssagcn.models.graph import uses_sparse
from ssagcn.sampling import GOAL, forecast_positions, get_sampler
from ssagcn.data.datasets import dataset_class
from ssagcn.data.scenes import Scene, SceneBank, SceneError, scene_fit, scene_misfit, walkable_note

MODEL_DT = 0.4  #: seconds per model step (2.5 fps)
#: the largest distance (data units) of an observed position from the scene's centre that is
#: computed in float32 with millimetre precision for metres
MAX_EXTENT = 1e5
#: scenes of at least this many pedestrians get a status line before the forecast
LARGE_SCENE = 1000
log = logging.getLogger("ssagcn")
MAX_FILL = 2  #: longest interior gap (in steps) that ``fill_gaps=True`` interpolates
#: how a skipped pedestrian's reason starts where its history has a gap (``fill_gaps`` may fill it)
GAP_REASON = "gap in the last"
#: how far (in model steps) a frame may lie from the grid and be read on it, where the nominal frame
#: step is given (``frame_step=``, ``--frame-step``; the stream reads its updates so too)
STEP_TOLERANCE = 0.35


#: the largest acceleration (m/s^2) a forecast track may show between two model steps: a history
#: whose step changes by more than ``MAX_ACCELERATION * time_step^2`` (3.2 m at 0.4 s; in other
#: units times ``model.input_scale``, 80 px on SDD) is taken for two people under one id (a
#: tracker's id switch or reuse) and not forecast from. The largest change in all ETH/UCY recordings
#: is 1.16 m (biwi_eth); 0.26 % of SDD's 8-step track windows change by more than 80 px, jumps of its
#: annotation (experiments/scripts/step_change_probe.py)
MAX_ACCELERATION = 20.0


def jump_limit(time_step: float, input_scale: float) -> float:
    """The largest change of a track's step between two model steps, in data units
    (:data:`MAX_ACCELERATION` over ``time_step`` seconds, times the model's ``input_scale``)."""
    return MAX_ACCELERATION * time_step ** 2 * input_scale


def step_changes(obs: np.ndarray) -> np.ndarray:
    """The largest change of each track's step between consecutive steps, for ``obs`` (n, T, 2)."""
    if obs.shape[1] < 3:
        return np.zeros(len(obs))
    return np.linalg.norm(np.diff(obs, n=2, axis=1), axis=-1).max(axis=1)


#: how every :func:`jump_reason` begins, and how one blaming the units ends
#: (:meth:`Forecast.require_pedestrians` tells them from reasons of missing steps)
JUMP_REASON, UNITS_REASON = "its step changed by", "no walker's does in metres: see the note on units"


def jump_reason(change: float, limit: float, units: str, time_step: float, units_suspect: bool = False) -> str:
    """Why a track whose step changed by ``change`` (above ``limit``) is not forecast from its history:
    an id switch, or with ``units_suspect`` (a :func:`speed_note` was made) tracks not in ``units``."""
    why = UNITS_REASON if units_suspect else "two people under one id (a tracker's id switch or reuse)?"
    return f"{JUMP_REASON} {change:.3g} {units} in one step of {time_step:g} s (more than {limit:.3g} {units}): {why}"


# ----------------------------------------------------------------------------- reading tracks


def frame_tolerance(frames: np.ndarray) -> float:
    """How far apart two frame numbers may be and still be one frame: the float64 noise of numbers
    as large as ``frames`` (e.g. Unix times, whose differences carry about 1e-7 s of it), at least 1e-9."""
    return max(1e-9, 64 * float(np.spacing(np.abs(frames).max()))) if len(frames) else 1e-9


def decimals(value: float, tol: float) -> int | None:
    """The fewest decimals (0 to 9) that write ``value`` to within ``tol``, or None."""
    return next((d for d in range(10) if abs(round(value, d) - value) <= tol), None)


def infer_frame_step(frames: np.ndarray) -> float:
    """Most common positive difference of the sorted unique frame numbers, differences within
    :func:`frame_tolerance` of each other counted as one (their mean)."""
    diffs = np.sort(np.diff(np.unique(frames)))
    if len(diffs) == 0:
        raise ValueError("cannot infer the frame step from fewer than two frames")
    tol = frame_tolerance(frames)
    groups = np.split(diffs, np.flatnonzero(np.diff(diffs) > tol) + 1)
    step = float(max(groups, key=len).mean())
    d = decimals(step, tol)  # 0.4 rather than the 0.40000009536743164 of two Unix times
    return step if d is None else round(step, d)


def model_step_frames(frame_step: float, fps: float | None, model_dt: float = MODEL_DT) -> tuple[int, str | None]:
    """How many frame steps make one model step of ``model_dt`` seconds (1 unless resampling), and a
    note if resampled."""
    if fps is None:
        return 1, None
    if not 0 < fps < float("inf"):
        raise ValueError(f"fps must be a positive number, got {fps}")
    dt = frame_step / fps
    rate = f"{model_dt:g} s steps ({1 / model_dt:.4g} fps)"
    if abs(dt - model_dt) <= 1e-6 * model_dt:
        return 1, None
    ratio = model_dt / dt
    r = round(ratio)
    if r >= 1 and abs(ratio - r) <= RATE_TOLERANCE * ratio:
        off = abs(r * dt - model_dt) / model_dt  # of the model's step: 0 but for rounding unless within the tolerance
        if r == 1:
            return 1, f"input time step {dt:.5g} s ({off:.1%} off) read as the model's {model_dt:g} s"
        off_note = f" (steps of {r * dt:.5g} s, {off:.1%} off, read as {model_dt:g} s)" if off > 1e-6 else ""
        return r, (f"input time step {dt:.4g} s ({fps / frame_step:.4g} observations per second): "
                   f"resampled to the model's {rate} by keeping one frame in {r}, counted back from the last "
                   f"frame{off_note}")
    raise ValueError(
        f"the tracks' time step is {dt:.4g} s (frame step {frame_step:g} at {fps:g} fps) but the model "
        f"needs {rate}, and {model_dt:g} s is not an integer multiple of {dt:.4g} s (within "
        f"{RATE_TOLERANCE:.1%}): "
        f"resample your tracks to {1 / model_dt:.4g} fps"
    )


# ----------------------------------------------------------------------------- forecasting


def position_spread(target: str, g: Gaussian2D) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-step ``sigma`` (B, P, N, 2) and ``rho`` (B, P, N) of the predicted *position*. For the
    offset target these are the model's; for the displacement target the position covariance is the
    sum of the (independent) per-step displacement covariances up to that step."""
    if target == "offset":
        return g.sigma, g.rho
    L = g.scale_tril()
    cov = (L @ L.transpose(-1, -2)).cumsum(dim=1)
    sx, sy = cov[..., 0, 0].sqrt(), cov[..., 1, 1].sqrt()
    return torch.stack([sx, sy], -1), cov[..., 0, 1] / (sx * sy)


def scene_reader(model: SSAGCN, sampler: str, samples: int, point: str) -> str | None:
    """What of a forecast reads the scene, for messages: the model's scene branch (Eq. 7-10),
    ``samples`` > 0 draws of ``sampler`` or the K=1 forecast ``point`` (an ``eval.point``); None if
    nothing does."""
    if model.cfg.scene_dim:
        return f"the model's scene branch (model.scene_encoder={model.cfg.scene_encoder})"
    if samples > 0 and get_sampler(sampler).needs_scene:
        return f"sampler {sampler!r}"
    if point != "mean" and get_sampler(point).needs_scene:
        return f"the model's K=1 forecast (eval.point={point})"
    return None


def read_scene(value: str | Path, cfg: Config) -> Scene:
    """The scene that ``predict --scene VALUE`` names for a model of ``cfg``: a scene folder
    (:meth:`Scene.from_folder`) or, where no such folder exists, a scene of the model's dataset
    (:meth:`ssagcn.data.datasets.Dataset.scene`, e.g. ``crowds_zara01``, ``coupa_1``, or a dataset
    folder's ``scenes/<name>/``)."""
    if Path(value).exists():
        return Scene.from_folder(value)
    dataset = dataset_class(cfg.data.dataset)  # the class: a user's dataset folder need not be here
    names = dataset.scene_names(cfg)
    if str(value) not in names:
        shipped = f"; or name one of the model's dataset's scenes: {', '.join(names)}" if names else ""
        raise SceneError(f"scene folder not found: {value}{shipped}")
    return dataset.scene(str(value), cfg)


def forecast_scene_bank(model: SSAGCN, scene: Scene | None) -> SceneBank | None:
    """What ``model`` reads of ``scene``: its scene branch's maps and / or its goal sampler's walkable
    maps (None without a scene, or for a model that reads neither), built once and reused by
    :func:`forecast_scene`."""
    goal = GOAL.head(model).cfg if GOAL.section in model.sampler_heads else None
    if scene is None or (goal is None and not model.cfg.scene_dim):
        return None
    return SceneBank.from_scenes([scene.name or "scene"], [scene], [0], model.cfg, goal=goal)


def scene_files(model: SSAGCN) -> str:
    """The files a scene folder needs for what of ``model`` reads it: the reference image for a
    scene branch that reads the image, else the walkable mask, each with the homography."""
    reads_image = model.cfg.scene_dim and "image" in ENCODERS[model.cfg.scene_encoder].inputs(model.cfg)
    return f"{'reference.png' if reads_image else 'walkable.png'} and H.txt"


def reading_scene_bank(model: SSAGCN, scene: Scene | None, sampler: str, samples: int, point: str) -> SceneBank | None:
    """:func:`forecast_scene_bank` for a forecast of ``samples`` draws of ``sampler`` and the K=1
    ``point``: None where nothing of it reads the scene (:func:`scene_reader`); ValueError for a
    ``scene`` that nothing reads (it would be ignored)."""
    what = scene_reader(model, sampler, samples, point)
    if scene is not None and what is None:
        raise ValueError(f"a scene was given but nothing of this forecast reads it (no scene branch, sampler {sampler!r}, "
                         f"K=1 forecast {point!r}): drop the scene (--scene, scene=), or use a model or sampler that reads it")
    return forecast_scene_bank(model, scene) if what else None


def check_scene_fit(bank: SceneBank | None, obs: np.ndarray, input_scale: float = 1.0,
                    note_walkable: bool = True) -> str:
    """ValueError where the scene does not fit the tracks (:func:`ssagcn.data.scenes.scene_misfit`;
    ``input_scale``: the model's, by which it judges who walks), naming it; with ``note_walkable``
    (the model's dataset's :attr:`~ssagcn.data.datasets.Dataset.note_walkable`: not SDD, whose own
    coarse masks few tracks walk on) a note (else "") where few of them lie on walkable pixels (a
    mask of another camera, or inverted)."""
    if bank is None or not len(obs):
        return ""
    inside, walkable, image_step, pixel_step = scene_fit(bank, obs, input_scale)
    name = bank.names[0]
    if why := scene_misfit(inside, image_step, pixel_step):
        raise ValueError(f"scene {name}: {why}; nothing was forecast")
    return walkable_note(name, walkable) if note_walkable else ""


@torch.inference_mode()  # no autograd bookkeeping at all: about 6 % of a streaming update (docs/speed.md)
def forecast_scene(
    model: SSAGCN, obs: np.ndarray, samples: int, sampler: str, gen: torch.Generator,
    scene: SceneBank | None = None, point: str = "mean",
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Forecast one scene of ``obs`` (n, T_obs, 2) world positions, all agents real.

    Returns mean (n, P, 2), sigma (n, P, 2), rho (n, P) of each future position's Gaussian,
    ``samples`` draws (n, K, P, 2), drawn as :class:`ssagcn.evaluation.predictors.ModelPredictor` draws them,
    and the K=1 forecast of ``point`` (n, P, 2; an ``eval.point``, ``mean`` itself for "mean"). A
    model's scene branch, the ``goal`` sampler and point read ``scene`` (:func:`forecast_scene_bank`).
    """
    what = scene_reader(model, sampler, samples, point)
    if scene is None and what:
        if what.startswith("the model's scene"):
            instead = "use a model without a scene branch"
        else:  # every part that reads the scene, so that following the advice works
            fixes = (["choose a sampler that reads none (--sampler scene_halton)"]
                     if samples > 0 and get_sampler(sampler).needs_scene else [])
            if point != "mean" and get_sampler(point).needs_scene:
                fixes.append("make a copy whose K=1 forecast is the mean (ssagcn set-sampler --set eval.point=mean)")
            instead = " and ".join(fixes)
        raise ValueError(f"{what} reads the scene: pass the scene (--scene FOLDER with {scene_files(model)}, or the "
                         f"name of a shipped scene; in Python scene=ssagcn.Scene.from_folder(FOLDER) or "
                         f"ssagcn.read_scene(NAME, cfg)), or {instead}")
    n, P = obs.shape[0], model.cfg.pred_len
    if n == 0:  # the dtypes of a forecast of some: positions float64, the spread as the model gives it
        return (np.zeros((0, P, 2)), np.zeros((0, P, 2), np.float32), np.zeros((0, P), np.float32),
                np.zeros((0, samples, P, 2)), np.zeros((0, P, 2)))
    dense = not uses_sparse(model.graph_cfg, n)
    check_memory(forecast_bytes(model.cfg.obs_len, P, n, samples, dense=dense),
                 f"forecasting {n} pedestrian(s) with {samples} sample(s) each ({'dense' if dense else 'sparse'} graph)",
                 "forecast fewer pedestrians at once or draw fewer samples (--samples)")
    obs = np.asarray(obs, dtype=np.float64)
    # compute in a frame centred on the agents' last positions, in float64 before any float32
    # tensor exists, so that large absolute coordinates (e.g. UTM) lose no precision; the model is
    # translation invariant, and a scene is read through its homography moved by the same centre
    centre = obs[:, -1].mean(axis=0)
    extent = float(np.abs(obs - centre).max())
    if extent > MAX_EXTENT:
        raise ValueError(f"the pedestrians of one forecast lie up to {extent:.3g} units apart from their centre; more "
                         f"than {MAX_EXTENT:g} cannot be computed exactly in float32: forecast far-apart groups separately")
    x = torch.from_numpy(np.ascontiguousarray((obs - centre).transpose(1, 0, 2), dtype=np.float32))[None]
    mask = torch.ones(1, n, dtype=torch.bool)
    inputs = None if scene is None else scene.recentred(centre).inputs(np.zeros(1, np.int64), x, mask)
    g = model(x, mask, None, inputs if model.cfg.scene_dim else None)
    mean = model.to_positions(x, g.mu)
    sigma, rho = position_spread(model.cfg.target, g)
    best, draws = forecast_positions(model, x, g, mean, samples, sampler, point, gen, inputs, mask)
    if draws is not None:
        draws_np = draws[:, 0].permute(2, 0, 1, 3).numpy().astype(np.float64) + centre
    else:
        draws_np = np.zeros((n, 0, P, 2), np.float64)
    mean_np = mean[0].permute(1, 0, 2).numpy().astype(np.float64) + centre
    point_np = mean_np if point == "mean" else best[0].permute(1, 0, 2).numpy().astype(np.float64) + centre
    out = mean_np, sigma[0].permute(1, 0, 2).numpy(), rho[0].T.numpy(), draws_np, point_np
    if not all(np.isfinite(a).all() for a in out):  # never hand on (or write) NaN/inf
        raise ValueError(f"the model's forecast of these {n} pedestrian(s) is not finite (NaN or inf); the positions "
                         "are probably far outside what it was trained on")
    return out


@dataclass
class Forecast:
    """Forecast for the pedestrians ``ped_ids`` (sorted) at frame ``last_frame``.

    ``mean``/``sigma`` (n, 12, 2) and ``rho`` (n, 12) describe each future position's Gaussian,
    ``samples`` (n, K, 12, 2) are K draws (K may be 0), ``observed`` (n, 8, 2) the positions used.
    Future step s (1..12) is at frame ``last_frame + s * frame_step`` (``frame_step`` is the frame
    increment of one model step, after any resampling). ``skipped`` maps pedestrians seen in the
    observation window but not forecast, by their ids as given (as :attr:`ids`), to the reason;
    ``notes`` says what was done to the input.
    """

    ped_ids: np.ndarray
    last_frame: float
    frame_step: float
    mean: np.ndarray
    sigma: np.ndarray
    rho: np.ndarray
    samples: np.ndarray
    observed: np.ndarray
    skipped: dict[int | float | str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    sampler: str = ""
    seed: int = 0
    #: the original string ids when the input's ids were strings (``ped_ids`` index into it)
    labels: np.ndarray | None = None
    #: the model's K=1 forecast (n, 12, 2) where it is not ``mean`` (``eval.point``, e.g. "goal":
    #: the path toward the goal heatmap's goal); None: the K=1 forecast is ``mean``
    point: np.ndarray | None = None
    point_kind: str = "mean"
    #: which goal of the heatmap the K=1 forecast goes toward (``goal.point``) when ``point_kind`` is "goal"
    goal_point: str = ""
    #: what made it: the model (zoo name or file), its units and time step (seconds)
    model: str = ""
    units: str = "m"
    time_step: float = 0.4
    #: SHA-256 of the file forecast, where the forecast was made from one (``predict --out-dir``
    #: records it, so that a resumed run redoes an input that changed)
    input_sha256: str = ""
    #: the file forecast, where the forecast was made from one: :meth:`to_csv` / :meth:`to_json`
    #: never write over it
    input_path: str = ""

    def provenance(self) -> dict[str, Any]:
        """What every output file records: package version, model, units, time step, sampler, seed (None
        without samples), the
        K=1 forecast (and for "goal" which goal of the heatmap), and the input's SHA-256 where known."""
        drawn = self.samples.shape[1] > 0  # without samples, no sampler or seed made anything
        return {"ssagcn_version": version(), "model": self.model, "units": self.units, "time_step": self.time_step,
                "sampler": self.sampler if drawn else None, "seed": self.seed if drawn else None, "point": self.point_kind,
                **({"goal_point": self.goal_point} if self.point_kind == "goal" else {}),
                **({"input_sha256": self.input_sha256} if self.input_sha256 else {})}

    def ped_label(self, ped: float) -> int | float | str:
        """How outputs name pedestrian ``ped``: its string id as given, or the number."""
        return ped_label(ped, self.labels)

    @property
    def ids(self) -> list[int | float | str]:
        """Each pedestrian's id as the input gave it and the output files write it (``ped_ids`` holds
        numbers: the ids themselves, or indices into ``labels`` for string ids)."""
        return [self.ped_label(p) for p in self.ped_ids]

    @property
    def frames(self) -> np.ndarray:
        """Frame number of each future step (12,), on the decimals of the last frame and the step
        (3.2, not the 3.2000000000000006 of 0.8 + 6 * 0.4)."""
        frames = self.last_frame + self.frame_step * np.arange(1, self.mean.shape[1] + 1)
        tol = frame_tolerance(np.array([self.last_frame, self.frame_step]))
        places = [decimals(self.last_frame, tol), decimals(self.frame_step, tol)]
        return frames if None in places else np.round(frames, max(places))

    def rows(self) -> list[dict[str, Any]]:
        """One dict per (pedestrian, step): ped, step, frame, mean_x, mean_y, sigma_x, sigma_y, rho, samples
        (K x 2), and point_x, point_y where the K=1 forecast is not the mean (:attr:`point`)."""
        return list(self.iter_rows())

    def iter_rows(self) -> Iterator[dict[str, Any]]:
        """The rows of :meth:`rows` one at a time (what the writers use: a file of a large crowd with
        many samples is written without holding all its rows as Python objects)."""
        for i, ped in enumerate(self.ped_ids):
            for s, frame in enumerate(self.frames):
                yield {
                    "ped": self.ped_label(ped), "step": s + 1, "frame": as_number(frame),
                    "mean_x": float(self.mean[i, s, 0]), "mean_y": float(self.mean[i, s, 1]),
                    "sigma_x": float(self.sigma[i, s, 0]), "sigma_y": float(self.sigma[i, s, 1]),
                    "rho": float(self.rho[i, s]), "samples": self.samples[i, :, s].tolist(),
                    **({} if self.point is None else {"point_x": float(self.point[i, s, 0]),
                                                      "point_y": float(self.point[i, s, 1])}),
                }

    def to_csv(self, path: str | Path) -> Path:
        """One row per (pedestrian, step): ``ped,step,frame,mean_x,mean_y,sigma_x,sigma_y,rho`` then
        ``point_x,point_y`` where the K=1 forecast is not the mean (:attr:`point`), then
        ``sample_0_x,sample_0_y, ..., sample_{K-1}_y`` (K columns pairs, none when K = 0); integer
        ids and frames are written as integers.
        The first line is a ``#`` comment with :meth:`provenance`, the last frame, the frame step, K,
        the notes and the skipped pedestrians with their reasons (``pandas.read_csv(path, comment="#")`` or ``skiprows=1``); ids that start
        with ``#`` are quoted, so that such readers keep their rows."""
        path = self._output_path(path, ".json", "to_json")
        k = self.samples.shape[1]
        header = ["ped", "step", "frame", "mean_x", "mean_y", "sigma_x", "sigma_y", "rho"]
        extra = [] if self.point is None else ["point_x", "point_y"]
        header += extra + [f"sample_{j}_{c}" for j in range(k) for c in ("x", "y")]
        with atomic_open(path, "w", newline="", encoding="utf-8") as fh:
            fh.write("# " + json.dumps(self._head(), allow_nan=False) + "\n")
            w = csv.writer(fh)
            # an id that starts with "#" is quoted, so that readers skipping "#" comment lines keep its rows
            quoted = csv.writer(fh, quoting=csv.QUOTE_NONNUMERIC)
            w.writerow(header)
            for r in self.iter_rows():
                flat = [v for xy in r["samples"] for v in xy]
                comment_like = isinstance(r["ped"], str) and r["ped"].startswith("#")
                (quoted if comment_like else w).writerow([r["ped"], r["step"], r["frame"]]
                                                          + [r[c] for c in header[3:8] + extra] + flat)
        return path

    def to_json(self, path: str | Path) -> Path:
        """``{provenance..., "last_frame", "frame_step", "num_samples", "notes", "skipped": [{"ped",
        "reason"}], "predictions": [row, ...], "observed": [{"ped", "xy": 8 x 2}]}`` with rows as in
        :meth:`rows` (``samples`` a K x 2 list); strict JSON (no NaN)."""
        path = self._output_path(path, ".csv", "to_csv")
        head = self._head()
        dump = lambda v: json.dumps(v, allow_nan=False)  # noqa: E731
        with atomic_open(path, "w", encoding="utf-8") as fh:  # a row at a time: a crowd's file is not held whole
            fh.write("{\n" + "".join(f" {dump(k)}: {dump(v)},\n" for k, v in head.items()) + ' "predictions": [')
            for n, row in enumerate(self.iter_rows()):
                fh.write(("," if n else "") + "\n  " + dump(row))
            fh.write('\n ],\n "observed": [')
            for i, p in enumerate(self.ped_ids):
                fh.write(("," if i else "") + "\n  " + dump({"ped": self.ped_label(p), "xy": self.observed[i].tolist()}))
            fh.write("\n ]\n}\n")
        return path

    def _head(self) -> dict[str, Any]:
        """What a forecast file says before its rows (the CSV's ``#`` line, the JSON's first keys):
        :meth:`provenance`, the last frame, the frame step, K, the notes and the skipped pedestrians."""
        return {**self.provenance(), "last_frame": as_number(self.last_frame), "frame_step": as_number(self.frame_step),
                "num_samples": int(self.samples.shape[1]), "notes": self.notes,
                "skipped": [{"ped": p, "reason": r} for p, r in sorted(self.skipped.items())]}

    def _output_path(self, path: str | Path, other: str, use: str) -> Path:
        """``path`` as an output of this forecast; ValueError where it is the recording forecast or
        ends in the ``other`` format's suffix (for which ``use`` writes)."""
        path = Path(path)
        if self.input_path and Path(self.input_path).is_file() and path.resolve() == Path(self.input_path).resolve():
            raise ValueError(f"{path} is the recording forecast: the forecast would replace it; give another path")
        if path.suffix.lower() == other:
            raise ValueError(f"{path}: a {other} file; write it with Forecast.{use}")
        return path

    def require_pedestrians(self, source: str) -> "Forecast":
        """Self, or ValueError when no pedestrian was forecast (an output file would hold a header
        only): what a command line writes for ``source`` must forecast someone. The message gives
        the first reasons."""
        if len(self.ped_ids):
            return self
        first = sorted(self.skipped.items(), key=lambda kv: (not kv[1].startswith(GAP_REASON), kv[0]))  # fillable first
        why = "; ".join(f"ped {p}: {r}" for p, r in first[:3])
        more = f" (and {len(self.skipped) - 3} more)" if len(self.skipped) > 3 else ""
        notes = "".join(f"{n}; " for n in self.notes)  # first: a note may say why (frames off the grid, units)
        at = f"at the last frame ({self.last_frame:.12g}, steps of {self.frame_step:.12g})"
        reasons = self.skipped.values()
        if any(r.endswith(UNITS_REASON) for r in reasons):  # the note on units first: the steps are not the cause
            raise ValueError(f"{source}: no pedestrian can be forecast {at}: {notes}{why}{more}; nothing was written "
                             "(convert the tracks to metres: see the note on units)")
        if reasons and all(r.startswith(JUMP_REASON) for r in reasons):  # every track has its steps: they jump
            raise ValueError(f"{source}: no pedestrian can be forecast {at}: {notes}{why}{more}; nothing was written")
        fillable = any(r.startswith(GAP_REASON) and r.endswith("missing)") for r in reasons)  # not tried with fill_gaps
        fill = f"fill gaps of up to {MAX_FILL} steps with --fill-gaps; " if fillable else ""
        raise ValueError(f"{source}: no pedestrian has the 8 consecutive steps that end {at}: {notes}"
                         f"{why or 'none observed'}{more}; nothing was written ({fill}check the frame step, "
                         "--frame-step, and that every track reaches the last frame)")

    def summary(self) -> str:
        """A few lines: how many forecast, which skipped and why, and the notes."""
        lines = [f"forecast {len(self.ped_ids)} pedestrian(s) at frame {self.last_frame:.12g} "
                 f"({self.mean.shape[1]} steps of {self.frame_step:.12g} frame(s), {self.samples.shape[1]} samples)"]
        if self.skipped:
            lines.append(f"skipped {len(self.skipped)}:")
            lines += [f"  ped {p}: {r}" for p, r in sorted(self.skipped.items())]
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)


def _gap_lengths(missing: np.ndarray) -> np.ndarray:
    """Length of each run of True in a 1-D bool array."""
    edges = np.diff(np.concatenate([[0], missing.astype(np.int8), [0]]))
    return np.nonzero(edges == -1)[0] - np.nonzero(edges == 1)[0]


def _triage(
    peds: np.ndarray, present: np.ndarray, pos: np.ndarray, earlier: np.ndarray, fill_gaps: bool,
    label: Callable[[float], Any] = float,
) -> tuple[np.ndarray, dict[float, str], list[str]]:
    """Which pedestrians of the window (``present`` (n, T)) to forecast, why the others are
    skipped, and notes; with ``fill_gaps`` short interior gaps of ``pos`` are interpolated in place."""
    T = present.shape[1]
    keep = present.all(axis=1)
    skipped: dict[float, str] = {}
    notes: list[str] = []
    for i in np.nonzero(~keep)[0]:
        ped, miss = float(peds[i]), ~present[i]
        if miss[-1]:
            ago = T - 1 - int(np.nonzero(present[i])[0][-1])
            skipped[ped] = f"not observed at the last frame (last seen {ago} step{'s' * (ago != 1)} earlier)"
        elif miss[0] and not earlier[i]:
            skipped[ped] = f"only {int(present[i].sum())} of {T} observed steps"
        elif fill_gaps and not miss[0] and _gap_lengths(miss).max() <= MAX_FILL:
            seen = np.nonzero(present[i])[0]
            for d in range(2):
                pos[i, miss, d] = np.interp(np.nonzero(miss)[0], seen, pos[i, seen, d])
            keep[i] = True
            notes.append(f"ped {label(ped)}: interpolated {int(miss.sum())} missing step(s)")
        else:
            why = f"{GAP_REASON} {T} steps ({int(miss.sum())} missing"
            if fill_gaps:
                why += ", not interior" if miss[0] else f", longest {_gap_lengths(miss).max()} > {MAX_FILL}"
            skipped[ped] = why + ")"
    return keep, skipped, notes


class Predictor:
    """A trained :class:`SSAGCN` with its config, forecasting from raw ``frame ped x y`` tracks."""

    def __init__(self, model: SSAGCN, cfg: Config, meta: dict[str, Any] | None = None, name: str = ""):
        self.model = model.eval()
        self.cfg = cfg
        self.meta = meta or {}
        #: how outputs name the model: its zoo name or file
        self.name = name

    @classmethod
    def from_checkpoint(cls, path: str | Path) -> "Predictor":
        """Load a model file written by ``ssagcn train`` (or a Lightning checkpoint)."""
        return cls(*load_model(path), name=str(path) if str(path) in list_models() else display_path(resolve(path)))

    @classmethod
    def from_pretrained(cls, name: str) -> "Predictor":
        """A shipped model by its zoo name (:func:`ssagcn.zoo.list_models`; ``eth_ucy`` for a new
        scene in metres)."""
        get_entry(name)  # an unknown name is an error here, not a path
        return cls.from_checkpoint(name)

    def predict(
        self,
        tracks: TrackSource | Tracks,
        samples: int = 20,
        sampler: str | None = None,
        seed: int | None = None,
        frame_step: float | None = None,
        fps: float | None = None,
        fill_gaps: bool = False,
        scene: Scene | None = None,
        units: str | None = None,
        allow_mismatch: bool = False,
    ) -> Forecast:
        """Forecast every pedestrian observed at each of the 8 most recent frame steps.

        ``samples`` K draws per pedestrian (0: none); ``sampler`` defaults to the model's configured
        one; ``seed`` fixes the samples (default 0; with ``samples=0`` it is an error, as a sampler
        is: neither applies). ``frame_step`` and ``fps`` are explained in the module
        docstring. Pedestrians seen in that window but not forecast go to ``Forecast.skipped``: not
        at the last frame, fewer than 8 steps since they appeared, or a gap. ``fill_gaps=True``
        linearly interpolates interior gaps (observed before and after, inside the window) of at
        most 2 steps. ``scene`` (walkable mask and homography of the tracks' camera) is what the
        ``goal`` sampler reads. ``units`` ("m" or "px"), if given, must be the model's
        (:func:`ssagcn.config.check_compatible`) unless ``allow_mismatch``. Raises DataFormatError
        for malformed tracks, ValueError (ConfigError) for a time step or units the model cannot use.
        """
        samples = whole_number(samples, "samples", 0)
        if seed is not None and samples == 0:
            raise ConfigError(f"seed={seed!r} fixes the samples, and samples=0 asks for none: drop the seed (--seed), "
                              "or give samples > 0 (--samples)")
        seed = check_seed(0 if seed is None else seed)
        if frame_step is not None:
            frame_step = positive_number(frame_step, "frame_step")
        if fps is not None:
            fps = positive_number(fps, "fps")
        if not isinstance(fill_gaps, (bool, np.bool_)):
            raise ConfigError(f"fill_gaps must be True or False, got {fill_gaps!r}")
        if sampler is not None and (not isinstance(sampler, str) or not sampler):
            raise ConfigError(f"sampler must be a sampler name (or None for the model's own), got {sampler!r}")
        if scene is not None and not isinstance(scene, Scene):
            raise TypeError(f"scene must be a ssagcn.data.scenes.Scene, got {type(scene).__name__}: read a folder with "
                            "ssagcn.Scene.from_folder(FOLDER), or a shipped scene with ssagcn.read_scene(NAME, cfg)")
        if sampler is not None and samples == 0:
            raise ConfigError(f"sampler {sampler!r} draws samples, and samples=0 asks for none: give samples > 0 "
                              "(--samples), or drop the sampler (--sampler)")
        source = tracks.source if isinstance(tracks, Tracks) else display_path(tracks) if isinstance(tracks, (str, Path)) \
            else "the tracks"
        check_compatible(self.cfg.data, units, None, f"--units / units= for {source}", "--allow-mismatch / allow_mismatch=True",
                         allow_mismatch)
        table = tracks if isinstance(tracks, Tracks) else read_tracks(tracks)
        data = table.data
        frames = np.unique(data[:, 0])
        T = self.model.cfg.obs_len

        def too_few() -> ValueError:  # whatever the frame step: no track can have its 8 steps
            seen = f"{frames[0]:.12g}" + (f" to {frames[-1]:.12g}" if len(frames) > 1 else "")
            return ValueError(f"{table.source}: only {len(frames)} frame{'s' * (len(frames) > 1)} ({seen}): a forecast "
                              f"needs each pedestrian's {T} most recent steps, so {T} frames at least")

        if len(frames) == 1:
            raise too_few()
        try:
            step = infer_frame_step(frames) if frame_step is None else float(frame_step)
        except ValueError as err:
            raise ValueError(f"{table.source}: {err}") from None
        if not 0 < step < math.inf:
            raise ValueError(f"frame_step must be > 0, got {frame_step}")
        r, note = model_step_frames(step, fps, self.cfg.data.time_step)
        if len(frames) < T and (frames[-1] - frames[0]) / (r * step) < T - 1.5:  # 7 frames and a gap may still fill
            raise too_few()
        notes = [note] if note else []
        timed = table.frame_name in TIME_ALIASES or not float(step).is_integer()  # a name, or a fraction, of seconds
        if fps is None and timed and abs(step - self.cfg.data.time_step) > 1e-6 * step:
            why = (f"the frame column is named {table.frame_name!r}" if table.frame_name in TIME_ALIASES else
                   "the frames step by a fraction")
            notes.append(f"{why}, and its step of {step:.6g} is taken as one model step of {self.cfg.data.time_step:g} "
                         "s: if it counts seconds, give --fps 1 (fps=1); milliseconds, --fps 1000")
        mstep = r * step
        last = float(data[:, 0].max())
        k = (last - data[:, 0]) / mstep  # model steps before the last frame
        k_int = np.rint(k)
        off = np.abs(k - k_int)
        exact = 1e-6 + frame_tolerance(data[:, 0]) / mstep
        # a given (nominal) frame step reads frames within STEP_TOLERANCE of a frame step on its grid
        tolerance = STEP_TOLERANCE / r if frame_step is not None else exact
        on_grid = (off <= tolerance) & (k_int < T)
        recent = k < T - 0.5
        off_frames = np.abs(k * r - np.rint(k * r))  # off the grid of frame steps (subsampled frames are on it)
        if stray := int((recent & (off_frames > tolerance * r)).sum()):
            fix = (f"more than {STEP_TOLERANCE:g} of a step off: resample them" if frame_step is not None else
                   "for a jittery clock give the nominal frame step (--frame-step, frame_step=) to read them on its grid")
            own = infer_frame_step(frames) if frame_step is not None else step  # frames: 8 or more, checked above
            if round(step / own) >= 2 and abs(step / own - round(step / own)) < 0.01:  # a multiple of the data's own
                fix = (f"the frames step by {own:.6g}, and the frame step given is {round(step / own)} times that: give "
                       f"--frame-step {own:.6g} (frame_step=), or resample them")
            notes.append(f"{stray} of the {int(recent.sum())} observations of the last {T} steps lie off the grid of "
                         f"frame steps of {step:.6g} counted back from the last frame (up to "
                         f"{off_frames[recent].max():.2g} of a step) and are not used; {fix}")
        order = np.argsort(-off[on_grid], kind="stable")  # nearest the grid written last: it wins a shared step
        win = data[on_grid][order]
        t_idx = (T - 1 - k_int[on_grid][order]).astype(np.int64)
        peds, p_idx = np.unique(win[:, 1], return_inverse=True)
        present = np.zeros((len(peds), T), bool)
        pos = np.zeros((len(peds), T, 2), np.float64)
        present[p_idx, t_idx] = True
        pos[p_idx, t_idx] = win[:, 2:4]
        window_start = last - (T - 1) * mstep
        earlier = np.isin(peds, data[data[:, 0] < window_start - 1e-6 * mstep, 1])
        keep, skipped, fill_notes = _triage(peds, present, pos, earlier, fill_gaps, table.label)
        notes += fill_notes
        kept = np.flatnonzero(keep)
        # before the jumps: pixels jump too
        units_note = speed_note(pos[kept], self.cfg.data, self.cfg.model.input_scale) if units is None else ""
        notes += [units_note] if units_note else []
        if fps is None and not units_note and table.frame_name not in TIME_ALIASES:  # units explain a crawl first
            notes += [n for n in [frame_rate_note(pos[kept], self.cfg.data, step)] if n]
        # a history that jumps is most likely two people's (or, with the note, not in metres): not forecast from
        change, limit = step_changes(pos[kept]), jump_limit(self.cfg.data.time_step, self.cfg.model.input_scale)
        for i in np.flatnonzero(change > limit):
            skipped[float(peds[kept[i]])] = jump_reason(change[i], limit, self.cfg.data.units, self.cfg.data.time_step,
                                                        bool(units_note))
            keep[kept[i]] = False
        use = sampler or self.cfg.eval.sampler
        gen = torch.Generator().manual_seed(seed)
        obs = pos[keep]
        if len(obs) >= LARGE_SCENE:
            log.info("forecasting %d pedestrians, %d samples each (%s)", len(obs), samples, use)
        point = self.cfg.eval.point
        bank = reading_scene_bank(self.model, scene, use, samples, point)
        noted = dataset_class(self.cfg.data.dataset).note_walkable  # not on SDD's coarse masks
        if note := check_scene_fit(bank, obs, self.cfg.model.input_scale, noted):
            notes.append(note)
        mean, sigma, rho, draws, best = forecast_scene(self.model, obs, samples, use, gen, bank, point)
        return Forecast(
            ped_ids=peds[keep], last_frame=last, frame_step=mstep, mean=mean, sigma=sigma, rho=rho,
            samples=draws, observed=obs, skipped={ped_label(p, table.labels): r for p, r in skipped.items()},
            notes=notes, sampler=use, seed=seed, labels=table.labels,
            input_path=str(tracks) if isinstance(tracks, (str, Path)) else "",
            model=self.name, units=self.cfg.data.units, time_step=self.cfg.data.time_step,
            point=None if point == "mean" else best, point_kind=point,
            goal_point=self.cfg.goal.point if point == "goal" else "",
        )
