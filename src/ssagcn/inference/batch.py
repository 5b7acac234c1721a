"""Forecast many recordings in one run: one output per input, named after it, in one folder.

:func:`predict_many` runs in this process; :func:`predict_many_distributed` spreads the same job
over processes (and machines) with Lightning's ``Trainer.predict`` (e.g. ``strategy="ddp"``), each
rank taking every ``world_size``-th input. Both are resumable: the folder's manifest
(``ssagcn_predict.json``) records the model (a SHA-256 of its config and weights) and the settings,
outputs are written atomically (one that exists is complete) and record their input's SHA-256,
so a rerun with the same model and settings skips the inputs whose output exists and was made
from the input as it is now (a scene folder's files are in the manifest's fingerprint too). An
input that fails (unreadable, malformed, a time step the model cannot use, nobody to forecast)
is reported and the others are still forecast.
"""

from __future__ import annotations

import glob
import hashlib
import json
import logging
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch

from ssagcn.config import ConfigError
from ssagcn.inference.predict import Predictor, read_scene
from ssagcn.io.atomic import atomic_write_text, remove_partial_writes
from ssagcn.io.checksums import sha256_file
from ssagcn.progress import progress
from ssagcn.provenance import version

log = logging.getLogger("ssagcn")

#: the track files a folder given as input contributes
TRACK_SUFFIXES = (".txt", ".csv", ".tsv")
FORMATS = ("csv", "json")
#: what an output folder records about the forecasts in it
MANIFEST = "ssagcn_predict.json"


def expand_inputs(spec: str | Path) -> list[Path]:
    """The recordings ``spec`` names: a folder (its ``.txt``/``.csv``/``.tsv`` files), a glob
    pattern (the files it matches) or one file; sorted by path. ValueError when it names none."""
    path = Path(spec)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in TRACK_SUFFIXES)
        what = f"no track files ({', '.join(TRACK_SUFFIXES)}) in the folder"
    elif glob.has_magic(str(spec)):
        files = sorted(Path(p) for p in glob.glob(str(spec)) if Path(p).is_file())
        what = "no file matches"
    elif path.is_file():
        return [path]
    else:
        raise ValueError(f"--input {spec}: no such file or folder")
    if not files:
        raise ValueError(f"--input {spec}: {what}")
    return files


@dataclass(frozen=True)
class PredictSettings:
    """The :meth:`Predictor.predict` settings applied to every input (``scene`` a scene folder or a
    shipped scene's name, :func:`ssagcn.inference.predict.read_scene`)."""

    samples: int = 20
    sampler: str | None = None
    seed: int = 0
    frame_step: float | None = None
    fps: float | None = None
    fill_gaps: bool = False
    scene: str | None = None
    units: str | None = None
    allow_mismatch: bool = False

    def __post_init__(self) -> None:
        # as Predictor.predict: a seed and a sampler are for samples, and none are drawn
        if self.samples == 0 and self.seed != 0:
            raise ConfigError(f"seed={self.seed!r} fixes the samples, and samples=0 asks for none: drop the seed, "
                              "or give samples > 0")
        if self.samples == 0 and self.sampler is not None:
            raise ConfigError(f"sampler {self.sampler!r} draws samples, and samples=0 asks for none: drop the "
                              "sampler, or give samples > 0")


@dataclass
class BatchReport:
    """What a batch did: outputs ``written`` and ``skipped`` (already there from an earlier run of
    the same model and settings), and ``failed`` inputs with the reason."""

    written: list[Path] = field(default_factory=list)
    skipped: list[Path] = field(default_factory=list)
    failed: dict[Path, str] = field(default_factory=dict)

    def summary(self) -> str:
        return (f"{len(self.written) + len(self.skipped) + len(self.failed)} input(s): {len(self.written)} written, "
                f"{len(self.skipped)} skipped (already done), {len(self.failed)} failed")


def output_path(source: Path, out_dir: Path, fmt: str) -> Path:
    """Where the forecast of ``source`` goes: ``out_dir/<its name without suffix>.<fmt>``."""
    return out_dir / f"{source.stem}.{fmt}"


def model_fingerprint(predictor: Predictor) -> str:
    """SHA-256 of the model's config and weights: the same for the same model wherever its file lies."""
    h = hashlib.sha256(json.dumps(predictor.cfg.to_dict(), sort_keys=True).encode())
    for name, tensor in predictor.model.state_dict().items():
        h.update(name.encode())
        h.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


def folder_fingerprint(folder: Path) -> str:
    """SHA-256 of the names and bytes of every file in ``folder`` (e.g. a scene's mask and homography)."""
    h = hashlib.sha256()
    for f in sorted(p for p in folder.rglob("*") if p.is_file()):
        h.update(str(f.relative_to(folder)).encode() + b"\0" + sha256_file(f).encode())
    return h.hexdigest()


def _manifest(predictor: Predictor, fmt: str, settings: PredictSettings) -> dict[str, Any]:
    scene = Path(settings.scene) if settings.scene is not None else None
    return {"ssagcn_version": version(), "model": predictor.name, "model_sha256": model_fingerprint(predictor),
            "format": fmt, "settings": asdict(settings),
            **({"scene_sha256": folder_fingerprint(scene)} if scene is not None and scene.is_dir() else {})}


