"""PNG figures (ssagcn.evaluation.plots) and `ssagcn plot`."""

import matplotlib.image as mpimg
import numpy as np
import pytest
import torch
from matplotlib.figure import Figure

from ssagcn.cli import main as cli_main
from ssagcn.config import Config
from ssagcn.evaluation.evaluate import evaluate, save_predictions
from ssagcn.models.ssagcn import SSAGCN
from ssagcn.evaluation.plots import (STGCNN_GRAPH, draw_window, graph_weights, load_window, plot_curves, plot_graph, plot_predictions, read_homography, read_metrics, world_to_pixel)
from ssagcn.evaluation.predictors import ModelPredictor

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
# pixel [u, v, 1] -> world: about 4 cm per pixel with a slight perspective
H_SYNTH = np.array([[0.04, 0.002, -3.0], [0.001, 0.05, -4.0], [2e-5, 4e-5, 1.0]])
IMG_W, IMG_H = 320, 240


def assert_png(path, min_px: int = 100):
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 1000
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] >= min_px and img.shape[1] >= min_px
    assert img[..., :3].std() > 0.01  # something was drawn


def pixel_to_world(px: np.ndarray) -> np.ndarray:
    hom = np.concatenate([px, np.ones(px.shape[:-1] + (1,))], -1) @ H_SYNTH.T
    return hom[..., :2] / hom[..., 2:]


@pytest.fixture
def scene_files(tmp_path):
    """A synthetic scene image (gradient with a grid) and its H.txt."""
    fig = Figure(figsize=(IMG_W / 80, IMG_H / 80), dpi=80)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.imshow(np.linspace(0, 1, IMG_W)[None, :] * np.ones((IMG_H, 1)), cmap="gray")
    ax.axis("off")
    img = tmp_path / "scene.png"
    fig.savefig(img, dpi=80)
    h = tmp_path / "H.txt"
    np.savetxt(h, H_SYNTH)
    return img, h


@pytest.fixture
def predictions(tmp_path, tiny_windows):
    """A predictions file as `ssagcn evaluate --save-predictions` writes it, with world tracks that
    lie inside the synthetic image."""
    ws = tiny_windows
    t = np.arange(20)[None, :, None]
    rng = np.random.default_rng(0)
    start = rng.uniform([60, 60], [120, 120], (ws.num_agents, 1, 2))
    ws.traj = pixel_to_world(start + t * rng.uniform(2, 5, (ws.num_agents, 1, 2))).astype(np.float32)
    torch.manual_seed(0)
    cfg = Config()
    model = SSAGCN(cfg.model, cfg.graph)
    _, preds = evaluate(ModelPredictor(model), ws, 8, 6, "independent", 0, keep_predictions=True)
    path = tmp_path / "preds.npz"
    save_predictions(path, ws, 8, preds, {"sampler": "independent"})
    return path


def test_world_to_pixel_lands_in_the_image(scene_files):
    H = read_homography(scene_files[1])
    rng = np.random.default_rng(0)
    px = rng.uniform([0, 0], [IMG_W - 1, IMG_H - 1], (200, 2))
    back = world_to_pixel(pixel_to_world(px), H)
    np.testing.assert_allclose(back, px, atol=1e-6)
    assert ((back >= 0) & (back < [IMG_W, IMG_H])).all()
    with pytest.raises(ValueError, match="singular"):
        world_to_pixel(px, np.array([[1.0, 2, 0], [2, 4, 0], [0, 0, 1]]))
    bad = scene_files[1].parent / "bad.txt"
    bad.write_text("1 0\n0 1\n")
    with pytest.raises(ValueError, match="3x3"):
        read_homography(bad)


