#!/usr/bin/env python
"""Probes of how the 20 SDD samples are placed, on SDD val only (the test split is never loaded).

    OMP_NUM_THREADS=1 python scripts/sdd_sampler_probes.py --out results/selection/sdd_sampler_probes

For ``checkpoints/sdd.pt`` (seed 0, K=20 per-agent, pixels):

1. a spread factor on the Gaussians for the fixed ``scene_halton`` sampler (mu + f (sample - mu));
2. k-means over 1,000 ``shared`` draws, the 20 cluster mean trajectories as the samples;
3. the oracle: the FDE of the best single point of the model's final-position Gaussian with its
   heading-frame noise inside a box |z| <= b (what a perfect sampler could reach);
4. how often the true endpoint and the Gaussian's +-2 sigma grid lie on the walkable mask classes;
5. a purposive sampler (the features of :func:`ssagcn.sampling.purposive_features`) with and without
   the walkable-mask values at a 7 x 7 grid of its final-position Gaussian, trained in one plain loop
   (no rotation augmentation, so its numbers are below the shipped sampler's; the two rows differ
   only in the mask input).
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
from ssagcn.data import collate, size_sorted_chunks
from ssagcn.metrics import MetricAccumulator
from ssagcn.purposive import discrepancy
from ssagcn.sampling import heading_scale, purposive_features, sample_gaussians
from ssagcn.config import display_path
from ssagcn.sdd import SDD_CHECKPOINT, load_sdd, sdd_root, sdd_scene, video_name


def walkable_at(mask: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Bilinear value of a walkable ``mask`` (H, W) at pixel ``points`` (..., 2); 0 outside the image."""
    H, W = mask.shape
    uv = torch.stack([(2 * points[..., 0] + 1) / W - 1, (2 * points[..., 1] + 1) / H - 1], -1)
    return F.grid_sample(mask[None, None], uv.reshape(1, -1, 1, 2), align_corners=False).reshape(points.shape[:-1])


def chunks(model, cfg, phase: str, with_masks: bool = False, grid: torch.Tensor | None = None):
    """Per chunk of windows: obs, future, mask, Gaussians, mean, heading-frame factors and, with
    ``with_masks``, the walkable-mask value at each ``grid`` point of the final-position Gaussian."""
    ws = load_sdd(cfg, phase)
    masks = ([torch.from_numpy(sdd_scene(sdd_root(cfg.data), video_name(f), image=False).mask.astype(np.float32))
              for f in ws.files] if with_masks else None)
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", default=str(SDD_CHECKPOINT))
    ap.add_argument("--epochs", type=int, default=100, help="epochs of the plain-loop sampler probe (5)")
    ap.add_argument("--out", default="results/selection/sdd_sampler_probes")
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

    # 5. plain-loop purposive sampler with and without the walkable values at a 7 x 7 grid
    grid7 = torch.stack(torch.meshgrid(torch.linspace(-2.3, 2.3, 7), torch.linspace(-2.3, 2.3, 7), indexing="ij"),
                        -1).reshape(-1, 2)
    train7, val7 = (chunks(model, cfg, p, with_masks=True, grid=grid7) for p in ("train", "val"))
    res["plain_loop_sampler"] = {}
    for use_mask in (False, True):
        torch.manual_seed(0)
        n_in = 2 * (cfg.data.obs_len - 1) + 4 + (grid7.shape[0] if use_mask else 0)
        net = nn.Sequential(nn.Linear(n_in, 128), nn.ReLU(), nn.Linear(128, 128), nn.ReLU(), nn.Linear(128, 40))
        opt = torch.optim.AdamW(net.parameters(), lr=0.003)
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, args.epochs)

        def draw(it, net=net, use_mask=use_mask):
            x = purposive_features(model, it["obs"], it["g"], it["M"], it["heading"])
            if use_mask:
                x = torch.cat([x, it["walk"]], -1)
            B, N, _ = x.shape
            u = torch.sigmoid(net(x)).clamp(0.01, 0.99).reshape(B, N, 20, 2).permute(2, 0, 1, 3)
            s = it["g"].mu[None] + torch.einsum("bpnij,kbpnj->kbpni", it["M"], torch.special.ndtri(u)[:, :, None])
            return model.to_positions(it["obs"], s), u

        curve = []
        for _ in range(args.epochs):
            for i in torch.randperm(len(train7)).tolist():
                it = train7[i]
                pos, u = draw(it)
                err = (pos - it["fut"][None]).norm(dim=-1)
                m = it["mask"].float()
                dist = (err.mean(2) + err[:, :, -1]).min(0).values / model.cfg.input_scale
                loss = ((dist + 0.01 * discrepancy(u)) * m).sum() / m.sum()
                opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(net.parameters(), 10.0)
                opt.step()
            sched.step()
            with torch.no_grad():
                curve.append(best_of_k(val7, lambda it: draw(it)[0]))
        res["plain_loop_sampler"]["with_walkable_mask" if use_mask else "without_mask"] = {
            "best_val_fde": min(c[1] for c in curve), "last": curve[-1]}

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(res, indent=1))
    lines = [f"Generated by `OMP_NUM_THREADS=1 python scripts/sdd_sampler_probes.py --out {args.out}` "
             f"(`{res['checkpoint']}`, SDD val, K=20 per-agent, pixels, ADE / FDE; seed 0).", "",
             "| probe | ADE / FDE |", "|---|---|"]
    lines += [f"| scene_halton, spread x{f} | {a:.2f} / {d:.2f} |" for f, (a, d) in res["spread"].items()]
    a, d = res["kmeans_1000_shared"]
    lines.append(f"| k-means of 1,000 shared draws -> 20 | {a:.2f} / {d:.2f} |")
    for which, r in res["plain_loop_sampler"].items():
        lines.append(f"| plain-loop purposive sampler, {which.replace('_', ' ')} | last {r['last'][0]:.2f} / "
                     f"{r['last'][1]:.2f}, best val FDE {r['best_val_fde']:.2f} |")
    lines += ["", "Oracle FDE (the closest point of the final-position Gaussian with |z| <= b): "
              + ", ".join(f"b={b}: {v:.2f}" for b, v in res["oracle_fde_box"].items()) + " px.", "",
              f"Walkable (mask classes {list(cfg.data.walkable_classes)}): true endpoints "
              f"{100 * res['walkable_true_endpoint']:.0f} %, the 5 x 5 grid of the Gaussian's +-2 sigma "
              f"{100 * res['walkable_2sigma_grid']:.0f} %."]
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
