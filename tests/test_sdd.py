"""Stanford Drone Dataset (issue #5): shipped split, windows, pixel units, CV baseline, the input
scale hook, and the shipped checkpoint's golden values."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from ssagcn.config import Config, GraphConfig, ModelConfig, load_config
from ssagcn.resources import CHECKPOINT_DIR, CONFIG_DIR
from ssagcn.io.checksums import ChecksumError
from ssagcn.io.tracks import DataFormatError, read_tracks
from ssagcn.evaluation.evaluate import evaluate
from ssagcn.models.ssagcn import SSAGCN
from ssagcn.evaluation.predictors import ConstantVelocity, ModelPredictor
import ssagcn.data.datasets.sdd as sdd

ROOT = sdd.DEFAULT_SDD_ROOT


@pytest.fixture(scope="module")
def cfg():
    return load_config(sdd.SDD_CONFIG)


@pytest.fixture(scope="module")
def test_ws(cfg, tmp_path_factory):
    return sdd.load_sdd(cfg, "test", graphs=False, cache_dir=tmp_path_factory.mktemp("cache"))


def test_config_points_at_the_shipped_folder(cfg):
    assert sdd.sdd_root(cfg.data) == ROOT and cfg.data.min_peds == 1
    assert cfg.graph.min_distance == 1.0  # pixels
    assert (ROOT / "LICENSE-SDD.txt").is_file() and "NonCommercial-ShareAlike 3.0" in (ROOT / "LICENSE-SDD.txt").read_text()


def test_2829_test_trajectories_each_evaluated_once(test_ws):
    assert len(test_ws.files) == 17 and test_ws.num_agents == 2829
    keys = {(int(f), float(p)) for f, p in zip(np.repeat(test_ws.file_index, test_ws.sizes), test_ws.ped_ids)}
    assert len(keys) == 2829  # no trajectory in two windows
    # through the evaluation path: one mean prediction per evaluated trajectory
    metrics, preds = evaluate(ConstantVelocity(12), test_ws, 8, 1, "independent", 0, keep_predictions=True)
    assert preds["mean"].shape == (2829, 12, 2)
    assert all(np.isfinite(v) for v in metrics.values())
    # CV K=1 on the test set, pixels
    assert metrics["ade"] == pytest.approx(19.74, abs=0.01) and metrics["fde"] == pytest.approx(40.05, abs=0.01)


def test_train_val_disjoint_by_video(cfg):
    names = {ph: {sdd.video_name(f) for f in sdd.sdd_files(ROOT, ph)} for ph in sdd.PHASES}
    assert names["val"] == set(sdd.VAL_VIDEOS)
    assert not names["train"] & names["val"] and not names["train"] & names["test"] and not names["val"] & names["test"]
    assert len(names["train"] | names["val"]) == 30 and len(names["test"]) == 17
    n = {ph: sdd.load_sdd(cfg, ph, graphs=False, use_cache=False).num_agents for ph in ("train", "val")}
    assert n["train"] + n["val"] == 8494 and 0.15 <= n["val"] / 8494 <= 0.20
    assert len({sdd.scene_of_video(v) for v in sdd.VAL_VIDEOS}) == 5


def test_windows_are_whole_trajectories_and_neighbours_complete(test_ws):
    """Every agent of a window is present in all 20 of its frames, every agent of the video that is
    present in all of them is in the window, and positions are the file's pixels unchanged."""
    for f, path in enumerate(test_ws.files):
        raw = read_tracks(path).data
        table = {(r[0], r[1]): r[2:] for r in raw}
        starts = {a: raw[raw[:, 1] == a, 0].min() for a in np.unique(raw[:, 1])}
        for w in np.nonzero(test_ws.file_index == f)[0]:
            frames = test_ws.start_frames[w] + sdd.FRAME_STEP * np.arange(20)
            ids = test_ws.ped_ids[test_ws.offsets[w] : test_ws.offsets[w + 1]]
            expected = {float(a) for a, s in starts.items() if all((fr, a) in table for fr in frames)}
            assert set(ids.tolist()) == expected
            got = test_ws.tracks(w)
            want = np.array([[table[(fr, a)] for fr in frames] for a in ids], np.float32)
            np.testing.assert_array_equal(got, want)  # identity: pixels, no homography, no scaling


