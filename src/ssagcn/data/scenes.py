"""Scenes and the sequential scene attention (paper Sec. III-D, Eq. 7-9).

A :class:`Scene` is what a user supplies for one recording: an image and/or a walkable mask, and the
homography ``H`` mapping image pixels ``[u, v, 1]`` (u = column, v = row, integer coordinates at pixel
centres) to world ``[x, y, w]``. Data already in pixels uses the identity. The shipped ETH/UCY scenes
live in ``datasets/eth_ucy_scenes/<source file>/``; :func:`scene_for_file` maps a trajectory file to
its folder (its name without ``_train`` / ``_val``).

:class:`SceneBank` holds, for the files of a window set, what the scene branch reads: the encoder input
(trainable ``mask_cnn``) or the cached feature map V_ph (frozen pretrained encoders, Eq. 7: computed
once per scene image and stored on disk), and the world -> feature-grid projection of each scene.
:func:`ssagcn.data.batches.collate` turns it into a batch's :class:`SceneInputs`.

:class:`SceneAttention` is SceneAtt(V_ph, X_i^t) of Eq. 8. For every agent and observed step it lays
a ``scene_grid x scene_grid`` grid of points around the agent, ``+-scene_radius`` world units, in the
agent's heading frame (forward, left) at that step; projects the points exactly through inv(H) into
the image (so it knows where the agent stands, unlike the released code); reads the projected feature
map there (bilinear); and takes ``scene_heads`` soft attentions over the points, with logits from the
feature, a learned term per point (its position relative to the agent) and one per point scaled by
the agent's speed. Each head returns its attended value and attended offset; with the feature at the
agent's own position a linear map gives C_i^t (``scene_dim``, the paper's 8). phi of Eq. 9 then
embeds [displacement, C_i^t] into the node feature (:class:`ssagcn.models.ssagcn.SSAGCN`), and the graph
convolution shares it with the neighbours (Eq. 10).

Rotation augmentation: ``SSAGCNModule.training_step`` rotates the world coordinates of each training
scene, but the image does not rotate. :class:`SceneInputs` therefore carries its own copy of the
observed positions, taken in :func:`ssagcn.data.batches.collate` before any rotation, and the attention reads
only those: motion features see rotated displacements, the scene lookup the true place in the image.
Because the glimpse is laid out in the agent's heading frame, C_i^t describes the scene relative to
the agent's motion, which is what a rotated motion frame can use.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence, TypeVar

import numpy as np
import torch
import torch.nn.functional as F
from PIL import Image, UnidentifiedImageError
from torch import nn

from ssagcn.config import DEFAULT_SCENE_ROOT, Config, GoalConfig, ModelConfig
from ssagcn.data.windows import WindowSet, default_cache_dir, save_cache_file
from ssagcn.io.checksums import sha256_file, verify_checksums
from ssagcn.models.encoders import ENCODERS, IMAGENET_MEAN, IMAGENET_STD, EncoderError
from ssagcn.sampling import learned_samplers
from ssagcn.models.scene_attention import SceneInputs

IMAGE_NAMES = ("reference.png", "reference.jpg")
MASK_NAME = "walkable.png"
CLASSES_NAME = "classes.png"
HOMOGRAPHY_NAME = "H.txt"
#: a homography whose condition number exceeds this is treated as singular
MAX_CONDITION = 1e12
FEATURE_CACHE_VERSION = 1

Array = TypeVar("Array", np.ndarray, torch.Tensor)


class SceneError(ValueError):
    """A scene's files are missing, unreadable or inconsistent; the message names the file."""


# ----------------------------------------------------------------------------- homography


def apply_homography(M: Array, points: Array) -> Array:
    """``points`` (..., 2) -> (..., 2) through the 3x3 projective map ``M`` (numpy or torch)."""
    x, y = points[..., 0], points[..., 1]
    w = M[2, 0] * x + M[2, 1] * y + M[2, 2]
    u = (M[0, 0] * x + M[0, 1] * y + M[0, 2]) / w
    v = (M[1, 0] * x + M[1, 1] * y + M[1, 2]) / w
    return np.stack([u, v], -1) if isinstance(points, np.ndarray) else torch.stack([u, v], -1)


