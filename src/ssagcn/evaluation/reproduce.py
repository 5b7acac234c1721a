"""``ssagcn reproduce``: the paper's Tables 1, 3 (SDD), 4, 5, 6, 7 and Fig. 5 from shipped checkpoints
(``--retrain`` trains the missing ones first, resumably), written as Markdown and JSON.

Every model is one :class:`Variant`: config presets + overrides and a schedule. Headline models use
the full schedule (configs/base.yaml); ablation-only variants use ``configs/presets/ablation.yaml``
(a shorter schedule), and every table compares rows trained with the same schedule. All selection is
on val (checkpoints by val K=1 ADE); the tables are computed on test.
"""

from __future__ import annotations

import json
import logging
import statistics
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import torch

from ssagcn.io.atomic import atomic_write_text
from ssagcn.resources import CHECKPOINT_DIR, display_path
from ssagcn.data.datasets import EthUcy, StanfordDrone
from ssagcn.evaluation.benchmark import evaluate_dataset, results_markdown
from ssagcn.checkpoints import load_model
from ssagcn.config import CONFIG_DIR, SPLITS, load_config
from ssagcn.data.windows import WindowSet
from ssagcn.data.datasets import load_split
from ssagcn.data.batches import collate, size_sorted_chunks
from ssagcn.models.ssagcn import count_parameters
from ssagcn.evaluation.predictors import ConstantVelocity, ModelPredictor
from ssagcn.progress import progress

RESULTS_DIR = Path("results") / "reproduce"
ABLATION_DIR = CHECKPOINT_DIR / "ablations"
COLLISION_DISTANCE = 0.1  # metres (SoPhie's near-collision threshold)
log = logging.getLogger("ssagcn")
THETAS = (0.04, 0.06, 0.08, 0.10, 0.12, 0.14, 0.16)


@dataclass(frozen=True)
class Variant:
    """A trained model family, one checkpoint per split."""

    name: str
    label: str
    presets: tuple[str, ...] = ()
    overrides: tuple[str, ...] = ()
    ablation_schedule: bool = True
    checkpoint_dir: Path | None = None  # default ABLATION_DIR / name

    def checkpoint(self, split: str) -> Path:
        """The shipped model of ``split``."""
        return (self.checkpoint_dir or ABLATION_DIR / self.name) / f"{split}.pt"

    def retrained(self, run_dir: Path, split: str) -> Path:
        """The model of ``split`` that ``reproduce --retrain`` trains under ``run_dir`` (never into the
        package: an installed one keeps its shipped files)."""
        return run_dir / self.name / split / "model.pt"

    def layers(self) -> list[Path]:
        names = list(self.presets) + (["ablation"] if self.ablation_schedule else [])
        return [CONFIG_DIR / "presets" / f"{p}.yaml" for p in names]


def _fssa(speed: bool, direction: bool, distance: bool) -> Variant:
    tag = "".join("1" if f else "0" for f in (speed, direction, distance))
    return Variant(
        f"fssa_{tag}", f"speed {'✓' if speed else '×'} / direction {'✓' if direction else '×'} / distance {'✓' if distance else '×'}",
        overrides=(f"graph.use_speed={str(speed).lower()}", f"graph.use_direction={str(direction).lower()}",
                   f"graph.use_distance={str(distance).lower()}"),
    )


