"""A/B of one streaming update, old code against new, in one process: the functions that the
streaming-speed commits change are taken from an older checkout (``--base``, e.g.
``git worktree add /tmp/base 1785096``) and swapped in and out update by update, so that the
host's speed drifts (which move separate runs by 1.5x on a shared machine) fall on both alike. It
prints both sides' p50 / p99, the median of the per-update ratio new / old, and the largest
difference of their forecasts (samples and K=1 point).

What it swaps (``use``), each from the base checkout's own source: the goal sampler's functions
(``GOAL_FUNCTIONS``), the heatmap network's ``forward_all``, ``SceneBank.inputs``,
``SceneInputs.walkable_at`` (and its ``_walkable_in``), the "ssa" graph kernel, the Halton points,
``heading_scale``, ``purposive_features`` and the noise samplers' ``draw``. Run from the
repository root, one thread::

    OMP_NUM_THREADS=1 python experiments/scripts/update_ab.py --base /tmp/base \\
        --checkpoint src/ssagcn/assets/checkpoints/sdd_goal_rt.pt [--sampler scene_halton]

With ``--sampler scene_halton`` the update is the paper's reference (no scene, K=1 the mean).
(The run against 3e374a1, ``experiments/results/speed/update_ab_3e374a1.txt``, used this script at
c4b5d70, with hand copies of that checkout's ``SceneBank.inputs`` and ``walkable_at``.)
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
import types
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

import ssagcn.data.scenes as scenes_module  # noqa: E402
import ssagcn.models.graph as graph_module  # noqa: E402
import ssagcn.models.scene_attention as attention_module  # noqa: E402
import ssagcn.sampling.goal as goal_module  # noqa: E402
import ssagcn.sampling.noise as noise_module  # noqa: E402
import ssagcn.sampling.purposive as purposive_module  # noqa: E402
from bench_goal import DEFAULT_SDD_ROOT, PEDESTRIANS, PX_PER_M, Predictor, sdd_scene, walkers  # noqa: E402
from ssagcn.inference.streaming import StreamingPredictor  # noqa: E402

#: the module-level functions of ssagcn.sampling.goal that are taken from the base checkout
GOAL_FUNCTIONS = ("goal_inputs", "learned_goals", "heatmap_median", "goal_heatmap", "goal_point", "goal_gaussians")


def base_namespace(path: Path, cut: str | None = None, drop: str | None = None) -> dict:
    """The module source at ``path`` executed as a fresh module (up to ``cut``; without ``drop``),
    registered in ``sys.modules`` so that its dataclasses can be built; returns its namespace."""
    source = path.read_text()
    if cut:
        source = source[: source.index(cut)]
    if drop:
        source = source.replace(drop, "")
    module = types.ModuleType(f"base_{path.stem}")
    sys.modules[module.__name__] = module
    exec(compile(source, module.__name__, "exec"), module.__dict__)
    return module.__dict__


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--base", required=True, type=Path, help="an older checkout of the repository")
    parser.add_argument("--checkpoint", required=True, help="a goal model (goal.place=learned: K=20)")
    parser.add_argument("--sampler", default="goal", choices=["goal", "scene_halton"])
    parser.add_argument("--updates", type=int, default=200)
    args = parser.parse_args()
    torch.set_num_threads(1)
    src = args.base / "src/ssagcn"
    goal = base_namespace(src / "sampling/goal.py", drop="GOAL = register_sampler(GoalSampler())")
    goal["GOAL"] = goal_module.GOAL
    graph = base_namespace(src / "models/graph.py")
    noise = base_namespace(src / "sampling/noise.py", cut="for _name in sorted(SAMPLERS):")
    purposive = base_namespace(src / "sampling/purposive.py", cut="def purposive_gaussians")
    attention = base_namespace(src / "models/scene_attention.py")["SceneInputs"]
    bank = base_namespace(src / "data/scenes.py")["SceneBank"]
    here = attention_module.SceneInputs
    sides = {
        "new": ({n: getattr(goal_module, n) for n in GOAL_FUNCTIONS}, goal_module.GoalHeatmap.forward_all,
                dict(goal_module.GOAL_POINT), scenes_module.SceneBank.inputs, here.walkable_at,
                getattr(here, "_walkable_in", None), graph_module.KERNELS["ssa"], noise_module.halton_noise,
                noise_module.heading_scale, purposive_module.purposive_features, noise_module.NoiseSampler.draw),
        "old": ({n: goal[n] for n in GOAL_FUNCTIONS}, goal["GoalHeatmap"].forward_all, dict(goal["GOAL_POINT"]),
                bank.inputs, attention.walkable_at, getattr(attention, "_walkable_in", None), graph["ssa_weights"],
                noise["halton_noise"], noise["heading_scale"], purposive["purposive_features"],
                noise["NoiseSampler"].draw),
    }

    def use(side: str) -> None:
        functions, forward_all, points, inputs, walkable_at, walkable_in, ssa, halton, scale, features, draw = sides[side]
        for name, f in functions.items():
            setattr(goal_module, name, f)
        goal_module.GoalHeatmap.forward_all = forward_all
        goal_module.GOAL_POINT.clear()
        goal_module.GOAL_POINT.update(points)
        scenes_module.SceneBank.inputs = inputs
        here.walkable_at, here._walkable_in = walkable_at, walkable_in
        graph_module.KERNELS["ssa"] = ssa
        noise_module.halton_noise = halton
        for module in (noise_module, goal_module, purposive_module):  # each reads its own imported name
            module.heading_scale = scale
        goal["heading_scale"] = scale  # and the base goal functions their own namespace's
        goal_module.purposive_features = goal["purposive_features"] = features
        noise_module.NoiseSampler.draw = draw
        noise["heading_scale"] = scale  # the base draw reads its own namespace's

    pred = Predictor.from_checkpoint(args.checkpoint)
    scene = sdd_scene(DEFAULT_SDD_ROOT, "coupa_1", image=False)
    if args.sampler == "scene_halton":  # the reference of bench_goal.py: no scene, K=1 the mean
        pred = Predictor(pred.model, dataclasses.replace(pred.cfg, eval=dataclasses.replace(pred.cfg.eval,
                                                                                            point="mean")),
                         pred.meta, pred.name)
    w, h = scene.size
    warmup = 12
    traj = walkers(PEDESTRIANS, warmup + args.updates) * PX_PER_M + np.array([w / 2 - 15 * PX_PER_M,
                                                                             h / 2 - 15 * PX_PER_M])
    ids = np.arange(PEDESTRIANS, dtype=np.float64)
    streams = {s: StreamingPredictor(pred, samples=20, sampler=args.sampler,
                                     scene=scene if args.sampler == "goal" else None) for s in sides}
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
    print(f"{args.checkpoint}, sampler {args.sampler}: {PEDESTRIANS} pedestrians, K=20, {args.updates} updates, "
          "one thread, old and new alternating")
    print(f"  old  p50 {np.percentile(o, 50):6.2f} ms  p99 {np.percentile(o, 99):6.2f} ms")
    print(f"  new  p50 {np.percentile(n, 50):6.2f} ms  p99 {np.percentile(n, 99):6.2f} ms")
    print(f"  median per-update ratio new / old {np.median(n / o):.3f}; largest forecast difference {diff:.2g} "
          "(the checkpoint's units)")


if __name__ == "__main__":
    main()