def _inverse(H: Array) -> Array:
    return np.linalg.inv(H) if isinstance(H, np.ndarray) else torch.linalg.inv(H.double()).to(H.dtype)


def _like(M: np.ndarray, points: Array) -> Array:
    return M if isinstance(points, np.ndarray) else torch.as_tensor(M, dtype=points.dtype, device=points.device)


def pixel_to_world(H: Array, uv: Array) -> Array:
    """Image pixels ``[u, v]`` (..., 2) -> world ``[x, y]`` with the pixel -> world homography ``H``."""
    return apply_homography(H, uv)


def world_to_pixel(H: Array, xy: Array) -> Array:
    """World ``[x, y]`` (..., 2) -> image pixels ``[u, v]`` through inv(H)."""
    return apply_homography(_inverse(H), xy)


def check_homography(H: np.ndarray, where: str = "homography") -> np.ndarray:
    """``H`` as a float64 3x3 array; :class:`SceneError` if it is not 3x3, not finite or singular."""
    H = np.asarray(H, dtype=np.float64)
    if H.shape != (3, 3):
        raise SceneError(f"{where}: a homography is 3x3, got shape {H.shape}")
    if not np.isfinite(H).all():
        raise SceneError(f"{where}: homography has NaN or infinite entries")
    # conditioned with the world frame moved to the image origin's world point: a homography into UTM
    # coordinates (a translation of 1e6-1e7) is as regular as the same camera's in a local frame
    origin = H[:, 2]
    shift = np.eye(3)
    if abs(origin[2]) > 1e-12 * np.abs(H).max():
        shift[:2, 2] = -origin[:2] / origin[2]
    cond = np.linalg.cond(shift @ H)
    if not cond < MAX_CONDITION:
        raise SceneError(f"{where}: homography is singular (condition number {cond:.3g}); "
                         "it must map pixels to world one-to-one")
    return H


# ----------------------------------------------------------------------------- scenes


