"""How much a pedestrian's step changes between two model steps in the shipped recordings: the data behind
``ssagcn.inference.predict.MAX_ACCELERATION`` (a history whose step changes by more is taken for two people).

For every ETH/UCY recording (metres) and the SDD split files (pixels), over consecutive 0.4 s steps of one
track: quantiles of the step length and of the change of the step (|x[t+1] - 2 x[t] + x[t-1]|), and the share
of the 8-step track windows that the limit (3.2 m; 80 px on SDD, model.input_scale 25) would refuse.

    python experiments/scripts/step_change_probe.py > experiments/results/graph/step_change_probe.txt
"""

from __future__ import annotations

import glob

import numpy as np

from ssagcn.inference.predict import jump_limit
from ssagcn.resources import DATASET_DIR

QUANTILES = (0.5, 0.99, 0.999, 0.9999, 1.0)


def tracks(path: str, frame_step: float):
    """Each pedestrian's runs of consecutive steps (``frame_step`` apart) as (n, 2) positions."""
    d = np.loadtxt(path)
    for p in np.unique(d[:, 1]):
        t = d[d[:, 1] == p]
        t = t[np.argsort(t[:, 0])]
        cuts = np.flatnonzero(~np.isclose(np.diff(t[:, 0]), frame_step)) + 1
        yield from (run[:, 2:4] for run in np.split(t, cuts) if len(run) >= 3)


def report(name: str, files: list[str], frame_step: float, limit: float, units: str) -> None:
    steps, changes, windows, refused = [], [], 0, 0
    for f in files:
        for xy in tracks(f, frame_step):
            steps.append(np.linalg.norm(np.diff(xy, axis=0), axis=1))
            change = np.linalg.norm(np.diff(xy, n=2, axis=0), axis=1)
            changes.append(change)
            for s in range(len(xy) - 7):  # 8 positions: changes s .. s+5
                windows += 1
                refused += change[s:s + 6].max() > limit
    steps, changes = np.concatenate(steps), np.concatenate(changes)
    q = lambda x: ", ".join(f"{k:g}: {np.quantile(x, k):.3g}" for k in QUANTILES)  # noqa: E731
    print(f"{name} ({units}): step length quantiles {q(steps)}")
    print(f"{name} ({units}): step change quantiles {q(changes)}")
    print(f"{name}: {refused} of {windows} 8-step track windows ({100 * refused / max(windows, 1):.2f} %) change by "
          f"more than the limit of {limit:g} {units}")


def main() -> None:
    eth = sorted(glob.glob(str(DATASET_DIR / "eth_ucy" / "raw" / "all_data" / "*.txt")))
    for f in eth:
        report(f.rsplit("/", 1)[-1], [f], 10, jump_limit(0.4, 1.0), "m")
    report("ETH/UCY, all", eth, 10, jump_limit(0.4, 1.0), "m")
    report("SDD, train + val + test", sorted(glob.glob(str(DATASET_DIR / "sdd" / "*" / "*.txt"))), 12,
           jump_limit(0.4, 25.0), "px")


if __name__ == "__main__":
    main()