VARIANTS: dict[str, Variant] = {
    v.name: v
    for v in [
        Variant("ssagcn", "SSAGCN (scene, every step)", presets=("scene",), ablation_schedule=False,
                checkpoint_dir=CHECKPOINT_DIR / "scene"),
        Variant("wo_sen", "SSAGCN-w/o-sen (no scene)", ablation_schedule=False, checkpoint_dir=CHECKPOINT_DIR),
        Variant("wo_seq", "SSAGCN-w/o-seq (scene, last step only)", presets=("scene_last",), ablation_schedule=False,
                checkpoint_dir=CHECKPOINT_DIR / "scene_last"),
        Variant("wo_ssa", "SSAGCN-w/o-ssa (plain complete graph)", ablation_schedule=False,
                overrides=("graph.kernel=plain", "graph.normalization=symmetric", "graph.theta=1.0"),
                checkpoint_dir=CHECKPOINT_DIR / "wo_ssa"),
        Variant("stgcnn_kernel", "Social-STGCNN kernel", overrides=("graph.kernel=stgcnn", "graph.normalization=laplacian", "graph.theta=1.0")),
        *[_fssa(s, d, l) for s in (False, True) for d in (False, True) for l in (False, True)],
        *[Variant(f"theta_{t:.2f}", f"θ = {t:.2f}", overrides=(f"graph.theta={t}",)) for t in THETAS if t != 0.10],
    ]
}
VARIANTS["theta_0.10"] = VARIANTS["fssa_111"]  # the ablation-schedule reference model (all factors, θ = 0.10)

PAPER_TABLE1 = {  # (K=1, K=20) ADE/FDE per split and avg, paper Table 1
    "ssagcn": ("0.30/0.59 0.22/0.42 0.25/0.47 0.20/0.39 0.14/0.28 0.22/0.43", "0.21/0.38 0.11/0.19 0.14/0.25 0.12/0.22 0.09/0.15 0.13/0.24"),
    "wo_sen": ("0.50/0.87 0.31/0.49 0.35/0.72 0.27/0.45 0.24/0.36 0.33/0.58", "0.27/0.46 0.20/0.27 0.26/0.43 0.17/0.34 0.16/0.28 0.21/0.36"),
    "wo_seq": ("0.45/0.76 0.29/0.52 0.35/0.68 0.25/0.43 0.26/0.40 0.32/0.51", "0.26/0.41 0.18/0.27 0.24/0.41 0.18/0.33 0.15/0.26 0.20/0.34"),
    "wo_ssa": ("0.38/0.63 0.25/0.48 0.26/0.53 0.22/0.42 0.23/0.36 0.27/0.49", "0.23/0.41 0.17/0.26 0.19/0.36 0.17/0.30 0.12/0.21 0.18/0.31"),
}
PAPER_TABLE4 = {"gt": "0.000 0.092 0.124 0.000 0.732 0.189", "cv": "3.137 1.568 1.242 3.776 3.631 2.670",
                "ssagcn": "1.145 0.573 0.277 0.634 1.428 0.811"}
PAPER_TABLE5 = {"stgcnn_kernel": "0.81/1.58 0.47/0.76 0.53/0.95 0.38/0.60 0.32/0.53 0.50/0.88",
                "fssa_111": "0.81/1.24 0.37/0.59 0.50/0.89 0.38/0.62 0.31/0.51 0.47/0.77"}
PAPER_TABLE6 = {"fssa_000": "0.33/0.58", "fssa_100": "0.31/0.57", "fssa_010": "0.30/0.56", "fssa_001": "0.31/0.54",
                "fssa_110": "0.28/0.50", "fssa_101": "0.27/0.51", "fssa_011": "0.25/0.47", "fssa_111": "0.22/0.43"}
PAPER_TABLE7 = {"params": {"ssagcn": 7578, "stgcnn": 7563},
                "seconds": {"ssagcn": "5.00 4.58 17.10 6.63 9.62 8.59", "stgcnn": "4.63 4.54 19.54 6.75 9.74 9.04"}}

TABLES: dict[str, list[str]] = {
    "table1": ["ssagcn", "wo_sen", "wo_seq", "wo_ssa"],
    "table4": ["wo_sen"],
    "table5": ["stgcnn_kernel", "fssa_111"],
    "table6": [f"fssa_{a}{b}{c}" for a in "01" for b in "01" for c in "01"],
    "fig5": [f"theta_{t:.2f}" for t in THETAS],
    "table7": ["wo_sen", "stgcnn_kernel"],
    "table3": [],  # SDD: checkpoints/sdd.pt, sdd_purposive.pt and sdd_goal.pt (see retrain_sdd)
    # the qualitative figures (ssagcn.evaluation.figures), from the shipped zara1, zara1_purposive, sdd and sdd_goal models
    "fig6": [],
    "fig7": [],
    "fig8": [],
}