@dataclass(frozen=True, eq=False)
class Scene:
    """One camera view: ``image`` (h, w, 3) uint8 RGB and/or ``mask`` (h, w) bool (True = walkable),
    and ``homography`` (3, 3) pixel -> world; optionally ``classes`` (h, w) integer semantic labels
    (e.g. the SDD mask classes), which a goal sampler with ``goal.classes`` reads beside the mask."""

    homography: np.ndarray
    image: np.ndarray | None = None
    mask: np.ndarray | None = None
    name: str = ""
    classes: np.ndarray | None = None

    def __repr__(self) -> str:  # the arrays are summarised, not printed
        parts = [f"name={self.name!r}", "size={}x{}".format(*self.size)]
        parts += [what for what, a in (("image", self.image), ("mask", self.mask), ("classes", self.classes)) if a is not None]
        return f"Scene({', '.join(parts)})"

    def __post_init__(self) -> None:
        object.__setattr__(self, "homography", check_homography(self.homography, self.name or "scene"))
        if self.image is None and self.mask is None:
            raise SceneError(f"{self.name or 'scene'}: needs an image or a walkable mask (or both)")
        if self.image is not None and self.mask is not None and self.image.shape[:2] != self.mask.shape:
            raise SceneError(f"{self.name or 'scene'}: image is {self.image.shape[1]}x{self.image.shape[0]} "
                             f"but mask is {self.mask.shape[1]}x{self.mask.shape[0]} pixels; they must match")
        if self.classes is not None:
            w, h = self.size
            if self.classes.ndim != 2 or self.classes.shape != (h, w):
                raise SceneError(f"{self.name or 'scene'}: the class map has shape {self.classes.shape} but the "
                                 f"scene is {w}x{h} pixels; they must match")
            if not np.issubdtype(self.classes.dtype, np.integer):
                raise SceneError(f"{self.name or 'scene'}: the class map holds {self.classes.dtype} values; "
                                 "it must hold integer class labels")

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        h, w = (self.image if self.image is not None else self.mask).shape[:2]
        return w, h

    def world_to_pixel(self, xy: Array) -> Array:
        """World (..., 2) -> pixels (..., 2), numpy or torch (inv(H) taken in float64)."""
        return apply_homography(_like(np.linalg.inv(self.homography), xy), xy)

    def pixel_to_world(self, uv: Array) -> Array:
        """Pixels (..., 2) -> world (..., 2), numpy or torch."""
        return apply_homography(_like(self.homography, uv), uv)

    def content_key(self) -> str:
        """SHA-256 of the homography, image, mask and class map."""
        h = hashlib.sha256(self.homography.tobytes())
        for a in (self.image, self.mask):
            h.update(b"-" if a is None else np.ascontiguousarray(a).tobytes() + str(a.shape).encode())
        if self.classes is not None:  # (scenes without one keep the keys of the feature cache)
            h.update(b"classes" + np.ascontiguousarray(self.classes).tobytes())
        return h.hexdigest()

    def world_to_grid(self) -> np.ndarray:
        """3x3 map from world ``[x, y, 1]`` to homogeneous normalised image coordinates in [-1, 1]
        (``grid_sample`` with ``align_corners=False``: pixel centre u -> (2u + 1) / width - 1)."""
        w, h = self.size
        norm = np.array([[2.0 / w, 0.0, 1.0 / w - 1.0], [0.0, 2.0 / h, 1.0 / h - 1.0], [0.0, 0.0, 1.0]])
        return norm @ np.linalg.inv(self.homography)

    @classmethod
    def from_files(
        cls,
        homography: str | Path | np.ndarray,
        image: str | Path | None = None,
        mask: str | Path | None = None,
        name: str = "",
        classes: str | Path | None = None,
    ) -> "Scene":
        """Load a scene: ``homography`` is a text file of 3 rows of 3 numbers (or the array itself;
        ``np.eye(3)`` for data in pixels), ``image`` any RGB picture, ``mask`` a single-channel picture
        with values {0, 1} or {0, 255} (0 = obstacle), ``classes`` a single-channel picture of
        integer semantic labels (:func:`read_class_map`)."""
        if isinstance(homography, (str, Path)):
            H = read_homography(homography)
            name = name or Path(homography).parent.name
        else:
            H = np.asarray(homography, dtype=np.float64)
        return cls(H, None if image is None else read_image(image), None if mask is None else read_mask(mask), name,
                   None if classes is None else read_class_map(classes))

    @classmethod
    def from_folder(cls, folder: str | Path) -> "Scene":
        """``folder/{reference.png, walkable.png, H.txt}`` and an optional ``classes.png``; the image or
        the mask may be absent."""
        folder = Path(folder)
        if folder.is_file():
            raise SceneError(f"{folder} is a file; a scene is the folder that holds {MASK_NAME} and/or "
                             f"{IMAGE_NAMES[0]} with {HOMOGRAPHY_NAME}")
        if not folder.is_dir():
            raise SceneError(f"scene folder not found: {folder}")
        H = folder / HOMOGRAPHY_NAME
        if not H.is_file():
            raise SceneError(f"{folder}: missing {HOMOGRAPHY_NAME} (3x3 pixel -> world homography; "
                             "write the identity for data in pixels)")
        image = next((folder / n for n in IMAGE_NAMES if (folder / n).is_file()), None)
        mask = folder / MASK_NAME if (folder / MASK_NAME).is_file() else None
        if image is None and mask is None:
            raise SceneError(f"{folder}: needs {IMAGE_NAMES[0]} or {MASK_NAME} (or both)")
        classes = folder / CLASSES_NAME if (folder / CLASSES_NAME).is_file() else None
        return cls.from_files(H, image, mask, folder.name, classes)


def read_homography(path: str | Path) -> np.ndarray:
    """A 3x3 pixel -> world homography from a text file, checked by :func:`check_homography`."""
    path = Path(path)
    if not path.is_file():
        raise SceneError(f"homography file not found: {path}")
    try:
        H = np.loadtxt(path, dtype=np.float64, ndmin=2)
    except ValueError as err:
        raise SceneError(f"{path}: not a 3x3 table of numbers ({err})") from None
    return check_homography(H, str(path))


def open_picture(path: str | Path) -> Image.Image:
    path = Path(path)
    if not path.is_file():
        raise SceneError(f"scene file not found: {path}")
    try:
        return Image.open(path)
    except (UnidentifiedImageError, OSError) as err:
        raise SceneError(f"{path}: not a readable image ({err})") from None


