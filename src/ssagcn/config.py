"""Typed configuration: dataclasses, YAML layering (``inherit:``) and ``key.sub=value`` overrides,
validated on load, the names of plugins (scene encoders, samplers) against their registries."""

from __future__ import annotations

import dataclasses
import json
import math
import numbers
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ssagcn.models.encoders import ENCODERS, MASK_CNN_INPUTS
from ssagcn.models.graph import KERNELS, NORMALISATIONS, SPARSE_NORMALISATIONS
from ssagcn.resources import CONFIG_DIR, DATASET_DIR, display_path  # noqa: F401 (re-exported)
from ssagcn.sampling import get_sampler, list_samplers

SPLITS = ("eth", "hotel", "univ", "zara1", "zara2")
#: every ETH/UCY recording: the train and val files of all five scenes, no held-out test scene
#: (the model to use on a new scene; see ssagcn.data.windows.split_files)
ALL_SCENES = "all"
DEFAULT_DATA_ROOT = DATASET_DIR / "eth_ucy"
DEFAULT_SCENE_ROOT = DATASET_DIR / "eth_ucy_scenes"


#: graph.radius when a config leaves it out, in network units (metres at model.input_scale 1): the
#: smallest radius whose K=1 val ADE and FDE stay within 0.002 m of the dense graph on all five
#: ETH/UCY splits (results/sparse_val.json)
DEFAULT_RADIUS = 5.0


class ConfigError(ValueError):
    """A configuration file or override is malformed."""


@dataclass(frozen=True)
class DataConfig:
    #: which files: "eth_ucy" (root/split/phase, leave-one-out), "sdd" (ssagcn.data.datasets.sdd) or "folder" (a
    #: user's dataset folder, root/phase, see ssagcn.data.datasets)
    dataset: str = "eth_ucy"
    split: str = "zara1"
    root: str = str(DEFAULT_DATA_ROOT)
    obs_len: int = 8
    pred_len: int = 12
    min_peds: int = 2
    #: what the positions are measured in: "m" (metres, ETH/UCY) or "px" (image pixels, SDD); a model
    #: records it, and the zoo shows it
    units: str = "m"
    #: seconds between two observed steps (ETH/UCY and SDD: 0.4 s, 2.5 fps); the model's time step
    time_step: float = 0.4
    #: frame numbers per second of the files (0: one frame step is one model step); a folder
    #: dataset's recordings with a shorter step than time_step are subsampled (ssagcn.data.datasets)
    fps: float = 0.0
    #: rotate each training scene by a uniform random angle (the adjacency is rotation invariant;
    #: the scene branch reads the unrotated positions, see ssagcn.data.scenes)
    augment_rotate: bool = True
    #: semantic-mask classes counted as walkable when a binary map is made (SDD masks, classes 1-5;
    #: binary walkable.png masks ignore it)
    walkable_classes: tuple[int, ...] = (1, 2)
    #: one folder per trajectory file (its name without _train/_val): image and/or mask + H.txt
    scene_root: str = str(DEFAULT_SCENE_ROOT)
    #: fit on the train and val windows together: a final refit once the recipe was chosen on val
    #: (needs train.select = "last"; val is then only logged, it no longer measures anything)
    fit_val: bool = False
    #: SDD only, training windows: 0 = the release's 20-step chunks, each trajectory once (its
    #: windows); s > 0 = the chunks stitched back into the tracks they were cut from
    #: (ssagcn.data.datasets.sdd.stitch_sdd_chunks) and cut every s steps, as ETH/UCY windows. Val and test
    #: always keep the release's chunks, so the 2,829 test trajectories stay the evaluated set.
    sdd_train_stride: int = 0


@dataclass(frozen=True)
class GraphConfig:
    """Adjacency of each observed step (paper Eq. 5-6); see :mod:`ssagcn.models.graph`."""

    kernel: str = "ssa"  # ssa | stgcnn | plain
    normalization: str = "public"  # softmax_row | softmax_positive | public | symmetric | laplacian
    theta: float = 0.10
    use_speed: bool = True
    use_direction: bool = True
    use_distance: bool = True
    #: distances below this (metres, or pixels) are clamped in the 1/l factor
    min_distance: float = 0.05
    #: which pairs enter each step's graph (issue 20, ssagcn.models.graph): "dense" every pair (an
    #: N x N matrix); "radius" pairs within ``radius``; "knn" each agent's ``k`` nearest within
    #: ``radius`` (a pair stays if either keeps the other); "auto" dense up to ``sparse_above``
    #: agents per scene, radius above (dense at any N for softmax_row, which has no sparse form).
    #: The sparse paths are edge lists (no N x N tensor)
    neighbours: str = "auto"
    #: neighbourhood radius of the radius / knn / auto graphs in data units (metres, or pixels); a
    #: config that does not set it (e.g. an older checkpoint's) gets DEFAULT_RADIUS network units,
    #: DEFAULT_RADIUS * model.input_scale data units (5 m; 125 px on SDD, where 25 px ~ 1 m)
    radius: float = DEFAULT_RADIUS
    #: neighbours kept per agent by graph.neighbours=knn
    k: int = 0
    #: graph.neighbours=auto uses the radius graph above this many agents (N) per scene
    sparse_above: int = 100


