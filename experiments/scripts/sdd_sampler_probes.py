#!/usr/bin/env python
"""Probes of how the 20 SDD samples are placed, on SDD val only (the test split is never loaded).

    OMP_NUM_THREADS=1 python experiments/scripts/sdd_sampler_probes.py --out experiments/results/selection/sdd_sampler_probes

For ``checkpoints/sdd.pt`` (seed 0, K=20 per-agent, pixels):

1. a spread factor on the Gaussians for the fixed ``scene_halton`` sampler (mu + f (sample - mu));
2. k-means over 1,000 ``shared`` draws, the 20 cluster mean trajectories as the samples;
3. the oracle: the FDE of the best single point of the model's final-position Gaussian with its
   heading-frame noise inside a box |z| <= b (what a perfect sampler could reach);
4. how often the true endpoint and the Gaussian's +-2 sigma grid lie on the walkable mask classes;
5. a purposive sampler (the features of :func:`ssagcn.sampling.purposive_features`) trained in one
   plain loop (no rotation augmentation, so its numbers are below the shipped sampler's), with extra
   inputs: the walkable-mask values at a 7 x 7 grid of its final-position Gaussian; a small CNN over
   a 24 x 24 heading-frame crop of the semantic classes (fixed: 300 x 300 px ahead of the agent;
   adaptive: scaled with the predicted travel and sigma); the 4 nearest neighbours (relative
   position, last velocity and predicted final offset, in the agent's heading frame); and with other
   losses (best-of-20 FDE only, sum of the separate best ADE and best FDE as the metric counts them,
   and an epsilon-relaxed winner-takes-all). Each row differs from "without mask" in one thing;
6. where the error of the shipped sampler (``checkpoints/sdd_purposive.pt``) comes from: the share of
   the val FDE sum in the worst agents, and the errors by observed speed next to constant velocity.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ssagcn.checkpoints import load_model
from ssagcn.data.batches import collate, size_sorted_chunks
from ssagcn.evaluation.metrics import MetricAccumulator
from ssagcn.training.purposive import discrepancy
from ssagcn.sampling import sample_positions
from ssagcn.sampling import heading_frame, heading_scale, purposive_features, sample_gaussians
from ssagcn.config import display_path
from ssagcn.data.datasets.sdd import (MASK_CLASSES, SDD_CHECKPOINT, SDD_PURPOSIVE_CHECKPOINT, load_sdd, read_semantic_mask, scene_paths, sdd_root, sdd_scene, video_name)


#: side of the semantic-class crops of probe 5 (cells)
CROP = 24
#: neighbours of probe 5
NEIGHBOURS = 4


def maps_at(maps: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Bilinear values (..., C) of the maps (C, H, W) at pixel ``points`` (..., 2); 0 outside the image."""
    C, H, W = maps.shape
    uv = torch.stack([(2 * points[..., 0] + 1) / W - 1, (2 * points[..., 1] + 1) / H - 1], -1)
    v = F.grid_sample(maps[None], uv.reshape(1, -1, 1, 2), align_corners=False)
    return v.reshape(C, -1).T.reshape(*points.shape[:-1], C)


