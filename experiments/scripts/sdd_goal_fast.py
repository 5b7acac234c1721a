#!/usr/bin/env python
"""Needs three selection checkpoints of commit c6ae590, e.g.
`git show c6ae590:checkpoints/selection/sdd_goal/merged_h64_stitch4_seed2_seed3_r3.pt > checkpoints/selection/sdd_goal/merged_h64_stitch4_seed2_seed3_r3.pt`
(and the same for seed0_seed1, seed4_seed5).

A fast replacement for the goal sampler's weighted k-means (issue 21, item 6), on SDD val only (the
test split is never loaded); the rule is in docs/experiments.md ("SDD: a fast goal sampler"):

    OMP_NUM_THREADS=1 python experiments/scripts/sdd_goal_fast.py --out experiments/results/selection/sdd_goal_fast

Every candidate reduces the same tempered heatmap of a goal model (``goal.refine`` = 3) to K = 20
goals, heading-frame noise z per agent; ``exact15`` is a copy of the code before the change. Per
checkpoint, K=20 per-agent and joint ADE / FDE in pixels (deterministic, one evaluation), the heatmap
network run once per batch for all candidates. The cost is the seconds of refinement plus reduction
for every val agent of the first checkpoint (logits computed beforehand), one thread, best of 3,
every candidate in the same run.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Callable

import torch
import torch.nn.functional as F

from ssagcn.checkpoints import load_model
from ssagcn.config import display_path
from ssagcn.data.batches import collate, size_sorted_chunks
from ssagcn.evaluation.metrics import MetricAccumulator
from ssagcn.sampling import GOAL, goal_logits
from ssagcn.sampling.goal import refine_heatmap
from ssagcn.data.datasets.sdd import load_sdd, sdd_scene_bank

SELECTION = Path("checkpoints/selection/sdd_goal")
DEFAULT = [str(SELECTION / f"merged_h64_stitch4_seed{p}_r3.pt") for p in ("2_seed3", "0_seed1", "4_seed5")]
KEYS = ("min_ade", "min_fde", "joint_ade", "joint_fde")
K = 20
REPEATS = 3
Reducer = Callable[[torch.Tensor, torch.Tensor, torch.Tensor, int, int], torch.Tensor]


def exact15(logits: torch.Tensor, points: torch.Tensor, z: torch.Tensor, k: int, r: int) -> torch.Tensor:
    """Today's sampler (before the change): refine, farthest-first, 15 Lloyd iterations (cdist, one-hot)."""
    p, points, z = refine_heatmap(logits, points, z, r)
    A, Q = p.shape
    rows = torch.arange(A)
    first = p.argmax(1)
    chosen = [first]
    d = ((points - points[rows, first][:, None]) ** 2).sum(-1)
    for _ in range(1, k):
        j = (p * d).argmax(1)
        chosen.append(j)
        d = torch.minimum(d, ((points - points[rows, j][:, None]) ** 2).sum(-1))
    cw = torch.stack([points[rows, j] for j in chosen], 1)
    cz = torch.stack([z[j] for j in chosen], 1)
    mass = torch.zeros(A, k, dtype=p.dtype)
    for _ in range(15):
        assign = torch.cdist(points, cw).argmin(-1)
        w = F.one_hot(assign, k).to(p.dtype) * p[..., None]
        mass = w.sum(1)
        keep = mass[..., None] > 1e-12
        safe = mass[..., None].clamp_min(1e-12)
        cw = torch.where(keep, torch.einsum("aqk,aqd->akd", w, points) / safe, cw)
        cz = torch.where(keep, torch.einsum("aqk,qd->akd", w, z) / safe, cz)
    order = mass.argsort(1, descending=True)
    return torch.gather(cz, 1, order[..., None].expand(-1, -1, 2))


def farthest_first(p: torch.Tensor, points: torch.Tensor, k: int) -> torch.Tensor:
    """Indices (A, K) of the farthest-first cells, starting from the most likely one."""
    rows = torch.arange(p.shape[0])
    j = p.argmax(1)
    chosen = [j]
    d = ((points - points[rows, j][:, None]) ** 2).sum(-1)
    for _ in range(1, k):
        j = (p * d).argmax(1)
        chosen.append(j)
        d = torch.minimum(d, ((points - points[rows, j][:, None]) ** 2).sum(-1))
    return torch.stack(chosen, 1)


