"""The dataset interface (:class:`Dataset`) and its registry (:func:`register_dataset`).

Training, evaluation and the command line only call this interface: a dataset says which files
make each phase and split, how its windows are cut, its units and time step, its scenes, and the
defaults its results start from (shipped models, the val-chosen baseline noise, published numbers)."""

from __future__ import annotations

import dataclasses
import itertools
import warnings
from abc import ABC, abstractmethod
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np

from ssagcn.config import Config, ConfigError, DataConfig, GraphConfig, check_compatible
from ssagcn.data.windows import WindowSet, load_windows, window_rule

if TYPE_CHECKING:
    from ssagcn.data.scenes import Scene, SceneBank

#: the trajectory file endings a dataset folder's phase folders may hold
TRACK_SUFFIXES = (".txt", ".csv", ".tsv")
PHASES = ("train", "val", "test")
#: dataset.yaml keys and whether each is required
SPEC_KEYS = {"units": True, "fps": True, "time_step": False, "min_peds": False, "name": False,
             "pixels_per_metre": False}
#: the sampled constant-velocity baseline's noise grid searched on val (heading std in radians,
#: log-speed std); ssagcn.evaluation.benchmark.select_cv_noise
CV_HEADING_GRID = (0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4)
CV_SPEED_GRID = (0.0, 0.1, 0.2, 0.3, 0.4)
#: a model is not scored on windows of which more than this share of the agents lie in the data it
#: was fitted or selected on (:func:`seen_share`): 1 %, far above chance coincidences of positions
SEEN_LIMIT = 0.01
#: the grid, in the data's units, on which an agent's first two positions in a window are compared
#: (:func:`seen_share`): positions within one cell (1 cm, or 0.01 px) of each other match, so a copy
#: written with two or more decimals is found
SEEN_GRID = 1e-2
#: :func:`seen_share` counts the agents whose first step is longer than this many grid cells (5 cm)
MOVING_CELLS = 5
#: :func:`seen_share` compares the path of an agent whose window takes it further than this many
#: grid cells (1 m) wherever it lies (a copy moved by a constant, e.g. into UTM coordinates): the
#: paths of people who stay near one spot match by chance (2.6 % of hotel's test agents against its
#: train + val windows; none of those who go further, on any ETH/UCY split)
SHAPE_CELLS = 100
#: a path matched wherever it lies counts where this many people of its file, and this share of
#: those whose paths match anywhere, are matched with one shift (within a :data:`SHIFT_CELLS` cell,
#: 10 cm): a copy moved by a constant (24 of its 25 far-walking people in a copied simulation; 9 of
#: 25 at best where everyone walks at one speed and heading, and so matches everyone)
SHIFT_SUPPORT, SHIFT_SHARE, SHIFT_CELLS = 5, 0.5, 10