# ----------------------------------------------------------------------------- training


def seconds_per_epoch(split: str) -> float:
    """Rough CPU cost of one epoch on one thread (0.22 ms per training window, measured here)."""
    cfg = load_config(CONFIG_DIR / f"{split}.yaml")
    return 2.2e-4 * len(load_split(cfg.data, "train")) + 0.5


def plan(names: Sequence[str], splits: Sequence[str], run_dir: Path, force: bool = False) -> list[tuple[Variant, str]]:
    """(variant, split) pairs not yet retrained under ``run_dir`` (all with ``force``)."""
    out, seen = [], set()
    for name in names:
        v = VARIANTS[name]
        for split in splits:
            key = str(v.retrained(run_dir, split))
            if key in seen:
                continue
            seen.add(key)
            if force or not v.retrained(run_dir, split).is_file():
                if all(layer.is_file() for layer in v.layers()):
                    out.append((v, split))
    return out


def retrain(todo: list[tuple[Variant, str]], run_dir: Path, progress: bool = True) -> None:
    """Train each (variant, split) into ``run_dir/<variant>/<split>/`` (its ``model.pt``, read by the
    tables in place of the shipped one), resuming from its ``checkpoints/last.ckpt``."""
    from ssagcn.training.trainer import train

    estimate = 0.0
    for v, split in todo:
        cfg = load_config(CONFIG_DIR / f"{split}.yaml", list(v.overrides), layers=v.layers())
        estimate += cfg.train.epochs * seconds_per_epoch(split)
    log.info(f"retraining {len(todo)} models: about {estimate / 60:.0f} min on one CPU thread")
    for i, (v, split) in enumerate(todo, 1):
        cfg = load_config(CONFIG_DIR / f"{split}.yaml", list(v.overrides), layers=v.layers())
        log.info(f"[{i}/{len(todo)}] {v.name} on {split} ({cfg.train.epochs} epochs)")
        train(cfg, v.retrained(run_dir, split).parent, progress=progress, export_path=v.retrained(run_dir, split))


def sdd_models(run_dir: Path | None = None) -> dict[str, Path]:
    """Table 3's models, by row: the shipped ``sdd``, ``sdd_purposive`` and ``sdd_goal`` files, or
    each one ``reproduce --retrain`` trained under ``run_dir`` (``<row>/model.pt``) where there is one."""
    from ssagcn.data.datasets.sdd import SDD_CHECKPOINT, SDD_GOAL_CHECKPOINT, SDD_PURPOSIVE_CHECKPOINT

    shipped = {"ssagcn": SDD_CHECKPOINT, "ssagcn_purposive": SDD_PURPOSIVE_CHECKPOINT,
               "ssagcn_goal": SDD_GOAL_CHECKPOINT}
    if run_dir is None:
        return shipped
    return {row: retrained if (retrained := sdd_retrained(run_dir)[row]).is_file() else file
            for row, file in shipped.items()}


def sdd_retrained(run_dir: Path) -> dict[str, Path]:
    """Where ``reproduce --retrain`` writes Table 3's models under ``run_dir``."""
    return {"ssagcn": run_dir / "sdd" / "model.pt", "ssagcn_purposive": run_dir / "sdd_purposive" / "model.pt",
            "ssagcn_goal": run_dir / "sdd_goal" / "model.pt"}


