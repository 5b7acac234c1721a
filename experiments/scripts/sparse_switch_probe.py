"""How far one agent's forecast moves when a far newcomer joins a crowd (docs/model.md, "graph.neighbours"):
the shipped ``eth_ucy`` model, 100 random walkers in a 12 m square (seeds 0-4), then one more 80 m away, so the
scene crosses ``graph.sparse_above`` (dense -> 5 m sparse graph); and 99 walkers + 1, both dense.

    python experiments/scripts/sparse_switch_probe.py > experiments/results/graph/sparse_switch_probe.txt
"""

from __future__ import annotations

import numpy as np

from ssagcn import Predictor


def scene(start: np.ndarray, vel: np.ndarray, extra: int) -> np.ndarray:
    """Rows ``frame ped x y`` of the walkers over 8 steps of 0.4 s, with ``extra`` walkers 80 m away."""
    rows = [(t, i, *(start[i] + vel[i] * 0.4 * t)) for t in range(8) for i in range(len(start))]
    rows += [(t, 1000 + j, 80.0 + j, 80.0 + 0.4 * t) for t in range(8) for j in range(extra)]
    return np.array(rows, dtype=np.float64)


def main() -> None:
    pred = Predictor.from_pretrained("eth_ucy")
    print(f"model eth_ucy, graph.neighbours={pred.model.graph_cfg.neighbours}, sparse_above={pred.model.graph_cfg.sparse_above}, "
          f"radius={pred.model.graph_cfg.radius:g} m; forecast means, |dx|, |dy| per step and agent")
    for n in (100, 99):
        for seed in range(5):
            rng = np.random.default_rng(seed)
            start, vel = rng.uniform(0, 12, (n, 2)), rng.normal(0, 0.7, (n, 2))
            alone = pred.predict(scene(start, vel, 0), samples=0).mean
            joined = pred.predict(scene(start, vel, 1), samples=0).mean[:n]
            shift = np.abs(alone - joined)
            print(f"{n:3d} walkers + 1 at 80 m (seed {seed}): max {shift.max():.4f} m, mean {shift.mean():.5f} m")


if __name__ == "__main__":
    main()
