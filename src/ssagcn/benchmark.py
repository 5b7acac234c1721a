"""ETH/UCY benchmark: shipped checkpoints and baselines on the five leave-one-out splits, over
seeds, into one JSON results file and a Markdown table."""

from __future__ import annotations

import dataclasses
import json
import statistics
from pathlib import Path
from typing import Any, Sequence

from .atomic import atomic_write_text
from .checkpoints import load_model
from .config import CONFIG_DIR, SPLITS, Config, ConfigError, DataConfig, check_compatible, load_config
from .datasets import FolderDataset
from .resources import BASELINE_DIR, CHECKPOINT_DIR, display_path  # noqa: F401 (CHECKPOINT_DIR re-exported)
from .provenance import version
from .zoo import model_label
from .data import WindowSet, load_split
from .evaluation import evaluate_seeds
from .predictors import ConstantVelocity, ModelPredictor
from .scene import scene_bank

#: the sampled constant-velocity baseline's noise, chosen on each split's val (``ssagcn select-cv-noise``)
CV_NOISE_FILE = BASELINE_DIR / "eth_ucy_cv_noise.json"
METRICS = ("ade", "fde", "min_ade", "min_fde", "joint_ade", "joint_fde")

PROTOCOLS = {
    "k1": "K=1: the Gaussian mean (deterministic).",
    "per_agent": "K=20 per-agent: min over 20 samples for each agent, ADE and FDE minimised separately "
    "(the paper's and Social-STGCNN's protocol).",
    "joint": "K=20 joint: per window the one sample index with the lowest mean ADE over its agents; "
    "ADE and FDE of that sample.",
}

HEADING_GRID = (0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4)
SPEED_GRID = (0.0, 0.1, 0.2, 0.3, 0.4)


def select_cv_noise(
    val: WindowSet, obs_len: int, pred_len: int, k: int = 20, seed: int = 0,
    heading_grid: Sequence[float] = HEADING_GRID, speed_grid: Sequence[float] = SPEED_GRID,
) -> dict[str, Any]:
    """Grid-search the sampled constant-velocity noise on a val split, separately for the per-agent
    and the joint protocol (lowest ADE, then FDE)."""
    grid = []
    for h in heading_grid:
        for s in speed_grid:
            if h == s == 0:
                continue
            m = evaluate_seeds(ConstantVelocity(pred_len, h, s), val, obs_len, k, "independent", [seed])["mean"]
            grid.append({"heading_std": h, "speed_std": s, **m})
    best_pa = min(grid, key=lambda r: (r["min_ade"], r["min_fde"]))
    best_joint = min(grid, key=lambda r: (r["joint_ade"], r["joint_fde"]))
    pick = lambda r: {"heading_std": r["heading_std"], "speed_std": r["speed_std"]}  # noqa: E731
    return {"per_agent": pick(best_pa), "joint": pick(best_joint), "grid": grid}


