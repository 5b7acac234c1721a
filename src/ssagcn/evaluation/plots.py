"""PNG figures (matplotlib, Agg canvas, no pyplot state): predictions of one window, the social
graph of one observed step, and training curves.

Homographies: ``H`` (3x3, e.g. ETH/UCY ``H.txt``) maps pixel ``[u, v, 1]`` to world; world points
are mapped to pixels with ``inv(H)`` and divided by the third coordinate.
"""

from __future__ import annotations

import csv
import json
import zipfile
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.image as mpimg
import numpy as np
import torch
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import FancyArrowPatch
from scipy.stats import gaussian_kde

from ssagcn.io.atomic import atomic_open
from ssagcn.io.tracks import ped_label
from ssagcn.config import GraphConfig
from ssagcn.provenance import command, version
from ssagcn.models.graph import adjacency, velocities
from ssagcn.data.scenes import check_homography, read_homography
from ssagcn.data.scenes import world_to_pixel as scene_world_to_pixel

SSA_GRAPH = GraphConfig()
STGCNN_GRAPH = GraphConfig(kernel="stgcnn", normalization="laplacian", theta=1.0)


#: figure formats by file ending, and where each records the package version and command
FORMATS = {".png": ("png", "Software", "Source"), ".svg": ("svg", "Creator", "Description"),
           ".pdf": ("pdf", "Creator", "Subject")}
DEFAULT_DPI = 150


def check_output(path: str | Path) -> Path:
    """A figure's file name: .png, .svg or .pdf (checked before any work is done)."""
    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise ValueError(f"--output {path}: a figure is .png, .svg or .pdf")
    return path


def save_figure(fig: Figure, path: str | Path, dpi: int = DEFAULT_DPI) -> Path:
    """Write the figure as PNG, SVG or PDF (by ``path``'s ending) atomically; the file's metadata
    records the package version and the command."""
    path = check_output(path)
    if not 10 <= dpi <= 2400:
        raise ValueError(f"--dpi must be in 10..2400, got {dpi}")
    fmt, who, what = FORMATS[path.suffix.lower()]
    FigureCanvasAgg(fig)
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, format=fmt, dpi=dpi, metadata={who: f"ssagcn {version()}", what: command()})
    return path


def _unit_label(units: str | None) -> str:
    return {"m": "m", "px": "px"}.get(units or "", "world units")


# ----------------------------------------------------------------------------- homography


