"""The paper's qualitative figures for ``ssagcn reproduce``: Fig. 6 (predicted distributions of
several models side by side), Fig. 7 (the social graph: social soft attention beside the
Social-STGCNN kernel) and Fig. 8 (SDD predictions drawn on the scene).

The windows are chosen by fixed rules, written here before any figure was looked at: Fig. 6 and 7
show the first zara1 test window (in file order) with 4 to 6 pedestrians, Fig. 8 the first SDD
test window of video ``coupa_0`` with at least 3 pedestrians.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch

from ssagcn.checkpoints import load_model
from ssagcn.data.windows import WindowSet
from ssagcn.data.batches import collate
from ssagcn.data.datasets import build_dataset
from ssagcn.evaluation.predictors import ModelPredictor

#: Fig. 6 / 7: the split and the window rule (number of pedestrians)
FIG6_SPLIT, FIG6_SIZES = "zara1", (4, 6)
#: Fig. 6: the models side by side (zoo names) and the label of each panel
FIG6_MODELS = (("zara1", "SSAGCN (scene_halton)"), ("zara1_purposive", "SSAGCN + purposive sampler"))
#: Fig. 8: the SDD test video and the smallest window shown; the models side by side
FIG8_VIDEO, FIG8_MIN_AGENTS = "coupa_0", 3
FIG8_MODELS = (("sdd", "SSAGCN (scene_halton)"), ("sdd_goal", "SSAGCN + goal sampler"))
K, SEED = 20, 0


def first_window(ws: WindowSet, sizes: tuple[int, int], file_stem: str | None = None) -> int:
    """The first window (file order) with ``sizes[0] <= n <= sizes[1]`` agents, of ``file_stem`` if given."""
    n = ws.sizes
    for w in range(len(ws)):
        if sizes[0] <= n[w] <= sizes[1] and (file_stem is None or Path(ws.files[ws.file_index[w]]).stem == file_stem):
            return w
    raise ValueError(f"no window with {sizes[0]}-{sizes[1]} agents" + (f" in {file_stem}" if file_stem else ""))


def window_forecast(ref: str, dataset: str, phase: str, window: int, split: str | None = None) -> dict[str, Any]:
    """One window forecast by model ``ref`` (K samples, seed 0), in the layout of
    :func:`ssagcn.evaluation.plots.load_window`."""
    model, cfg, _ = load_model(ref)
    ds = build_dataset(dataset)
    cfg = ds.model_config(cfg)
    ws, scenes = ds.windows(cfg, phase)
    if split is not None and cfg.data.split != split:
        raise ValueError(f"{ref} is a model of split {cfg.data.split}, not {split}")
    batch = collate(ws, [window], cfg.data.obs_len, scenes)
    n = int(batch.mask.sum())
    _, samples, mean = ModelPredictor(model).predict(batch, cfg.data.obs_len, K, cfg.eval.sampler,
                                                     torch.Generator().manual_seed(SEED))
    lo = ws.offsets[window]
    return {"obs": ws.traj[lo:lo + n, :cfg.data.obs_len], "future": ws.traj[lo:lo + n, cfg.data.obs_len:],
            "mean": mean[0, :, :n].permute(1, 0, 2).numpy(), "samples": samples[:, 0, :, :n].permute(2, 0, 1, 3).numpy(),
            "ped_ids": ws.ped_ids[lo:lo + n], "labels": [str(p) for p in ws.agent_ids(window)], "file": ws.files[ws.file_index[window]],
            "meta": json.dumps({"units": cfg.data.units, "sampler": cfg.eval.sampler, "checkpoint": ref})}


def _panels(panels: Sequence[tuple[str, dict[str, Any]]], out: Path, title: str, units: str,
            scene_image: Path | None = None) -> Path:
    from matplotlib.figure import Figure

    from ssagcn.evaluation.plots import draw_window, save_figure

    fig = Figure(figsize=(6.5 * len(panels), 5.5), layout="constrained")
    for k, (label, w) in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), k + 1)
        draw_window(ax, w, units, scene_image, None if scene_image is None else np.eye(3))
        ax.set_title(label, fontsize=10)
        if k == 0:
            ax.legend(loc="best", fontsize=8)
    fig.suptitle(title)
    return save_figure(fig, out)


def paper_figures(out_dir: Path) -> dict[str, Any]:
    """Write ``fig6_distributions.png``, ``fig7_graph.png`` and ``fig8_sdd_scene.png`` into
    ``out_dir``; returns what each shows."""
    from ssagcn.data.datasets import load_split
    from ssagcn.evaluation.plots import plot_graph
    from ssagcn.data.datasets.sdd import DEFAULT_SDD_ROOT, load_sdd, scene_paths

    out_dir.mkdir(parents=True, exist_ok=True)
    _, zcfg, _ = load_model(FIG6_MODELS[0][0])
    zws = load_split(zcfg.data, "test")
    w6 = first_window(zws, FIG6_SIZES)
    panels = [(label, window_forecast(ref, "eth_ucy", "test", w6, FIG6_SPLIT)) for ref, label in FIG6_MODELS]
    name = Path(zws.files[zws.file_index[w6]]).name
    _panels(panels, out_dir / "fig6_distributions.png",
            f"Fig. 6: {FIG6_SPLIT} test window {w6} ({name}), K={K} samples each, seed {SEED}", "m")
    plot_graph(zws.tracks(w6)[:, :zcfg.data.obs_len], -1, out_dir / "fig7_graph.png",
               title=f"Fig. 7: {FIG6_SPLIT} test window {w6}", graph=zcfg.graph,
               labels=[str(p) for p in zws.agent_ids(w6)], units="m")
    _, scfg, _ = load_model(FIG8_MODELS[0][0])
    sws = load_sdd(scfg, "test", graphs=False)
    w8 = first_window(sws, (FIG8_MIN_AGENTS, 10**6), FIG8_VIDEO)
    panels = [(label, window_forecast(ref, "sdd", "test", w8)) for ref, label in FIG8_MODELS]
    _panels(panels, out_dir / "fig8_sdd_scene.png",
            f"Fig. 8: SDD test window {w8} ({FIG8_VIDEO}), K={K} samples each, on the reference frame", "px",
            scene_image=scene_paths(DEFAULT_SDD_ROOT, FIG8_VIDEO)["reference"])
    return {"fig6": {"split": FIG6_SPLIT, "window": w6, "file": name, "models": [r for r, _ in FIG6_MODELS]},
            "fig7": {"split": FIG6_SPLIT, "window": w6, "graph": zcfg.graph.__dict__},
            "fig8": {"video": FIG8_VIDEO, "window": w8, "models": [r for r, _ in FIG8_MODELS]},
            "samples": K, "seed": SEED}
