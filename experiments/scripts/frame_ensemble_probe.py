"""Two frames together on ETH/UCY (docs/experiments.md, "Two frames together on ETH/UCY"; val only, a
measurement that chooses nothing): metrics of the agent-frame and world-frame goal models' val
predictions and of their combinations, from ``ssagcn evaluate --save-predictions`` files.

    python experiments/scripts/frame_ensemble_probe.py --dir PRED_DIR --out experiments/results/selection/frame_ensemble_val

``PRED_DIR`` holds ``agent_SPLIT.npz`` and ``world_SPLIT.npz`` for each split. A file's ``mean`` is
the model's K=1 forecast (its ``eval.point``) and ``samples`` its 20 goal paths in the model's goal
order (ETH/UCY: largest heatmap mass first). Rows: each model alone; ``mean of both``: the K=1
forecasts averaged, and for best-of-20 (a) ``10 + 10``: the first 10 paths of each model, (b)
``index-averaged``: path k of the two models averaged. Per-agent and joint best-of-20 as in
:mod:`ssagcn.evaluation.metrics`.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

import numpy as np

SPLITS = ("eth", "hotel", "univ", "zara1", "zara2")


def k1(point: np.ndarray, future: np.ndarray) -> tuple[float, float]:
    """Mean ADE and FDE of ``point`` (M, P, 2) against ``future`` (M, P, 2)."""
    d = np.linalg.norm(point - future, axis=-1)
    return float(d.mean()), float(d[:, -1].mean())


def best_of(samples: np.ndarray, future: np.ndarray, offsets: np.ndarray) -> dict[str, float]:
    """Per-agent minADE / minFDE (each minimised on its own) and joint ADE / FDE (per window the one
    sample index of the lowest mean ADE over its agents) of ``samples`` (M, K, P, 2)."""
    d = np.linalg.norm(samples - future[:, None], axis=-1)  # (M, K, P)
    ade, fde = d.mean(-1), d[..., -1]  # (M, K)
    joint_ade, joint_fde = [], []
    for a, b in zip(offsets[:-1], offsets[1:]):
        k = int(ade[a:b].mean(0).argmin())
        joint_ade.append(ade[a:b, k])
        joint_fde.append(fde[a:b, k])
    return {"min_ade": float(ade.min(1).mean()), "min_fde": float(fde.min(1).mean()),
            "joint_ade": float(np.concatenate(joint_ade).mean()), "joint_fde": float(np.concatenate(joint_fde).mean())}


def split_rows(agent: dict, world: dict) -> dict[str, dict[str, float]]:
    """Every row of one split from its two prediction files."""
    for key in ("obs", "future", "window_offsets"):
        if not np.array_equal(agent[key], world[key]):
            raise SystemExit(f"the two files differ in {key!r}: not predictions of the same val windows")
    future, offsets = agent["future"], agent["window_offsets"]
    half = agent["samples"].shape[1] // 2
    rows = {}
    for name, point, samples in (
        ("agent frame", agent["mean"], agent["samples"]),
        ("world frame", world["mean"], world["samples"]),
        ("mean of both, (a) 10 + 10", (agent["mean"] + world["mean"]) / 2,
         np.concatenate([agent["samples"][:, :half], world["samples"][:, :half]], 1)),
        ("mean of both, (b) index-averaged", (agent["mean"] + world["mean"]) / 2,
         (agent["samples"] + world["samples"]) / 2),
    ):
        ade, fde = k1(point, future)
        rows[name] = {"ade": ade, "fde": fde, **best_of(samples, future, offsets)}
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
