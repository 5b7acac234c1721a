"""Evaluation of any predictor on a window set: K=1 and best-of-K (per-agent and joint, see
:mod:`ssagcn.evaluation.metrics`), over several seeds, with an optional dump of every prediction."""

from __future__ import annotations

import json
import statistics
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch

from ssagcn.io.atomic import atomic_open
from ssagcn.data.windows import WindowSet
from ssagcn.data.batches import collate, size_sorted_chunks
from ssagcn.evaluation.metrics import MetricAccumulator
from ssagcn.limits import check_memory, forecast_bytes
from ssagcn.models.graph import sparse_switch, uses_sparse
from ssagcn.evaluation.predictors import Predictor
from ssagcn.progress import progress
from ssagcn.sampling.base import nonfinite_agents
from ssagcn.data.scenes import SceneBank


def evaluate(
    predictor: Predictor,
    ws: WindowSet,
    obs_len: int,
    k: int,
    sampler: str,
    seed: int,
    batch_size: int = 128,
    keep_predictions: bool = False,
    scenes: SceneBank | None = None,
) -> tuple[dict[str, float], dict[str, np.ndarray] | None]:
    """Metrics of one seeded run over all windows; with ``keep_predictions`` also every prediction,
    flat per agent in window order (see :func:`save_predictions`). ``scenes``: the window set's
    scenes, for a model with a scene branch."""
    gen = torch.Generator().manual_seed(seed)
    acc = MetricAccumulator()
    kept: dict[str, list] = {"index": [], "point": [], "mean": [], "samples": []}
    model = getattr(predictor, "model", None)  # the constant-velocity baselines build no graph
    chunks = size_sorted_chunks(ws, batch_size, None if model is None else sparse_switch(model.graph_cfg))
    if chunks:  # the last chunk holds the largest windows
        n, pred_len = int(ws.sizes[chunks[-1]].max()), ws.traj.shape[1] - obs_len
        dense = model is not None and not uses_sparse(model.graph_cfg, n)
        check_memory(forecast_bytes(obs_len, pred_len, n, k, len(chunks[-1]), dense=dense),
                     f"evaluating batches of {len(chunks[-1])} window(s) of up to {n} pedestrians with {k} sample(s)",
                     "evaluate fewer samples (--samples)")
    for chunk in progress(chunks, f"evaluating ({sampler}, seed {seed})"):
        batch = collate(ws, chunk, obs_len, scenes, centre=True)  # float64 re-centring: metrics in float32 near 0
        point, samples, mean = predictor.predict(batch, obs_len, k, sampler, gen)
        check_finite(point, samples, batch.mask, chunk, ws, getattr(predictor, "name", "the predictor"))
        future = batch.traj[:, obs_len:]
        acc.update(point, samples, future, batch.mask)
        if keep_predictions:
            world_point, world_mean = batch.world(point), batch.world(mean)
            world_samples = None if samples is None else batch.world(samples)
            for b, w in enumerate(chunk):
                n = int(batch.mask[b].sum())
                kept["index"].append(int(w))
                kept["point"].append(world_point[b, :, :n].transpose(1, 0, 2))
                kept["mean"].append(world_mean[b, :, :n].transpose(1, 0, 2))
                if world_samples is not None:
                    kept["samples"].append(world_samples[:, b, :, :n].transpose(2, 0, 1, 3))
    preds = None
    if keep_predictions:
        order = np.argsort(kept["index"])
        preds = {key: np.concatenate([kept[key][i] for i in order]) for key in ("point", "mean")}
        if kept["samples"]:
            preds["samples"] = np.concatenate([kept["samples"][i] for i in order])
    return acc.compute(), preds


def check_finite(point: torch.Tensor, samples: torch.Tensor | None, mask: torch.Tensor, chunk: Sequence[int],
                 ws: WindowSet, name: str) -> None:
    """ValueError naming the first window of ``chunk`` whose forecast (``point`` (B, P, N, 2), ``samples``
    (K, B, P, N, 2)) is NaN or inf for a real agent of ``mask`` (B, N): it would be scored as a number."""
    bad = nonfinite_agents(point, False)
    if samples is not None:
        bad |= nonfinite_agents(samples, True)
    bad = (bad & mask).any(1).nonzero()
    if len(bad):
        w = int(chunk[int(bad[0, 0])])
        raise ValueError(f"{name}: its forecast of window {w} ({ws.files[ws.file_index[w]]}, frame "
                         f"{ws.start_frames[w]:g}) is NaN or inf; nothing can be scored (a broken model file, or "
                         "positions far outside what it was trained on)")


def evaluate_seeds(
    predictor: Predictor, ws: WindowSet, obs_len: int, k: int, sampler: str, seeds: Sequence[int],
    scenes: SceneBank | None = None,
) -> dict[str, Any]:
    """Mean and (population) standard deviation of every metric over ``seeds``. A deterministic
    predictor (:meth:`Predictor.deterministic`: a learned sampler's fixed points) is run once, its
    result standing for every seed (``"deterministic": True``, std 0). With ``k`` at most 1 (the K=1
    rows only) nothing is drawn: one run, and no seeds are recorded."""
    deterministic = predictor.deterministic(k, sampler)
    if k <= 1:
        runs, seeds = [evaluate(predictor, ws, obs_len, k, sampler, 0, scenes=scenes)[0]], []
    elif deterministic and seeds:
        once = evaluate(predictor, ws, obs_len, k, sampler, seeds[0], scenes=scenes)[0]
        runs = [dict(once) for _ in seeds]
    else:
        runs = [evaluate(predictor, ws, obs_len, k, sampler, s, scenes=scenes)[0] for s in seeds]
    keys = runs[0].keys() if runs else []
    return {
        "seeds": list(seeds),
        "mean": {m: statistics.fmean(r[m] for r in runs) for m in keys},
        "std": {m: statistics.pstdev([r[m] for r in runs]) for m in keys},
        "per_seed": runs,
        **({"deterministic": True} if deterministic else {}),
        "windows": len(ws),
        "agents": ws.num_agents,
    }


def save_predictions(path: str | Path, ws: WindowSet, obs_len: int, preds: dict[str, np.ndarray], meta: dict) -> None:
    """Write an ``.npz``: per agent ``obs`` (M, obs, 2), ``future`` (M, pred, 2), ``point`` (M, pred, 2)
    the K=1 forecast the K=1 metrics score, ``mean`` (M, pred, 2) the Gaussians' mean (the same as
    ``point`` unless the model's ``eval.point`` is a sampler's, e.g. ``goal``), ``samples``
    (M, K, pred, 2), all world coordinates; ``window_offsets`` (W+1,) groups agents into
    windows; ``ped_ids`` (numeric codes), ``ped_labels`` (the ids as the files give them, as text),
    ``start_frames``, ``file_index``, ``files`` and ``meta`` (JSON) describe them."""
    bad = [k for k, v in preds.items() if not np.isfinite(v).all()]
    if bad:
        raise ValueError(f"{path}: not written, the predictions ({', '.join(bad)}) hold NaN or inf")
    arrays = dict(
        obs=ws.traj[:, :obs_len], future=ws.traj[:, obs_len:], window_offsets=ws.offsets,
        ped_ids=ws.ped_ids, ped_labels=ws.all_agent_ids(), start_frames=ws.start_frames, file_index=ws.file_index,
        files=np.array(ws.files), meta=np.array(json.dumps(meta)), **preds,
    )
    with atomic_open(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)