@dataclass(frozen=True)
class ModelConfig:
    obs_len: int = 8
    pred_len: int = 12
    node_dim: int = 2
    #: scene branch (Sec. III-D, Table 1): none (SSAGCN-w/o-sen) | full (scene attention at every
    #: observed step) | last (SSAGCN-w/o-seq: the last step's, repeated over the observed steps)
    scene: str = "none"
    #: size of the scene attention C_i^t (Eq. 8; the paper: 8); 0 exactly when scene is none
    scene_dim: int = 0
    #: V_ph = CNN(I_scene) (Eq. 7): mask_cnn | efficientnet_lite0 | vgg19 | walkable (the mask itself;
    #: see ssagcn.models.encoders)
    scene_encoder: str = "efficientnet_lite0"
    #: what mask_cnn reads: mask | image | mask+image
    scene_inputs: str = "mask"
    #: vgg19: local ImageNet weights file in torchvision's state-dict layout
    scene_weights: str = ""
    #: the encoder reads the image / mask resized to scene_size x scene_size pixels
    scene_size: int = 224
    #: channels of the projected feature map that the attention samples
    scene_hidden: int = 8
    #: attention points: a scene_grid x scene_grid grid around the agent, in its heading frame,
    #: spanning +-scene_radius world units (metres on ETH/UCY)
    scene_grid: int = 3
    scene_radius: float = 2.0
    scene_heads: int = 2
    hidden: int = 5
    tcn_layers: int = 6
    tcn_kernel: int = 3
    #: kernel width over the pedestrian axis in the TCN stage; 3 is Social-STGCNN's (order-dependent)
    tcn_node_kernel: int = 1
    dropout: float = 0.0
    #: what the Gaussians describe: per-step displacement (Social-STGCNN) or offset from the last observation
    target: str = "offset"
    #: the axes of each agent's inputs and outputs: "world" (the paper's; rotation augmentation
    #: teaches approximate rotation invariance) or "agent" (its own heading frame, e1 along its
    #: observed displacement: a rotated scene gives the rotated forecast exactly; ssagcn.models.ssagcn)
    frame: str = "world"
    sigma_min: float = 1e-3
    #: cap on the predicted sigma in data units (0: none); keeps inputs far outside the training
    #: distribution (SDD annotation jumps of hundreds of pixels) from producing sigma of 1e5+ px
    sigma_max: float = 0.0
    # --- input scale hook (issue #5, SDD in pixels; used by ssagcn.data.datasets.sdd) ---
    #: data units per network unit: positions are divided by it on the way in, mu and sigma (before
    #: sigma_min, which stays in data units) multiplied by it on the way out, so the network sees
    #: displacements of order one whatever the data's unit (1 for metres; SDD pixels: 25 ~ 1 m)
    input_scale: float = 1.0


@dataclass(frozen=True)
class PurposiveConfig:
    """The learned purposive sampler's head (NPSN-style, :mod:`ssagcn.sampling.purposive`), trained
    in a second stage on a frozen model (``ssagcn train-sampler --kind purposive``)."""

    #: its number of points K per agent (0: no purposive sampler)
    samples: int = 0
    hidden: int = 64