def retrain_sdd(run_dir: Path, progress: bool = True) -> None:
    """Train Table 3's SDD models under ``run_dir`` (:func:`sdd_retrained`; each resumable, each one
    present kept): ``sdd/model.pt``, then on it its learned samplers ``sdd_purposive/model.pt`` and
    ``sdd_goal/model.pt`` (one run per seed of ``sdd.SDD_GOAL_SEEDS`` with
    ``sdd.SDD_GOAL_TRAIN_SETTINGS`` under ``sdd_goal/seed<s>``, merged into one ensemble as ``ssagcn
    merge-goal`` does, then given the test-time settings ``sdd.SDD_GOAL_SAMPLER_SETTINGS``, as
    ``ssagcn set-sampler``)."""
    from ssagcn.checkpoints import load_model, save_model, with_sampler_settings
    from ssagcn.training import stage_config, train_sampler
    from ssagcn.training.goal import merge_command, merge_goal_models
    from ssagcn.data.datasets.sdd import SDD_CONFIG, SDD_GOAL_SAMPLER_SETTINGS, SDD_GOAL_SEEDS, SDD_GOAL_TRAIN_SETTINGS
    from ssagcn.training import TrajectoryDataModule, train

    sdd = StanfordDrone()
    files = sdd_retrained(run_dir)
    base = files["ssagcn"]
    if not base.is_file():
        cfg = load_config(SDD_CONFIG)
        log.info(f"[sdd] training {cfg.train.epochs} epochs on SDD train")
        train(cfg, base.parent, datamodule=TrajectoryDataModule(cfg, dataset=sdd), export_path=base, progress=progress)
    if not files["ssagcn_purposive"].is_file():
        cfg = stage_config(load_model(base)[1])
        log.info(f"[sdd] training the purposive sampler, {cfg.train.epochs} epochs")
        train_sampler(base, TrajectoryDataModule(cfg, dataset=sdd), cfg, files["ssagcn_purposive"].parent,
                      export_path=files["ssagcn_purposive"], progress=progress)
    if not files["ssagcn_goal"].is_file():
        runs, base_cfg = [], load_model(base)[1]
        for seed in SDD_GOAL_SEEDS:
            cfg = stage_config(base_cfg, overrides=[*SDD_GOAL_TRAIN_SETTINGS, f"train.seed={seed}"], kind="goal")
            trained = files["ssagcn_goal"].parent / f"seed{seed}" / "model.pt"
            if not trained.is_file():
                log.info(f"[sdd] training the goal sampler, seed {seed}, {cfg.train.epochs} epochs")
                train_sampler(base, TrajectoryDataModule(cfg, dataset=sdd), cfg, trained.parent, export_path=trained,
                              progress=progress)
            runs.append(trained)
        source = runs[0]
        if len(runs) > 1:
            source = files["ssagcn_goal"].parent / "merged.pt"
            model, cfg, meta = merge_goal_models(runs)
            save_model(model, cfg, source, {**meta, "command": merge_command(runs, source)})
        model, cfg, meta = with_sampler_settings(source, list(SDD_GOAL_SAMPLER_SETTINGS))
        save_model(model, cfg, files["ssagcn_goal"], meta)


# ----------------------------------------------------------------------------- metrics


def collision_rate(traj: torch.Tensor, mask: torch.Tensor, threshold: float = COLLISION_DISTANCE) -> tuple[int, int]:
    """Pedestrians that come closer than ``threshold`` to another pedestrian of the same window at the
    same predicted step, and all pedestrians: ``traj`` (B, P, N, 2), ``mask`` (B, N)."""
    d = (traj[:, :, :, None] - traj[:, :, None, :]).norm(dim=-1)  # (B, P, N, N)
    pair = mask[:, None, :, None] & mask[:, None, None, :]
    pair = pair & ~torch.eye(mask.shape[-1], dtype=torch.bool)
    hit = ((d < threshold) & pair).any(dim=-1).any(dim=1) & mask  # (B, N)
    return int(hit.sum()), int(mask.sum())


def sdd_table3(seeds: Sequence[int] = (0, 1, 2), run_dir: Path | None = None) -> tuple[str, dict[str, Any]]:
    """Paper Table 3 (SDD): the ``sdd`` model (the paper's random sampling), the same model with its
    learned purposive and goal samplers where present (:func:`sdd_models`: shipped, or retrained
    under ``run_dir``), and the CV baselines on SDD test, as (markdown, results)."""
    files = sdd_models(run_dir)
    models = {row: str(f) for row, f in files.items() if row == "ssagcn" or f.is_file()}
    results = evaluate_dataset(StanfordDrone(), models, phase="test", seeds=seeds)
    return results_markdown(results), results


