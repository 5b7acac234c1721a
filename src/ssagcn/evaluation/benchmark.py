"""One evaluator for every dataset: trained models and the constant-velocity baselines on a
dataset's splits, over seeds, into one JSON results file and a Markdown table
(:func:`evaluate_dataset`, :func:`results_markdown`); the baseline's noise chosen on val
(:func:`select_dataset_cv_noise`)."""

from __future__ import annotations

import json
import statistics
import warnings
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ssagcn.checkpoints import load_model
from ssagcn.config import Config, ConfigError, DataConfig, check_seed, whole_number
from ssagcn.data.datasets import Dataset
from ssagcn.data.datasets.base import (CV_HEADING_GRID, CV_SPEED_GRID, SEEN_LIMIT, counted_agents, data_source,
                                       seen_mask, seen_phases, share_seen)
from ssagcn.data.windows import WindowSet
from ssagcn.evaluation.evaluate import evaluate, evaluate_seeds, save_predictions
from ssagcn.evaluation.predictors import ConstantVelocity, ModelPredictor
from ssagcn.io.atomic import atomic_write_text
from ssagcn.progress import progress
from ssagcn.provenance import version
from ssagcn.resources import display_path
from ssagcn.zoo import model_label

METRICS = ("ade", "fde", "min_ade", "min_fde", "joint_ade", "joint_fde")
#: the names a split's results already give their own rows and counts: no model row may take them
RESERVED_ROWS = ("cv", "cv_sampled", "windows", "agents", "files")

def protocols(k: int) -> dict[str, str]:
    """What each row of a results table measures, for best-of-``k`` (0: the K=1 rows only)."""
    out = {"k1": "K=1: the model's one forecast (deterministic): the Gaussians' means, or where a row says so the path "
           "toward its goal heatmap's goal (`eval.point=goal`)."}
    if k:
        out["per_agent"] = (f"K={k} per-agent: min over {k} samples for each agent, ADE and FDE minimised separately "
                            "(the paper's and Social-STGCNN's protocol" + (")." if k == 20 else ", which they use "
                                                                             "with K=20)."))
        out["joint"] = (f"K={k} joint: per window the one sample index with the lowest mean ADE over its agents; "
                        "ADE and FDE of that sample.")
    return out


def check_samples(samples: Any) -> int:
    """``samples`` as K of best-of-K: 0 (the K=1 rows only) or at least 2 (ConfigError otherwise: a best
    of one sample is one random draw, and a negative K is no K)."""
    k = whole_number(samples, "--samples")
    if k < 0 or k == 1:
        raise ConfigError(f"--samples {samples!r}: K of best-of-K is 0 (the K=1 rows only) or at least 2 (the "
                          "papers' protocol: 20)")
    return k


def select_cv_noise(
    val: WindowSet, obs_len: int, pred_len: int, k: int = 20, seed: int = 0,
    heading_grid: Sequence[float] = CV_HEADING_GRID, speed_grid: Sequence[float] = CV_SPEED_GRID,
) -> dict[str, Any]:
    """Grid-search the sampled constant-velocity noise on a val split, separately for the per-agent
    and the joint protocol (lowest ADE, then FDE)."""
    if len(val) == 0:
        raise ConfigError("the val files give no window to choose the constant-velocity noise on; add val recordings "
                          f"with tracks of at least {obs_len + pred_len} steps")
    check_samples(k)
    if k == 0:
        raise ConfigError("choosing the constant-velocity noise needs best-of-K samples (K >= 2, e.g. 20)")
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


def select_dataset_cv_noise(dataset: Dataset, splits: Sequence[str] | None = None, k: int = 20,
                            seed: int = 0) -> dict[str, Any]:
    """The sampled-CV noise of each split of ``dataset`` chosen on its val windows over the
    dataset's grid (``Dataset.cv_grid``); never looks at test."""
    out = {}
    for split in progress(dataset.splits_of(splits), "select-cv-noise"):
        cfg = dataset.split_config(split)
        val, _ = dataset.windows(cfg, "val")
        if len(val) == 0:
            raise dataset.no_windows("val", val, cfg.data, " (the constant-velocity noise is chosen on them)")
        r = select_cv_noise(val, cfg.data.obs_len, cfg.data.pred_len, k, seed, *dataset.cv_grid)
        out[split] = {"per_agent": r["per_agent"], "joint": r["joint"], "phase": "val", "samples": k, "seed": seed,
                      "grid": r["grid"]}
    return out


