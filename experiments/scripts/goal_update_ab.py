"""A/B of the goal sampler's streaming update, old code against new, in one process: the goal
functions of an older checkout (``--base``, e.g. ``git worktree add /tmp/base 3e374a1``) are patched
in and out update by update, so that the host's speed drifts (which move separate runs by 1.5x on
a shared machine) fall on both alike. It prints both sides' p50 / p99, the median of the per-update
ratio new / old, and the largest difference of their forecasts (samples and K=1 point).

Which functions it swaps is written below (``SWAPPED``, the network's ``forward_all`` and
``SceneBank.inputs``): those changed after 3e374a1 to make the update faster. Run from the
repository root, one thread::

    OMP_NUM_THREADS=1 python experiments/scripts/goal_update_ab.py --base /tmp/base \
        --checkpoint src/ssagcn/assets/checkpoints/sdd_goal_rt.pt
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

import ssagcn.data.scenes as scenes_module  # noqa: E402
import ssagcn.sampling.goal as goal_module  # noqa: E402
from bench_goal import DEFAULT_SDD_ROOT, PEDESTRIANS, PX_PER_M, Predictor, sdd_scene, walkers  # noqa: E402
from ssagcn.inference.streaming import StreamingPredictor  # noqa: E402

#: the module-level functions of ssagcn.sampling.goal that are taken from the base checkout
SWAPPED = ("goal_inputs", "learned_goals", "heatmap_median", "goal_heatmap", "goal_point", "goal_gaussians")


def old_scene_inputs(self, file_index, positions, mask):
    """SceneBank.inputs before this change: it always indexed (copied) the scenes it used."""
    used, index = np.unique(self.file_scene[np.asarray(file_index, np.int64)], return_inverse=True)
    sel = torch.from_numpy(used)
    return scenes_module.SceneInputs(self.maps[sel], self.world_to_grid[sel], torch.from_numpy(index.reshape(-1)),
                                     positions, mask, None if self.walkable is None else self.walkable[sel])


def base_goal_namespace(base: Path) -> dict:
    """The base checkout's ssagcn/sampling/goal.py executed without registering its sampler again."""
    source = (base / "src/ssagcn/sampling/goal.py").read_text()
    source = source.replace("GOAL = register_sampler(GoalSampler())", "")
    namespace = {"__name__": "base_goal"}
    exec(compile(source, "base_goal", "exec"), namespace)
    namespace["GOAL"] = goal_module.GOAL
    return namespace


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--base", required=True, type=Path, help="an older checkout of the repository")
    parser.add_argument("--checkpoint", required=True, help="a goal model (goal.place=learned: K=20)")
    parser.add_argument("--updates", type=int, default=200)
    args = parser.parse_args()
    torch.set_num_threads(1)
    old = base_goal_namespace(args.base)
    sides = {
        "new": ({n: getattr(goal_module, n) for n in SWAPPED}, goal_module.GoalHeatmap.forward_all,
                scenes_module.SceneBank.inputs, dict(goal_module.GOAL_POINT)),
        "old": ({n: old[n] for n in SWAPPED}, old["GoalHeatmap"].forward_all, old_scene_inputs,
                dict(old["GOAL_POINT"])),
    }

    def use(side: str) -> None:
        functions, forward_all, inputs, points = sides[side]
        for name, f in functions.items():
            setattr(goal_module, name, f)
        goal_module.GoalHeatmap.forward_all = forward_all
        scenes_module.SceneBank.inputs = inputs
        goal_module.GOAL_POINT.clear()
        goal_module.GOAL_POINT.update(points)

    pred = Predictor.from_checkpoint(args.checkpoint)
    scene = sdd_scene(DEFAULT_SDD_ROOT, "coupa_1", image=False)
    w, h = scene.size
    warmup = 12
    traj = walkers(PEDESTRIANS, warmup + args.updates) * PX_PER_M + np.array([w / 2 - 15 * PX_PER_M,
                                                                             h / 2 - 15 * PX_PER_M])
    ids = np.arange(PEDESTRIANS, dtype=np.float64)
    streams = {s: StreamingPredictor(pred, samples=20, sampler="goal", scene=scene) for s in sides}
    times: dict[str, list[float]] = {s: [] for s in sides}
    diff = 0.0
    for t in range(len(traj)):
        out = {}
        for side in ("old", "new") if t % 2 else ("new", "old"):
            use(side)
            t0 = time.perf_counter()
            out[side] = streams[side].update(t, np.column_stack([ids, traj[t]]))
            if t >= warmup:
                times[side].append((time.perf_counter() - t0) * 1e3)
        if out["old"] is not None and out["old"].samples.size:
            diff = max(diff, float(np.abs(out["old"].samples - out["new"].samples).max()))
            if out["old"].point is not None:
                diff = max(diff, float(np.abs(out["old"].point - out["new"].point).max()))
    use("new")
    o, n = np.array(times["old"]), np.array(times["new"])
    print(f"{args.checkpoint}: {PEDESTRIANS} pedestrians, K=20, {args.updates} updates, one thread, old and new "
          "alternating")
    print(f"  old  p50 {np.percentile(o, 50):6.2f} ms  p99 {np.percentile(o, 99):6.2f} ms")
    print(f"  new  p50 {np.percentile(n, 50):6.2f} ms  p99 {np.percentile(n, 99):6.2f} ms")
    print(f"  median per-update ratio new / old {np.median(n / o):.3f}; largest forecast difference {diff:.2g} "
          "(the checkpoint's units)")


if __name__ == "__main__":
    main()
