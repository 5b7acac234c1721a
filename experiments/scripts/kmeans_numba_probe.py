#!/usr/bin/env python
"""A compiled weighted k-means against the shipped batched one (issue 21, item 6; docs/speed.md):
the same farthest-first start and 15 Lloyd iterations in float32, one agent at a time in numba,
on 64 random smooth heatmaps refined to 70 x 70 cells with per-agent affine world maps. Prints
the milliseconds per agent of both and how many agents end with other centres. numba is not a
dependency of ssagcn (see docs/speed.md); install it to run this: ``pip install numba``.

    OMP_NUM_THREADS=1 python experiments/scripts/kmeans_numba_probe.py
"""

from __future__ import annotations

import time

import numba
import numpy as np
import torch

from ssagcn.sampling.goal import refine_heatmap, weighted_kmeans

torch.set_num_threads(1)

@numba.njit(cache=False, nogil=True)
def km_nb(p, points, z, k, iters, out):
    """weighted_kmeans of ssagcn.sampling.goal for A agents, one at a time, into ``out`` (A, k, 2)."""
    A, Q = p.shape
    d = np.empty(Q, np.float32); assign = np.empty(Q, np.int64); best = np.empty(Q, np.float32)
    x = np.empty((Q, 2), np.float32)
    for a in range(A):
        pa = p[a]; pt = points[a]
        chosen = np.empty(k, np.int64)
        j = 0; bm = pa[0]
        for q in range(1, Q):
            if pa[q] > bm: bm = pa[q]; j = q
        chosen[0] = j
        for q in range(Q):
            dx = pt[q, 0] - pt[j, 0]; dy = pt[q, 1] - pt[j, 1]
            d[q] = dx * dx + dy * dy
        for c in range(1, k):
            j = 0; bm = pa[0] * d[0]
            for q in range(1, Q):
                v = pa[q] * d[q]
                if v > bm: bm = v; j = q
            chosen[c] = j
            for q in range(Q):
                dx = pt[q, 0] - pt[j, 0]; dy = pt[q, 1] - pt[j, 1]
                v = dx * dx + dy * dy
                if v < d[q]: d[q] = v
        m0 = np.float32(0.0); m1 = np.float32(0.0)
        for q in range(Q):
            m0 += pt[q, 0]; m1 += pt[q, 1]
        m0 /= Q; m1 /= Q
        for q in range(Q):
            x[q, 0] = pt[q, 0] - m0; x[q, 1] = pt[q, 1] - m1
        cw = np.empty((k, 2), np.float32); cz = np.empty((k, 2), np.float32); cc = np.empty(k, np.float32)
        for c in range(k):
            cw[c, 0] = x[chosen[c], 0]; cw[c, 1] = x[chosen[c], 1]
            cz[c, 0] = z[chosen[c], 0]; cz[c, 1] = z[chosen[c], 1]
        mass = np.zeros(k, np.float32)
        sw = np.zeros((k, 2), np.float32); sz = np.zeros((k, 2), np.float32)
        for it in range(iters):
            for c in range(k):
                cc[c] = cw[c, 0] * cw[c, 0] + cw[c, 1] * cw[c, 1]
            for q in range(Q):
                best[q] = np.inf
            for c in range(k):
                c0 = np.float32(-2.0) * cw[c, 0]; c1 = np.float32(-2.0) * cw[c, 1]; c2 = cc[c]
                for q in range(Q):
                    s = c2 + (x[q, 0] * c0 + x[q, 1] * c1)
                    if s < best[q]:
                        best[q] = s; assign[q] = c
            mass[:] = 0; sw[:] = 0; sz[:] = 0
            for q in range(Q):
                c = assign[q]; w = pa[q]
                mass[c] += w
                sw[c, 0] += w * x[q, 0]; sw[c, 1] += w * x[q, 1]
                sz[c, 0] += w * z[q, 0]; sz[c, 1] += w * z[q, 1]
            for c in range(k):
                if mass[c] > 1e-12:
                    cw[c, 0] = sw[c, 0] / mass[c]; cw[c, 1] = sw[c, 1] / mass[c]
                    cz[c, 0] = sz[c, 0] / mass[c]; cz[c, 1] = sz[c, 1] / mass[c]
        order = np.argsort(-mass, kind="mergesort")
        for c in range(k):
            out[a, c, 0] = cz[order[c], 0]; out[a, c, 1] = cz[order[c], 1]


def main() -> None:
    gen = torch.Generator().manual_seed(0)
    G = 24
    lin = torch.linspace(-2.6, 2.6, G)
    zz = torch.stack(torch.meshgrid(lin, lin, indexing="ij"), -1).reshape(-1, 2)
    A = 64
    logits = torch.randn(A, 1, G, G, generator=gen)
    logits = torch.nn.functional.avg_pool2d(logits, 5, 1, 2) * 8
    F_ = torch.randn(A, 2, 2, generator=gen) * 20
    pts = 1000 + torch.randn(A, 1, 2, generator=gen) * 300 + torch.einsum("aij,qj->aqi", F_, zz)
    p, cells, cz = refine_heatmap(logits.reshape(A, -1), pts, zz, 3)
    t = time.perf_counter(); ref = weighted_kmeans(p, cells, cz, 20); tt = time.perf_counter() - t
    out = np.empty((A, 20, 2), np.float32)
    t = time.perf_counter()
    km_nb(p.numpy()[:2], cells.contiguous().numpy()[:2], cz.contiguous().numpy(), 20, 15, out[:2])
    print(f"first call (numba compiles): {time.perf_counter() - t:.2f} s")
    t = time.perf_counter(); km_nb(p.numpy(), cells.contiguous().numpy(), cz.contiguous().numpy(), 20, 15, out); tn = time.perf_counter() - t
    o = torch.from_numpy(out)
    print(f"torch {tt*1e3/A:.3f} ms/agent, numba {tn*1e3/A:.3f} ms/agent, x{tt/tn:.1f}")
    diff = (o - ref).abs().amax((1, 2))
    print("max diff", diff.max().item(), "agents differing >1e-5:", (diff > 1e-5).sum().item())


if __name__ == "__main__":
    main()