def walkable_at(mask: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Bilinear value of a walkable ``mask`` (H, W) at pixel ``points`` (..., 2); 0 outside the image."""
    return maps_at(mask[None], points)[..., 0]


def class_maps(cfg, video: str) -> torch.Tensor:
    """One channel per semantic mask class, plus one that is 1 inside the image: (6, H, W)."""
    classes = torch.from_numpy(read_semantic_mask(scene_paths(sdd_root(cfg.data), video)["mask"]).astype(np.int64))
    onehot = F.one_hot(classes, max(MASK_CLASSES) + 1)[..., 1:].permute(2, 0, 1).float()
    return torch.cat([onehot, torch.ones_like(onehot[:1])])


def crop_points(origin: torch.Tensor, heading: torch.Tensor, along: torch.Tensor, across: torch.Tensor) -> torch.Tensor:
    """Pixel points (B, N, CROP, CROP, 2) of a heading-frame grid at ``origin`` (B, N, 2) spanning
    ``along`` = (start, end) and ``across`` = (-w, w) offsets (each (B, N) or scalars)."""
    t = torch.linspace(0.0, 1.0, CROP)
    a = along[0][..., None] + (along[1] - along[0])[..., None] * t  # (B, N, CROP)
    c = across[0][..., None] + (across[1] - across[0])[..., None] * t
    local = torch.stack(torch.broadcast_tensors(a[..., None, :], c[..., :, None]), -1)  # rows across, cols along
    return origin[:, :, None, None] + torch.einsum("bnij,bnstj->bnsti", heading_frame(heading), local)


def neighbour_features(obs: torch.Tensor, mask: torch.Tensor, heading: torch.Tensor, scale: float) -> torch.Tensor:
    """(B, N, 7 * NEIGHBOURS): for the nearest neighbours at the last observed step, in the agent's
    heading frame and through asinh(x / scale): relative position, last velocity, predicted final
    offset, and a presence flag."""
    last, vel = obs[:, -1], obs[:, -1] - obs[:, -2]
    B, N, _ = last.shape
    d = (last[:, None] - last[:, :, None]).norm(dim=-1)
    valid = mask[:, None] & mask[:, :, None] & ~torch.eye(N, dtype=torch.bool)[None]
    d = torch.where(valid, d, torch.full_like(d, float("inf")))
    k = min(NEIGHBOURS, N)
    dk, jk = d.topk(k, dim=-1, largest=False)

    def pick(t):
        return torch.gather(t[:, None].expand(B, N, N, 2), 2, jk[..., None].expand(B, N, k, 2))

    frame = heading_frame(heading)
    local = [torch.einsum("bnij,bnki->bnkj", frame, t) for t in (pick(last) - last[:, :, None], pick(vel), pick(heading))]
    present = dk.isfinite().to(obs.dtype)[..., None]
    f = torch.cat([torch.asinh(torch.cat(local, -1) / scale) * present, present], -1)
    f = F.pad(f, (0, 0, 0, NEIGHBOURS - k))
    return f.reshape(B, N, -1)


def chunks(model, cfg, phase: str, with_masks: bool = False, grid: torch.Tensor | None = None):
    """Per chunk of windows: obs, future, mask, Gaussians, mean, heading-frame factors and, with
    ``with_masks``, the walkable-mask value at each ``grid`` point of the final-position Gaussian,
    the semantic-class crops and the neighbour features of probe 5."""
    ws = load_sdd(cfg, phase)
    masks = ([torch.from_numpy(sdd_scene(sdd_root(cfg.data), video_name(f), image=False).mask.astype(np.float32))
              for f in ws.files] if with_masks else None)
    classes = [class_maps(cfg, video_name(f)) for f in ws.files] if with_masks else None
    out = []
    with torch.no_grad():
        for chunk in size_sorted_chunks(ws, 256):
            b = collate(ws, chunk, cfg.data.obs_len, None)
            obs, fut = b.traj[:, : cfg.data.obs_len], b.traj[:, cfg.data.obs_len :]
            g = model(obs, b.mask, b.adj, None)
            mean = model.to_positions(obs, g.mu)
            heading = mean[:, -1] - obs[:, -1]
            M = heading_scale(g, heading)
            item = {"obs": obs, "fut": fut, "mask": b.mask, "g": g, "mean": mean, "heading": heading, "M": M}
            if with_masks:
                ends = mean[:, -1][None] + torch.einsum("bnij,kj->kbni", M.sum(1), grid)  # (Q, B, N, 2)
                scene = [masks[ws.file_index[w]] for w in chunk]
                item["walk"] = torch.stack([walkable_at(mk, ends[:, bi]) for bi, mk in enumerate(scene)]).permute(0, 2, 1)
                item["walk_gt"] = torch.stack([walkable_at(mk, fut[bi, -1]) for bi, mk in enumerate(scene)])
                total = M.sum(1) if model.cfg.target == "displacement" else M[:, -1]
                reach = (heading.norm(dim=-1) + 2.33 * total[..., 0, 0].abs()).clamp_min(model.cfg.input_scale)
                z = torch.zeros_like(reach)
                for name, pts in (("crop_fixed", crop_points(obs[:, -1], heading, (z - 50, z + 250), (z - 150, z + 150))),
                                  ("crop_adaptive", crop_points(obs[:, -1], heading, (-0.1 * reach, 1.1 * reach),
                                                                (-0.8 * reach, 0.8 * reach)))):
                    item[name] = torch.stack([maps_at(classes[ws.file_index[w]], pts[bi])
                                              for bi, w in enumerate(chunk)]).permute(0, 1, 4, 2, 3)
                item["neighbours"] = neighbour_features(obs, b.mask, heading, model.cfg.input_scale)
            out.append(item)
    return out


def best_of_k(items, draw) -> tuple[float, float]:
    """K=20 per-agent ADE / FDE of ``draw(item)`` (K, B, P, N, 2) over all chunks."""
    acc = MetricAccumulator()
    for it in items:
        acc.update(None, draw(it), it["fut"], it["mask"])
    r = acc.compute()
    return r["min_ade"], r["min_fde"]


def kmeans_trajectories(pos: torch.Tensor, k: int, iters: int = 20) -> torch.Tensor:
    """``pos`` (M, A, P, 2) draws per agent -> k cluster mean trajectories (k, A, P, 2), clustering
    the endpoints (farthest-point initialisation)."""
    M, A, _, _ = pos.shape
    e = pos[:, :, -1]
    ar = torch.arange(A)
    idx = [torch.zeros(A, dtype=torch.long)]
    d = ((e - e[0:1]) ** 2).sum(-1)
    for _ in range(1, k):
        j = d.argmax(0)
        idx.append(j)
        d = torch.minimum(d, ((e - e[j, ar][None]) ** 2).sum(-1))
    c = torch.stack([e[j, ar] for j in idx])
    for _ in range(iters):
        a = ((e[:, None] - c[None]) ** 2).sum(-1).argmin(1)
        oh = F.one_hot(a, k).float()
        cnt = oh.sum(0).T[..., None]
        c = torch.where(cnt > 0, torch.einsum("mak,mad->kad", oh, e) / cnt.clamp_min(1), c)
    return torch.einsum("mak,mapd->kapd", oh, pos) / cnt[..., None].clamp_min(1)


#: rows of probe 5: (name, extra input, loss, seed); the seed-1 row measures run-to-run spread
PLAIN_LOOP_ROWS = (
    ("without_mask", None, "ade+fde", 0),
    ("without_mask_seed_1", None, "ade+fde", 1),
    ("with_walkable_mask", "walk", "ade+fde", 0),
    ("with_class_crop_fixed", "crop_fixed", "ade+fde", 0),
    ("with_class_crop_adaptive", "crop_adaptive", "ade+fde", 0),
    ("with_neighbours", "neighbours", "ade+fde", 0),
    ("loss_fde_only", None, "fde", 0),
    ("loss_sum_of_separate_minima", None, "min ade + min fde", 0),
    ("loss_relaxed_wta_0.05", None, "relaxed 0.05", 0),
)


class PlainLoopSampler(nn.Module):
    """The shipped sampler's MLP (width 128) over the purposive features and an optional extra input
    (a vector, or a crop of class maps through a small CNN)."""

    def __init__(self, n_features: int, extra: str | None, n_extra: int, k: int = 20):
        super().__init__()
        self.extra, self.k = extra, k
        self.cnn = None
        if extra is not None and extra.startswith("crop"):
            self.cnn = nn.Sequential(nn.Conv2d(n_extra, 16, 3, 2, 1), nn.ReLU(), nn.Conv2d(16, 32, 3, 2, 1), nn.ReLU(),
                                     nn.Conv2d(32, 32, 3, 2, 1), nn.ReLU(), nn.AdaptiveAvgPool2d(1), nn.Flatten())
            n_extra = 32
        n_in = n_features + (n_extra if extra is not None else 0)
        self.mlp = nn.Sequential(nn.Linear(n_in, 128), nn.ReLU(), nn.Linear(128, 128), nn.ReLU(), nn.Linear(128, 2 * k))

    def forward(self, x: torch.Tensor, it: dict) -> torch.Tensor:
        if self.extra is not None:
            e = it[self.extra]
            if self.cnn is not None:
                B, N = e.shape[:2]
                e = self.cnn(e.reshape(B * N, *e.shape[2:])).reshape(B, N, -1)
            x = torch.cat([x, e], -1)
        B, N, _ = x.shape
        return torch.sigmoid(self.mlp(x)).clamp(0.01, 0.99).reshape(B, N, self.k, 2).permute(2, 0, 1, 3)


def plain_loop_sampler(model, cfg, train, val, extra: str | None, loss: str, epochs: int, seed: int = 0) -> dict:
    """Train a :class:`PlainLoopSampler` on ``train`` chunks, score every epoch on ``val``: the best
    val FDE and the last epoch's ADE / FDE."""
    torch.manual_seed(seed)
    n_features = 2 * (cfg.data.obs_len - 1) + 4
    n_extra = 0 if extra is None else train[0][extra].shape[2 if extra.startswith("crop") else -1]
    net = PlainLoopSampler(n_features, extra, n_extra)
    opt = torch.optim.AdamW(net.parameters(), lr=0.003)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, epochs)

    def draw(it):
        u = net(purposive_features(model, it["obs"], it["g"], it["M"], it["heading"]), it)
        s = it["g"].mu[None] + torch.einsum("bpnij,kbpnj->kbpni", it["M"], torch.special.ndtri(u)[:, :, None])
        return model.to_positions(it["obs"], s), u

    curve = []
    for epoch in range(epochs):
        for i in torch.randperm(len(train)).tolist():
            it = train[i]
            pos, u = draw(it)
            err = (pos - it["fut"][None]).norm(dim=-1)
            ade, fde = err.mean(2), err[:, :, -1]  # (K, B, N), pixels
            if loss == "fde":
                dist = fde.min(0).values
            elif loss == "min ade + min fde":
                dist = ade.min(0).values + fde.min(0).values
            elif loss.startswith("relaxed"):  # epsilon of the mean over all K, annealed to 0 by mid-training
                eps = float(loss.split()[1]) * max(0.0, 1.0 - 2.0 * epoch / epochs)
                dist = (1 - eps) * (ade + fde).min(0).values + eps * (ade + fde).mean(0)
            else:
                dist = (ade + fde).min(0).values
            dist = dist / model.cfg.input_scale
            m = it["mask"].float()
            total = ((dist + 0.01 * discrepancy(u)) * m).sum() / m.sum()
            opt.zero_grad()
            total.backward()
            nn.utils.clip_grad_norm_(net.parameters(), 10.0)
            opt.step()
        sched.step()
        with torch.no_grad():
            curve.append(best_of_k(val, lambda it: draw(it)[0]))
    return {"extra": extra, "loss": loss, "seed": seed, "best_val_fde": min(c[1] for c in curve), "last": curve[-1]}