class Dataset(ABC):
    """What every dataset provides to training, evaluation and the command line."""

    #: how runs and results name it
    name: str
    #: what positions are measured in ("m" or "px") and the seconds per model step; a model of
    #: other units or another step is refused (:meth:`check_model`)
    units: str
    time_step: float
    #: whether ``--split`` chooses among its splits (ETH/UCY's leave-one-out)
    has_splits: bool = False

    @property
    def default_split(self) -> str:
        """The split a command reads when none is given (a dataset without splits: itself)."""
        return self.name
    #: the models evaluated when none is given: row name -> zoo name or file (``{split}``: each split);
    #: the best val-chosen model first (the one ``--save-predictions`` saves), then the paper-faithful
    #: :attr:`paper_model` (docs/experiments.md, "The best model as the default")
    default_models: dict[str, str] = {}
    #: the paper-faithful SSAGCN among the shipped models (no learned sampler), labelled so in tables
    paper_model: str = ""
    #: the sampled-CV noise chosen on val per split (``ssagcn select-cv-noise``); None: chosen on the
    #: val files whenever the dataset is evaluated
    cv_noise_file: Path | None = None
    #: the noise grid :meth:`ssagcn.evaluation.benchmark.select_cv_noise` searches on val
    cv_grid: tuple[tuple[float, ...], tuple[float, ...]] = (CV_HEADING_GRID, CV_SPEED_GRID)
    #: published K=20 per-agent ADE / FDE on the test files, printed beside a results table, and the
    #: row of the SSAGCN paper among them (compared at the paper's two decimals)
    paper_k20: dict[str, tuple[float, float]] = {}
    paper_row: str = ""
    #: whether a scene whose mask few of the tracks walk on is noted (a warning) when its windows
    #: are read, as a forecast notes it (:func:`ssagcn.data.scenes.walkable_note`)
    note_walkable: bool = True
    #: whether its phases are known to share no recording (a shipped benchmark's published splits), so
    #: that a model of its own split is not compared window by window (:func:`seen_share`); a user's
    #: folder is: a recording copied from train/ into test/ is found
    disjoint_phases: bool = False

    @abstractmethod
    def train_config(self, config: str | Path | None, layers: Sequence[Path], sets: Sequence[str],
                     split: str | None = None) -> Config:
        """The training config: ``config`` (default: the dataset's own), preset ``layers``, ``--set``s."""

    @staticmethod
    @abstractmethod
    def phase_files(data_cfg: Any, phase: str) -> list[Path]:
        """The files of one phase of a config of this dataset (``data.root``, ``data.split``)."""

    def splits_of(self, splits: Sequence[str] | None) -> list[str]:
        """The split names a command runs over (one for a dataset without splits)."""
        if splits and list(splits) != [self.name]:
            raise ConfigError(f"--split {','.join(splits)}: the dataset {self.name} has no splits (it is one split)")
        return [self.name]

    def split_config(self, split: str) -> Config:
        """The config a split's windows are read with for evaluation (its shipped config)."""
        return self.train_config(None, (), (), split if self.has_splits else None)

    @property
    def source(self) -> str:
        """What messages call this dataset."""
        return f"the dataset {self.name}"

    def check_model(self, cfg: Config) -> None:
        """ConfigError unless a model of ``cfg`` works in this dataset's units and time step
        (:func:`ssagcn.config.check_compatible`, the one check)."""
        check_compatible(cfg.data, self.units, self.time_step, self.source)

    def model_config(self, cfg: Config, split: str | None = None) -> Config:
        """A trained model's config made to read this dataset's files of ``split`` (default: as it
        is), after :meth:`check_model`."""
        self.check_model(cfg)
        return cfg

    @classmethod
    def from_config(cls, data_cfg: DataConfig) -> "Dataset":
        """The dataset a config's data settings read (default: the class's one instance)."""
        return cls()

    def scenes(self, files: Sequence[str | Path], cfg: Config) -> SceneBank | None:
        """The scenes of ``files`` for a model of ``cfg`` with a scene branch or a goal sampler
        (default: the scene folders under ``data.scene_root``, :func:`ssagcn.data.scenes.scene_bank`)."""
        from ssagcn.data.scenes import scene_bank

        return scene_bank(files, cfg)

    @classmethod
    def scene_names(cls, cfg: Config) -> list[str]:
        """The dataset's scenes a user may name instead of a scene folder (``predict --scene NAME``)
        for a model of ``cfg`` (default: the folders under ``data.scene_root`` that hold a homography,
        e.g. ETH/UCY's cameras or a dataset folder's ``scenes/<stem>/``)."""
        from ssagcn.data.scenes import HOMOGRAPHY_NAME

        root = Path(cfg.data.scene_root)
        return sorted(f.parent.name for f in root.glob(f"*/{HOMOGRAPHY_NAME}")) if root.is_dir() else []

    @classmethod
    def scene(cls, name: str, cfg: Config) -> Scene:
        """The scene ``name`` (one of :meth:`scene_names`, which
        :func:`ssagcn.inference.predict.read_scene` checks) as a model of ``cfg`` reads it."""
        from ssagcn.data.scenes import Scene

        return Scene.from_folder(Path(cfg.data.scene_root) / name)

    def windows(self, cfg: Config, phase: str) -> tuple[WindowSet, SceneBank | None]:
        """The ``phase`` windows that ``cfg`` (a model's config, see :meth:`model_config`) reads, and
        their scenes (default: :func:`load_split`)."""
        ws = load_split(cfg.data, phase)
        return ws, self.fitting_scenes(ws, cfg)

    def fitting_scenes(self, ws: WindowSet, cfg: Config) -> SceneBank | None:
        """:meth:`scenes` of ``ws``'s files, checked against their tracks
        (:func:`ssagcn.data.scenes.check_windows_fit`: SceneError naming a scene that does not fit)."""
        from ssagcn.data.scenes import check_windows_fit

        bank = self.scenes(ws.files, cfg)
        check_windows_fit(bank, ws, cfg.data.obs_len, note_walkable=self.note_walkable, input_scale=cfg.model.input_scale)
        return bank

    def fit_windows(self, cfg: Config) -> tuple[WindowSet, SceneBank | None]:
        """The windows a model of ``cfg`` is trained on (the files of :func:`fit_phases`, with their
        graphs) and their scenes; ConfigError where there are none."""
        phases = fit_phases(cfg.data)
        ws = load_phases(cfg.data, phases, cfg.graph)
        if len(ws) == 0:
            raise self.no_windows("+".join(phases), ws, cfg.data)
        return ws, self.fitting_scenes(ws, cfg)

    def val_windows(self, cfg: Config) -> tuple[WindowSet, SceneBank | None]:
        """The windows training validates on (with their graphs) and their scenes; ConfigError where
        there are none and the epoch is chosen on them (``train.select=best``)."""
        ws = load_split(cfg.data, "val", cfg.graph)
        if len(ws) == 0 and cfg.train.select != "last":
            raise self.no_windows("val", ws, cfg.data, " (the epoch is chosen on them; or train a fixed schedule, "
                                                       "--set train.select=last)")
        if len(ws) == 0:
            warnings.warn(f"{self.windowless('val', ws, cfg.data)}: training runs its fixed schedule "
                          "(train.select=last) without validation", stacklevel=2)
        return ws, self.fitting_scenes(ws, cfg)

    def windowless(self, phase: str, ws: WindowSet, data: DataConfig) -> str:
        """What is wrong with ``phase`` files (read with ``data``) that give no window."""
        where = self.name + (f" split {data.split}" if self.has_splits and data.split else "")
        return (f"{where}: its {phase} files ({len(ws.files)}) give no window of {data.obs_len} + {data.pred_len} "
                f"consecutive steps with at least {data.min_peds} pedestrian(s) present throughout")

    def no_windows(self, phase: str, ws: WindowSet, data: DataConfig, why: str = "") -> ConfigError:
        """The error for ``phase`` files (read with ``data``) that give no window."""
        lower = " (or lower data.min_peds)" if data.min_peds > 1 else ""
        return ConfigError(f"{self.windowless(phase, ws, data)}{why}; add {phase} recordings with tracks that "
                           f"long{lower}")