def world_to_pixel(points: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Map world points (..., 2) to pixel ``(u, v)`` with ``inv(H)`` (:func:`ssagcn.data.scenes.world_to_pixel`);
    ValueError if ``H`` is singular (:func:`ssagcn.data.scenes.check_homography`) or a point maps to infinity."""
    with np.errstate(divide="ignore", invalid="ignore"):
        px = scene_world_to_pixel(check_homography(H), np.asarray(points, dtype=np.float64))
    if not np.isfinite(px).all():
        raise ValueError("a point maps to infinity under the homography")
    return px


# ----------------------------------------------------------------------------- predictions


#: the arrays of a predictions file that :func:`load_window` reads
PREDICTION_KEYS = ("window_offsets", "obs", "future", "mean", "ped_ids", "files", "file_index", "meta")


def load_window(npz: str | Path, window: int) -> dict[str, Any]:
    """One window of a predictions file from ``ssagcn evaluate --save-predictions``: obs (n, 8, 2),
    future (n, 12, 2), mean (n, 12, 2), point (n, 12, 2) where the K=1 forecast is not the mean
    (``mean_label`` "K=1 forecast" for a file of ssagcn before 2026-12-17, whose ``mean`` held it),
    samples (n, K, 12, 2) when saved, ped_ids, labels (the ids
    as the tracks file gave them), file, meta. ValueError for any other file."""
    what = ("not a predictions file: give the .npz of `ssagcn evaluate --save-predictions` (or, to plot "
            "predictions, the .json / .csv of `ssagcn predict`)")
    if not Path(npz).is_file():
        raise FileNotFoundError(f"predictions file not found: {npz}")
    if not zipfile.is_zipfile(npz):
        raise ValueError(f"{npz}: {what}")
    with np.load(npz) as z:
        missing = sorted(set(PREDICTION_KEYS) - set(z.files))
        if missing:
            raise ValueError(f"{npz}: {what}; it lacks {', '.join(missing)}")
        offsets = z["window_offsets"]
        n_windows = len(offsets) - 1
        if not 0 <= window < n_windows:
            raise ValueError(f"window {window} out of range: {npz} holds windows 0..{n_windows - 1}")
        a, b = int(offsets[window]), int(offsets[window + 1])
        out: dict[str, Any] = {k: z[k][a:b] for k in ("obs", "future", "mean", "ped_ids")}
        if "samples" in z:
            out["samples"] = z["samples"][a:b]
        meta = json.loads(str(z["meta"]))
        if "point" in z and meta.get("point", "mean") != "mean":
            out["point"] = z["point"][a:b]  # the K=1 forecast, drawn beside the mean
        if "point" not in meta:  # written before the Gaussians' mean was saved apart: "mean" holds the K=1 forecast
            out["mean_label"] = "K=1 forecast"
        # files written before ped_labels was saved: the numeric ids
        out["labels"] = ([str(t) for t in z["ped_labels"][a:b]] if "ped_labels" in z
                         else [str(ped_label(p)) for p in out["ped_ids"]])
        out["file"] = str(z["files"][int(z["file_index"][window])])
        out["meta"] = str(z["meta"])
    return out


def load_forecast(path: str | Path) -> dict[str, Any]:
    """A forecast written by ``ssagcn predict`` (.json or .csv), in the layout of :func:`load_window`:
    mean (n, 12, 2), samples (n, K, 12, 2), ped_ids and labels (the ids as text); obs (n, 8, 2) from a .json (a .csv holds no
    observed steps); point (n, 12, 2), the K=1 forecast, where the file has one apart from the mean;
    meta (its provenance) and file."""
    path = Path(path)
    if path.suffix.lower() == ".json":
        doc = json.loads(path.read_text(encoding="utf-8"))
        rows, meta, observed = doc.get("predictions"), doc, {str(o["ped"]): o["xy"] for o in doc.get("observed", [])}
    else:
        with open(path, newline="", encoding="utf-8") as fh:
            first = fh.readline()
            meta = json.loads(first[1:]) if first.startswith("#") else {}
            if not first.startswith("#"):
                fh.seek(0)
            rows = list(csv.DictReader(fh))
        observed = {}
    if not rows or "mean_x" not in rows[0]:
        raise ValueError(f"{path}: not a forecast written by ssagcn predict (no predictions rows)")
    peds = list(dict.fromkeys(str(r["ped"]) for r in rows))
    steps = max(int(r["step"]) for r in rows)
    k = len(rows[0]["samples"]) if isinstance(rows[0].get("samples"), list) else \
        sum(1 for c in rows[0] if c.startswith("sample_") and c.endswith("_x"))
    mean, samples = np.zeros((len(peds), steps, 2)), np.zeros((len(peds), k, steps, 2))
    # the K=1 forecast, where it is not the mean (e.g. toward the heatmap's goal)
    point = np.zeros_like(mean) if "point_x" in rows[0] else None
    index = {p: i for i, p in enumerate(peds)}
    for r in rows:
        i, s = index[str(r["ped"])], int(r["step"]) - 1
        mean[i, s] = float(r["mean_x"]), float(r["mean_y"])
        if point is not None:
            point[i, s] = float(r["point_x"]), float(r["point_y"])
        draws = r["samples"] if isinstance(r.get("samples"), list) else \
            [(float(r[f"sample_{j}_x"]), float(r[f"sample_{j}_y"])) for j in range(k)]
        samples[i, :, s] = np.asarray(draws, dtype=np.float64).reshape(k, 2)
    out: dict[str, Any] = {"mean": mean, "samples": samples, "ped_ids": np.array(peds), "labels": peds,
                           "meta": json.dumps(meta), "file": str(path)}
    if point is not None:
        out["point"] = point
    if observed and all(p in observed for p in peds):
        out["obs"] = np.asarray([observed[p] for p in peds], dtype=np.float64)
    return out


def _density(ax, agents: np.ndarray, grid: int = 150) -> None:
    """Gaussian KDE of each agent's sample points (n, S, 2), each scaled to a peak of 1, drawn as
    filled contours of their maximum; an agent whose samples are degenerate is drawn as dots."""
    pts = agents.reshape(-1, 2)
    lo, hi = pts.min(0), pts.max(0)
    # a margin wide enough that every density has fallen off before the grid's edge (no hard edges)
    pad = 0.5 * np.maximum(hi - lo, 1e-6)
    X, Y = np.meshgrid(np.linspace(lo[0] - pad[0], hi[0] + pad[0], grid), np.linspace(lo[1] - pad[1], hi[1] + pad[1], grid))
    dens = np.zeros_like(X)
    for a in agents:
        try:
            d = gaussian_kde(a.T)(np.stack([X.ravel(), Y.ravel()])).reshape(X.shape)
        except (np.linalg.LinAlgError, ValueError):  # identical points, or fewer than 3
            ax.scatter(a[:, 0], a[:, 1], s=4, color="orange", zorder=1)
            continue
        dens = np.maximum(dens, d / d.max())
    if dens.max() > 0:
        ax.contourf(X, Y, np.ma.masked_less(dens, 0.02), levels=np.linspace(0.02, 1, 9), cmap="YlOrRd", alpha=0.6, zorder=1)


def draw_window(ax, w: dict[str, Any], units: str | None, scene_image: str | Path | None = None,
                homography: str | Path | np.ndarray | None = None) -> None:
    """Draw one window (the layout of :func:`load_window`) on ``ax``: observed (blue dashed), ground
    truth (red dashed), mean (green), the K=1 forecast where it is not the mean (``point``, orange),
    the samples' density; over ``scene_image`` in pixels (cropped to the agents) when given with its
    ``homography``, else in the data's ``units``."""
    mean, point = w["mean"], w.get("point")
    obs, fut, samples = w.get("obs"), w.get("future"), w.get("samples")
    unit = _unit_label(units)
    project = lambda p: p  # noqa: E731
    if scene_image is not None:
        H = read_homography(homography) if isinstance(homography, (str, Path)) else np.asarray(homography)
        img = mpimg.imread(scene_image)
        project = lambda p: world_to_pixel(p, H)  # noqa: E731
        ax.imshow(img, zorder=0)
        ax.set_xlabel("u (px)")
        ax.set_ylabel("v (px)")
    else:
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(f"x ({unit})")
        ax.set_ylabel(f"y ({unit})")
    if samples is not None and samples.size:
        _density(ax, project(samples.reshape(len(samples), -1, 2)))
    drawn = [project(mean.reshape(-1, 2))] + ([] if point is None else [project(point.reshape(-1, 2))])
    for i in range(len(mean)):
        m = project(mean[i])
        k1 = None if point is None else project(point[i])
        if obs is not None:
            o = project(obs[i])
            drawn.append(o)
            ax.plot(o[:, 0], o[:, 1], "b--", lw=1.5, zorder=3, label="observed" if i == 0 else None)
            ax.plot(*o[-1:].T, "o", color="blue", ms=4, zorder=5)
            m = np.concatenate([o[-1:], m])
            k1 = None if k1 is None else np.concatenate([o[-1:], k1])
            if fut is not None:
                f = np.concatenate([o[-1:], project(fut[i])])
                drawn.append(f)
                ax.plot(*f.T, "r--", lw=1.5, zorder=3, label="ground truth" if i == 0 else None)
        ax.plot(*m.T, "-", color="green", lw=2, zorder=4, label=w.get("mean_label", "mean") if i == 0 else None)
        if k1 is not None:
            ax.plot(*k1.T, "-", color="darkorange", lw=2, zorder=4, label="K=1 forecast" if i == 0 else None)
    if scene_image is not None:  # the agents with a margin, inside the image
        pts = np.concatenate(drawn)
        lo, hi = pts.min(0), pts.max(0)
        pad = np.maximum(0.15 * (hi - lo), 20.0)
        ax.set_xlim(max(lo[0] - pad[0], -0.5), min(hi[0] + pad[0], img.shape[1] - 0.5))
        ax.set_ylim(min(hi[1] + pad[1], img.shape[0] - 0.5), max(lo[1] - pad[1], -0.5))  # y down, as the image
    elif units == "px":
        ax.invert_yaxis()  # image pixels: v grows downwards


def plot_predictions(
    predictions: str | Path,
    window: int,
    out: str | Path,
    scene_image: str | Path | None = None,
    homography: str | Path | np.ndarray | None = None,
    dpi: int = DEFAULT_DPI,
) -> Path:
    """Observed tracks (blue dashed), ground truth (red dashed), mean forecast (green), the K=1
    forecast where a predict output has one apart from the mean (orange) and the density of the
    samples: one window of an ``evaluate --save-predictions`` .npz, or the forecast
    of ``ssagcn predict`` (.json / .csv; ``window`` must be 0). Over the scene image in pixel
    coordinates when ``scene_image`` and ``homography`` are given (cropped to the agents), else in the
    data's units with equal aspect (y pointing down for pixels, as in an image)."""
    if (scene_image is None) != (homography is None):
        raise ValueError("give both a scene image and its homography, or neither")
    check_output(out)
    if Path(predictions).suffix.lower() in (".json", ".csv"):
        if window != 0:
            raise ValueError(f"--window {window}: a forecast of ssagcn predict is one scene (window 0)")
        w = load_forecast(predictions)
    else:
        w = load_window(predictions, window)
    meta = json.loads(str(w["meta"]))
    fig = Figure(figsize=(8, 6))
    ax = fig.add_subplot()
    draw_window(ax, w, meta.get("units"), scene_image, homography)
    samples, mean = w.get("samples"), w["mean"]
    k = 0 if samples is None else samples.shape[1]
    forecast = Path(predictions).suffix.lower() in (".json", ".csv")
    where = f"forecast {Path(str(w['file'])).name}" if forecast else f"window {window} of {Path(str(w['file'])).name}"
    ax.set_title(f"{where}: {len(mean)} agents, {k} samples" + (f" ({meta['sampler']})" if "sampler" in meta else ""))
    ax.legend(loc="best", fontsize=8)
    return save_figure(fig, out, dpi)


# ----------------------------------------------------------------------------- graph


#: edges weaker than this fraction of a panel's strongest are not drawn
NEGLIGIBLE_EDGE = 0.01


def _draw_graph(fig: Figure, ax, pos: np.ndarray, vel: np.ndarray, adj: np.ndarray, title: str,
                labels: list[str] | None = None) -> None:
    """Nodes at ``pos`` (n, 2) with velocity arrows, labelled by pedestrian id; an arrow j -> i for
    each A[i, j], i != j, of at least NEGLIGIBLE_EDGE of the strongest, coloured by |A[i, j]|."""
    n = len(pos)
    weights = np.abs(adj) * (1 - np.eye(n))
    vmax = weights.max() if weights.max() > 0 else 1.0
    weights[weights < NEGLIGIBLE_EDGE * vmax] = 0
    norm, cmap = Normalize(0, vmax), matplotlib.colormaps["viridis"]
    ii, jj = np.nonzero(weights)
    order = np.argsort(weights[ii, jj])  # strongest edges on top
    for i, j in zip(ii[order], jj[order]):
        ax.add_patch(FancyArrowPatch(pos[j], pos[i], connectionstyle="arc3,rad=0.15", arrowstyle="-|>",
                                     mutation_scale=8, lw=1.0 + 2.0 * weights[i, j] / vmax,
                                     color=cmap(norm(weights[i, j])), zorder=2))
    ax.scatter(pos[:, 0], pos[:, 1], s=40, c="black", zorder=3)
    ax.quiver(pos[:, 0], pos[:, 1], vel[:, 0], vel[:, 1], color="tab:red", angles="xy", scale_units="xy",
              scale=1.0, width=0.004, zorder=4)
    for k, p in enumerate(pos):
        ax.annotate(labels[k] if labels else str(k), p, xytext=(3, 3), textcoords="offset points", fontsize=8)
    pad = max(np.ptp(pos, axis=0).max() * 0.15, 0.5)
    ax.set_xlim(pos[:, 0].min() - pad, pos[:, 0].max() + pad)
    ax.set_ylim(pos[:, 1].min() - pad, pos[:, 1].max() + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_title(title, fontsize=9)
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.8, label="|A[i, j]|")


def graph_weights(obs: np.ndarray, step: int, cfg: GraphConfig) -> np.ndarray:
    """Normalised adjacency (n, n) at observed ``step`` of one window's ``obs`` (n, T, 2)."""
    pos = torch.from_numpy(np.asarray(obs, np.float64).transpose(1, 0, 2))[None]
    return adjacency(pos, torch.ones(1, len(obs), dtype=torch.bool), cfg)[0, step].numpy()


def plot_graph(obs: np.ndarray, step: int, out: str | Path, title: str = "", graph: GraphConfig = SSA_GRAPH,
               labels: list[str] | None = None, units: str | None = None, dpi: int = DEFAULT_DPI) -> Path:
    """The social graph at observed ``step`` of one window (``obs`` (n, T, 2) world positions) under
    ``graph`` (a model's own graph settings; default the shipped social soft attention) beside the
    Social-STGCNN kernel (normalised Laplacian). Self edges and negligible edges are not drawn;
    nodes carry ``labels`` (pedestrian ids)."""
    check_output(out)
    obs = np.asarray(obs, np.float64)
    if obs.ndim != 3 or obs.shape[-1] != 2 or len(obs) == 0:
        raise ValueError(f"obs must be (n, T, 2) with n >= 1, got shape {obs.shape}")
    T = obs.shape[1]
    if not -T <= step < T:
        raise ValueError(f"step {step} out of range for {T} observed steps")
    step %= T
    pos = obs[:, step]
    vel = velocities(torch.from_numpy(obs.transpose(1, 0, 2)))[step].numpy()
    fig = Figure(figsize=(13, 6), layout="constrained")
    panels = (
        (graph, f"{graph.kernel} kernel\n({graph.normalization} normalisation, theta={graph.theta:g})"),
        (STGCNN_GRAPH, "Social-STGCNN kernel, normalised Laplacian\n(off-diagonals are negative: coloured by |weight|)"),
    )
    for k, (cfg, name) in enumerate(panels):
        ax = fig.add_subplot(1, 2, k + 1)
        _draw_graph(fig, ax, pos, vel, graph_weights(obs, step, cfg), name, labels)
        ax.set_xlabel(f"x ({_unit_label(units)})")
        ax.set_ylabel(f"y ({_unit_label(units)})")
        if units == "px":
            ax.invert_yaxis()
    fig.suptitle((title + ": " if title else "") + f"observed step {step + 1} of {T}; arrow j->i: weight A[i, j]; red: velocity")
    return save_figure(fig, out, dpi)


# ----------------------------------------------------------------------------- curves

CURVE_COLUMNS = ("epoch", "train/loss", "val/loss", "val/ade", "val/fde")


def read_metrics(path: str | Path) -> dict[str, np.ndarray]:
    """Per epoch from a Lightning CSVLogger file: ``epoch``, mean ``train/loss`` and the last logged
    ``val/loss``, ``val/ade``, ``val/fde`` (NaN where missing, a column not logged at all included). ``path`` is the CSV or a run folder
    holding ``logs/metrics.csv``."""
    path = Path(path)
    if path.is_dir():
        path = path / "logs" / "metrics.csv"
    if not path.is_file():
        raise FileNotFoundError(f"no metrics file {path}")
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        have = reader.fieldnames or []
        # train/loss is logged every 10 optimiser steps: a run of fewer steps has only the val columns
        if "epoch" not in have or not any(c in have for c in CURVE_COLUMNS[1:]):
            raise ValueError(f"{path}: needs an epoch column and one of {list(CURVE_COLUMNS[1:])}; got {have}")
        rows = list(reader)
    if not rows:
        raise ValueError(f"{path}: no rows")
    epoch = np.array([int(float(r["epoch"])) for r in rows])
    epochs = np.unique(epoch)
    out = {"epoch": epochs}
    for col in CURVE_COLUMNS[1:]:
        values = np.array([float(r[col]) if r.get(col) else np.nan for r in rows])
        series = np.full(len(epochs), np.nan)
        for k, e in enumerate(epochs):
            got = values[(epoch == e) & ~np.isnan(values)]
            if len(got):
                series[k] = got.mean() if col == "train/loss" else got[-1]
        out[col] = series
    return out


def plot_curves(run: str | Path, out: str | Path, dpi: int = DEFAULT_DPI) -> Path:
    """Loss (train mean per epoch, val) and val ADE/FDE per epoch, best val ADE marked."""
    check_output(out)
    m = read_metrics(run)
    fig = Figure(figsize=(12, 4.5))
    ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    e = m["epoch"]
    for col, style in (("train/loss", "-"), ("val/loss", "o-")):
        ok = ~np.isnan(m[col])
        if ok.any():
            ax1.plot(e[ok], m[col][ok], style, ms=3, label=col)
        else:  # train/loss is logged every 10 optimiser steps
            ax1.plot([], [], style, label=f"{col}: not logged (a run of fewer than 10 steps)")
    ax1.set_xlabel("epoch")
    ax1.set_ylabel("Gaussian NLL")
    ax1.set_title("loss")
    ax1.legend()
    for col in ("val/ade", "val/fde"):
        ok = ~np.isnan(m[col])
        ax2.plot(e[ok], m[col][ok], "o-", ms=3, label=col)
    ade = m["val/ade"]
    if (~np.isnan(ade)).any():
        best = int(np.nanargmin(ade))
        ax2.axvline(e[best], color="gray", ls=":", label=f"best val/ade {ade[best]:.3f} (epoch {e[best]})")
    ax2.set_xlabel("epoch")
    ax2.set_ylabel("data units (m or px)")
    ax2.set_title("validation ADE / FDE (K=1)")
    ax2.legend()
    fig.suptitle(str(run))
    return save_figure(fig, out, dpi)