@dataclass(frozen=True)
class GoalConfig:
    """The scene-aware goal sampler's head (not in the paper, :mod:`ssagcn.sampling.goal`), trained
    in a second stage on a frozen model (``ssagcn train-sampler --kind goal``): a heatmap over a
    grid x grid grid of the final Gaussian's heading-frame noise z in [-box, box]^2, read with the
    walkable mask at those points; K goals per agent by weighted k-means on the heatmap (or, with
    ``slots`` and ``place``, placed by the network)."""

    #: cells per side (0: no goal sampler)
    grid: int = 0
    box: float = 2.6
    hidden: int = 64
    #: test-time: the heatmap is sharpened (< 1) or flattened (> 1) before the k-means
    temperature: float = 1.0
    #: test-time: the heatmap is interpolated onto a grid ``refine`` times finer before the k-means
    #: (ssagcn.sampling.goal.refine_heatmap; 1: the G x G cells themselves)
    refine: int = 1
    #: heatmap networks averaged (a deep ensemble, each member trained on its own loss); 1: one
    members: int = 1
    #: the walkable mask is area-averaged to at most map_size pixels a side for the lookups
    map_size: int = 512
    #: semantic classes whose area fraction the heatmap also reads at each cell (a scene's class map,
    #: e.g. the SDD mask classes 1-5; Scene.classes); empty: the binary walkable mask only
    classes: tuple[int, ...] = ()
    #: training only: the heatmap's target is the true endpoint's cell (0) or, with sigma > 0 (in
    #: cells), a Gaussian around its exact z over the cells, a soft label (ssagcn.training.goal.goal_target)
    label_sigma: float = 0.0
    #: extra dilated, residual convolutions of the heatmap (dilation 4, 8, ...), widening its view
    #: over the grid (ssagcn.sampling.goal.GoalHeatmap); 0: three layers, 9 cells across
    context: int = 0
    #: the heatmap also reads the scene channels at ``path`` points evenly spaced on the straight
    #: way from the last observed position to each cell's point (fractions 1/(n+1) .. n/(n+1)), so it
    #: sees an obstacle between the agent and a goal; 0: at the cell's point only
    path: int = 0
    #: test-time: the goal of the K=1 forecast with ``eval.point=goal`` (ssagcn.sampling.goal.goal_point):
    #: "expected", the heatmap's probability-weighted mean goal, "median", its geometric median (the
    #: least expected Euclidean distance), or "mode", its most probable cell
    point: str = "expected"
    #: test-time: how the K goals of each agent are numbered (ssagcn.sampling.goal.order_goals):
    #: "mass", the most likely first; "along" / "across", by their heading-frame noise z_1 (along the
    #: heading, slowest first) / z_2 (across it), ascending. Joint best-of-K pairs the agents' goals
    #: of one number; the set of goals, so per-agent best-of-K and K=1, does not depend on it
    order: str = "mass"
    #: test-time: how the K goals are placed (ssagcn.sampling.goal.weighted_kmeans): "mean", weighted
    #: k-means (the least expected squared distance to the nearest goal), or "median", weighted
    #: k-medians (Weiszfeld steps: the least expected distance, what best-of-K FDE measures)
    cluster: str = "mean"
    #: test-time: Lloyd iterations of the k-means that places the K goals (ssagcn.sampling.goal.weighted_kmeans)
    iters: int = 15
    #: test-time: the k-means runs on the refined cells pooled in pool x pool blocks (each block's
    #: mass and mass-weighted mean, ssagcn.sampling.goal.pool_cells: pool^2 times fewer cells), then
    #: ``polish`` Lloyd iterations on the cells themselves; 1: on the cells (k-means only)
    pool: int = 1
    polish: int = 0
    #: the heatmap network also places this many goals itself (a learned, amortised k-means: one
    #: map over the cells per goal, the goal its softmax-weighted mean cell; ssagcn.sampling.goal.GoalHeatmap),
    #: trained on the k-means distortion of the (teacher's) refined heatmap; one network only; 0: none
    slots: int = 0
    #: test-time: how the K goals are placed: "kmeans" (weighted_kmeans on the heatmap, any K),
    #: "learned" (the network's goal.slots goals; K must be goal.slots) or "learned_lloyd" (goal.iters
    #: Lloyd iterations of the k-means started from the network's goals)
    place: str = "kmeans"
    #: test-time: how a goal becomes a path (ssagcn.sampling.goal.goal_values): "quantile", the goal's
    #: heading-frame quantile at every step; "conditional", each step's least-squares conditional
    #: mean given the goal, fitted on the model's training data (ssagcn.sampling.bridge.fit_goal_bridge;
    #: ``ssagcn set-sampler --set goal.bridge=conditional`` fits it). The endpoint is the goal either way
    bridge: str = "quantile"
    #: training only: a goal-sampler model (file or zoo name) on the same SSAGCN with the same cells
    #: whose heatmap is the target instead of the true endpoint's cell (distillation into a smaller
    #: heatmap, ssagcn.training.goal.teacher_target); empty: the true endpoint
    teacher: str = ""
    #: training only: reflect each batch in the x axis with probability 1/2, the scene read at the
    #: unreflected points (ssagcn.training.goal.mirror_batch)
    augment_mirror: bool = False
    #: training only: play each batch backwards in time with probability 1/2
    #: (ssagcn.training.goal.reverse_batch), the adjacency recomputed from the reversed observed steps
    augment_reverse: bool = False


@dataclass(frozen=True)
class TrainConfig:
    optimizer: str = "adamw"  # sgd | adam | adamw
    lr: float = 0.01
    momentum: float = 0.9
    weight_decay: float = 0.0
    epochs: int = 150
    batch_size: int = 64
    scheduler: str = "cosine"  # none | step | cosine
    step_size: int = 150
    gamma: float = 0.2
    grad_clip: float = 10.0
    seed: int = 0
    monitor: str = "val/ade"  # val/loss | val/ade
    #: > 0: validate, select and export an exponential moving average of the weights, updated after
    #: every optimizer step with this decay (Lightning's WeightAveraging, ssagcn.training.weight_averaging);
    #: 0: the weights themselves
    ema_decay: float = 0.0
    #: the exported weights: "best", the epoch with the lowest train.monitor on val (for a sampler
    #: stage val/min_fde), or "last", the end of a fixed schedule (the only choice with data.fit_val)
    select: str = "best"