def lloyd(p: torch.Tensor, points: torch.Tensor, z: torch.Tensor, cw: torch.Tensor, cz: torch.Tensor,
          iters: int) -> torch.Tensor:
    """Lloyd iterations from world centres ``cw`` / noise centres ``cz`` (A, K, 2) over cells with
    world ``points`` (A, Q, 2), noise ``z`` (A, Q, 2) and weights ``p`` (A, Q); centres by mass."""
    A, k = cw.shape[:2]
    x = points - points.mean(1, keepdim=True)
    c = cw - points.mean(1, keepdim=True)
    mass = p.new_zeros(A, k)
    pz, px = p[..., None] * z, p[..., None] * x
    for _ in range(iters):
        assign = torch.baddbmm((c**2).sum(-1)[:, None], x, c.transpose(1, 2), alpha=-2).argmin(-1)  # (A, Q)
        idx = assign[..., None].expand(-1, -1, 2)
        mass = p.new_zeros(A, k).scatter_add_(1, assign, p)
        keep = mass[..., None] > 1e-12
        safe = mass[..., None].clamp_min(1e-12)
        c = torch.where(keep, p.new_zeros(A, k, 2).scatter_add_(1, idx, px) / safe, c)
        cz = torch.where(keep, p.new_zeros(A, k, 2).scatter_add_(1, idx, pz) / safe, cz)
    order = mass.argsort(1, descending=True)
    return torch.gather(cz, 1, order[..., None].expand(-1, -1, 2))


