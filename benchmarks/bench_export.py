"""Forward latency of the exported model: PyTorch eager vs TorchScript vs onnxruntime, one thread.

    OMP_NUM_THREADS=1 python benchmarks/bench_export.py [--checkpoint univ] [--json FILE]

On the univ test split (947 windows, up to 57 agents): (1) the whole split in size-sorted padded
batches of 128 windows (best of 3), (2) one window of the largest size, batch 1 (p50 of 200 calls).
Both adjacency modes: built inside the model, or given as an input (then the cached graphs are
used and graph building is not timed). The exported outputs are checked against eager.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from ssagcn.checkpoints import load_model
from ssagcn.data.batches import collate, size_sorted_chunks
from ssagcn.data.datasets import load_split
from timing import best_of

from ssagcn.inference.export import ExportModule, export_model, onnx_session


def p50(fn: Callable[[], object], calls: int = 200, warmup: int = 20) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(calls):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.percentile(times, 50))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default="univ", help="zoo name or model file")
    ap.add_argument("--split", default="univ")
    ap.add_argument("--json")
    args = ap.parse_args()
    torch.set_num_threads(1)
    model, cfg, _ = load_model(args.checkpoint)
    ws = load_split(dataclasses.replace(cfg.data, split=args.split), "test", cfg.graph)
    T = cfg.data.obs_len
    batches = [collate(ws, c, T) for c in size_sorted_chunks(ws, 128)]
    single = collate(ws, [int(np.argmax(ws.sizes))], T)
    eager = ExportModule(model)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for mode in ("inside", "input"):
            feeds = lambda b: (b.traj[:, :T], b.mask.float()) + ((b.adj,) if mode == "input" else ())  # noqa: E731
            ts = torch.jit.load(str(export_model(model, Path(tmp) / f"{mode}.pt", "torchscript", mode)))
            sess = onnx_session(export_model(model, Path(tmp) / f"{mode}.onnx", "onnx", mode))
            names = [i.name for i in sess.get_inputs()]
            np_feeds = {id(b): dict(zip(names, [a.numpy() for a in feeds(b)])) for b in batches + [single]}
            backends = {
                "pytorch eager": lambda b: eager(*feeds(b)),
                "torchscript": lambda b: ts(*feeds(b)),
                "onnxruntime": lambda b: sess.run(None, np_feeds[id(b)]),
            }
            with torch.no_grad():
                ref = [eager(*feeds(b))[0].numpy() for b in batches]
                for name, fn in backends.items():
                    out = [np.asarray(fn(b)[0]) for b in batches]
                    diff = max(float(np.abs(o - r).max()) for o, r in zip(out, ref))
                    split_s = best_of(lambda: [fn(b) for b in batches])
                    one_ms = p50(lambda: fn(single)) * 1e3
                    results.append({"adjacency": mode, "backend": name, "split_s": split_s, "single_ms": one_ms, "max_diff": diff})
    print(f"forward latency, {args.split} test ({len(ws)} windows, up to {int(ws.sizes.max())} agents), 1 thread, "
          f"model {args.checkpoint}")
    print(f"| adjacency | backend | whole split, batches of 128 (s) | one window of {int(ws.sizes.max())} agents, p50 (ms) | max |mu diff| vs eager |")
    print("|---|---|---|---|---|")
    for r in results:
        print(f"| {r['adjacency']} | {r['backend']} | {r['split_s']:.3f} | {r['single_ms']:.2f} | {r['max_diff']:.1e} |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=1)


if __name__ == "__main__":
    main()