def collisions(ws: WindowSet, model_pred: ModelPredictor, obs_len: int, sampler: str, seeds: Sequence[int], k: int = 20) -> dict[str, Any]:
    """Table 4 percentages: ground truth, constant velocity, the model's mean, and the model's K
    samples (each sample index is one forecast of the whole window; the rate is averaged over the
    K samples and then over seeds)."""
    counts = {"gt": [0, 0], "cv": [0, 0], "ssagcn_mean": [0, 0]}
    sample_rates = []
    cv = ConstantVelocity(ws.traj.shape[1] - obs_len)
    for seed in seeds:
        gen = torch.Generator().manual_seed(seed)
        hits = total = 0
        for chunk in size_sorted_chunks(ws, 128):
            b = collate(ws, chunk, obs_len)
            point, samples, _ = model_pred.predict(b, obs_len, k, sampler, gen)
            if seed == seeds[0]:
                for key, traj in (("gt", b.traj[:, obs_len:]), ("cv", cv.predict(b, obs_len, 1, sampler, gen).point),
                                  ("ssagcn_mean", point)):
                    h, n = collision_rate(traj, b.mask)
                    counts[key][0] += h
                    counts[key][1] += n
            for s in samples:
                h, n = collision_rate(s, b.mask)
                hits, total = hits + h, total + n
        sample_rates.append(100.0 * hits / total)
    out = {key: 100.0 * h / n for key, (h, n) in counts.items()}
    out["ssagcn_samples"] = statistics.fmean(sample_rates)
    out["ssagcn_samples_std"] = statistics.pstdev(sample_rates)
    return out


def inference_time(model_file: Path, split: str, k: int = 20, repeat: int = 3) -> dict[str, float]:
    """Whole test split, one thread: forward only, and forward + K samples (adjacency included)."""
    model, cfg, _ = load_model(model_file)
    ws = load_split(cfg.data, "test")
    batches = [collate(ws, c, cfg.data.obs_len) for c in size_sorted_chunks(ws, 128)]
    pred = ModelPredictor(model)

    def forward() -> None:  # in the no-autograd mode of the sampled run (ModelPredictor)
        with torch.inference_mode():
            for b in batches:
                model(b.traj[:, : cfg.data.obs_len], b.mask)

    def sampled() -> None:
        gen = torch.Generator().manual_seed(0)
        for b in batches:
            pred.predict(b, cfg.data.obs_len, k, cfg.eval.sampler, gen)

    def best(fn: Callable[[], None]) -> float:
        times = []
        for _ in range(repeat):
            t = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t)
        return min(times)

    return {"forward_s": best(forward), "k20_s": best(sampled), "parameters": count_parameters(model)}


# ----------------------------------------------------------------------------- tables


def _fmt(res: dict | None, a: str, f: str) -> str:
    if not res:
        return "-"
    m, s = res["mean"], res["std"]
    spread = max(s.get(a, 0), s.get(f, 0))
    return f"{m[a]:.2f} / {m[f]:.2f}" + (f" ±{spread:.3f}" if spread > 0 else "")


def _paper_for(cells: list[str], splits: Sequence[str]) -> list[str]:
    """A paper row's per-split cells (all five splits, then the average) for the ``splits`` shown,
    then its average, so that every cell stands under its own split."""
    if len(cells) != len(SPLITS) + 1:
        return cells
    return [cells[SPLITS.index(s)] for s in splits] + [cells[-1]]


def _paper_cells(text: str) -> list[str]:
    return [c.replace("/", " / ") for c in text.split()]


def _variant_pattern(v: Variant, splits: Sequence[str], run_dir: Path | None) -> str:
    """The model file of ``v`` with ``{split}`` for each split: retrained under ``run_dir`` where every
    split of ``splits`` is (``reproduce --retrain``), else shipped."""
    if run_dir is not None and all(v.retrained(run_dir, s).is_file() for s in splits):
        return str(v.retrained(run_dir, "{split}"))
    return str(v.checkpoint("{split}"))