@dataclass(frozen=True)
class EvalConfig:
    samples: int = 20
    sampler: str = "scene_halton"  # see ssagcn.sampling.SAMPLERS
    #: the K=1 forecast: "mean", the Gaussians' means (the paper), or a sampler with a point
    #: forecast (ssagcn.sampling.Sampler.point; "goal": the path to the goal heatmap's goal, goal.point)
    point: str = "mean"


@dataclass(frozen=True)
class Config:
    data: DataConfig = field(default_factory=DataConfig)
    graph: GraphConfig = field(default_factory=GraphConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    purposive: PurposiveConfig = field(default_factory=PurposiveConfig)
    goal: GoalConfig = field(default_factory=GoalConfig)

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(dataclasses.asdict(self)))

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> "Config":
        sections = {f.name: f.type for f in dataclasses.fields(cls)}
        unknown = set(raw) - set(sections)
        if unknown:
            raise ConfigError(f"unknown config section(s): {sorted(unknown)}; expected {sorted(sections)}")
        raw = _without_legacy_seeds(raw)
        built = {}
        for f in dataclasses.fields(cls):
            section_cls = f.default_factory().__class__  # type: ignore[misc]
            built[f.name] = _build_section(section_cls, raw.get(f.name, {}) or {}, f.name)
        if "radius" not in (raw.get("graph") or {}):  # DEFAULT_RADIUS network units, in the data's units
            built["graph"] = dataclasses.replace(built["graph"], radius=DEFAULT_RADIUS * built["model"].input_scale)
        return cls(**built)


#: ``eval.seeds`` as every model file written before it was dropped holds it (evaluate's --seed default)
LEGACY_EVAL_SEEDS = [0, 1, 2]


def _without_legacy_seeds(raw: dict[str, Any]) -> dict[str, Any]:
    """``raw`` without ``eval.seeds``, a key no command read (evaluate takes ``--seed``): dropped where
    it holds the value every older model file recorded, refused where a user set it."""
    section = raw.get("eval")
    if not isinstance(section, dict) or "seeds" not in section:
        return raw
    if list(section["seeds"] or []) != LEGACY_EVAL_SEEDS:
        raise ConfigError(f"eval.seeds={section['seeds']!r}: no command reads the seeds from a config; give them to "
                          "evaluate (--seed 0,1,2) or predict (--seed N)")
    return {**raw, "eval": {k: v for k, v in section.items() if k != "seeds"}}


def _build_section(section_cls: type, values: dict[str, Any], name: str) -> Any:
    if not isinstance(values, dict):
        raise ConfigError(f"config section '{name}' must be a mapping, got {type(values).__name__}")
    known = {f.name: f for f in dataclasses.fields(section_cls)}
    unknown = set(values) - set(known)
    if unknown:
        raise ConfigError(f"unknown key(s) in '{name}': {sorted(unknown)}; expected {sorted(known)}")
    defaults = section_cls()
    kwargs = {}
    for key, value in values.items():
        default = getattr(defaults, key)
        kwargs[key] = _coerce(value, default, f"{name}.{key}")
    return section_cls(**kwargs)


def _coerce(value: Any, default: Any, where: str) -> Any:
    if isinstance(default, bool):
        if isinstance(value, bool):
            return value
        raise ConfigError(f"{where} must be true/false, got {value!r}")
    if isinstance(default, tuple):
        if isinstance(value, (int, float)):
            value = [value]
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where} must be a list, got {value!r}")
        return tuple(int(v) for v in value)
    if isinstance(default, (int, float)) and not isinstance(default, bool) and isinstance(value, str):
        value = _number(value, where)
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or int(value) != value:
            raise ConfigError(f"{where} must be an integer, got {value!r}")
        return int(value)
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where} must be a number, got {value!r}")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(f"{where} must be a string, got {value!r}")
        return value
    return value


def _number(text: str, where: str) -> float | int:
    """A number YAML 1.1 leaves as a string (``1e-3``, ``2E5``); ConfigError if it is none."""
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(f"{where} must be a number, got {text!r}") from None
    return int(value) if value.is_integer() and "." not in text and "e" not in text.lower() else value


