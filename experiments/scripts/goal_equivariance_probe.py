#!/usr/bin/env python
"""How far the shipped ``zara1_goal`` follows a rigidly moved scene end to end (docs/model.md,
``model.frame``): windows of zara1's val file ``crowds_zara02_val.txt`` (every 25th frame from the
20th, 12 windows), predicted with K=20 on the camera's scene as they are and with the tracks and
the scene's homography moved together (rotated by 0.7 rad, by 90 degrees and shifted (3, -2) m,
or shifted by 1 mm). In exact arithmetic every forecast would move with them. Reported per motion:
the largest error of the moved Gaussian means, and the share of agents whose K=20 final goals
(matched one to one by least distance) moved by more than 1 cm; then, for the 0.7 rad rotation,
the error of each agent's means beside the distance it moved over its 8 observed steps (the
agent-frame heading of an agent that barely moved is set by its annotation jitter). A stability
measurement: no metric is computed.

    OMP_NUM_THREADS=1 python experiments/scripts/goal_equivariance_probe.py
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import torch
from scipy.optimize import linear_sum_assignment

from ssagcn import Predictor, read_scene
from ssagcn.resources import DATASET_DIR

MOTIONS = {"rotated 0.7 rad": (0.7, (0.0, 0.0)), "rotated 90 deg, shifted (3, -2) m": (math.pi / 2, (3.0, -2.0)),
           "shifted 1 mm": (0.0, (1e-3, 0.0))}


def main() -> None:
    torch.set_num_threads(1)
    pred = Predictor.from_pretrained("zara1_goal")
    scene = read_scene("crowds_zara02", pred.cfg)
    data = np.loadtxt(DATASET_DIR / "eth_ucy" / "zara1" / "val" / "crowds_zara02_val.txt")
    frames = np.unique(data[:, 0])
    step = np.diff(frames).min()
    windows = [data[(data[:, 0] <= end) & (data[:, 0] > end - 8 * step)] for end in frames[20::25][:12]]
    per_agent: list[tuple[float, float]] = []
    for name, (angle, shift) in MOTIONS.items():
        c, s = math.cos(angle), math.sin(angle)
        T = np.array([[c, -s, shift[0]], [s, c, shift[1]], [0.0, 0.0, 1.0]])
        moved_scene = dataclasses.replace(scene, homography=T @ np.asarray(scene.homography))
        mean_err, goal_moves = 0.0, []
        for win in windows:
            a = pred.predict(win, samples=20, seed=0, scene=scene)
            if not len(a.ped_ids):
                continue
            moved = win.copy()
            moved[:, 2:4] = win[:, 2:4] @ T[:2, :2].T + T[:2, 2]
            b = pred.predict(moved, samples=20, seed=0, scene=moved_scene)
            err = np.abs(a.mean @ T[:2, :2].T + T[:2, 2] - b.mean).max(axis=(1, 2))
            mean_err = max(mean_err, float(err.max()))
            ends = a.samples[:, :, -1] @ T[:2, :2].T + T[:2, 2]
            for i, pid in enumerate(a.ped_ids):
                d = np.linalg.norm(ends[i][:, None] - b.samples[i, :, -1][None], axis=-1)
                r, k = linear_sum_assignment(d)
                goal_moves.append(d[r, k].max())
                if name == "rotated 0.7 rad":
                    track = win[win[:, 1] == pid][:, 2:4]
                    per_agent.append((float(np.linalg.norm(track[-1] - track[0])), float(err[i])))
        g = np.array(goal_moves)
        print(f"{name}: {len(g)} agents; means off by at most {mean_err:.1e} m; K=20 goal set moved > 1 cm for "
              f"{np.mean(g > 1e-2):.1%} of agents (largest {g.max():.3f} m)")
    moved_by, err = np.array(per_agent).T
    for lo, hi in ((0.0, 0.05), (0.05, 0.5), (0.5, np.inf)):
        sel = (moved_by >= lo) & (moved_by < hi)
        if sel.any():
            print(f"rotated 0.7 rad, agents that moved {lo:g}-{hi:g} m in 3.2 s: {sel.sum()}, "
                  f"means off by at most {err[sel].max():.1e} m")


if __name__ == "__main__":
    main()