def error_breakdown(checkpoint: str) -> dict:
    """Per-agent best-of-20 FDE of a model with a learned sampler on SDD val: the share of the FDE
    sum in the worst 1 / 5 / 10 % of agents, and the errors by observed speed (px per 0.4 s step,
    the mean over the observed steps) beside the model's K=1 and constant velocity's FDE."""
    model, cfg, _ = load_model(checkpoint)
    ws = load_sdd(cfg, "val")
    rows = {"fde20": [], "fde1": [], "cv": [], "speed": []}
    with torch.no_grad():
        for chunk in size_sorted_chunks(ws, 256):
            b = collate(ws, chunk, cfg.data.obs_len, None)
            obs, fut = b.traj[:, : cfg.data.obs_len], b.traj[:, cfg.data.obs_len :]
            g = model(obs, b.mask, b.adj, None)
            mean = model.to_positions(obs, g.mu)
            pos = sample_positions(model, obs, g, mean, 20, cfg.eval.sampler, torch.Generator().manual_seed(0))
            cv = obs[:, -1] + fut.shape[1] * (obs[:, -1] - obs[:, -2])
            m = b.mask
            rows["fde20"].append((pos[:, :, -1] - fut[None, :, -1]).norm(dim=-1).min(0).values[m])
            rows["fde1"].append((mean[:, -1] - fut[:, -1]).norm(dim=-1)[m])
            rows["cv"].append((cv - fut[:, -1]).norm(dim=-1)[m])
            rows["speed"].append(((obs[:, -1] - obs[:, 0]).norm(dim=-1) / (obs.shape[1] - 1))[m])
    r = {k: torch.cat(v).numpy().astype(np.float64) for k, v in rows.items()}
    worst = np.sort(r["fde20"])[::-1]
    out = {"checkpoint": display_path(checkpoint), "agents": int(len(worst)), "mean_fde20": float(worst.mean()),
           "median_fde20": float(np.median(worst)),
           "worst_share": {f"{q:g}": float(worst[: int(len(worst) * q)].sum() / worst.sum()) for q in (0.01, 0.05, 0.1)},
           "by_speed": []}
    for lo, hi in ((0, 5), (5, 10), (10, 15), (15, 25), (25, float("inf"))):
        sel = (r["speed"] >= lo) & (r["speed"] < hi)
        out["by_speed"].append({"speed": [lo, hi], "agents": int(sel.sum()),
                                "share_of_fde20_sum": float(r["fde20"][sel].sum() / r["fde20"].sum()),
                                **{k: float(r[k][sel].mean()) for k in ("fde20", "fde1", "cv")}})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", default=str(SDD_CHECKPOINT))
    ap.add_argument("--purposive-checkpoint", default=str(SDD_PURPOSIVE_CHECKPOINT),
                    help="the model with a learned sampler of probe 6")
    ap.add_argument("--epochs", type=int, default=100, help="epochs of the plain-loop sampler probe (5)")
    ap.add_argument("--out", default="experiments/results/selection/sdd_sampler_probes")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    model, cfg, _ = load_model(args.checkpoint)
    res: dict = {"checkpoint": display_path(args.checkpoint), "phase": "val", "k": 20}
    grid = torch.stack(torch.meshgrid(torch.linspace(-2.0, 2.0, 5), torch.linspace(-2.0, 2.0, 5), indexing="ij"),
                       -1).reshape(-1, 2)
    val = chunks(model, cfg, "val", with_masks=True, grid=grid)

    def spread(f: float):
        gen = torch.Generator().manual_seed(0)

        def draw(it):
            g = it["g"]
            s = sample_gaussians(g, 20, "scene_halton", gen, it["heading"])
            return model.to_positions(it["obs"], g.mu[None] + f * (s - g.mu[None]))
        return draw

    res["spread"] = {str(f): best_of_k(val, spread(f)) for f in (0.5, 0.75, 0.9, 1.0, 1.25, 1.5, 2.0, 3.0)}
    gen = torch.Generator().manual_seed(0)

    def kmeans(it):
        pos = model.to_positions(it["obs"], sample_gaussians(it["g"], 1000, "shared", gen, it["heading"]))
        M, B, P, N, _ = pos.shape
        traj = kmeans_trajectories(pos.permute(0, 1, 3, 2, 4).reshape(M, B * N, P, 2), 20)
        return traj.reshape(20, B, N, P, 2).permute(0, 1, 3, 2, 4)

    res["kmeans_1000_shared"] = best_of_k(val, kmeans)
    oracle, n = {b: 0.0 for b in (1.0, 2.0, 2.33, 3.09)}, 0.0
    for it in val:
        total = it["M"].sum(1) if model.cfg.target == "displacement" else it["M"][:, -1]
        d = it["fut"][:, -1] - it["mean"][:, -1]
        z = torch.linalg.solve(total, d.unsqueeze(-1)).squeeze(-1)
        m = it["mask"].float()
        for b in oracle:
            end = it["mean"][:, -1] + (total @ z.clamp(-b, b).unsqueeze(-1)).squeeze(-1)
            oracle[b] += float(((end - it["fut"][:, -1]).norm(dim=-1) * m).sum())
        n += float(m.sum())
    res["oracle_fde_box"] = {str(b): v / n for b, v in oracle.items()}
    m_all = torch.cat([it["mask"].reshape(-1) for it in val])
    res["walkable_true_endpoint"] = float(torch.cat([it["walk_gt"].reshape(-1) for it in val])[m_all].mean())
    res["walkable_2sigma_grid"] = float(torch.cat([it["walk"].mean(-1).reshape(-1) for it in val])[m_all].mean())

    # 5. plain-loop purposive sampler: extra inputs and other losses, one change per row
    grid7 = torch.stack(torch.meshgrid(torch.linspace(-2.3, 2.3, 7), torch.linspace(-2.3, 2.3, 7), indexing="ij"),
                        -1).reshape(-1, 2)
    train7, val7 = (chunks(model, cfg, p, with_masks=True, grid=grid7) for p in ("train", "val"))
    res["plain_loop_sampler"] = {}
    for name, extra, loss, seed in PLAIN_LOOP_ROWS:
        res["plain_loop_sampler"][name] = plain_loop_sampler(model, cfg, train7, val7, extra, loss, args.epochs, seed)

    # 6. where the shipped sampler's val error comes from
    res["error_breakdown"] = error_breakdown(args.purposive_checkpoint)

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(res, indent=1))
    lines = [f"Generated by `OMP_NUM_THREADS=1 python experiments/scripts/sdd_sampler_probes.py --out {args.out}` "
             f"(`{res['checkpoint']}`, SDD val, K=20 per-agent, pixels, ADE / FDE; seed 0).", "",
             "| probe | ADE / FDE |", "|---|---|"]
    lines += [f"| scene_halton, spread x{f} | {a:.2f} / {d:.2f} |" for f, (a, d) in res["spread"].items()]
    a, d = res["kmeans_1000_shared"]
    lines.append(f"| k-means of 1,000 shared draws -> 20 | {a:.2f} / {d:.2f} |")
    for which, r in res["plain_loop_sampler"].items():
        lines.append(f"| plain-loop purposive sampler, {which.replace('_', ' ')} | last {r['last'][0]:.2f} / "
                     f"{r['last'][1]:.2f}, best val FDE {r['best_val_fde']:.2f} |")
    eb = res["error_breakdown"]
    lines += ["", "Oracle FDE (the closest point of the final-position Gaussian with |z| <= b): "
              + ", ".join(f"b={b}: {v:.2f}" for b, v in res["oracle_fde_box"].items()) + " px.", "",
              f"Walkable (mask classes {list(cfg.data.walkable_classes)}): true endpoints "
              f"{100 * res['walkable_true_endpoint']:.0f} %, the 5 x 5 grid of the Gaussian's +-2 sigma "
              f"{100 * res['walkable_2sigma_grid']:.0f} %.", "",
              f"Where the val error of `{eb['checkpoint']}` (learned sampler, K=20 per-agent FDE "
              f"{eb['mean_fde20']:.2f} px, median {eb['median_fde20']:.2f}) comes from: the worst "
              + ", ".join(f"{100 * float(q):g} %" for q in eb["worst_share"]) + " of the agents hold "
              + ", ".join(f"{100 * v:.0f} %" for v in eb["worst_share"].values()) + " of the FDE sum.", "",
              "| observed speed (px / step) | agents | share of FDE sum | K=20 FDE | K=1 FDE | CV FDE |",
              "|---|---|---|---|---|---|"]
    lines += [f"| {b['speed'][0]:g}-{b['speed'][1]:g} | {b['agents']} | {100 * b['share_of_fde20_sum']:.0f} % | "
              f"{b['fde20']:.1f} | {b['fde1']:.1f} | {b['cv']:.1f} |" for b in eb["by_speed"]]
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