def deep_merge(base: dict[str, Any], update: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = value
    return out


class _UniqueKeyLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses a key given twice in one mapping (plain YAML keeps the last)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(None, None, f"key {key!r} is given twice",
                                                        key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep)


def read_yaml_mapping(path: Path, not_a_mapping: str) -> dict[str, Any]:
    """A YAML file that holds a mapping (empty: {}); ConfigError naming the file for invalid YAML,
    non-UTF-8 text, a key given twice, or another top level (``not_a_mapping`` says what was expected)."""
    try:
        raw = yaml.load(path.read_text(encoding="utf-8"), Loader=_UniqueKeyLoader)
    except yaml.MarkedYAMLError as err:  # one line: what and where
        mark = err.problem_mark or err.context_mark
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        raise ConfigError(f"{path}: not valid YAML: {err.problem or err.context}{where}") from None
    except (yaml.YAMLError, UnicodeDecodeError) as err:
        raise ConfigError(f"{path}: not valid YAML: {' '.join(str(err).split())}") from None
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: {not_a_mapping}")
    return raw


def read_yaml_layers(path: str | Path, _chain: tuple[Path, ...] = ()) -> dict[str, Any]:
    """Read a YAML config, resolving ``inherit: other.yaml`` (relative to the file) recursively."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file not found: {path}")
    if path.resolve() in _chain:
        loop = " -> ".join(str(p) for p in (*_chain, path.resolve()))
        raise ConfigError(f"{path}: 'inherit:' loops back to itself ({loop})")
    raw = read_yaml_mapping(path, "top level must be a mapping")
    parent = raw.pop("inherit", None)
    if parent is not None:
        # relative to the file; a name the user's folder lacks (e.g. base.yaml) is the shipped config
        base = path.parent / parent
        if not base.is_file() and (CONFIG_DIR / parent).is_file():
            base = CONFIG_DIR / parent
        raw = deep_merge(read_yaml_layers(base, (*_chain, path.resolve())), raw)
    return raw


def parse_override(text: str) -> dict[str, Any]:
    """``train.lr=0.01`` -> ``{"train": {"lr": 0.01}}`` (the value is parsed as YAML)."""
    if "=" not in text:
        raise ConfigError(f"override must look like section.key=value, got {text!r}")
    key, value = text.split("=", 1)
    parts = key.strip().split(".")
    if len(parts) != 2:
        raise ConfigError(f"override key must be section.key, got {key!r}")
    try:
        parsed = yaml.safe_load(value)
    except yaml.YAMLError as err:
        raise ConfigError(f"--set {text}: the value is not plain YAML ({str(err).splitlines()[0]})") from None
    return {parts[0]: {parts[1]: parsed}}


def load_config(
    path: str | Path | None = None,
    overrides: list[str] | None = None,
    split: str | None = None,
    layers: list[str | Path] | None = None,
    data: dict[str, Any] | None = None,
) -> Config:
    """Config from ``path`` (with its ``inherit:`` chain), then each of ``layers`` (e.g. a preset),
    then the split and ``data`` settings (e.g. a dataset folder's), then ``section.key=value``
    overrides; validated."""
    raw: dict[str, Any] = read_yaml_layers(path) if path else {}
    for layer in layers or []:
        raw = deep_merge(raw, read_yaml_layers(layer))
    if split is not None:
        raw = deep_merge(raw, {"data": {"split": split}})
    if data:
        raw = deep_merge(raw, {"data": dict(data)})
    for text in overrides or []:
        raw = deep_merge(raw, parse_override(text))
    cfg = Config.from_dict(raw)
    validate(cfg)
    return cfg


def validate(cfg: Config) -> None:
    if cfg.model.obs_len != cfg.data.obs_len or cfg.model.pred_len != cfg.data.pred_len:
        raise ConfigError("model.obs_len/pred_len must equal data.obs_len/pred_len")
    if cfg.data.obs_len < 2 or cfg.data.pred_len < 1:
        raise ConfigError("need obs_len >= 2 and pred_len >= 1")
    if cfg.data.min_peds < 1:
        raise ConfigError("data.min_peds must be >= 1")
    if not isinstance(cfg.data.dataset, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", cfg.data.dataset):
        # which kinds exist is the dataset registry's to say (ssagcn.data.datasets.dataset_class),
        # a dataset registered outside the package included
        raise ConfigError(f"data.dataset must be a dataset kind's name (e.g. eth_ucy, sdd, folder), "
                          f"got {cfg.data.dataset!r}")
    if not 0 <= cfg.data.fps < float("inf"):
        raise ConfigError(f"data.fps must be >= 0 (0: one frame step is one model step), got {cfg.data.fps}")
    if cfg.data.units not in UNITS:
        raise ConfigError(f"data.units must be one of {UNITS} (metres or image pixels), got {cfg.data.units!r}")
    if not 0 < cfg.data.time_step < float("inf"):
        raise ConfigError(f"data.time_step must be a positive number of seconds, got {cfg.data.time_step}")
    if cfg.model.frame not in FRAMES:
        raise ConfigError(f"model.frame must be one of {', '.join(FRAMES)}, got {cfg.model.frame!r}")
    if cfg.model.target not in ("displacement", "offset"):
        raise ConfigError(f"model.target must be 'displacement' or 'offset', got {cfg.model.target!r}")
    if cfg.model.tcn_layers < 2:
        raise ConfigError("model.tcn_layers must be >= 2 (input and output convolutions)")
    if cfg.model.tcn_kernel % 2 == 0 or cfg.model.tcn_node_kernel % 2 == 0:
        raise ConfigError("TCN kernel sizes must be odd")
    _validate_scene(cfg.model)
    if not cfg.model.input_scale > 0:  # input scale hook (issue #5)
        raise ConfigError(f"model.input_scale must be > 0, got {cfg.model.input_scale}")
    if cfg.graph.min_distance <= 0:
        raise ConfigError("graph.min_distance must be > 0")
    _validate_neighbours(cfg.graph)
    for key in ("lr", "momentum", "weight_decay", "gamma", "grad_clip"):
        value = getattr(cfg.train, key)
        if not math.isfinite(value) or value < 0 or (key == "lr" and value == 0):
            raise ConfigError(f"train.{key} must be a finite number {'> 0' if key == 'lr' else '>= 0'}, got {value}")
    if cfg.train.monitor not in MONITORS:
        raise ConfigError(f"train.monitor must be one of {', '.join(MONITORS)}, got {cfg.train.monitor!r}")
    if cfg.model.hidden < 1:
        raise ConfigError(f"model.hidden must be >= 1, got {cfg.model.hidden}")
    if cfg.train.epochs < 1 or cfg.train.batch_size < 1:
        raise ConfigError("train.epochs and train.batch_size must be >= 1")
    if not 0 <= cfg.train.ema_decay < 1:
        raise ConfigError(f"train.ema_decay must be in [0, 1) (0: no weight averaging), got {cfg.train.ema_decay}")
    if cfg.train.select not in SELECT:
        raise ConfigError(f"train.select must be one of {SELECT}, got {cfg.train.select!r}")
    if cfg.data.fit_val and cfg.train.select != "last":
        raise ConfigError("data.fit_val fits on the val windows too, so val can no longer choose the epoch; "
                          "set train.select=last (a fixed schedule chosen on val beforehand)")
    if cfg.data.sdd_train_stride < 0:
        raise ConfigError(f"data.sdd_train_stride must be >= 0 (0: the release's chunks), got {cfg.data.sdd_train_stride}")
    if cfg.eval.samples < 1:
        raise ConfigError("eval.samples must be >= 1")
    if cfg.eval.samples != EvalConfig.samples and not (cfg.goal.grid or cfg.purposive.samples):
        raise ConfigError(f"eval.samples={cfg.eval.samples}: it is the K a learned sampler's stage chooses its epoch "
                          "on, and this config has no learned sampler; give K to evaluate or predict (--samples), or to "
                          "train-sampler (--samples)")
    _validate_sampler(cfg)
    _validate_goal(cfg.goal)
    if cfg.purposive.samples < 0 or cfg.purposive.hidden < 1:
        raise ConfigError("purposive.samples must be >= 0 (0: none) and purposive.hidden >= 1")
    if cfg.goal.place != "kmeans" and cfg.eval.samples != cfg.goal.slots:
        raise ConfigError(f"goal.place={cfg.goal.place} places goal.slots={cfg.goal.slots} goals, so eval.samples must be "
                          f"{cfg.goal.slots} (got {cfg.eval.samples})")
    if cfg.goal.grid and cfg.purposive.samples:
        raise ConfigError("a model has either a purposive sampler or a goal sampler, not both")

SCENE_VARIANTS = ("none", "full", "last")
#: model.frame
FRAMES = ("world", "agent")
#: train.monitor: the val metrics a model stage logs (the sampler stages select on val/min_fde)
MONITORS = ("val/ade", "val/fde", "val/loss", "val/min_fde", "val/min_ade")
#: data.units: metres or image pixels
UNITS = ("m", "px")
#: train.select: the val-best epoch or the last one
SELECT = ("best", "last")


def whole_number(value: Any, name: str, minimum: int | None = None) -> int:
    """``value`` as an int (an integral number, not a bool), at least ``minimum``; else ConfigError
    naming it (the one check of every count and seed an API or flag takes)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) \
            or not float(value).is_integer():
        raise ConfigError(f"{name} must be a whole number, got {value!r}")
    if minimum is not None and value < minimum:
        raise ConfigError(f"{name} must be >= {minimum}, got {value!r}")
    return int(value)


#: seeds are taken by torch.Generator.manual_seed (64-bit)
MAX_SEED = 2**63 - 1


def check_seed(value: Any, name: str = "seed") -> int:
    """``value`` as a seed: a whole number from 0 to 2^63 - 1; else ConfigError naming it."""
    seed = whole_number(value, name, 0)
    if seed > MAX_SEED:
        raise ConfigError(f"{name} must be at most 2^63 - 1, got {value!r}")
    return seed


def positive_number(value: Any, name: str) -> float:
    """``value`` as a finite float > 0 (not a bool); else ConfigError naming it."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not 0 < float(value) < math.inf:
        raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


def check_compatible(model: DataConfig, units: str | None, time_step: float | None, data: str,
                     override: str | None = None, allow: bool = False) -> None:
    """The one check that data suits a model: the units and time step ``model`` (a trained model's
    data config) was trained on must be those of ``data`` (a description for the message; None:
    not known, not checked). A mismatch is a ConfigError unless ``allow``; ``override`` names the
    flag or argument that allows it, if there is one."""
    if units is not None and units not in UNITS:
        raise ConfigError(f"units must be one of {', '.join(UNITS)} (metres or image pixels), got {units!r}")
    if time_step is not None:
        positive_number(time_step, "time_step (seconds)")
    if allow:
        if units is None and time_step is None and override:
            raise ConfigError(f"{override} applies with the units (or time step) of the data given, which would "
                              "otherwise be refused: give them, or drop it")
        return
    for key, want in (("units", units), ("time_step", time_step)):
        have = getattr(model, key)
        if want is None:
            continue
        if (have != want) if key == "units" else not math.isclose(have, float(want), rel_tol=1e-9):
            hint = f" (or, knowingly, {override})" if override else ""
            raise ConfigError(f"the model works in {key} {have!r} but {data} says {want!r}; use a model trained "
                              f"on data like it{hint}")
#: graph.neighbours (ssagcn.models.graph)
NEIGHBOURS = ("dense", "radius", "knn", "auto")


def _validate_neighbours(g: GraphConfig) -> None:
    """graph.kernel, normalization and theta (Eq. 5-6); graph.neighbours, radius, k and sparse_above (issue 20)."""
    if g.kernel not in KERNELS:
        raise ConfigError(f"graph.kernel must be one of {', '.join(KERNELS)}, got {g.kernel!r}")
    if g.normalization not in NORMALISATIONS:
        raise ConfigError(f"graph.normalization must be one of {', '.join(NORMALISATIONS)}, got {g.normalization!r}")
    # theta is a self weight that the degree normalisations divide by (> 0); the softmaxes read it as a logit
    divides = not g.normalization.startswith("softmax")
    if not math.isfinite(g.theta) or (divides and g.theta <= 0):
        raise ConfigError(f"graph.theta must be a finite number{' > 0' if divides else ''} (the self weight of "
                          f"graph.normalization={g.normalization}), got {g.theta}")
    if g.neighbours not in NEIGHBOURS:
        raise ConfigError(f"graph.neighbours must be one of {', '.join(NEIGHBOURS)}, got {g.neighbours!r}")
    if not 0 < g.radius < float("inf"):
        raise ConfigError(f"graph.radius must be a finite number > 0 (data units), got {g.radius}")
    if g.k < 0 or (g.neighbours == "knn" and g.k < 1):
        raise ConfigError(f"graph.k must be >= 1 with graph.neighbours=knn (and never negative), got {g.k}")
    if g.sparse_above < 0:
        raise ConfigError(f"graph.sparse_above must be >= 0 agents, got {g.sparse_above}")
    if g.neighbours in ("radius", "knn") and g.normalization not in SPARSE_NORMALISATIONS:
        raise ConfigError(f"graph.normalization={g.normalization} weights every pair, so it has no sparse form: "
                          f"graph.neighbours={g.neighbours} needs one of {', '.join(SPARSE_NORMALISATIONS)}")


def _validate_sampler(cfg: Config) -> None:
    """eval.sampler names a registered sampler, and a learned one a model config that has its head."""
    if cfg.eval.sampler not in list_samplers():
        raise ConfigError(f"eval.sampler must be one of {', '.join(list_samplers())}, got {cfg.eval.sampler!r}")
    spec = get_sampler(cfg.eval.sampler)
    if spec.section is not None and not spec.has_head(cfg):
        raise ConfigError(f"eval.sampler={spec.name} needs a model trained with that sampler (ssagcn train-sampler "
                          f"--kind {spec.name}); this config has no {spec.section} head ({spec.enabling_key}=0)")
    points = ["mean"] + [n for n in list_samplers() if get_sampler(n).has_point]
    if cfg.eval.point not in points:
        raise ConfigError(f"eval.point must be one of {', '.join(points)}, got {cfg.eval.point!r}")
    if cfg.eval.point != "mean":
        spec = get_sampler(cfg.eval.point)
        if spec.section is not None and not spec.has_head(cfg):
            raise ConfigError(f"eval.point={spec.name} needs a model trained with that sampler (ssagcn train-sampler "
                              f"--kind {spec.name}); this config has no {spec.section} head ({spec.enabling_key}=0)")


#: goal.point
GOAL_POINTS = ("expected", "median", "mode")
#: goal.order
GOAL_ORDERS = ("mass", "along", "across")
#: goal.cluster
GOAL_CLUSTERS = ("mean", "median")
#: goal.place
GOAL_PLACES = ("kmeans", "learned", "learned_lloyd")
GOAL_BRIDGES = ("quantile", "conditional")
#: settings that change only how a trained model samples, not its weights (``ssagcn set-sampler``)
TEST_TIME_KEYS = ("goal.temperature", "goal.refine", "goal.point", "goal.order", "goal.cluster", "goal.iters",
                  "goal.pool", "goal.polish", "goal.place", "goal.bridge", "eval.sampler", "eval.point")


def _validate_goal(g: GoalConfig) -> None:
    if g.point not in GOAL_POINTS:
        raise ConfigError(f"goal.point must be one of {', '.join(GOAL_POINTS)}, got {g.point!r}")
    if g.order not in GOAL_ORDERS:
        raise ConfigError(f"goal.order must be one of {', '.join(GOAL_ORDERS)}, got {g.order!r}")
    if g.cluster not in GOAL_CLUSTERS:
        raise ConfigError(f"goal.cluster must be one of {', '.join(GOAL_CLUSTERS)}, got {g.cluster!r}")
    ok = (g.box > 0 and g.hidden >= 1 and g.temperature > 0 and g.refine >= 1 and g.map_size >= 8 and g.members >= 1
          and g.label_sigma >= 0 and g.context >= 0 and g.path >= 0
          and len(set(g.classes)) == len(g.classes) and min(g.classes, default=0) >= 0)
    if g.grid < 0 or g.grid == 1 or (g.grid and not ok):
        raise ConfigError("a goal sampler needs goal.grid >= 2, goal.box > 0, goal.hidden >= 1, goal.temperature > 0, "
                          "goal.refine >= 1, goal.map_size >= 8, goal.members >= 1, goal.label_sigma >= 0, "
                          "goal.context >= 0, goal.path >= 0 and distinct goal.classes >= 0 (goal.grid=0 means no goal sampler)")
    if g.iters < 1:
        raise ConfigError(f"goal.iters (the k-means' Lloyd iterations) must be >= 1, got {g.iters}")
    if g.pool < 1 or g.polish < 0:
        raise ConfigError(f"goal.pool must be >= 1 and goal.polish >= 0, got {g.pool} and {g.polish}")
    if g.polish and g.pool == 1:
        raise ConfigError(f"goal.polish={g.polish} applies only to pooled cells (goal.pool > 1); "
                          "for more iterations on the cells set goal.iters")
    if g.pool > 1 and g.cluster != "mean":
        raise ConfigError(f"goal.pool={g.pool} pools the cells for the k-means; goal.cluster={g.cluster} does not pool")
    if g.place not in GOAL_PLACES:
        raise ConfigError(f"goal.place must be one of {', '.join(GOAL_PLACES)}, got {g.place!r}")
    if g.bridge not in GOAL_BRIDGES:
        raise ConfigError(f"goal.bridge must be one of {', '.join(GOAL_BRIDGES)}, got {g.bridge!r}")
    if g.slots < 0 or (g.slots and g.members > 1):
        raise ConfigError(f"goal.slots={g.slots}: learned goal placement needs goal.slots >= 0 and one network "
                          f"(goal.members=1, got {g.members})")
    if g.place != "kmeans" and not g.slots:
        raise ConfigError(f"goal.place={g.place} needs a heatmap trained with goal.slots > 0; use goal.place=kmeans")
    if g.teacher and g.label_sigma > 0:
        raise ConfigError("goal.teacher and goal.label_sigma > 0 are two targets of the heatmap; set one")


def _validate_scene(m: ModelConfig) -> None:
    if m.scene not in SCENE_VARIANTS:
        raise ConfigError(f"model.scene must be one of {SCENE_VARIANTS}, got {m.scene!r}")
    if (m.scene == "none") != (m.scene_dim == 0):
        raise ConfigError(
            f"model.scene={m.scene} needs model.scene_dim {'= 0' if m.scene == 'none' else '> 0 (the paper: 8)'}, "
            f"got {m.scene_dim} (--preset scene sets both)"
        )
    if m.scene_encoder not in ENCODERS:
        raise ConfigError(f"model.scene_encoder must be one of {sorted(ENCODERS)}, got {m.scene_encoder!r}")
    if m.scene_inputs not in MASK_CNN_INPUTS:
        raise ConfigError(f"model.scene_inputs must be one of {sorted(MASK_CNN_INPUTS)}, got {m.scene_inputs!r}")
    if m.scene_inputs != "mask" and m.scene_encoder != "mask_cnn":
        raise ConfigError(f"model.scene_inputs={m.scene_inputs} applies to scene_encoder mask_cnn only; "
                          f"{m.scene_encoder} reads its own input (drop the setting)")
    if m.scene_size < 32 or m.scene_hidden < 1 or m.scene_grid < 2 or m.scene_heads < 1 or m.scene_radius <= 0:
        raise ConfigError("need model.scene_size >= 32, scene_hidden >= 1, scene_grid >= 2, scene_heads >= 1, scene_radius > 0")