def read_image(path: str | Path) -> np.ndarray:
    """(h, w, 3) uint8 RGB."""
    with open_picture(path) as im:
        return np.asarray(im.convert("RGB"), dtype=np.uint8).copy()


def read_mask(path: str | Path) -> np.ndarray:
    """(h, w) bool, True = walkable, from values {0, 1} or {0, 255} (grey, grey + alpha, grey RGB(A), or
    a palette of such colours)."""
    with open_picture(path) as im:
        # a palette picture's pixels are indices into its colours (index 0 may be white): read the colours
        a = np.asarray(im.convert("RGBA") if im.mode in ("P", "PA") else im)
    if a.ndim == 3:  # grey + alpha, RGB or RGBA: the grey (colour) channels; alpha is not read
        if a.shape[-1] >= 3 and not (a[..., :3] == a[..., :1]).all():
            raise SceneError(f"{path}: a walkable mask has one channel (grey values), got colours")
        a = a[..., 0]
    values = set(np.unique(a).tolist())
    if not (values <= {0, 1} or values <= {0, 255}):
        raise SceneError(f"{path}: walkable mask is not binary (values {sorted(values)[:6]}; "
                         "expected 0 = obstacle and 1 or 255 = walkable)")
    if not a.any():
        raise SceneError(f"{path}: the walkable mask has no walkable pixel (all 0); 0 = obstacle, 1 or 255 = walkable")
    return a > 0


def read_class_map(path: str | Path) -> np.ndarray:
    """(h, w) uint8 semantic labels from a single-channel picture (values 0-255, one per class)."""
    with open_picture(path) as im:
        if im.mode not in ("L", "P", "I", "I;16"):
            raise SceneError(f"{path}: a class map has one channel of integer labels, got mode {im.mode}")
        a = np.asarray(im)
    if a.min() < 0 or a.max() > 255:
        raise SceneError(f"{path}: class labels must lie in 0-255, got {a.min()}-{a.max()}")
    return a.astype(np.uint8)


def scene_name_for_file(path: str | Path) -> str:
    """``crowds_zara01_train.txt`` -> ``crowds_zara01``; ``students001.txt`` -> ``students001``."""
    return re.sub(r"_(train|val)$", "", Path(path).stem)


@functools.lru_cache(maxsize=32)
def _load_scene(folder: str, stamp: tuple[tuple[str, int, int], ...]) -> Scene:
    """The scene of ``folder``, cached under ``stamp`` (its files' names, modification times and
    sizes), so that an edited H.txt or mask is read again."""
    folder_p = Path(folder)
    if folder_p.is_dir():
        verify_checksums(folder_p.parent, sorted(folder_p.iterdir()))
    return Scene.from_folder(folder_p)