def _flat(manifest: dict[str, Any]) -> dict[str, Any]:
    """A manifest's entries with ``settings.KEY`` for each setting."""
    return {**{k: v for k, v in manifest.items() if k != "settings"},
            **{f"settings.{k}": v for k, v in manifest.get("settings", {}).items()}}


def plan(predictor: Predictor, inputs: list[Path], out_dir: Path, fmt: str, settings: PredictSettings,
         resume: bool = True) -> tuple[list[Path], list[Path]]:
    """Check the job and prepare ``out_dir``: returns the inputs to forecast and the outputs kept.

    Refuses (ConfigError) two inputs of one output name, and a folder whose outputs another model
    or other settings made (``resume=False`` replaces them). Writes the manifest."""
    if fmt not in FORMATS:
        raise ConfigError(f"--format {fmt}: choose from {', '.join(FORMATS)}")
    seen: dict[Path, Path] = {}
    for source in inputs:
        out = output_path(source, out_dir, fmt)
        if out.resolve() == source.resolve():
            raise ConfigError(f"--out-dir {out_dir}: the forecast of {source} would replace it (same name and folder); "
                              "give another --out-dir")
        if out.name == MANIFEST:
            raise ConfigError(f"--input: {source} would be written to {out}, the folder's manifest; rename it")
        if out in seen:
            raise ConfigError(f"--input: {seen[out]} and {source} would both be written to {out}; "
                              "give inputs of distinct names")
        seen[out] = source
    manifest = _manifest(predictor, fmt, settings)
    path = out_dir / MANIFEST
    if resume and path.is_file():
        try:
            old = _flat(json.loads(path.read_text()))
        except ValueError:
            raise ConfigError(f"--out-dir {out_dir}: {MANIFEST} is not JSON; --no-resume replaces it") from None
        now = _flat(manifest)
        # a scene folder is the same scene by its contents (scene_sha256), however its path is written
        same_by_content = {"settings.scene"} if "scene_sha256" in now and "scene_sha256" in old else set()
        changed = [k for k in now if old.get(k) != now[k] and k not in same_by_content]
        if changed:
            raise ConfigError(f"--out-dir {out_dir}: holds forecasts of another model or settings (changed: "
                              f"{', '.join(changed)}); --no-resume replaces them, or give another --out-dir")
    elif resume:
        clash = next((o for o in seen if o.exists()), None)
        if clash is not None:
            raise ConfigError(f"--out-dir {out_dir}: {clash.name} exists but no {MANIFEST} says what made it; "
                              "--no-resume replaces it, or give another --out-dir")
    remove_partial_writes(out_dir)
    atomic_write_text(path, json.dumps(manifest, indent=1, allow_nan=False))
    # an output counts as done where it records the SHA-256 of its input as it is now
    done = [o for o, src in seen.items() if resume and o.is_file() and recorded_input(o) == sha256_file(src)]
    return [s for o, s in seen.items() if o not in done], done


def recorded_input(output: Path) -> str | None:
    """The input SHA-256 an output file records (:attr:`Forecast.input_sha256`), or None."""
    try:
        if output.suffix.lower() == ".json":
            doc = json.loads(output.read_text(encoding="utf-8"))
        else:
            with open(output, encoding="utf-8") as fh:
                first = fh.readline()
            doc = json.loads(first[1:]) if first.startswith("#") else {}
    except (OSError, ValueError):
        return None
    return doc.get("input_sha256") if isinstance(doc, dict) else None


def predict_one(predictor: Predictor, source: Path, out: Path, fmt: str, settings: PredictSettings,
                scene: Any = None) -> str | None:
    """Forecast ``source`` into ``out`` (written atomically); the error message if it failed."""
    kwargs = asdict(settings)
    kwargs["scene"] = scene
    kwargs["seed"] = settings.seed if settings.samples else None  # no seed where no sample is drawn
    try:
        fc = predictor.predict(source, **kwargs).require_pedestrians(str(source))
        fc.input_sha256 = sha256_file(source)
        (fc.to_csv if fmt == "csv" else fc.to_json)(out)
    except (ValueError, OSError) as err:  # a bad input: reported, the others go on
        out.unlink(missing_ok=True)  # an earlier forecast of it is not of the input as it is now
        return str(err) if str(source) in str(err) else f"{source}: {err}"
    return None


def _scene(predictor: Predictor, settings: PredictSettings) -> Any:
    """The scene ``settings`` names, read for ``predictor``'s model (:func:`read_scene`), or None."""
    if settings.scene is None:
        return None
    return read_scene(settings.scene, predictor.cfg)


def _report(inputs: list[Path], out_dir: Path, fmt: str, skipped: list[Path], errors: dict[Path, str]) -> BatchReport:
    report = BatchReport(skipped=skipped)
    for source in inputs:
        if source in errors:
            report.failed[source] = errors[source]
        else:
            report.written.append(output_path(source, out_dir, fmt))
    return report


