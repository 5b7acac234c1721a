"""Plot results/bench_crowd.json (benchmarks/bench_crowd.py) as docs/crowd_scaling.png.

    python benchmarks/plot_crowd.py [--json results/bench_crowd.json] [--output docs/crowd_scaling.png]

Left: StreamingPredictor.update p99 (p50 thin, p99 of the process's CPU time dash-dotted) against N, dense and sparse, with the targets and a line
through the sparse N = 1,000 point with slope 1 (linear cost); right: Predictor.predict peak
resident memory. Hollow markers and dashed lines are estimated (dense at 10,000, not run).
"""

from __future__ import annotations

import argparse
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default="results/bench_crowd.json")
    ap.add_argument("--output", default="docs/crowd_scaling.png")
    args = ap.parse_args()
    with open(args.json) as fh:
        doc = json.load(fh)
    rows = doc["rows"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    style = {"dense": ("tab:red", "s"), "sparse": ("tab:blue", "o")}
    for ax, key, label in ((axes[0], "stream_p99_ms", "streaming update (ms): wall p99 (markers), p50 thin"),
                           (axes[1], "predict_peak_mb", "predict peak resident memory (MB)")):
        for graph, (color, marker) in style.items():
            mine = sorted((r for r in rows if r["graph"] == graph), key=lambda r: r["pedestrians"])
            run = [r for r in mine if not r["estimated"]]
            ax.plot([r["pedestrians"] for r in run], [r[key] for r in run], marker=marker, color=color,
                    label=f"{graph}" + (f" (radius {doc['radius_m']:g} m)" if graph == "sparse" else ""))
            est = [r for r in mine if r["estimated"]]
            if est and run:
                ax.plot([run[-1]["pedestrians"], est[0]["pedestrians"]], [run[-1][key], est[0][key]], ls="--",
                        color=color)
                ax.plot([r["pedestrians"] for r in est], [r[key] for r in est], marker=marker, ls="none",
                        mfc="white", color=color, label=f"{graph}, estimated (not run)")
        if key == "stream_p99_ms":  # p50 as a thin line under each p99 curve
            for graph, (color, marker) in style.items():
                run = sorted((r for r in rows if r["graph"] == graph and not r["estimated"]), key=lambda r: r["pedestrians"])
                ax.plot([r["pedestrians"] for r in run], [r["stream_p50_ms"] for r in run], color=color, lw=0.8,
                        alpha=0.6, label=f"{graph} p50")
                ax.plot([r["pedestrians"] for r in run], [r["stream_cpu_p99_ms"] for r in run], color=color, lw=1.2,
                        ls="-.", label=f"{graph} p99 of CPU time")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("pedestrians N")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    sparse = {r["pedestrians"]: r for r in rows if r["graph"] == "sparse"}
    if 1000 in sparse:
        n = np.array([100, 10000])
        axes[0].plot(n, sparse[1000]["stream_p99_ms"] * n / 1000, color="gray", lw=0.8, ls=":", label="linear in N")
    axes[0].plot([1000, 10000], [25, 250], "k_", ms=14, mew=2, label="target p99")
    axes[1].plot([10000], [2048], "k_", ms=14, mew=2, label="target 2 GB")
    for ax in axes:
        ax.legend(fontsize=8)
    fig.suptitle(f"crowd scaling, one CPU thread, {doc['density_per_m2']:.2f} pedestrians/m$^2$ "
                 "(benchmarks/bench_crowd.py)", fontsize=10)
    fig.tight_layout()
    fig.savefig(args.output, dpi=110)
    print(f"written to {args.output}")


if __name__ == "__main__":
    main()