def _evaluate_variants(names: Sequence[str], splits: Sequence[str], seeds: Sequence[int],
                       run_dir: Path | None = None) -> dict[str, Any]:
    models = {n: _variant_pattern(VARIANTS[n], splits, run_dir) for n in names}
    present = {n: p for n, p in models.items() if all(Path(p.format(split=s)).is_file() for s in splits)}
    if not present:
        return {"splits": {}, "average": {}, "missing": sorted(models)}
    log.info("evaluating %s on %s, seeds %s", ", ".join(present), ", ".join(splits), list(seeds))
    res = evaluate_dataset(EthUcy(), present, splits, seeds=seeds)
    res["missing"] = sorted(set(models) - set(present))
    return res


def _label(name: str) -> str:
    if name.startswith("theta_"):
        return f"θ = {name.split('_')[1]}"
    return VARIANTS[name].label if name in VARIANTS else name


def table_rows(res: dict, names: Sequence[str], splits: Sequence[str], paper: dict[str, str] | None,
               proto: tuple[str, str], label: str) -> list[str]:
    a, f = proto
    lines = [f"| model | {label} | " + " | ".join(splits) + " | avg |", "|---|---|" + "---|" * (len(splits) + 1)]
    for n in names:
        cells = [_fmt(res["splits"].get(s, {}).get(n), a, f) for s in splits] + [_fmt(res.get("average", {}).get(n), a, f)]
        lines.append(f"| {_label(n)} | ours | " + " | ".join(cells) + " |")
        if paper and n in paper:
            lines.append(f"| {_label(n)} | paper | " + " | ".join(_paper_for(_paper_cells(paper[n]), splits)) + " |")
    return lines