def gather_cells(x: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """``x`` (A, Q, 2) at ``idx`` (A, M) -> (A, M, 2)."""
    return torch.gather(x, 1, idx[..., None].expand(-1, -1, 2))


def lloyd_from_ff(p: torch.Tensor, points: torch.Tensor, z: torch.Tensor, k: int, iters: int) -> torch.Tensor:
    zz = z.expand(p.shape[0], -1, -1)
    j = farthest_first(p, points, k)
    return lloyd(p, points, zz, gather_cells(points, j), gather_cells(zz, j), iters)


def make_lloyd(iters: int) -> Reducer:
    def reduce(logits, points, z, k, r):
        p, points, z = refine_heatmap(logits, points, z, r)
        return lloyd_from_ff(p, points, z, k, iters)
    return reduce


def top512(logits, points, z, k, r):
    p, points, z = refine_heatmap(logits, points, z, r)
    idx = p.topk(min(512, p.shape[1]), 1).indices
    return lloyd_from_ff(torch.gather(p, 1, idx), gather_cells(points, idx),
                         gather_cells(z.expand(p.shape[0], -1, -1), idx), k, 15)


def coarse2fine(logits, points, z, k, r):
    p0 = torch.softmax(logits, -1)
    zz = z.expand(p0.shape[0], -1, -1)
    j = farthest_first(p0, points, k)
    A = p0.shape[0]
    # 15 iterations on the coarse cells, keeping the world centres for the fine ones
    x0 = points
    cw, cz = gather_cells(points, j), gather_cells(zz, j)
    for _ in range(15):
        assign = torch.cdist(x0, cw).argmin(-1)
        idx = assign[..., None].expand(-1, -1, 2)
        mass = p0.new_zeros(A, k).scatter_add_(1, assign, p0)
        keep = mass[..., None] > 1e-12
        safe = mass[..., None].clamp_min(1e-12)
        cw = torch.where(keep, p0.new_zeros(A, k, 2).scatter_add_(1, idx, p0[..., None] * x0) / safe, cw)
        cz = torch.where(keep, p0.new_zeros(A, k, 2).scatter_add_(1, idx, p0[..., None] * zz) / safe, cz)
    p, fpoints, fz = refine_heatmap(logits, points, z, r)
    return lloyd(p, fpoints, fz.expand(A, -1, -1), cw, cz, 2)


def systematic(logits, points, z, k, r):
    p, _, z = refine_heatmap(logits, points, z, r)
    A, Q = p.shape
    G = round(Q**0.5)
    grid = torch.arange(Q).reshape(G, G)
    grid[1::2] = grid[1::2].flip(1)  # serpentine: neighbouring cells stay neighbours in the order
    perm = grid.reshape(-1)
    cdf = p[:, perm].cumsum(1)
    u = ((torch.arange(k, dtype=p.dtype) + 0.5) / k).expand(A, -1).contiguous()
    cells = perm[torch.searchsorted(cdf, u * cdf[:, -1:]).clamp_max(Q - 1)]  # (A, K)
    order = torch.gather(p, 1, cells).argsort(dim=1, descending=True, stable=True)
    return z[torch.gather(cells, 1, order)]


CANDIDATES: dict[str, Reducer] = {"exact15": exact15, "lloyd15": make_lloyd(15), "lloyd3": make_lloyd(3),
                                  "top512": top512, "coarse2fine": coarse2fine, "systematic": systematic}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", nargs="+", default=DEFAULT)
    ap.add_argument("--candidates", nargs="+", default=list(CANDIDATES))
    ap.add_argument("--out", default="experiments/results/selection/sdd_goal_fast")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    res: dict[str, dict[str, dict[str, float]]] = {}
    seconds: dict[str, float] = {}
    ws = None
    for n, path in enumerate(args.checkpoint):
        model, cfg, _ = load_model(path)
        if ws is None:
            ws = load_sdd(cfg, "val")
        bank = sdd_scene_bank(ws.files, cfg)
        T, r = cfg.data.obs_len, cfg.goal.refine
        acc = {c: MetricAccumulator() for c in args.candidates}
        cached = []
        with torch.no_grad():
            for chunk in size_sorted_chunks(ws, 128):
                b = collate(ws, chunk, T, bank)
                obs = b.traj[:, :T]
                g = model(obs, b.mask, b.adj, b.scene)
                mean = model.to_positions(obs, g.mu)
                heading = mean[:, -1] - obs[:, -1]
                logits, M, points = goal_logits(model, obs, g, heading, b.scene)
                tempered, pts = logits[b.mask] / cfg.goal.temperature, points[b.mask]
                cached.append((tempered, pts))
                B, N = b.mask.shape
                for c in args.candidates:
                    z = torch.zeros(B, N, K, 2, dtype=g.mu.dtype)
                    z[b.mask] = CANDIDATES[c](tempered, pts, GOAL.head(model).z, K, r)
                    s = g.mu[None] + torch.einsum("bpnij,kbpnj->kbpni", M, z.permute(2, 0, 1, 3)[:, :, None])
                    acc[c].update(mean, model.to_positions(obs, s), b.traj[:, T:], b.mask)
            if n == 0:
                for c in args.candidates:
                    best = float("inf")
                    for _ in range(REPEATS):
                        t0 = time.perf_counter()
                        for tempered, pts in cached:
                            CANDIDATES[c](tempered, pts, GOAL.head(model).z, K, r)
                        best = min(best, time.perf_counter() - t0)
                    seconds[c] = best
                    print(f"{c}: {best:.3f} s", flush=True)
        name = display_path(path)
        res[name] = {c: {k: acc[c].compute()[k] for k in KEYS} for c in args.candidates}
        for c in args.candidates:
            print(name, c, {k: round(v, 3) for k, v in res[name][c].items()}, flush=True)
    mean = {c: {k: sum(v[c][k] for v in res.values()) / len(res) for k in KEYS} for c in args.candidates}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(
        {"phase": "val", "k": K, "runs": res, "mean": mean, "seconds": seconds,
         "timed_on": display_path(args.checkpoint[0]), "agents": ws.num_agents}, indent=1))
    cmd = "OMP_NUM_THREADS=1 python experiments/scripts/sdd_goal_fast.py"
    if args.checkpoint != DEFAULT:
        cmd += " --checkpoint " + " ".join(display_path(p) for p in args.checkpoint)
    if args.candidates != list(CANDIDATES):
        cmd += " --candidates " + " ".join(args.candidates)
    lines = [f"Generated by `{cmd} --out {args.out}` (SDD val, {ws.num_agents} agents, pixels, K=20; deterministic; "
             "one thread on a 2-core machine that other agents were loading).", "",
             "K=20 per-agent ADE / FDE, then joint ADE / FDE, per checkpoint and their mean; the time is refinement + "
             f"reduction for every val agent of {display_path(args.checkpoint[0])} (heatmap logits precomputed), "
             f"best of {REPEATS}, all candidates in this run:", "",
             "| candidate | " + " | ".join(display_path(p) for p in args.checkpoint) + " | **mean** | mean FDE - exact15 | seconds |",
             "|---" * (len(args.checkpoint) + 4) + "|"]
    for c in args.candidates:
        cells = [f"{row[c]['min_ade']:.2f} / {row[c]['min_fde']:.2f}; joint {row[c]['joint_ade']:.2f} / "
                 f"{row[c]['joint_fde']:.2f}" for row in [*res.values(), mean]]
        delta = mean[c]["min_fde"] - mean["exact15"]["min_fde"] if "exact15" in mean else float("nan")
        lines.append(f"| {c} | " + " | ".join(cells) + f" | {delta:+.3f} | {seconds[c]:.3f} |")
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