def scene_for_file(path: str | Path, root: str | Path = DEFAULT_SCENE_ROOT) -> Scene:
    """The scene of a trajectory file: ``root/<scene_name_for_file(path)>/`` (checked against
    ``root/SHA256SUMS`` where it lists the files)."""
    root = Path(root)
    folder = root / scene_name_for_file(path)
    if not folder.is_dir():
        known = sorted(p.name for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
        raise SceneError(f"no scene folder {folder} for {Path(path).name} (scenes under {root}: {known or 'none'})")
    stamp = tuple((p.name, p.stat().st_mtime_ns, p.stat().st_size) for p in sorted(folder.iterdir()) if p.is_file())
    return _load_scene(str(folder.resolve()), stamp)


# ----------------------------------------------------------------------------- encoder inputs and cached features


def encoder_input(scene: Scene, kind: str, size: int, standardise_image: bool) -> torch.Tensor:
    """(C, size, size) float32: the mask as -1 obstacle / +1 walkable and/or the RGB image in [0, 1]
    (ImageNet-standardised if ``standardise_image``), resized with area / antialiased bilinear."""
    parts = []
    if "mask" in kind:
        if scene.mask is None:
            raise SceneError(f"{scene.name}: this model's scene branch reads a walkable mask, and the scene has none "
                             f"(add {MASK_NAME}: 0 = obstacle, 1 or 255 = walkable)")
        m = torch.from_numpy(scene.mask.astype(np.float32))[None, None] * 2 - 1
        parts.append(F.interpolate(m, size=(size, size), mode="area")[0])
    if "image" in kind:
        if scene.image is None:
            raise SceneError(f"{scene.name}: this scene encoder needs an image ({IMAGE_NAMES[0]})")
        im = torch.from_numpy(scene.image).permute(2, 0, 1)[None].float() / 255
        im = F.interpolate(im, size=(size, size), mode="bilinear", antialias=True, align_corners=False)[0].clamp(0, 1)
        if standardise_image:
            im = (im - torch.tensor(IMAGENET_MEAN)[:, None, None]) / torch.tensor(IMAGENET_STD)[:, None, None]
        parts.append(im)
    return torch.cat(parts)


@functools.lru_cache(maxsize=8)
def _file_digest(path: str, mtime: float, size: int) -> str:
    return sha256_file(path)


@functools.lru_cache(maxsize=2)
def _frozen_encoder(name: str, weights: str) -> nn.Module:
    return ENCODERS[name].build(ModelConfig(scene_encoder=name, scene_weights=weights))


def scene_features(scene: Scene, cfg: ModelConfig, cache_dir: str | Path | None = None, use_cache: bool = True) -> torch.Tensor:
    """V_ph of a frozen pretrained encoder (Eq. 7), (D, h, w), scaled to unit RMS; computed once and
    cached on disk under a key of the image pixels, the encoder, its weights file and the input size."""
    spec = ENCODERS[cfg.scene_encoder]
    x = encoder_input(scene, spec.inputs(cfg), cfg.scene_size, standardise_image=False)
    weights = spec.weights(cfg)
    if not weights.is_file():
        raise EncoderError(f"{cfg.scene_encoder} weights file not found: {weights}")
    st = weights.stat()
    h = hashlib.sha256()
    h.update(f"v{FEATURE_CACHE_VERSION}|{cfg.scene_encoder}|{cfg.scene_size}|".encode())
    h.update(_file_digest(str(weights), st.st_mtime, st.st_size).encode())
    h.update(x.numpy().tobytes())
    path = Path(cache_dir or default_cache_dir()) / f"scene-{cfg.scene_encoder}-{h.hexdigest()[:24]}.npz"
    if use_cache and path.is_file():
        try:
            with np.load(path) as z:
                return torch.from_numpy(z["features"])
        except Exception:  # truncated / foreign file: recompute (zipfile, EOF, key and value errors)
            pass
    with torch.no_grad():
        feats = _frozen_encoder(cfg.scene_encoder, cfg.scene_weights)(x[None])[0]
    feats = feats / feats.pow(2).mean().sqrt().clamp_min(1e-8)
    if use_cache:
        save_cache_file(path, features=feats.numpy())
    return feats


# ----------------------------------------------------------------------------- batches


def walkable_input(scene: Scene, size: int, classes: Sequence[int] = ()) -> torch.Tensor:
    """(2 + len(classes), size, size) float32 maps of the goal sampler (:mod:`ssagcn.training.goal`): the
    walkable fraction (the mask, area-averaged), a channel of ones, which reads 0 outside the image,
    and the area fraction of each of ``classes`` in the scene's class map."""
    if scene.mask is None:
        raise SceneError(f"{scene.name}: the goal sampler needs a walkable mask ({MASK_NAME})")
    if classes and scene.classes is None:
        raise SceneError(f"{scene.name}: this goal sampler reads semantic classes {list(classes)} but the scene has "
                         f"no class map ({CLASSES_NAME})")
    planes = [scene.mask] + [scene.classes == c for c in classes]
    m = torch.from_numpy(np.stack(planes).astype(np.float32))[None]
    m = F.interpolate(m, size=(size, size), mode="area")[0]
    return torch.cat([m[:1], torch.ones_like(m[:1]), m[1:]])


@dataclass
class SceneBank:
    """The scenes of a window set's ``files``: ``file_scene[f]`` is the scene of file ``f``, ``maps``
    and ``world_to_grid`` are stacked per scene (see :class:`SceneInputs`)."""

    files: list[str]
    names: list[str]
    file_scene: np.ndarray
    maps: torch.Tensor
    world_to_grid: torch.Tensor
    #: (S, 2) float64: each scene's image width and height in pixels
    sizes: np.ndarray
    walkable: torch.Tensor | None = None
    #: ``world_to_grid`` in float64, for :meth:`recentred`
    world_to_grid64: np.ndarray | None = None

    def recentred(self, centre: np.ndarray) -> "SceneBank":
        """The same scenes read in world coordinates moved by ``-centre`` (2,): ``world_to_grid``
        composed with that translation in float64 before float32, so that a forecast re-centred on its
        agents (e.g. UTM coordinates) reads each map where the world point is."""
        if self.world_to_grid64 is None:
            raise ValueError("this scene bank keeps no float64 world_to_grid to re-centre")
        T = np.eye(3)
        T[:2, 2] = np.asarray(centre, np.float64)
        G = self.world_to_grid64 @ T
        return dataclasses.replace(self, world_to_grid=torch.from_numpy(G).float(), world_to_grid64=G)

    @classmethod
    def from_scenes(
        cls, files: Sequence[str | Path], scenes: Sequence[Scene], file_scene: Sequence[int], cfg: ModelConfig,
        cache_dir: str | Path | None = None, use_cache: bool = True, goal: GoalConfig | None = None,
    ) -> "SceneBank":
        """A bank of ``scenes`` for ``files`` (``file_scene[f]``: the scene of file ``f``): cached
        V_ph for a frozen encoder, the resized mask / image for a trainable one (an empty map
        without a scene branch), and the maps of :func:`walkable_input` for a goal sampler of the
        settings ``goal`` (none without one)."""
        if cfg.scene_dim:
            spec = ENCODERS[cfg.scene_encoder]
            if spec.frozen:
                maps = [scene_features(s, cfg, cache_dir, use_cache) for s in scenes]
            else:
                maps = [encoder_input(s, spec.inputs(cfg), cfg.scene_size, standardise_image=True) for s in scenes]
        else:
            maps = [torch.zeros(0, 1, 1) for _ in scenes]
        walkable = (torch.stack([walkable_input(s, goal.map_size, goal.classes) for s in scenes])
                    if goal is not None and goal.grid else None)
        G = np.stack([s.world_to_grid() for s in scenes])
        return cls(
            files=[str(f) for f in files], names=[s.name for s in scenes], file_scene=np.asarray(file_scene, np.int64),
            maps=torch.stack(maps).float(), world_to_grid=torch.from_numpy(G).float(),
            sizes=np.array([s.size for s in scenes], np.float64).reshape(-1, 2), walkable=walkable, world_to_grid64=G,
        )

    @classmethod
    def for_files(
        cls, files: Sequence[str | Path], cfg: ModelConfig, root: str | Path = DEFAULT_SCENE_ROOT,
        cache_dir: str | Path | None = None, use_cache: bool = True, goal: GoalConfig | None = None,
    ) -> "SceneBank":
        """The scene of each of ``files`` (:func:`scene_for_file` under ``root``); folders with the same
        image, mask and homography (a shared camera, e.g. students001 and students003) are one scene."""
        ids: dict[str, int] = {}
        scenes: list[Scene] = []
        file_scene = []
        for f in files:
            scene = scene_for_file(f, root)
            key = scene.content_key()
            if key not in ids:
                ids[key] = len(scenes)
                scenes.append(scene)
            file_scene.append(ids[key])
        return cls.from_scenes(files, scenes, file_scene, cfg, cache_dir, use_cache, goal)

    def inputs(self, file_index: np.ndarray, positions: torch.Tensor, mask: torch.Tensor) -> SceneInputs:
        """:class:`SceneInputs` for windows of files ``file_index`` (B,), with only their scenes."""
        used, index = np.unique(self.file_scene[np.asarray(file_index, np.int64)], return_inverse=True)
        index = torch.from_numpy(index.reshape(-1))
        if len(used) == len(self.names):  # every scene (``used`` is sorted): the bank's own maps, not a copy
            return SceneInputs(self.maps, self.world_to_grid, index, positions, mask, self.walkable)
        sel = torch.from_numpy(used)
        return SceneInputs(self.maps[sel], self.world_to_grid[sel], index, positions, mask,
                           None if self.walkable is None else self.walkable[sel])


def needs_scenes(cfg: Config) -> bool:
    """Whether a model of ``cfg`` reads scenes: a scene branch, or a goal sampler's walkable maps."""
    return bool(cfg.model.scene_dim) or any(s.needs_scene and s.has_head(cfg) for s in learned_samplers())


def scene_bank(files: Sequence[str | Path], cfg: Config, cache_dir: str | Path | None = None) -> SceneBank | None:
    """The :class:`SceneBank` a model of ``cfg`` needs for ``files`` (scenes under
    ``cfg.data.scene_root``); None without a scene branch or a goal sampler."""
    if not needs_scenes(cfg):
        return None
    return SceneBank.for_files(files, cfg.model, cfg.data.scene_root, cache_dir, goal=cfg.goal)


# ----------------------------------------------------------------------------- does a scene fit its tracks

#: a scene is refused where fewer of the observed positions fall inside its image (through its
#: homography): every shipped recording has at least 99 % inside its own scene's image
MIN_INSIDE = 0.5
#: a note where fewer of the observed positions inside the image lie on walkable pixels (shipped
#: recordings: 97-100 % on ETH/UCY, 7-100 % on SDD's coarser masks)
MIN_WALKABLE = 0.5


#: a scene is refused where the moving tracks' steps (their :data:`STEP_QUANTILE` quantile) are
#: both less than this share of its image's size and less than :data:`MIN_PIXEL_STEP` pixels: a
#: homography that is inverted, the identity, or in other units than the tracks. Real cameras see a
#: walker move at least a few pixels a step (the shipped recordings: 0.8 to 4.5 % of the image); a
#: coarse map (e.g. 0.5 m a pixel) sees fewer pixels but spans far more steps than 1 / this
MIN_IMAGE_STEP = 2e-3
#: see :data:`MIN_IMAGE_STEP`: an identity H with tracks in metres moves a walker 0.3 to 1.2 px a step
MIN_PIXEL_STEP = 2.0
#: the quantile of the moving steps that :data:`MIN_IMAGE_STEP` bounds: the walkers' steps, not the
#: median, which in a crowd of standing people is their sub-centimetre jitter
STEP_QUANTILE = 0.9
#: only steps longer than this (metre-sized units, times ``model.input_scale``: 0.2 m, 5 px on SDD;
#: 0.5 m/s) count for :data:`MIN_IMAGE_STEP`: a scene where nobody walks says nothing of its
#: homography, whose step test is then skipped (before, 2.6 % of SDD's real windows, people
#: standing, were refused with their own shipped scenes)
MIN_WALK_STEP = 0.2


def scene_fit(bank: SceneBank, obs: np.ndarray, input_scale: float = 1.0) -> tuple[float, float | None, float, float]:
    """How the observed positions ``obs`` (n, T, 2; world coordinates) sit in the bank's one scene:
    the share that falls inside its image through its homography, of those the share on walkable
    pixels of its mask (None without the goal sampler's walkable maps), and the
    :data:`STEP_QUANTILE` quantile of the walking steps' lengths in the image (longer than
    :data:`MIN_WALK_STEP` x ``input_scale`` world units), as a share of its size and in pixels (inf
    where nobody walks). Read, as the forecast reads the scene, in a frame centred
    on the agents in float64 before float32."""
    centre = obs[:, -1].mean(axis=0)
    bank = bank.recentred(centre)
    pts = torch.from_numpy(np.ascontiguousarray((obs - centre).reshape(-1, 2), dtype=np.float32))
    G = bank.world_to_grid[0]
    h = pts @ G[:, :2].T + G[:, 2]
    w = h[:, 2]
    uv = h[:, :2] / w.clamp_min(1e-9)[:, None]  # the image is [-1, 1]^2
    inside = (w > 1e-9) & (uv.abs() <= 1).all(-1)
    share = float(inside.float().mean())
    world_steps = np.linalg.norm(np.diff(obs, axis=1), axis=-1).reshape(-1)
    moving = world_steps > max(MIN_WALK_STEP * input_scale, 1e-9 * max(1.0, float(np.abs(obs).max())))
    grid_steps = uv.reshape(*obs.shape[:2], 2).diff(dim=1).reshape(-1, 2).numpy()[moving]
    if len(grid_steps):
        image_step = float(np.quantile(np.linalg.norm(grid_steps, axis=-1) / 2, STEP_QUANTILE))
        pixel_step = float(np.quantile(np.linalg.norm(grid_steps * bank.sizes[0] / 2, axis=-1), STEP_QUANTILE))
    else:
        image_step = pixel_step = float("inf")
    if bank.walkable is None or not bool(inside.any()):
        return share, None, image_step, pixel_step
    scene = bank.inputs(np.zeros(1, np.int64), torch.zeros(1, 1, 1, 2), torch.ones(1, 1, dtype=torch.bool))
    walk = scene.walkable_at(pts[inside][None, None])[0, 0, 0]
    return share, float((walk > 0.5).float().mean()), image_step, pixel_step


def scene_misfit(inside: float, image_step: float, pixel_step: float) -> str:
    """Why a scene does not fit the tracks, from :func:`scene_fit`'s numbers ("" where it does):
    fewer than :data:`MIN_INSIDE` of the observed positions inside its image (a homography of
    another camera), or moving tracks that barely move in its image (:data:`MIN_IMAGE_STEP` and
    :data:`MIN_PIXEL_STEP`: an inverted or identity homography, or one in other units)."""
    if inside < MIN_INSIDE:
        return (f"only {inside:.0%} of the observed positions fall inside its image through its homography (H.txt maps "
                "image pixels to the tracks' world coordinates): it is probably another camera's, inverted (world to "
                "pixels), or in other units than the tracks")
    if image_step < MIN_IMAGE_STEP and pixel_step < MIN_PIXEL_STEP:
        return (f"the tracks' longer steps (their {STEP_QUANTILE:.0%} quantile) move {pixel_step:.2g} px, "
                f"{image_step:.2g} of the image's size, through its homography, less than any camera sees a walker "
                "move: H.txt is probably inverted (world to pixels), the identity, or in other units than the tracks")
    return ""


#: at most this many observed tracks per scene are read by :func:`check_windows_fit` (a sample
#: spread over the scene's windows: the shares it checks are far from the thresholds either way)
FIT_SAMPLE = 4096


def walkable_note(name: str, walkable: float | None) -> str:
    """The note where few observed positions lie on a scene's walkable pixels (fewer than
    :data:`MIN_WALKABLE`: a mask of another camera, or inverted), else ""."""
    if walkable is None or walkable >= MIN_WALKABLE:
        return ""
    return (f"scene {name}: only {walkable:.0%} of the observed positions lie on walkable pixels of its mask: check "
            "that walkable.png (0 obstacle, 1 or 255 walkable) is this camera's and not inverted")


def check_windows_fit(bank: SceneBank | None, ws: WindowSet, obs_len: int, note_walkable: bool = True,
                      input_scale: float = 1.0) -> None:
    """SceneError where a scene of ``bank`` does not fit the observed tracks of ``ws`` (its files'
    windows, :func:`scene_misfit`), naming the scene and a file of it: a dataset's wrong H.txt
    refused before any number is computed with it, as a forecast refuses it. With
    ``note_walkable``, a warning for a mask that few tracks walk on (:func:`walkable_note`), as a
    forecast notes it."""
    if bank is None or len(ws) == 0:
        return
    file_of_row = np.repeat(ws.file_index, np.diff(ws.offsets))
    for s, name in enumerate(bank.names):
        files = np.flatnonzero(bank.file_scene == s)
        rows = np.flatnonzero(np.isin(file_of_row, files))
        if not len(rows):
            continue
        rows = rows[np.linspace(0, len(rows) - 1, min(len(rows), FIT_SAMPLE)).astype(np.int64)]
        one = dataclasses.replace(bank, names=[name], file_scene=np.zeros(1, np.int64), maps=bank.maps[s : s + 1],
                                  world_to_grid=bank.world_to_grid[s : s + 1], sizes=bank.sizes[s : s + 1],
                                  walkable=None if bank.walkable is None else bank.walkable[s : s + 1],
                                  world_to_grid64=None if bank.world_to_grid64 is None else bank.world_to_grid64[s : s + 1])
        inside, walkable, image_step, pixel_step = scene_fit(one, ws.traj[rows, :obs_len], input_scale)
        where = f"{name} (of {Path(bank.files[files[0]]).name})"
        if why := scene_misfit(inside, image_step, pixel_step):
            raise SceneError(f"scene {where}: {why}; fix its H.txt")
        if note_walkable and (note := walkable_note(where, walkable)):
            warnings.warn(note, stacklevel=2)