def test_plot_predictions_world_and_scene(predictions, scene_files, tmp_path):
    w = load_window(predictions, 1)
    assert w["samples"].shape[1:] == (6, 12, 2) and w["obs"].shape[1:] == (8, 2)
    px = world_to_pixel(np.concatenate([w["obs"], w["future"]], 1), read_homography(scene_files[1]))
    assert ((px >= 0) & (px < [IMG_W, IMG_H])).all()  # the tracks are drawn inside the image
    assert_png(plot_predictions(predictions, 1, tmp_path / "world.png"))
    assert_png(plot_predictions(predictions, 1, tmp_path / "scene.png", *scene_files))
    with pytest.raises(ValueError, match="out of range"):
        plot_predictions(predictions, 10_000, tmp_path / "x.png")
    with pytest.raises(ValueError, match="both"):
        plot_predictions(predictions, 0, tmp_path / "x.png", scene_image=scene_files[0])


def test_plot_graph(predictions, tmp_path):
    obs = load_window(predictions, 0)["obs"]
    lap = graph_weights(obs, 7, STGCNN_GRAPH)
    off = lap[~np.eye(len(obs), dtype=bool)]
    assert (off <= 0).all() and (off < 0).any()  # why the panel is coloured by |weight|
    assert_png(plot_graph(obs, -1, tmp_path / "g.png"))
    assert_png(plot_graph(obs[:1], 3, tmp_path / "one.png"))  # one node, no edges
    with pytest.raises(ValueError, match="out of range"):
        plot_graph(obs, 8, tmp_path / "x.png")


def test_curves_from_a_run_folder(tmp_path):
    logs = tmp_path / "run" / "logs"
    logs.mkdir(parents=True)
    lines = ["epoch,step,train/loss,val/ade,val/fde,val/loss"]
    for e in range(4):
        lines += [f"{e},{10 * e + 4},{5 - e},,,", f"{e},{10 * e + 9},{4 - e},,,", f"{e},{10 * e + 9},,{1 - e / 10},{2 - e / 10},{3 - e}"]
    (logs / "metrics.csv").write_text("\n".join(lines) + "\n")
    m = read_metrics(tmp_path / "run")
    np.testing.assert_array_equal(m["epoch"], [0, 1, 2, 3])
    np.testing.assert_allclose(m["train/loss"], [4.5, 3.5, 2.5, 1.5])
    np.testing.assert_allclose(m["val/ade"], [1.0, 0.9, 0.8, 0.7])
    assert_png(plot_curves(tmp_path / "run", tmp_path / "c.png"))
    assert cli_main(["plot", "curves", "--run", str(tmp_path / "run"), "--output", str(tmp_path / "c2.png")]) == 0
    # a run of fewer than 10 optimiser steps logs no train/loss: its val curves are plotted
    (logs / "metrics.csv").write_text("epoch,step,val/ade,val/fde,val/loss\n0,3,1.0,2.0,3.0\n1,7,0.9,1.8,2.5\n")
    assert np.isnan(read_metrics(tmp_path / "run")["train/loss"]).all()
    assert cli_main(["plot", "curves", "--run", str(tmp_path / "run"), "--output", str(tmp_path / "c4.png")]) == 0
    (logs / "metrics.csv").write_text("epoch,step,lr\n0,1,2\n")
    assert cli_main(["plot", "curves", "--run", str(tmp_path / "run"), "--output", str(tmp_path / "c3.png")]) == 2
    assert cli_main(["plot", "curves", "--run", str(tmp_path / "none"), "--output", str(tmp_path / "c3.png")]) == 2