def predict_many(predictor: Predictor, inputs: list[Path], out_dir: str | Path, fmt: str = "csv",
                 settings: PredictSettings = PredictSettings(), resume: bool = True) -> BatchReport:
    """Forecast every input into ``out_dir`` in this process, skipping the finished ones."""
    out_dir = Path(out_dir)
    todo, skipped = plan(predictor, inputs, out_dir, fmt, settings, resume)
    if skipped:
        log.info("%d input(s) already forecast in %s: skipped", len(skipped), out_dir)
    scene = _scene(predictor, settings)
    errors = {}
    for source in progress(todo, "forecasting recordings"):
        err = predict_one(predictor, source, output_path(source, out_dir, fmt), fmt, settings, scene)
        if err is not None:
            errors[source] = err
    return _report(todo, out_dir, fmt, skipped, errors)


class _Shard(torch.utils.data.IterableDataset):
    """The input indices of one rank, padded with -1 (no work) to the longest rank's count, so
    every rank runs as many steps as the others."""

    def __init__(self, n: int, rank: int, world: int):
        self.items = list(range(rank, n, world))
        self.items += [-1] * (-(-n // world) - len(self.items))
        self.rank = rank

    def __len__(self) -> int:
        return len(self.items)

    def __iter__(self):
        return iter(progress(self.items, "forecasting recordings (rank 0's share)") if self.rank == 0 else self.items)


def _lightning_module(predictor: Predictor, todo: list[Path], out_dir: Path, fmt: str, settings: PredictSettings):
    import lightning as L

    class BatchPredictModule(L.LightningModule):
        """Each rank forecasts its share of ``todo`` and writes the outputs; the errors are kept."""

        def __init__(self) -> None:
            super().__init__()
            self.errors: dict[Path, str] = {}
            self.scene = None

        def setup(self, stage: str) -> None:
            self.scene = _scene(predictor, settings)

        def predict_dataloader(self):
            shard = _Shard(len(todo), self.global_rank, self.trainer.world_size)
            return torch.utils.data.DataLoader(shard, batch_size=None)

        def predict_step(self, batch: Any, batch_idx: int) -> None:
            i = int(batch)
            if i < 0:
                return
            err = predict_one(predictor, todo[i], output_path(todo[i], out_dir, fmt), fmt, settings, self.scene)
            if err is not None:
                self.errors[todo[i]] = err

    return BatchPredictModule()


def predict_many_distributed(predictor: Predictor, inputs: list[Path], out_dir: str | Path, fmt: str = "csv",
                             settings: PredictSettings = PredictSettings(), resume: bool = True,
                             devices: int | str = 1, strategy: str = "auto", num_nodes: int = 1) -> BatchReport | None:
    """:func:`predict_many` over ``devices`` CPU processes per machine on ``num_nodes`` machines
    (Lightning's ``Trainer.predict``; ``strategy="ddp"`` launches the processes, re-running this
    command in each). The report, with every rank's failures, is returned on global rank 0 and
    None on the other ranks. The forecast computes on CPU."""
    import lightning as L

    from ssagcn.engine import check_devices

    if any(word in str(strategy) for word in ("spawn", "fork", "notebook")):
        # these start the processes from this one and hand it only rank 0's result, not every rank's failures
        raise ValueError(f"--strategy {strategy}: predict --out-dir runs its processes with --strategy ddp (each "
                         "re-runs the command); give --strategy ddp")
    check_devices(None, devices, strategy, num_nodes, use_distributed_sampler=False)  # before any file is written
    out_dir = Path(out_dir)
    # every process plans before any rank can write: Lightning starts the ranks, then none passes
    # the process group's setup until all have joined
    todo, skipped = plan(predictor, inputs, out_dir, fmt, settings, resume)
    if not todo:
        log.info("%d input(s) already forecast in %s: nothing to do", len(skipped), out_dir)
        return _report(todo, out_dir, fmt, skipped, {})
    module = _lightning_module(predictor, todo, out_dir, fmt, settings)
    trainer = L.Trainer(accelerator="cpu", devices=devices, strategy=strategy, num_nodes=num_nodes, logger=False,
                        enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False,
                        use_distributed_sampler=False)
    trainer.predict(module, return_predictions=False)
    errors = module.errors
    if trainer.world_size > 1:
        gathered: list[dict[Path, str]] = [{} for _ in range(trainer.world_size)]
        torch.distributed.all_gather_object(gathered, errors)
        errors = {k: v for part in gathered for k, v in part.items()}
        # leave no process group behind: torn down at interpreter exit, its gloo threads can abort the
        # process ("terminate called without an active exception", exit -6) after the work is done
        torch.distributed.destroy_process_group()
    if not trainer.is_global_zero:
        return None
    log.info("forecast %d input(s) on %d process(es)", len(todo), trainer.world_size)
    if skipped:
        log.info("%d input(s) already forecast in %s: skipped", len(skipped), out_dir)
    return _report(todo, out_dir, fmt, skipped, errors)