def fit_phases(data_cfg: DataConfig) -> tuple[str, ...]:
    """The phases a model is fitted on: train, with ``data.fit_val`` also val."""
    return ("train", "val") if data_cfg.fit_val else ("train",)


def seen_phases(data_cfg: DataConfig, phase: str) -> tuple[str, ...]:
    """The phases of a model's own data (``data_cfg``) that a score on ``phase`` must not share: those
    it was fitted on (:func:`fit_phases`) and, for a test score, val too (its epoch was chosen there)."""
    fit = fit_phases(data_cfg)
    return fit + (("val",) if phase == "test" and "val" not in fit else ())


def window_cells(ws: WindowSet) -> np.ndarray:
    """(M, 4) int64: each agent of every window of ``ws`` by its first two positions on the
    :data:`SEEN_GRID` grid, the same person at the same moment of a recording in any window set cut
    with the same time step, whatever the file's name, ids or frame numbers."""
    return np.floor(ws.traj[:, :2].reshape(-1, 4) / SEEN_GRID).astype(np.int64)


def path_cells(ws: WindowSet) -> np.ndarray:
    """(M, 4) int64: each agent's path in its window by where it is halfway and at the last step
    relative to its first position, on the :data:`SEEN_GRID` grid: the same wherever the recording
    is moved to."""
    path = ws.traj - ws.traj[:, :1]
    return np.floor(np.concatenate([path[:, path.shape[1] // 2], path[:, -1]], -1) / SEEN_GRID).astype(np.int64)


def cell_keys(cells: np.ndarray) -> np.ndarray:
    """(M,) int64 hashes of (M, 4) grid cells (int64 arithmetic wraps; distinct cells collide with
    probability about 2^-64 per pair)."""
    return cells @ np.array([1, 0x9E3779B97F4A7C15 - 2**64, 0x632BE59BD9B4E019, 0x2545F4914F6CDD1D], np.int64)


def near_pairs(known: np.ndarray, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pairs (i, j) of rows ``cells[i]`` and ``known[j]`` ((M, 4) and (K, 4) grid cells) that lie
    in the same or a neighbouring cell in every coordinate (values less than a cell apart do: each of
    the 3^4 shifts is looked up in the sorted hashes)."""
    keys = cell_keys(known)
    order = np.argsort(keys, kind="stable")
    keys = keys[order]
    rows, cols = [], []
    for shift in itertools.product((-1, 0, 1), repeat=4):
        want = cell_keys(cells + np.array(shift, np.int64))
        lo, hi = np.searchsorted(keys, want, "left"), np.searchsorted(keys, want, "right")
        n = hi - lo
        i = np.repeat(np.arange(len(cells)), n)
        rows.append(i)
        cols.append(order[np.repeat(lo, n) + (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n))])
    return np.concatenate(rows), np.concatenate(cols)


def seen_agents(mine: WindowSet, ws: WindowSet) -> np.ndarray:
    """(M,) bool: which agents of ``ws`` are people of ``mine`` at the same moment of the same
    recording, found two ways: the first two positions within a grid cell (:func:`window_cells`), or,
    for an agent that goes further than :data:`SHAPE_CELLS`, the whole path relative to its first
    position within two cells at every step (:func:`path_cells` finds the candidates) where at least
    :data:`SHIFT_SUPPORT` people of its file (a file's id, over all its windows), and half of those
    whose paths match anywhere, are so matched with one shift between them (a copy moved by a
    constant moves everyone alike; people who only walk alike, e.g. in a simulation, lie at shifts of
    their own)."""
    i, _ = near_pairs(window_cells(mine), window_cells(ws))
    hit = np.zeros(ws.num_agents, bool)
    hit[i] = True
    far = np.abs(ws.traj[:, -1] - ws.traj[:, 0]).sum(-1) > SHAPE_CELLS * SEEN_GRID
    i, j = near_pairs(path_cells(mine), path_cells(ws)[far])
    i = np.flatnonzero(far)[i]
    path, known = ws.traj - ws.traj[:, :1], mine.traj - mine.traj[:, :1]
    same = np.abs(path[i] - known[j]).max((1, 2)) <= 2 * SEEN_GRID
    i, j = i[same], j[same]
    if not len(i):
        return hit
    # the shift of each matched pair on a SHIFT_CELLS grid, per file; a pair counts where the distinct
    # people (a file's id: one person's overlapping windows match one walker alike) matched at a shift
    # within a cell of its own number SHIFT_SUPPORT or more, and SHIFT_SHARE of the file's people
    # whose paths match anywhere (a copy moves them all alike; where everyone walks alike, as in a
    # simulation of one speed and heading, the matches spread over many shifts)
    shift = np.floor((ws.traj[i, 0] - mine.traj[j, 0]) / (SHIFT_CELLS * SEEN_GRID)).astype(np.int64)
    file_of = np.repeat(ws.file_index, ws.sizes)[i]
    person = np.unique(np.column_stack([np.repeat(ws.file_index, ws.sizes), ws.ped_ids]), axis=0,
                       return_inverse=True)[1].reshape(-1)[i]
    near = shift[:, None] + np.array(list(itertools.product((-1, 0, 1), repeat=2)))[None]  # (P, 9, 2)
    where = np.concatenate([near, np.broadcast_to(file_of[:, None, None], (len(i), 9, 1)),
                            np.zeros((len(i), 9, 1), np.int64)], -1).reshape(-1, 4)
    spread = np.unique(np.column_stack([cell_keys(where), np.repeat(person, 9)]), axis=0)
    keys, counts = np.unique(spread[:, 0], return_counts=True)  # distinct people around each (shift, file)
    own = cell_keys(np.column_stack([shift, file_of, np.zeros(len(i), np.int64)]))
    support = counts[np.searchsorted(keys, own)]
    matched = np.bincount(np.unique(np.column_stack([file_of, person]), axis=0)[:, 0], minlength=len(ws.files))
    hit[i[(support >= SHIFT_SUPPORT) & (support >= SHIFT_SHARE * matched[file_of])]] = True
    return hit


def counted_agents(ws: WindowSet) -> np.ndarray:
    """(M,) bool: the agents of ``ws`` that :func:`seen_share` counts, those that move
    (:data:`MOVING_CELLS`), or all where none does. Someone standing on the same spot of the same
    camera in a training recording would match without being the same moment (1 % of ETH/UCY val
    agents against their split's train files; of the moving ones, 0.06 % at most)."""
    moving = np.abs(ws.traj[:, 1] - ws.traj[:, 0]).sum(-1) > MOVING_CELLS * SEEN_GRID
    return moving if moving.any() else np.ones(ws.num_agents, bool)


def seen_mask(model_data: DataConfig, ws: WindowSet, data: DataConfig, phase: str) -> np.ndarray | None:
    """(M,) bool: which agents of ``ws`` (the ``phase`` windows of ``data``) a model of the data
    settings ``model_data`` has seen (:func:`seen_phases`, :func:`seen_agents`); the same split of a
    dataset whose phases are disjoint (:attr:`Dataset.disjoint_phases`): all or none by phase,
    without reading; None where the model's own files cannot be read (e.g. a dataset folder that
    was moved): nothing can be said."""
    seen = seen_phases(model_data, phase)
    same = (model_data.dataset == data.dataset and model_data.split == data.split
            and Path(model_data.root).resolve() == Path(data.root).resolve())
    if same and (phase in seen or dataset_class(data.dataset).disjoint_phases):
        return np.full(ws.num_agents, phase in seen)
    if ws.num_agents == 0:
        return np.zeros(0, bool)
    try:
        mine = load_phases(model_data, seen) if Path(model_data.root).is_dir() else None
    except (ConfigError, OSError, ValueError):
        mine = None
    if mine is None or len(mine) == 0:  # its data is gone (or was never windows): nothing can be said
        return None
    return seen_agents(mine, ws)


def seen_share(model_data: DataConfig, ws: WindowSet, data: DataConfig, phase: str) -> float | None:
    """The share of the agents of ``ws`` (the ``phase`` windows of ``data``) that a model of its own
    data settings ``model_data`` has seen (:func:`seen_mask`): the same person at the same moment,
    where they are or by the path they take wherever it was moved to, among the agents that
    :func:`counted_agents` counts (windows cached); None where nothing can be said."""
    hit = seen_mask(model_data, ws, data, phase)
    return None if hit is None else share_seen(hit, ws)


def share_seen(hit: np.ndarray, ws: WindowSet) -> float:
    """The share of the agents :func:`counted_agents` counts that ``hit`` (M,) marks (0 without agents)."""
    return float(hit[counted_agents(ws)].mean()) if ws.num_agents else 0.0


def data_source(data_cfg: DataConfig) -> str:
    """What messages call the data of ``data_cfg``: its dataset's :attr:`Dataset.source` (a folder's
    ``dataset.yaml``) and split, or where that cannot be read, its kind and root."""
    try:
        dataset = dataset_of(data_cfg)
    except (ConfigError, OSError, ValueError):
        return f"{data_cfg.dataset} at {data_cfg.root}"
    return dataset.source + (f" split {data_cfg.split}" if dataset.has_splits else "")


def with_data(cfg: Config, data: Any) -> Config:
    """``cfg`` with its data settings replaced by ``data`` (a model's config reading other files)."""
    return dataclasses.replace(cfg, data=data)


DATASETS: dict[str, Callable[[], Dataset]] = {}
#: the class of each ``data.dataset`` a config may name (the registered datasets and "folder")
KINDS: dict[str, type[Dataset]] = {}


def register_dataset(name: str, shipped: bool = True) -> Callable[[type], type]:
    """Class decorator: the class of configs with ``data.dataset: name``; a ``shipped`` one is also
    ``--dataset NAME`` (a folder dataset is given by its path instead)."""

    def add(cls: type) -> type:
        KINDS[name] = cls
        if shipped:
            DATASETS[name] = cls
        return cls

    return add


def dataset_class(kind: str) -> type[Dataset]:
    """The class of a config's ``data.dataset``."""
    if kind not in KINDS:
        raise ConfigError(f"data.dataset={kind!r}: not a dataset kind ({', '.join(KINDS)}); a dataset registered in "
                          "your own code (@register_dataset) is known where that code is imported: use the Python "
                          "API there (e.g. ssagcn.train_sampler)")
    return KINDS[kind]


def dataset_of(data_cfg: DataConfig) -> Dataset:
    """The dataset a config's data settings read (``data.dataset``, ``data.root``)."""
    return dataset_class(data_cfg.dataset).from_config(data_cfg)


def phase_files(data_cfg: DataConfig, phase: str) -> list[Path]:
    """The files of one phase of the dataset the config names (``data.dataset``, ``data.root``), as
    its class lays them out."""
    return dataset_class(data_cfg.dataset).phase_files(data_cfg, phase)


def load_split(
    data_cfg: DataConfig, phase: str, graph_cfg: GraphConfig | None = None, **kwargs
) -> WindowSet:
    """The windows of one phase of the config's dataset (see :func:`phase_files`)."""
    return load_phases(data_cfg, (phase,), graph_cfg, **kwargs)


def load_phases(
    data_cfg: DataConfig, phases: Sequence[str], graph_cfg: GraphConfig | None = None, **kwargs
) -> WindowSet:
    """The windows of the files of several phases together (e.g. train + val for a final refit)."""
    cut, rule = window_rule(data_cfg)  # the standard rule, after subsampling to the model's time step
    files = [f for phase in phases for f in phase_files(data_cfg, phase)]
    return load_windows(files, data_cfg, graph_cfg, cut=cut, rule=rule, **kwargs)


def list_datasets() -> list[str]:
    return list(DATASETS)