def test_scene_files_per_video_identity_homography(test_ws):
    video = sdd.window_videos(test_ws)[0]
    scene = sdd.sdd_scene(ROOT, video)
    np.testing.assert_array_equal(scene.homography, np.eye(3))
    assert scene.mask.shape == scene.image.shape[:2]
    classes = sdd.read_semantic_mask(sdd.scene_paths(ROOT, video)["mask"])
    assert set(np.unique(classes).tolist()) <= set(sdd.MASK_CLASSES)
    np.testing.assert_array_equal(scene.mask, np.isin(classes, sdd.DEFAULT_WALKABLE))
    # every video has its mask and reference frame, and every test point lies inside the image
    from PIL import Image

    for f, path in enumerate(test_ws.files):
        p = sdd.scene_paths(ROOT, sdd.video_name(path))
        with Image.open(p["reference"]) as im, Image.open(p["mask"]) as m:
            assert im.size == m.size
            w, h = im.size
        pts = test_ws.traj[np.repeat(test_ws.file_index == f, test_ws.sizes)]
        assert (pts[..., 0] >= 0).all() and (pts[..., 0] < w).all() and (pts[..., 1] >= 0).all() and (pts[..., 1] < h).all()


def test_sdd_scene_bank_only_for_scene_models(test_ws):
    assert sdd.sdd_scene_bank(test_ws.files, Config()) is None


def test_bad_files_give_clear_errors(tmp_path):
    rows = [f"{12 * i} 7 {i}.0 0.0" for i in range(19)]
    (tmp_path / "short.txt").write_text("\n".join(rows) + "\n")
    with pytest.raises(DataFormatError, match=r"short.txt: agent 7 has 19 rows"):
        sdd.build_sdd_windows([tmp_path / "short.txt"], 20)
    rows = [f"{12 * i + (12 if i > 9 else 0)} 3 {i}.0 0.0" for i in range(20)]
    (tmp_path / "gap.txt").write_text("\n".join(rows) + "\n")
    with pytest.raises(DataFormatError, match=r"gap.txt: agent 3 has frames"):
        sdd.build_sdd_windows([tmp_path / "gap.txt"], 20)


def test_checksums_are_verified(tmp_path):
    root = tmp_path / "sdd"
    (root / "test").mkdir(parents=True)
    shutil.copy(ROOT / "SHA256SUMS", root / "SHA256SUMS")
    shutil.copy(ROOT / "test" / "quad_0.txt", root / "test" / "quad_0.txt")
    assert len(sdd.sdd_files(root, "test")) == 1
    with open(root / "test" / "quad_0.txt", "a") as fh:
        fh.write("999 1 0 0\n")
    with pytest.raises(ChecksumError):
        sdd.sdd_files(root, "test")


def test_cache_round_trip(cfg, tmp_path):
    files = [ROOT / "test" / "quad_1.txt", ROOT / "test" / "hyang_3.txt"]
    a = sdd.load_sdd_windows(files, cfg.data, cfg.graph, cache_dir=tmp_path)
    assert len(list(tmp_path.glob("windows-*.npz"))) == 1
    b = sdd.load_sdd_windows(files, cfg.data, cfg.graph, cache_dir=tmp_path)
    # the SDD window rule is part of the key: the generic rule on the same files caches separately
    from ssagcn.data.windows import load_windows

    load_windows(files, cfg.data, cfg.graph, cache_dir=tmp_path)
    assert len(list(tmp_path.glob("windows-*.npz"))) == 2
    for k in ("traj", "offsets", "ped_ids", "start_frames", "file_index", "graphs", "graph_offsets"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))