def _average(per_split: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Unweighted mean over splits; spread is the std over seeds of the per-seed split average."""
    splits = list(per_split)
    n_seeds = len(per_split[splits[0]]["per_seed"])
    keys = per_split[splits[0]]["mean"].keys()
    mean = {m: statistics.fmean(per_split[s]["mean"][m] for s in splits) for m in keys}
    seed_avgs = [{m: statistics.fmean(per_split[s]["per_seed"][i][m] for s in splits) for m in keys} for i in range(n_seeds)]
    std = {m: statistics.pstdev([r[m] for r in seed_avgs]) for m in keys}
    return {"mean": mean, "std": std}


def evaluate_benchmark(
    splits: Sequence[str] = SPLITS,
    seeds: Sequence[int] = (0, 1, 2),
    phase: str = "test",
    samples: int = 20,
    sampler: str | None = None,
    cv_noise: dict[str, Any] | None = None,
    models: dict[str, str] | None = None,
) -> dict[str, Any]:
    """Evaluate ``models`` (row name -> a zoo name or model file, ``{split}`` standing for each split;
    default: the shipped leave-one-out models) and the CV baselines."""
    models = models or {"ssagcn": "{split}"}
    if cv_noise is None and CV_NOISE_FILE.is_file():
        cv_noise = json.loads(CV_NOISE_FILE.read_text())
    out: dict[str, Any] = {"ssagcn_version": version(), "phase": phase, "seeds": list(seeds), "samples": samples, "protocols": PROTOCOLS,
                           "splits": {}, "models": {}}
    for split in splits:
        cfg = load_config(CONFIG_DIR / f"{split}.yaml")
        loaded = {name: load_model(pattern.format(split=split)) for name, pattern in models.items()}
        for _, mcfg, _ in loaded.values():  # before any work
            check_compatible(mcfg.data, cfg.data.units, cfg.data.time_step, f"ETH/UCY split {split}")
        ws = load_split(cfg.data, phase)
        res: dict[str, Any] = {"windows": len(ws), "agents": ws.num_agents}
        for name, pattern in models.items():
            model, mcfg, meta = loaded[name]
            use = sampler or mcfg.eval.sampler
            scenes = scene_bank(ws.files, mcfg.model, cfg.data.scene_root)
            res[name] = evaluate_seeds(ModelPredictor(model), ws, mcfg.data.obs_len, samples, use, seeds, scenes)
            res[name]["sampler"] = use
            out["models"].setdefault(name, {})[split] = {"checkpoint": model_label(pattern.format(split=split)),
                                                         "units": mcfg.data.units,
                                                         "time_step": mcfg.data.time_step, **meta}
        res.update(cv_baselines(ws, cfg.data, samples, seeds, (cv_noise or {}).get(split)))
        out["splits"][split] = res
    names = [n for n in out["splits"][splits[0]] if isinstance(out["splits"][splits[0]][n], dict) and "mean" in out["splits"][splits[0]][n]]
    out["average"] = {n: _average({s: out["splits"][s][n] for s in splits}) for n in names} if len(splits) > 1 else {}
    return out


def cv_baselines(ws: WindowSet, data: DataConfig, samples: int, seeds: Sequence[int],
                 noise: dict[str, Any] | None) -> dict[str, Any]:
    """The constant-velocity rows of a results table: ``cv`` (K=1, deterministic) and, given the
    val-chosen ``noise`` ({"per_agent", "joint"}, :func:`select_cv_noise`), ``cv_sampled``: K samples
    scored per-agent with the per-agent noise and jointly with the joint noise."""
    out = {"cv": evaluate_seeds(ConstantVelocity(data.pred_len), ws, data.obs_len, 1, "independent", [0])}
    if noise is not None:
        pa = evaluate_seeds(ConstantVelocity(data.pred_len, **noise["per_agent"]), ws, data.obs_len, samples,
                            "independent", seeds)
        jt = evaluate_seeds(ConstantVelocity(data.pred_len, **noise["joint"]), ws, data.obs_len, samples,
                            "independent", seeds)
        out["cv_sampled"] = _merge_protocols(pa, jt)
        out["cv_sampled"]["noise"] = {"per_agent": noise["per_agent"], "joint": noise["joint"]}
    return out


def _merge_protocols(per_agent: dict[str, Any], joint: dict[str, Any]) -> dict[str, Any]:
    """Per-agent metrics from one run, joint metrics from another (each with its own val-chosen noise)."""
    def merge(a: dict, b: dict) -> dict:
        return {**{k: v for k, v in a.items() if not k.startswith("joint")}, **{k: v for k, v in b.items() if k.startswith("joint")}}

    return {**per_agent, "mean": merge(per_agent["mean"], joint["mean"]), "std": merge(per_agent["std"], joint["std"]),
            "per_seed": [merge(a, b) for a, b in zip(per_agent["per_seed"], joint["per_seed"])]}


def _cell(res: dict[str, Any] | None, a: str, f: str) -> str:
    if res is None or a not in res["mean"]:
        return "-"
    m, s = res["mean"], res["std"]
    spread = max(s[a], s[f])
    return f"{m[a]:.2f} / {m[f]:.2f}" + (f" ±{spread:.3f}" if spread > 0 else "")


def markdown_table(results: dict[str, Any], names: Sequence[str] | None = None) -> str:
    """One row per (model, protocol), one column per split plus the average."""
    splits = list(results["splits"])
    first = results["splits"][splits[0]]
    names = names or [n for n in first if isinstance(first[n], dict) and "mean" in first[n]]
    cols = splits + (["avg"] if results.get("average") else [])
    lines = ["| model | protocol | " + " | ".join(cols) + " |", "|---|---|" + "---|" * len(cols)]
    for name in names:
        for proto, a, f in (("K=1", "ade", "fde"), ("K=20 per-agent", "min_ade", "min_fde"), ("K=20 joint", "joint_ade", "joint_fde")):
            cells = [_cell(results["splits"][s].get(name), a, f) for s in splits]
            if results.get("average"):
                cells.append(_cell(results["average"].get(name), a, f))
            if all(c == "-" for c in cells):
                continue
            lines.append(f"| {name} | {proto} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_results(output: str | Path, results: dict[str, Any], table: str, heading: str) -> None:
    """``output`` (JSON, every metric and seed) and a Markdown file beside it: ``heading``, then ``table``."""
    output = Path(output)
    atomic_write_text(output, json.dumps(results, indent=1, allow_nan=False))
    atomic_write_text(output.with_suffix(".md"), f"{heading}\n\n{table}\n")


def folder_data_config(dataset: FolderDataset, model_cfg: Config) -> Config:
    """``model_cfg`` reading ``dataset``'s files: its window and graph settings, the folder's data;
    a model of other units or another time step is refused (it would give meaningless numbers)."""
    check_compatible(model_cfg.data, dataset.units, dataset.time_step, str(dataset.root / "dataset.yaml"))
    return dataclasses.replace(model_cfg, data=dataclasses.replace(model_cfg.data, **dataset.data_overrides()))


def evaluate_folder(
    dataset: FolderDataset, models: dict[str, str], seeds: Sequence[int] = (0, 1, 2), phase: str = "test",
    samples: int = 20, sampler: str | None = None,
) -> dict[str, Any]:
    """Evaluate ``models`` (row name -> zoo name or file) on a dataset folder's ``phase`` files, with
    the constant-velocity baselines; the sampled baseline's noise is chosen on the folder's val files
    here (per protocol, :func:`select_cv_noise`). The layout of :func:`evaluate_benchmark`, with one
    split named after the dataset."""
    if not models:
        raise ConfigError("evaluating a dataset folder needs a model: --checkpoint FILE (e.g. runs/<name>/model.pt) "
                          "or --pretrained NAME")
    out: dict[str, Any] = {"ssagcn_version": version(), "dataset": dataset.name, "root": display_path(dataset.root),
                           "units": dataset.units, "time_step": dataset.time_step, "phase": phase, "seeds": list(seeds),
                           "samples": samples, "protocols": PROTOCOLS, "splits": {}, "models": {}, "average": {}}
    res: dict[str, Any] = {}
    base_cfg = None
    for name, ref in models.items():
        model, mcfg, meta = load_model(ref)
        cfg = folder_data_config(dataset, mcfg)
        base_cfg = base_cfg or cfg
        ws = load_split(cfg.data, phase)
        res.setdefault("windows", len(ws))
        res.setdefault("agents", ws.num_agents)
        use = sampler or cfg.eval.sampler
        scenes = scene_bank(ws.files, cfg.model, cfg.data.scene_root)
        res[name] = evaluate_seeds(ModelPredictor(model), ws, cfg.data.obs_len, samples, use, seeds, scenes)
        res[name]["sampler"] = use
        out["models"][name] = {"checkpoint": model_label(ref), "units": mcfg.data.units,
                               "time_step": mcfg.data.time_step, **meta}
    data = base_cfg.data
    noise = select_cv_noise(load_split(data, "val"), data.obs_len, data.pred_len, k=samples)
    res.update(cv_baselines(load_split(data, phase), data, samples, seeds, noise))
    res["cv_sampled"]["noise"]["chosen_on"] = "val"
    out["splits"][dataset.name] = res
    return out