def test_cli_plots(predictions, scene_files, tmp_path, monkeypatch):
    monkeypatch.setenv("SSAGCN_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "p.png"
    assert cli_main(["plot", "predictions", "--predictions", str(predictions), "--window", "2", "--output", str(out),
                     "--scene-image", str(scene_files[0]), "--homography", str(scene_files[1])]) == 0
    assert_png(out)
    assert cli_main(["plot", "graph", "--predictions", str(predictions), "--window", "2", "--step", "4",
                     "--output", str(tmp_path / "g.png")]) == 0
    assert_png(tmp_path / "g.png")
    assert cli_main(["plot", "graph", "--split", "zara1", "--window", "3", "--output", str(tmp_path / "z.png")]) == 0
    assert cli_main(["plot", "predictions", "--predictions", str(predictions), "--window", "-1", "--output", str(out)]) == 2


def test_a_file_that_is_not_a_predictions_file_is_one_line(predictions, tmp_path, capsys):
    """A tracks file, or an .npz of other arrays, given as --predictions: exit 2, one line saying
    which files plot reads (not numpy's advice to unpickle it)."""
    tracks = tmp_path / "tracks.txt"
    tracks.write_text("0 1 2.0 3.0\n")
    other = tmp_path / "other.npz"
    np.savez(other, obs=np.zeros(3))
    for bad, tail in ((tracks, "(or, to plot predictions, the .json / .csv of `ssagcn predict`)"),
                      (other, "it lacks file_index, files, future, mean, meta, ped_ids, window_offsets")):
        for kind in ("predictions", "graph"):
            assert cli_main(["plot", kind, "--predictions", str(bad), "--output", str(tmp_path / "x.png")]) == 2
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1 and err[0].startswith(f"ssagcn: error: {bad}: not a predictions file") \
                and err[0].endswith(tail), err
    assert not (tmp_path / "x.png").exists()


def test_figure_formats_dpi_and_metadata(predictions, tmp_path):
    from ssagcn import __version__

    svg = plot_predictions(predictions, 1, tmp_path / "w.svg").read_text()
    assert svg.lstrip().startswith("<?xml") and f"ssagcn {__version__}" in svg
    assert plot_predictions(predictions, 1, tmp_path / "w.pdf").read_bytes()[:5] == b"%PDF-"
    small, large = (plot_predictions(predictions, 1, tmp_path / f"d{d}.png", dpi=d) for d in (60, 200))
    assert mpimg.imread(large).shape[1] > 3 * mpimg.imread(small).shape[1] * 0.9
    with pytest.raises(ValueError, match=r"\.png, \.svg or \.pdf"):
        plot_predictions(predictions, 1, tmp_path / "w.jpg")


def test_plot_reads_the_outputs_of_predict(tmp_path):
    """`ssagcn plot predictions` draws a forecast of `ssagcn predict` (.json with the observed steps,
    .csv without), the same means from both."""
    from ssagcn import Predictor
    from ssagcn.evaluation.plots import load_forecast

    rows = [[f, p, 0.4 * f / 10 + p, 0.3 * p] for f in range(0, 100, 10) for p in (1, 2, 3)]
    fc = Predictor.from_pretrained("zara1").predict(np.asarray(rows, dtype=float), samples=5)
    js, cs = fc.to_json(tmp_path / "f.json"), fc.to_csv(tmp_path / "f.csv")
    a, b = load_forecast(js), load_forecast(cs)
    np.testing.assert_allclose(a["mean"], fc.mean, atol=1e-6)
    np.testing.assert_allclose(b["mean"], fc.mean, atol=1e-6)
    np.testing.assert_allclose(a["samples"], fc.samples, atol=1e-6)
    np.testing.assert_allclose(a["obs"], fc.observed, atol=1e-9)
    assert "obs" not in b
    for path in (js, cs):
        assert cli_main(["plot", "predictions", "--predictions", str(path), "--output", str(tmp_path / "p.png")]) == 0
        assert_png(tmp_path / "p.png")
    assert cli_main(["plot", "predictions", "--predictions", str(js), "--window", "1", "--output", str(tmp_path / "p.png")]) == 2
    assert "point" not in a and "point" not in b  # zara1's K=1 forecast is its mean
    # a goal model's K=1 forecast (toward the heatmap's goal) is read from both files and drawn
    from ssagcn.inference.predict import read_scene

    goal = Predictor.from_pretrained("zara1_goal")
    fc = goal.predict(np.asarray(rows, dtype=float), samples=20, scene=read_scene("crowds_zara01", goal.cfg))
    assert fc.point is not None and not np.allclose(fc.point, fc.mean)
    for path in (fc.to_json(tmp_path / "g.json"), fc.to_csv(tmp_path / "g.csv")):
        np.testing.assert_allclose(load_forecast(path)["point"], fc.point, atol=1e-6)
        fig = Figure()
        ax = fig.add_subplot()
        draw_window(ax, load_forecast(path), "m")
        assert [t.get_text() for t in ax.legend().get_texts()][-1] == "K=1 forecast"