def test_input_scale_hook_is_exact_unit_change():
    """A model with input_scale s on data in units u*s predicts exactly s times what the same
    weights predict with input_scale 1 on data in units u (sigma_min aside)."""
    torch.manual_seed(0)
    base = SSAGCN(ModelConfig(target="displacement", sigma_min=0.0), GraphConfig())
    scaled = SSAGCN(ModelConfig(target="displacement", sigma_min=0.0, input_scale=25.0), GraphConfig())
    scaled.load_state_dict(base.state_dict())
    obs = torch.randn(2, 8, 3, 2).cumsum(1)
    mask = torch.ones(2, 3, dtype=torch.bool)
    g1, g2 = base(obs, mask), scaled(obs * 25.0, mask)
    torch.testing.assert_close(g2.mu, g1.mu * 25.0, rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(g2.sigma, g1.sigma * 25.0, rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(g2.rho, g1.rho)


# ----------------------------------------------------------------------------- shipped checkpoint

CHECKPOINT = CHECKPOINT_DIR / "sdd.pt"
REPO = Path(__file__).resolve().parents[1]
GOLDEN_VIDEOS = ("coupa_1", "gates_2", "hyang_3", "quad_2")
# checkpoints/sdd.pt on the test videos GOLDEN_VIDEOS, K=20, its configured sampler, seed 0 (pixels)
GOLDEN = {"ade": 15.1468, "fde": 31.1498, "min_ade": 7.9926, "min_fde": 14.743, "joint_ade": 9.1367, "joint_fde": 18.2255}


@pytest.mark.skipif(not CHECKPOINT.is_file(), reason="checkpoints/sdd.pt not shipped yet")
def test_shipped_sdd_checkpoint_golden_values(tmp_path):
    from ssagcn.checkpoints import load_model

    model, mcfg, meta = load_model(CHECKPOINT)
    assert meta["monitor"] == "val/ade" and mcfg.data.split == "sdd"
    files = [f for f in sdd.sdd_files(ROOT, "test") if sdd.video_name(f) in GOLDEN_VIDEOS]
    ws = sdd.load_sdd_windows(files, mcfg.data, mcfg.graph, cache_dir=tmp_path)
    metrics, _ = evaluate(ModelPredictor(model), ws, mcfg.data.obs_len, 20, mcfg.eval.sampler, 0)
    assert ws.num_agents == 481
    for key, value in GOLDEN.items():
        assert metrics[key] == pytest.approx(value, abs=2e-3), key


# checkpoints/sdd_purposive.pt (sdd.pt + its learned sampler) on GOLDEN_VIDEOS, K=20 (deterministic)
GOLDEN_PURPOSIVE = {"ade": 15.1468, "fde": 31.1498, "min_ade": 6.3912, "min_fde": 10.7831, "joint_ade": 7.651,
                    "joint_fde": 14.9441}


def test_shipped_purposive_checkpoint_golden_values_and_frozen_base(tmp_path):
    from ssagcn.checkpoints import load_model

    model, mcfg, meta = load_model(sdd.SDD_PURPOSIVE_CHECKPOINT)
    base, _, _ = load_model(CHECKPOINT)
    assert mcfg.eval.sampler == "purposive" and meta["monitor"] == "val/min_fde"
    assert meta["base_checkpoint"].endswith("checkpoints/sdd.pt")
    for k, v in base.state_dict().items():  # the sampler stage did not touch the SSAGCN
        torch.testing.assert_close(model.state_dict()[k], v, atol=0, rtol=0)
    files = [f for f in sdd.sdd_files(ROOT, "test") if sdd.video_name(f) in GOLDEN_VIDEOS]
    ws = sdd.load_sdd_windows(files, mcfg.data, mcfg.graph, cache_dir=tmp_path)
    metrics, _ = evaluate(ModelPredictor(model), ws, mcfg.data.obs_len, 20, mcfg.eval.sampler, 0)
    for key, value in GOLDEN_PURPOSIVE.items():
        assert metrics[key] == pytest.approx(value, abs=2e-3), key
    # K=1 is the same model's mean: identical to sdd.pt's golden K=1 values
    assert metrics["ade"] == pytest.approx(GOLDEN["ade"], abs=2e-3)


@pytest.mark.skipif(not (REPO / "results" / "sdd_test.json").is_file(), reason="no results/sdd_test.json")
def test_results_file_counts_every_test_trajectory():
    results = json.loads((REPO / "results" / "sdd_test.json").read_text())
    res = results["splits"]["sdd"]
    assert res["agents"] == 2829 and results["units"] == "px" and results["phase"] == "test"
    assert res["ssagcn"]["agents"] == 2829 and res["ssagcn"]["seeds"] == [0, 1, 2]


@pytest.mark.skipif(not CHECKPOINT.is_file(), reason="checkpoints/sdd.pt not shipped yet")
def test_shipped_checkpoint_works_in_pixels():
    """The shipped model takes and returns pixels (its config carries the input scale)."""
    from ssagcn.checkpoints import load_model

    model, mcfg, _ = load_model(CHECKPOINT)
    assert mcfg.model.input_scale == 25.0 and mcfg.model.scene == "none"
    assert sdd.sdd_root(mcfg.data) == ROOT


def test_cli_evaluate_sdd_on_val(tmp_path, capsys, monkeypatch):
    """The default rows of ``ssagcn evaluate --dataset sdd`` on nexus_4, one of the five val videos (the
    whole of val costs 40 s here; its window count is checked by the datamodule test below)."""
    if not CHECKPOINT.is_file():
        pytest.skip("checkpoints/sdd.pt not shipped yet")
    from ssagcn.cli import main

    every = sdd.sdd_files
    monkeypatch.setattr(sdd, "sdd_files", lambda root, phase, verify=True: [
        f for f in every(root, phase, verify) if phase != "val" or f.stem == "nexus_4"])
    out = tmp_path / "sdd_val.json"
    assert main(["evaluate", "--dataset", "sdd", "--phase", "val", "--seed", "0", "--output", str(out)]) == 0
    res = json.loads(out.read_text())["splits"]["sdd"]
    want = sdd.load_sdd_windows(sdd.sdd_files(ROOT, "val"), load_config(sdd.SDD_CONFIG).data, None,
                                cache_dir=tmp_path).num_agents
    assert res["agents"] == want > 0 and np.isfinite(res["ssagcn"]["mean"]["min_ade"])
    # the default rows: the val-chosen best model (sdd_goal) first, then the paper-faithful sdd
    assert list(res)[3:5] == ["ssagcn_goal", "ssagcn"] and res["ssagcn_goal"]["point"] == "goal"
    assert res["ssagcn_goal"]["mean"]["min_fde"] < res["ssagcn"]["mean"]["min_fde"]
    md = out.with_suffix(".md").read_text()
    assert "Published K=20 per-agent numbers" in md and "| SSAGCN (paper) | 10.36 / 11.80 |" in md


def test_scene_model_forward_on_real_test_window(tmp_path):
    """configs/sdd_scene.yaml builds a scene model that runs on a real SDD test window with its
    video's scene (reference frame through the frozen encoder, radius in pixels)."""
    from ssagcn.data.batches import collate

    scfg = load_config(sdd.SDD_SCENE_CONFIG)
    assert scfg.model.scene == "full" and scfg.model.scene_dim == 8 and scfg.model.scene_radius == 75.0
    assert scfg.model.input_scale == 25.0 and scfg.graph.min_distance == 1.0  # the pixel settings of sdd.yaml
    f = sdd.sdd_files(ROOT, "test")[0]
    ws = sdd.load_sdd_windows([f], scfg.data, None, cache_dir=tmp_path)
    w = int(np.argmax(ws.sizes))
    assert ws.sizes[w] > 1
    bank = sdd.sdd_scene_bank(ws.files, scfg, cache_dir=tmp_path)
    assert bank is not None and bank.names == [sdd.video_name(f)]
    batch = collate(ws, [w], scfg.data.obs_len, bank)
    torch.manual_seed(0)
    model = SSAGCN(scfg.model, scfg.graph).eval()
    obs = batch.traj[:, : scfg.data.obs_len]
    with torch.no_grad():
        c = model.scene_att(batch.scene)
        g = model(obs, batch.mask, None, batch.scene)
        mean = model.to_positions(obs, g.mu)
    n = int(ws.sizes[w])
    assert c.shape == (1, scfg.data.obs_len, n, 8) and torch.isfinite(c).all() and c.abs().sum() > 0
    assert mean.shape == (1, scfg.data.pred_len, n, 2) and torch.isfinite(mean).all()
    assert torch.isfinite(g.sigma).all()
    with pytest.raises(ValueError):
        model(obs, batch.mask, None, None)  # a scene model needs its scene


def test_walkable_classes_shape_the_scene_mask():
    """``data.walkable_classes`` picks the semantic classes of the binary map the mask encoder sees."""
    video = "quad_0"
    both = sdd.sdd_scene(ROOT, video, walkable=(1, 2)).mask
    pavement = sdd.sdd_scene(ROOT, video, walkable=(1,)).mask
    classes = sdd.read_semantic_mask(ROOT / "masks" / f"{video}_mask.png")
    np.testing.assert_array_equal(pavement, classes == 1)
    np.testing.assert_array_equal(both, (classes == 1) | (classes == 2))
    assert pavement.sum() < both.sum()
    np.testing.assert_array_equal(sdd.sdd_scene(ROOT, video, image=False).classes, classes)  # for goal_classes
    with pytest.raises(ValueError, match="not SDD mask classes"):
        sdd.walkable_map(classes, (1, 7))
    cfg = load_config(CONFIG_DIR / "sdd_scene_mask.yaml")
    assert cfg.data.walkable_classes == sdd.DEFAULT_WALKABLE == (1, 2) and cfg.model.scene_encoder == "mask_cnn"


def test_paper_verdict_compares_at_the_papers_two_decimals():
    """11.7955 and 11.80 are equal at the paper's precision: a tie, not a win; 11.79 beats it."""
    from ssagcn.evaluation.benchmark import paper_verdict

    assert paper_verdict("FDE", 11.7955, 11.80, "px") == "ties its FDE (11.7955 vs 11.80 px: equal at the paper's two decimals)"
    assert paper_verdict("FDE", 11.79, 11.80, "px") == "beats its FDE (11.79 vs 11.80 px)"
    assert paper_verdict("FDE", 11.94, 11.80, "px") == "does not beat its FDE (11.94 vs 11.80 px)"


def _chunk_rows(agent: int, start: int, xs) -> list[list[float]]:
    return [[start + 12 * i, agent, float(x), 0.0] for i, x in enumerate(xs)]


def test_stitch_joins_consecutive_chunks_of_one_track():
    """Chunk a + 1 continues chunk a only when it starts one step after a ends, within max_gap."""
    rows = (_chunk_rows(5, 0, range(0, 40, 2)) + _chunk_rows(6, 240, range(40, 80, 2))  # one track of 40 steps
            + _chunk_rows(7, 480, range(500, 540, 2))  # next id, next step, but 420 px away: a new track
            + _chunk_rows(9, 720, range(540, 580, 2))  # next step after 7, but id 8 is missing: a new track
            + _chunk_rows(10, 1200, range(580, 620, 2)))  # next id, not the next step: a new track
    data = np.array(rows)
    out = sdd.stitch_sdd_chunks(data[::-1].copy(), 20)  # row order does not matter
    assert out.shape == data.shape
    tracks = {int(t): out[out[:, 1] == t] for t in np.unique(out[:, 1])}
    assert sorted(tracks) == [5, 7, 9, 10] and len(tracks[5]) == 40
    np.testing.assert_array_equal(tracks[5][:, 2], np.arange(0, 80, 2))  # in time order
    np.testing.assert_array_equal(np.diff(tracks[5][:, 0]), 12)
    # the rows themselves are unchanged, only the ids of continuing chunks
    key = lambda a: a[np.lexsort((a[:, 2], a[:, 0]))][:, [0, 2, 3]]  # noqa: E731
    np.testing.assert_array_equal(key(out), key(data))
    # a tighter max_gap cuts the 40-step track (its chunks meet 2 px apart) into its two chunks
    assert len(np.unique(sdd.stitch_sdd_chunks(data, 20, max_gap=1.0)[:, 1])) == 5


def test_strided_windows_of_stitched_tracks():
    rows = (_chunk_rows(5, 0, range(0, 40, 2)) + _chunk_rows(6, 240, range(40, 80, 2))
            + _chunk_rows(20, 120, range(300, 320, 1)))  # a neighbour present from step 10 to 29
    data = np.array(rows)
    traj, offsets, ids, starts = sdd.windows_from_stitched_sdd(data, 20, stride=1)
    assert len(starts) == 21 and list(starts) == [12 * s for s in range(21)]
    sizes = np.diff(offsets)
    assert sizes[10] == 2 and (np.delete(sizes, 10) == 1).all()  # the neighbour fills one window
    for w, s in enumerate(starts):  # the target's rows are the slices of its 40-step track
        i = offsets[w] + list(ids[offsets[w]:offsets[w + 1]]).index(5)
        np.testing.assert_array_equal(traj[i, :, 0], np.arange(0, 80, 2)[int(s) // 12: int(s) // 12 + 20])
    t4, o4, i4, s4 = sdd.windows_from_stitched_sdd(data, 20, stride=4)
    assert list(s4) == [0, 48, 96, 144, 192, 240]
    rows = np.concatenate([np.arange(offsets[w], offsets[w + 1]) for w in (0, 4, 8, 12, 16, 20)])
    np.testing.assert_array_equal(t4, traj[rows])


def test_stitched_training_windows_hold_every_release_chunk():
    """Stitching only re-cuts the same tracks: at stride 1 each chunk of a train video is, row for
    row, one agent of the window starting at its start frame; val keeps the release's chunks."""
    f = ROOT / "train" / "bookstore_0.txt"
    data = read_tracks(f).data
    traj, offsets, ids, starts = sdd.windows_from_stitched_sdd(data, 20, stride=1)
    chunks, c_off, _, c_starts = sdd.windows_from_sdd_tracks(data, 20)
    at = {int(s): traj[offsets[w]:offsets[w + 1]] for w, s in enumerate(starts)}
    for w, s in enumerate(c_starts):
        for chunk in chunks[c_off[w]:c_off[w + 1]]:
            assert (at[int(s)] == chunk).all(axis=(1, 2)).any()
    assert len(traj) > 10 * len(chunks)


def test_sdd_datamodule_strides_only_the_training_windows(tmp_path, monkeypatch):
    monkeypatch.setenv("SSAGCN_CACHE", str(tmp_path))
    cfg = load_config(sdd.SDD_CONFIG, ["data.sdd_train_stride=4"])
    from ssagcn.training import TrajectoryDataModule

    dm = TrajectoryDataModule(cfg, dataset=sdd.StanfordDrone())
    dm.setup()
    assert dm.val_ws.num_agents == 1578  # the release's val chunks
    plain = sdd.load_sdd(load_config(sdd.SDD_CONFIG), "train", graphs=False, use_cache=False)
    assert dm.train_ws.num_agents > 3 * plain.num_agents and set(dm.train_ws.files) == set(plain.files)
    assert dm.train_ws.graphs is not None
    from ssagcn.config import ConfigError

    with pytest.raises(ConfigError, match="sdd_train_stride"):
        load_config(sdd.SDD_CONFIG, ["data.sdd_train_stride=-1"])
