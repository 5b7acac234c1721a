"""Two frames together on ETH/UCY (docs/experiments.md, "Two frames together on ETH/UCY"; val only, a
measurement that chooses nothing): metrics of the agent-frame and world-frame goal models' val
predictions and of their combinations, from ``ssagcn evaluate --save-predictions`` files.

    python experiments/scripts/frame_ensemble_probe.py --dir PRED_DIR --out experiments/results/selection/frame_ensemble_val

``PRED_DIR`` holds ``agent_SPLIT.npz`` and ``world_SPLIT.npz`` for each split. A file's ``mean`` is
the model's K=1 forecast (its ``eval.point``) and ``samples`` its 20 goal paths in the model's goal
order (ETH/UCY: largest heatmap mass first). Rows: each model alone; ``mean of both``: the K=1
forecasts averaged, and for best-of-20 (a) ``10 + 10``: the first 10 paths of each model, (b)
``index-averaged``: path k of the two models averaged. Per-agent and joint best-of-20 by
:mod:`ssagcn.evaluation.metrics`.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

import numpy as np
import torch

from ssagcn.evaluation.metrics import MetricAccumulator

SPLITS = ("eth", "hotel", "univ", "zara1", "zara2")


def as_batch(x: np.ndarray) -> torch.Tensor:
    """One window's agents ``x`` (n, ..., P, 2) laid out as a batch holds them: (..., 1, P, n, 2)."""
    return torch.from_numpy(np.ascontiguousarray(np.moveaxis(x, 0, -2))).float().unsqueeze(-4)


def metrics(point: np.ndarray, samples: np.ndarray, future: np.ndarray, offsets: np.ndarray) -> dict[str, float]:
    """K=1 ADE / FDE of ``point`` (M, P, 2) and per-agent and joint best-of-K of ``samples``
    (M, K, P, 2) against ``future`` (M, P, 2), window by window (``offsets``), by the package's own
    :class:`~ssagcn.evaluation.metrics.MetricAccumulator`."""
    acc = MetricAccumulator()
    for a, b in zip(offsets[:-1], offsets[1:]):
        real = torch.ones(1, b - a, dtype=torch.bool)
        acc.update(as_batch(point[a:b]), as_batch(samples[a:b]), as_batch(future[a:b]), real)
    return acc.compute()


def split_rows(agent: dict, world: dict) -> dict[str, dict[str, float]]:
    """Every row of one split from its two prediction files."""
    for key in ("obs", "future", "window_offsets"):
        if not np.array_equal(agent[key], world[key]):
            raise SystemExit(f"the two files differ in {key!r}: not predictions of the same val windows")
    future, offsets = agent["future"], agent["window_offsets"]
    half = agent["samples"].shape[1] // 2
    # the K=1 forecast the metrics scored: `point` (files before it was saved held it as `mean`)
    a_point, w_point = (z["point"] if "point" in z else z["mean"] for z in (agent, world))
    rows = {}
    for name, point, samples in (
        ("agent frame", a_point, agent["samples"]),
        ("world frame", w_point, world["samples"]),
        ("mean of both, (a) 10 + 10", (a_point + w_point) / 2,
         np.concatenate([agent["samples"][:, :half], world["samples"][:, :half]], 1)),
        ("mean of both, (b) index-averaged", (a_point + w_point) / 2,
         (agent["samples"] + world["samples"]) / 2),
    ):
        rows[name] = metrics(point, samples, future, offsets)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dir", required=True, help="folder of agent_SPLIT.npz and world_SPLIT.npz")
    ap.add_argument("--out", required=True, help="output path without suffix (.json and .md are written)")
    args = ap.parse_args()
    folder = Path(args.dir)
    per_split = {s: split_rows(dict(np.load(folder / f"agent_{s}.npz")), dict(np.load(folder / f"world_{s}.npz")))
                 for s in SPLITS}
    names = list(per_split[SPLITS[0]])
    keys = list(per_split[SPLITS[0]][names[0]])
    average = {n: {k: statistics.fmean(per_split[s][n][k] for s in SPLITS) for k in keys} for n in names}
    Path(args.out).with_suffix(".json").write_text(json.dumps({"splits": per_split, "average": average}, indent=1))
    lines = ["Val, ETH/UCY, seed 0 (the goal samplers are deterministic); made by "
             "`python experiments/scripts/frame_ensemble_probe.py` (a measurement; it chooses nothing).", "",
             "| split | row | K=1 ADE / FDE | K=20 per-agent | K=20 joint |", "|---|---|---|---|---|"]
    for s, rows in [*per_split.items(), ("average", average)]:
        for n, r in rows.items():
            lines.append(f"| {s} | {n} | {r['ade']:.4f} / {r['fde']:.4f} | {r['min_ade']:.4f} / {r['min_fde']:.4f} | "
                         f"{r['joint_ade']:.4f} / {r['joint_fde']:.4f} |")
    Path(args.out).with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