def _cv_noise(dataset: Dataset, split: str, samples: int) -> dict[str, Any]:
    """The sampled-CV noise of ``split``: the dataset's val-chosen file, else chosen on val now."""
    if dataset.cv_noise_file is not None and dataset.cv_noise_file.is_file():
        chosen = json.loads(dataset.cv_noise_file.read_text()).get(split)
        if chosen is not None:
            return {**chosen, "chosen_on": "val", "file": display_path(dataset.cv_noise_file)}
    chosen = select_dataset_cv_noise(dataset, [split] if dataset.has_splits else None, k=samples)[split]
    return {"per_agent": chosen["per_agent"], "joint": chosen["joint"], "chosen_on": "val"}


def _average(per_split: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Unweighted mean over splits; spread is the std over seeds of the per-seed split average."""
    splits = list(per_split)
    n_seeds = len(per_split[splits[0]]["per_seed"])
    keys = per_split[splits[0]]["mean"].keys()
    mean = {m: statistics.fmean(per_split[s]["mean"][m] for s in splits) for m in keys}
    seed_avgs = [{m: statistics.fmean(per_split[s]["per_seed"][i][m] for s in splits) for m in keys} for i in range(n_seeds)]
    std = {m: statistics.pstdev([r[m] for r in seed_avgs]) for m in keys}
    return {"mean": mean, "std": std}


def evaluate_dataset(
    dataset: Dataset,
    models: dict[str, str] | None = None,
    splits: Sequence[str] | None = None,
    phase: str = "test",
    seeds: Sequence[int] = (0, 1, 2),
    samples: int = 20,
    sampler: str | None = None,
    predictions: str | Path | None = None,
    allow_seen: bool = False,
) -> dict[str, Any]:
    """Evaluate ``models`` (row name -> a zoo name or model file, ``{split}`` standing for each split;
    default: the dataset's shipped ones) and the CV baselines on the ``phase`` files of each split,
    over ``seeds``. Each model reads the split through :meth:`Dataset.model_config` (a model of other
    units or another time step is refused) with its own sampler unless ``sampler`` is given. With
    ``predictions`` (a ``.npz`` path), every track, mean and sample of the first model and seed is
    saved too (one file per split, ``_<split>`` added, when there are several). A model is refused on
    windows it has seen (:func:`check_unseen`) unless ``allow_seen``: then it is scored with a
    warning, and its results and the table say the share seen (``seen_share``: not held out)."""
    samples = check_samples(samples)
    if allow_seen and phase == "train":
        raise ConfigError("--allow-seen (allow_seen=True) applies to val and test scores; a train score is not "
                          "checked (drop it)")
    models = models or dict(dataset.default_models)
    if not models:
        raise ConfigError(f"evaluating {dataset.source} needs a model: --checkpoint FILE (e.g. runs/<name>/model.pt) "
                          "or --pretrained NAME")
    taken = [n for n in models if n in RESERVED_ROWS]
    if taken:
        raise ConfigError(f"model row name {taken[0]!r} is taken by the results' own rows and counts "
                          f"({', '.join(RESERVED_ROWS)}): name the model otherwise (--name, or the key of models)")
    seeds = [check_seed(s) for s in seeds]
    splits = dataset.splits_of(splits)
    for ref in models.values():
        if len(splits) > 1 and "{split}" not in ref:
            raise ConfigError(f"{ref}: with several splits, a model must contain '{{split}}' "
                              "(e.g. --pretrained '{split}_purposive' or --checkpoint 'runs/{split}/model.pt')")
    out: dict[str, Any] = {"ssagcn_version": version(), "dataset": dataset.name, "units": dataset.units,
                           "time_step": dataset.time_step, "phase": phase, "seeds": list(seeds) if samples else [], "samples": samples,
                           "protocols": protocols(samples), "splits": {}, "models": {}}
    if dataset.paper_k20:
        out["paper_k20"] = {k: list(v) for k, v in dataset.paper_k20.items()}
        out["paper_row"] = dataset.paper_row
    # every model loaded and checked against the dataset before any work; seen_shares: --allow-seen's scores
    loaded, own, windows, seen_shares = {}, {}, {}, {}
    for split in splits:
        for name, pattern in models.items():
            model, mcfg, meta = load_model(pattern.format(split=split))
            loaded[split, name], own[split, name] = (model, dataset.model_config(mcfg, split), meta), mcfg
    for split in splits:  # then the windows, and whether a model has seen them
        cfg = dataset.split_config(split)
        base = dataset.windows(cfg, phase)[0]
        if len(base) == 0:
            raise dataset.no_windows(phase, base, cfg.data)
        windows[split] = cfg, base
        for name, pattern in models.items():
            seen = check_unseen(pattern.format(split=split), own[split, name], base, cfg, phase, dataset, allow_seen)
            if seen is not None:
                seen_shares[split, name] = seen
    for split in splits:
        cfg, base = windows[split]
        res: dict[str, Any] = {"windows": len(base), "agents": base.num_agents, "files": len(base.files)}
        for i, (name, pattern) in enumerate(models.items()):
            ref = pattern.format(split=split)
            model, mcfg, meta = loaded[split, name]
            ws, scenes = dataset.windows(mcfg, phase)
            if ws.num_agents != base.num_agents:
                raise ConfigError(f"{ref}: its data settings give {ws.num_agents} {phase} agents on {split}, not the "
                                  f"{base.num_agents} of the split's own settings")
            use = sampler or mcfg.eval.sampler
            res[name] = evaluate_seeds(ModelPredictor(model, point=mcfg.eval.point), ws, mcfg.data.obs_len, samples, use, seeds, scenes)
            res[name]["sampler"] = use
            res[name]["point"] = mcfg.eval.point
            out["models"].setdefault(name, {})[split] = {"checkpoint": model_label(ref), **meta,
                                                         "units": mcfg.data.units, "time_step": mcfg.data.time_step,
                                                         **({"paper_faithful": True} if pattern == dataset.paper_model
                                                            else {}),
                                                         **({"seen_share": seen_shares[split, name]}
                                                            if (split, name) in seen_shares else {})}
            if predictions is not None and i == 0:
                path = Path(predictions) if len(splits) == 1 else Path(str(predictions).replace(".npz", f"_{split}.npz"))
                metrics, preds = evaluate(ModelPredictor(model, point=mcfg.eval.point), ws, mcfg.data.obs_len, samples, use, seeds[0],
                                          keep_predictions=True, scenes=scenes)
                save_predictions(path, ws, mcfg.data.obs_len, preds, {
                    "split": split, "phase": phase, "checkpoint": model_label(ref), "sampler": use,
                    "point": mcfg.eval.point, "seed": seeds[0],
                    "samples": samples, "metrics": metrics, "units": mcfg.data.units,
                    "time_step": mcfg.data.time_step, "ssagcn_version": version()})
        res.update(cv_baselines(base, cfg.data, samples, seeds, _cv_noise(dataset, split, samples) if samples else None))
        out["splits"][split] = res
    first = out["splits"][splits[0]]
    names = [n for n in first if isinstance(first[n], dict) and "mean" in first[n]]
    out["average"] = {n: _average({s: out["splits"][s][n] for s in splits}) for n in names} if len(splits) > 1 else {}
    return out


def check_unseen(ref: str, model_cfg: Config, ws: WindowSet, cfg: Config, phase: str, dataset: Dataset,
                 allow: bool = False) -> float | None:
    """ConfigError where more than :data:`SEEN_LIMIT` of the agents of ``ws`` (the ``phase`` windows
    of ``cfg``) lie in the data the model ``ref`` (its own config ``model_cfg``) was fitted or selected
    on (:func:`ssagcn.data.datasets.base.seen_share`; e.g. an ETH/UCY model of one split scored on
    another split's test camera, which its training files hold): that score would not be held out.
    With ``allow`` a warning instead, and the share is returned (None where it is within the limit)."""
    if phase == "train":  # a train score claims nothing held out
        return None
    own = model_cfg.data
    hit = seen_mask(own, ws, cfg.data, phase)
    if hit is None:
        warnings.warn(f"{ref}: whether it has seen these {phase} windows cannot be checked: its own data "
                      f"({data_source(own)}) cannot be read", stacklevel=2)
        return None
    share = share_seen(hit, ws)
    if share <= SEEN_LIMIT:
        return None
    # the files that hold them, most first, with how many of their counted agents
    counted = counted_agents(ws)
    file_of = np.repeat(ws.file_index, ws.sizes)
    per_file = np.bincount(file_of[hit & counted], minlength=len(ws.files))
    of = np.bincount(file_of[counted], minlength=len(ws.files))
    files = [f"{Path(ws.files[f]).name} {per_file[f]:,} of {of[f]:,}" for f in np.argsort(-per_file, kind="stable")
             if per_file[f]]
    named = ", ".join(files[:3]) + (f" and {len(files) - 3} more files" if len(files) > 3 else "")
    hint = (f"score it on its own split's {phase} files (--split {own.split}), or "
            if own.dataset == dataset.name and own.split in dataset.splits_of(None) else "")
    percent = f"{share:.1%}" if share < 0.1 else f"{share:.0%}"  # 1.3 %, not "1 %" against a limit of 1 %
    what = (f"{ref}: {percent} of the {phase} agents who move in {data_source(cfg.data)} ({named}) lie in the data "
            f"it was trained or selected on ({data_source(own)}, its {'+'.join(seen_phases(own, phase))} files), so "
            f"its {phase} score would not be held out")
    if allow:
        warnings.warn(f"{what}; scored as asked (--allow-seen), and the results say so (seen_share)", stacklevel=2)
        return share
    raise ConfigError(f"{what}; {hint}score a model that held them out (or, where the matches are coincidences, "
                      "--allow-seen scores it and records the share)")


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
        out["cv_sampled"]["noise"] = {k: v for k, v in noise.items() if k != "grid"}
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
    k = results.get("samples", 20)
    splits = list(results["splits"])
    first = results["splits"][splits[0]]
    names = names or [n for n in first if isinstance(first[n], dict) and "mean" in first[n]]
    cols = splits + (["avg"] if results.get("average") else [])
    lines = ["| model | protocol | " + " | ".join(cols) + " |", "|---|---|" + "---|" * len(cols)]
    for name in names:
        for proto, a, f in (("K=1", "ade", "fde"), (f"K={k} per-agent", "min_ade", "min_fde"), (f"K={k} joint", "joint_ade", "joint_fde")):
            cells = [_cell(results["splits"][s].get(name), a, f) for s in splits]
            if results.get("average"):
                cells.append(_cell(results["average"].get(name), a, f))
            if all(c == "-" for c in cells):
                continue
            lines.append(f"| {name} | {proto} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def paper_verdict(what: str, ours: float, paper: float, units: str) -> str:
    """How our error ``what`` compares with a paper's, at the paper's two decimals: "beats",
    "does not beat", or "ties" (with our value to four decimals) where both round to the same number."""
    if round(ours, 2) == round(paper, 2):
        return f"ties its {what} ({ours:.4f} vs {paper:.2f} {units}: equal at the paper's two decimals)"
    return f"{'beats' if ours < paper else 'does not beat'} its {what} ({ours:.2f} vs {paper:.2f} {units})"


def _describe(name: str, info: dict[str, Any], sampler: str, point: str = "mean") -> str:
    """One line on a results row: its file, size, how its epoch was chosen, its sampler and K=1 point."""
    last = info.get("select") == "last"
    epoch = (f"the last epoch ({info.get('best_epoch', '?')}) of a fixed schedule" if last
             else f"selected on val at epoch {info.get('best_epoch', '?')}")
    line = f"- `{name}`: `{info['checkpoint']}`"
    if info.get("paper_faithful"):
        line += ", the paper-faithful SSAGCN (no learned sampler)"
    if info.get("sampler_parameters"):  # the epoch is the sampler stage's; the SSAGCN is the frozen base's
        line += (f", an SSAGCN of {info.get('parameters', '?')} parameters (the frozen "
                 f"`{info.get('base_checkpoint', '?')}`); sampler `{sampler}`, a learned sampler of "
                 f"{info['sampler_parameters']} parameters trained on {info.get('fit', 'train')}, its stage {epoch} "
                 "(not in the paper)")
    else:
        line += f", {info.get('parameters', '?')} parameters, {epoch}; sampler `{sampler}`"
    steps, record = [], info.get("sampler_settings")
    while record:  # the newest set-sampler step first in the meta; printed oldest first
        changes = [f"{k} {v['from']} -> {v['to']}" for k, v in record["set"].items() if v["from"] != v["to"]]
        if changes:  # a setting given its current value changed nothing
            steps.insert(0, f"from `{record['from']}`: " + ", ".join(changes))
        record = record.get("earlier")
    if steps:
        line += "; test-time settings changed with `ssagcn set-sampler` " + "; then ".join(steps)
    if point != "mean":
        line += f"; its K=1 forecast is `eval.point={point}`"
    if info.get("merged_from"):
        line += "; its heatmaps merged (`ssagcn merge-goal`) from " + ", ".join(
            f"`{m['checkpoint']}` ({m['members']})" for m in info["merged_from"])
    return line + "."


def results_markdown(results: dict[str, Any]) -> str:
    """The results of :func:`evaluate_dataset` as Markdown: what was evaluated, the table, what each
    row is, the protocols, and the published numbers beside them where the dataset has some."""
    splits = list(results["splits"])
    units = {"m": "metres", "px": "pixels"}.get(results["units"], results["units"])
    counts = ", ".join(f"{s} {r['agents']:,} agents in {r['windows']:,} windows" for s, r in results["splits"].items())
    seeds = (f"seeds {results['seeds']}; ± is the largest std over seeds" if results["seeds"]
             else "K=1 only, deterministic (no samples, so no seeds)")
    lines = [f"{results['dataset']} {results['phase']}: {counts}; ADE / FDE in {units}, {seeds}.", "",
             markdown_table(results), ""]
    for name, per_split in results["models"].items():
        split = next(iter(per_split))
        row = results["splits"][split][name]
        lines.append(_describe(name, per_split[split], row["sampler"], row.get("point", "mean")))
        seen = {s: m["seen_share"] for s, m in per_split.items() if "seen_share" in m}
        if seen:
            lines.append(f"  **Not held out** (--allow-seen): of its moving {results['phase']} agents, "
                         f"{', '.join(f'{v:.0%} ({s})' for s, v in seen.items())} lie in the data it was trained or "
                         "selected on.")
    noise = results["splits"][splits[0]].get("cv_sampled", {}).get("noise")
    chosen = f" ({ {k: noise[k] for k in ('per_agent', 'joint')} })" if noise and len(splits) == 1 else ""
    sampled = ("" if noise is None else " `cv_sampled`: K samples of a rotated and rescaled last velocity, its noise "
               f"chosen on val per protocol{chosen}.")
    lines.append(f"- `cv`: constant velocity from the last observed step.{sampled}")
    lines += [f"- {v}" for v in results["protocols"].values()]
    paper = results.get("paper_k20")
    if paper and len(splits) == 1 and results.get("samples", 20) == 20:  # the papers' numbers are best-of-20
        res = results["splits"][splits[0]]
        lines += ["", "Published K=20 per-agent numbers (each paper's own):", "", "| model | ADE / FDE |", "|---|---|"]
        lines += [f"| {k} | {a:.2f} / {f:.2f} |" for k, (a, f) in paper.items()]
        ours = [n for n in results["models"] if "min_ade" in res[n]["mean"]]
        lines += [f"| {n} (this repository, {results['phase']}, per-agent) | {res[n]['mean']['min_ade']:.2f} / "
                  f"{res[n]['mean']['min_fde']:.2f} |" for n in ours]
        row = results.get("paper_row")
        if results["phase"] == "test" and row in paper:
            pa, pf = paper[row]
            for n in ours:
                m = res[n]["mean"]
                lines += ["", f"Against {row} (K=20 per-agent): `{n}` {paper_verdict('ADE', m['min_ade'], pa, results['units'])} "
                          f"and {paper_verdict('FDE', m['min_fde'], pf, results['units'])}."]
    return "\n".join(lines)


def write_results(output: str | Path, results: dict[str, Any], table: str, heading: str) -> None:
    """``output`` (JSON, every metric and seed) and a Markdown file beside it: ``heading``, then ``table``."""
    output = Path(output)
    atomic_write_text(output, json.dumps(results, indent=1, allow_nan=False))
    atomic_write_text(output.with_suffix(".md"), f"{heading}\n\n{table}\n")