def reproduce(out_dir: Path = RESULTS_DIR, splits: Sequence[str] = SPLITS, seeds: Sequence[int] = (0, 1, 2),
              only: Sequence[str] | None = None, run_dir: Path | None = None,
              command: str = "ssagcn reproduce") -> dict[str, Any]:
    """Write ``<table>.md`` and ``<table>.json`` for every table (each naming ``command``); returns all
    results. The models are the shipped ones, or where ``run_dir`` holds one retrained by
    ``reproduce --retrain`` (:func:`_variant_pattern`, :func:`sdd_models`), that one, as each table says."""
    out_dir.mkdir(parents=True, exist_ok=True)
    results: dict[str, Any] = {}
    wanted = list(only or TABLES)
    retrained = sorted({n for t in wanted for n in TABLES[t] if run_dir is not None
                        and _variant_pattern(VARIANTS[n], splits, run_dir) != str(VARIANTS[n].checkpoint("{split}"))})
    if run_dir is not None and "table3" in wanted:
        shipped = sdd_models()
        retrained += [row for row, f in sdd_models(run_dir).items() if f != shipped[row]]
    origin = (f"Retrained under `{display_path(run_dir)}` by `--retrain`: {', '.join(retrained)}; the other rows are the "
              "shipped models." if retrained else "The shipped models.")
    header = (f"Generated by `{command}` on the test splits, seeds {list(seeds)}; ADE / FDE in metres; "
              f"± = larger std over seeds. Checkpoints selected on val. {origin}\n\n")

    def write(name: str, markdown: str, data: dict[str, Any]) -> None:
        # a results dict names its command and origin; Table 7's maps each model to its timings
        keep = name == "table7"
        _write(out_dir, name, markdown, data if keep else {"command": command, "retrained": retrained, **data})

    if "table1" in wanted:
        names = TABLES["table1"]
        res = _evaluate_variants(names, splits, seeds, run_dir)
        md = [header, "## Table 1 (a): K=1 (Gaussian mean)\n"]
        md += table_rows(res, names + ["cv"], splits, {k: v[0] for k, v in PAPER_TABLE1.items()}, ("ade", "fde"), "source")
        md += ["", "## Table 1 (b): K=20, per-agent best (the paper's protocol)\n"]
        md += table_rows(res, names + ["cv_sampled"], splits, {k: v[1] for k, v in PAPER_TABLE1.items()}, ("min_ade", "min_fde"), "source")
        md += ["", "## Table 1 (b'): K=20, joint best (one sample index per window; not in the paper)\n"]
        md += table_rows(res, names + ["cv_sampled"], splits, None, ("joint_ade", "joint_fde"), "source")
        if res.get("missing"):
            md += ["", f"Missing checkpoints (run `ssagcn reproduce --retrain`): {', '.join(res['missing'])}"]
        results["table1"] = res
        write("table1", "\n".join(md), res)

    for name, title, paper, k_note in (
        ("table5", "Table 5: Social-STGCNN kernel vs social soft attention (same model, same ablation schedule)", PAPER_TABLE5, ""),
        ("table6", "Table 6: factors of the social soft attention function (ablation schedule)", None, ""),
        ("fig5", "Fig. 5: theta (ablation schedule)", None, ""),
    ):
        if name not in wanted:
            continue
        names = TABLES[name]
        res = _evaluate_variants(names, splits, seeds, run_dir)
        md = [header, f"## {title}\n", "K=1:\n"]
        md += table_rows(res, names, splits, None, ("ade", "fde"), "source")
        md += ["", "K=20 per-agent:\n"]
        md += table_rows(res, names, splits, paper if name == "table5" else None, ("min_ade", "min_fde"), "source")
        md += ["", "K=20 joint:\n"]
        md += table_rows(res, names, splits, None, ("joint_ade", "joint_fde"), "source")
        if name == "table6":
            md += ["", "Paper Table 6 (average ADE / FDE, the paper does not say at which K): "
                   + "; ".join(f"{VARIANTS[n].label}: {v}" for n, v in PAPER_TABLE6.items())]
        if name == "fig5" and res.get("average"):
            _plot_theta(res, out_dir / "fig5_theta.png")
            md += ["", "![theta](fig5_theta.png)"]
        if res.get("missing"):
            md += ["", f"Missing checkpoints (run `ssagcn reproduce --retrain`): {', '.join(res['missing'])}"]
        results[name] = res
        write(name, "\n".join(md), res)

    if "table4" in wanted:
        per_split = {}
        for split in progress(splits, "table4 collisions"):
            log.info("table4: collisions on %s", split)
            model, cfg, _ = load_model(Path(_variant_pattern(VARIANTS["wo_sen"], splits, run_dir).format(split=split)))
            ws = load_split(cfg.data, "test")
            per_split[split] = collisions(ws, ModelPredictor(model), cfg.data.obs_len, cfg.eval.sampler, seeds)
        keys = ["gt", "cv", "ssagcn_mean", "ssagcn_samples"]
        avg = {k: statistics.fmean(per_split[s][k] for s in splits) for k in keys}
        md = [header, f"## Table 4: near-collisions (% of pedestrians closer than {COLLISION_DISTANCE} m to another at the same step)\n",
              "Rule: within each test window, a pedestrian counts once if at any of the 12 predicted steps it is closer "
              f"than {COLLISION_DISTANCE} m to any other pedestrian of the window in the same forecast (ground truth; constant "
              "velocity; our mean; each of our 20 samples as one forecast of the whole window, averaged over samples and "
              "seeds). Model: the shipped no-scene checkpoints.\n",
              "| source | " + " | ".join(splits) + " | avg |", "|---|" + "---|" * (len(splits) + 1)]
        labels = {"gt": "ground truth", "cv": "constant velocity", "ssagcn_mean": "ours, mean (K=1)", "ssagcn_samples": "ours, K=20 samples"}
        for k in keys:
            md.append(f"| {labels[k]} | " + " | ".join(f"{per_split[s][k]:.3f}" for s in splits) + f" | {avg[k]:.3f} |")
        for k, label in (("gt", "paper: GT"), ("cv", "paper: Linear"), ("ssagcn", "paper: SSAGCN")):
            md.append(f"| {label} | " + " | ".join(_paper_for(PAPER_TABLE4[k].split(), splits)) + " |")
        res = {"splits": per_split, "average": avg, "threshold_m": COLLISION_DISTANCE}
        results["table4"] = res
        write("table4", "\n".join(md), res)

    if "table3" in wanted:
        if sdd_models(run_dir)["ssagcn"].is_file():
            md, res = sdd_table3(seeds, run_dir)
            results["table3"] = res
            write("table3", f"Generated by `{command}`. {origin}\n\n{md}", res)

    if {"fig6", "fig7", "fig8"} & set(wanted):
        from ssagcn.evaluation.figures import paper_figures

        log.info("figures 6-8: distributions, graphs, SDD on the scene")
        res = paper_figures(out_dir)
        md = [header, "## Figures 6-8 (qualitative; windows chosen by the fixed rules of ssagcn.evaluation.figures)\n",
              f"- Fig. 6 `fig6_distributions.png`: {res['fig6']['split']} test window {res['fig6']['window']} "
              f"({res['fig6']['file']}), models {', '.join(res['fig6']['models'])}, K={res['samples']}, seed {res['seed']}.",
              "- Fig. 7 `fig7_graph.png`: the same window's graph at the last observed step, the model's social soft "
              "attention beside the Social-STGCNN kernel.",
              f"- Fig. 8 `fig8_sdd_scene.png`: SDD test window {res['fig8']['window']} of {res['fig8']['video']} on its "
              f"reference frame, models {', '.join(res['fig8']['models'])}."]
        results["figures"] = res
        write("figures", "\n".join(md), res)

    if "table7" in wanted:
        rows = {}
        for name in TABLES["table7"]:
            v = VARIANTS[name]
            pattern = _variant_pattern(v, splits, run_dir)
            if all(Path(pattern.format(split=s)).is_file() for s in splits):
                rows[name] = {s: inference_time(Path(pattern.format(split=s)), s) for s in splits}
        md = [header, "## Table 7: parameters and inference time (whole test split, one CPU thread, this machine)\n",
              "| model | params | " + " | ".join(f"{s} fwd / K=20" for s in splits) + " | avg fwd / K=20 |",
              "|---|---|" + "---|" * (len(splits) + 1)]
        for name, per in rows.items():
            f = [per[s]["forward_s"] for s in splits]
            k = [per[s]["k20_s"] for s in splits]
            md.append(f"| {VARIANTS[name].label} | {per[splits[0]]['parameters']:,} | "
                      + " | ".join(f"{a:.3f} s / {b:.3f} s" for a, b in zip(f, k))
                      + f" | {statistics.fmean(f):.3f} s / {statistics.fmean(k):.3f} s |")
        md.append("| paper: SSAGCN (their hardware) | 7,578 | " + " | ".join(_paper_for(PAPER_TABLE7["seconds"]["ssagcn"].split(), splits)) + " |")
        md.append("| paper: Social-STGCNN (their hardware) | 7,563 | " + " | ".join(_paper_for(PAPER_TABLE7["seconds"]["stgcnn"].split(), splits)) + " |")
        results["table7"] = rows
        write("table7", "\n".join(md), rows)
    return results


def _plot_theta(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    from ssagcn.evaluation.plots import save_figure

    names = [n for n in TABLES["fig5"] if n in res["average"]]
    thetas = [float(n.split("_")[1]) for n in names]
    fig = Figure(figsize=(6, 3.5))
    ax = fig.add_subplot(1, 1, 1)
    for key, label in (("ade", "K=1 ADE"), ("min_ade", "K=20 per-agent ADE"), ("joint_ade", "K=20 joint ADE")):
        m = [res["average"][n]["mean"][key] for n in names]
        s = [res["average"][n]["std"][key] for n in names]
        ax.errorbar(thetas, m, yerr=s, marker="o", label=label, capsize=3)
    ax.set_xlabel("θ (self weight on the diagonal)")
    ax.set_ylabel("average ADE over 5 splits (m)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)


def _write(out_dir: Path, name: str, markdown: str, data: Any) -> None:
    atomic_write_text(out_dir / f"{name}.md", markdown + "\n")
    atomic_write_text(out_dir / f"{name}.json", json.dumps(data, indent=1, default=float, allow_nan=False))
    print(markdown, "\n", flush=True)
    log.info("written to %s", out_dir / f"{name}.md")
