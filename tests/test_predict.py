"""The prediction API (ssagcn.inference.predict) and `ssagcn predict`."""

import csv
import io
import json

import numpy as np
import pandas as pd
import pytest
import torch

from ssagcn.checkpoints import save_model
from ssagcn.cli import main as cli_main
from ssagcn.config import CONFIG_DIR, Config, GraphConfig, ModelConfig, load_config
from ssagcn.io.tracks import DataFormatError
from ssagcn.data.batches import collate
from ssagcn.data.datasets import load_split
from ssagcn.models.ssagcn import SSAGCN
from ssagcn.inference.predict import Predictor
from ssagcn.io.tracks import read_tracks
from ssagcn.evaluation.predictors import ModelPredictor


@pytest.fixture(scope="module")
def model_files(tmp_path_factory):
    """A displacement-target model and an offset-target one (the shipped settings)."""
    root = tmp_path_factory.mktemp("models")
    torch.manual_seed(0)
    out = {}
    for name, cfg in (("displacement", Config.from_dict({"model": {"target": "displacement"}})), ("offset", load_config(CONFIG_DIR / "zara1.yaml"))):
        out[name] = root / f"{name}.pt"
        save_model(SSAGCN(cfg.model, cfg.graph), cfg, out[name])
    return out


@pytest.fixture(scope="module")
def predictor(model_files):
    return Predictor.from_checkpoint(model_files["offset"])


def walkers(n_peds: int = 4, n_frames: int = 12, step: float = 10, seed: int = 0, noise: float = 0.02) -> np.ndarray:
    """``frame ped x y`` rows of pedestrians walking straight (ids 1..n), all present throughout."""
    rng = np.random.default_rng(seed)
    rows = []
    for p in range(n_peds):
        start, vel = rng.uniform(0, 10, 2), rng.normal(0, 0.5, 2)
        for f in range(n_frames):
            xy = start + vel * f + rng.normal(0, noise, 2)
            rows.append([f * step, p + 1, xy[0], xy[1]])
    return np.array(rows)


def test_file_and_array_inputs_agree(predictor, tmp_path):
    data = walkers()
    ref = predictor.predict(data, samples=5)
    txt = tmp_path / "t.txt"
    np.savetxt(txt, data, delimiter="\t")
    plain_csv = tmp_path / "plain.csv"
    np.savetxt(plain_csv, data, delimiter=",")
    header_csv = tmp_path / "header.csv"  # reordered columns plus an extra one
    with open(header_csv, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["x", "y", "frame", "label", "ped"])
        for f, p, x, y in data:
            w.writerow([repr(float(x)), repr(float(y)), f, "walker", p])
    for source in (txt, str(plain_csv), header_csv, data.tolist()):
        got = predictor.predict(source, samples=5)
        np.testing.assert_array_equal(got.ped_ids, ref.ped_ids)
        np.testing.assert_allclose(got.mean, ref.mean, atol=1e-6)
        np.testing.assert_allclose(got.samples, ref.samples, atol=1e-6)


def test_matches_the_model_on_real_windows(predictor):
    """Rows rebuilt from real zara1 test windows give the evaluation pipeline's mean forecast."""
    cfg = load_config(split="zara1")
    ws = load_split(cfg.data, "test", use_cache=False)
    pred = ModelPredictor(predictor.model)
    for w in (0, int(np.argmax(ws.sizes)), len(ws) // 2):
        tracks = ws.tracks(w)[:, :8].astype(np.float64)
        frames = ws.start_frames[w] + 10 * np.arange(8)
        rows = [[frames[t], ws.ped_ids[ws.offsets[w] + i], *tracks[i, t]] for i in range(len(tracks)) for t in range(8)]
        fc = predictor.predict(rows, samples=0)
        _, _, mean = pred.predict(collate(ws, [w], 8), 8, 1, "independent", torch.Generator())
        np.testing.assert_array_equal(fc.ped_ids, ws.ped_ids[ws.offsets[w] : ws.offsets[w + 1]])
        np.testing.assert_allclose(fc.mean, mean[0].permute(1, 0, 2).numpy(), atol=1e-5)
        np.testing.assert_array_equal(fc.frames, frames[-1] + 10 * np.arange(1, 13))
        assert fc.skipped == {}


def test_gaps_short_tracks_and_departures_are_skipped(predictor):
    data = walkers(n_peds=5, noise=0.0)
    last = data[:, 0].max()
    gap = (data[:, 1] == 2) & (data[:, 0] == last - 30)  # ped 2 misses one step inside the window
    short = (data[:, 1] == 3) & (data[:, 0] < last - 40)  # ped 3 appears 5 steps before the end
    gone = (data[:, 1] == 4) & (data[:, 0] == last)  # ped 4 left before the last frame
    fc = predictor.predict(data[~(gap | short | gone)], samples=0)
    np.testing.assert_array_equal(fc.ped_ids, [1, 5])
    assert fc.skipped[2.0] == "gap in the last 8 steps (1 missing)"
    assert fc.skipped[3.0] == "only 5 of 8 observed steps"
    assert fc.skipped[4.0].startswith("not observed at the last frame")
    assert list(fc.skipped) == [2, 3, 4] and all(type(p) is int for p in fc.skipped)  # as fc.ids gives them
    # string ids: skipped by the ids as given, not by the reader's internal numbers
    rows = ["frame,ped,x,y"] + [f"{10 * k},{p},{0.5 * k + i},{0.4 * k}" for k in range(8)
                                for i, p in enumerate(["p9", "p10"])] + ["60,p1,5,5", "70,p1,5,5.4"]
    named = predictor.predict(pd.read_csv(io.StringIO("\n".join(rows))), samples=0)
    assert named.ids == ["p10", "p9"] and named.skipped == {"p1": "only 2 of 8 observed steps"}


def test_ids_that_start_with_a_hash_survive_readers_that_skip_comments(predictor, tmp_path):
    """Forecast.to_csv quotes an id that starts with "#", so pandas.read_csv(comment="#") (and
    skiprows=1) read every row, with the numbers as written; other rows are not quoted."""
    rows = ["frame,ped,x,y"] + [f"{10 * k},{p},{0.5 * k + i},{0.4 * k}" for k in range(8)
                                for i, p in enumerate(["#3", "a"])]
    fc = predictor.predict(pd.read_csv(io.StringIO("\n".join(rows))), samples=2)
    path = fc.to_csv(tmp_path / "f.csv")
    text = path.read_text().splitlines()
    assert text[2].startswith('"#3",1,') and text[-1].startswith("a,12,")
    for table in (pd.read_csv(path, comment="#"), pd.read_csv(path, skiprows=1)):
        assert table["ped"].tolist() == ["#3"] * 12 + ["a"] * 12
        np.testing.assert_array_equal(table[["mean_x", "mean_y"]].to_numpy().reshape(2, 12, 2), fc.mean)
        np.testing.assert_array_equal(table["sample_1_y"].to_numpy().reshape(2, 12), fc.samples[:, 1, :, 1])


def test_fill_gaps_interpolates_short_interior_gaps(predictor):
    data = walkers(n_peds=3, noise=0.0)  # straight lines: interpolation restores the removed points
    last = data[:, 0].max()
    full = predictor.predict(data, samples=0)
    two = (data[:, 1] == 2) & np.isin(data[:, 0], [last - 30, last - 40])
    three = (data[:, 1] == 3) & np.isin(data[:, 0], [last - 20, last - 30, last - 40])
    fc = predictor.predict(data[~(two | three)], samples=0, fill_gaps=True)
    np.testing.assert_array_equal(fc.ped_ids, [1, 2])
    np.testing.assert_allclose(fc.mean, full.mean[:2], atol=1e-5)
    assert "longest 3 > 2" in fc.skipped[3.0]
    assert any("ped 2: interpolated 2" in n for n in fc.notes)
    assert 2.0 in predictor.predict(data[~two], samples=0).skipped  # off by default


def test_single_pedestrian(predictor):
    fc = predictor.predict(walkers(n_peds=1), samples=3)
    assert fc.mean.shape == (1, 12, 2) and fc.samples.shape == (1, 3, 12, 2)
    assert np.isfinite(fc.mean).all() and (fc.sigma > 0).all()


def test_tracks_too_fast_for_metres_get_a_note_unless_units_are_given(predictor):
    """A metres model given tracks whose median speed is beyond 10 m/s (pixels or millimetres, most
    likely), or a crowd's beyond 3.4 m/s (feet), says so in the forecast's notes; units="m" vouches for them, and
    walking tracks get no note. By hand:
    one pedestrian moving (3, 4) per 0.4 s step, 5 / 0.4 = 12.5 units/s; (0.3, 0.4) is 1.25 m/s."""
    from ssagcn.data.pace import speed_note

    rows = np.array([[f * 10, 1, 3.0 * f, 4.0 * f] for f in range(8)])
    fast = predictor.predict(rows, samples=0)
    assert [n for n in fast.notes if "12.5 units/s" in n and "pixel model" in n] and "note: the pedestrians move" in \
        fast.summary()
    vouched = predictor.predict(rows, samples=0, units="m")
    assert vouched.notes == []
    np.testing.assert_array_equal(vouched.mean, fast.mean)  # only a note
    walking = rows.copy()
    walking[:, 2:] /= 10
    assert predictor.predict(walking, samples=0).notes == []
    px = Config.from_dict({"data": {"units": "px"}})
    assert speed_note(rows[:, 2:][None], px.data) == "" and speed_note(np.zeros((0, 8, 2)), predictor.cfg.data) == ""
    # pixel tracks whose steps also change by more than the jump limit: skipped as id switches, and
    # the note is still made from them (before: judged on the survivors, none here, so no note)
    jerky = np.array([[f * 10, p, (8.0 + 6.0 * (f % 2)) * f, 10.0 * p] for f in range(8) for p in (1, 2)])
    both = predictor.predict(jerky, samples=0)
    assert len(both.ped_ids) == 0 and all("no walker's does in metres: see the note on units" in r
                                          for r in both.skipped.values())
    assert [n for n in both.notes if "pixel model" in n]
    # the refusal leads with the units, not with missing steps or the frame step (trial 8: millimetres)
    with pytest.raises(ValueError) as err:
        both.require_pedestrians("mm.csv")
    assert str(err.value).startswith("mm.csv: no pedestrian can be forecast at the last frame (70, steps of 10): "
                                     "the pedestrians move a median")
    assert "millimetres" in str(err.value) and "--frame-step" not in str(err.value)
    # a crowd at walking pace in feet (1.25 m/s is 4.1 ft/s): a softer note naming feet; one or two
    # people that fast are runners (re-check 9: biwi_eth), and a brisk 2.5 m/s gets none
    crowd = np.concatenate([walking + [0, p, 2.0 * p, 0] for p in range(3)])
    feet = crowd.copy()
    feet[:, 2:] /= 0.3048
    assert [n for n in predictor.predict(feet, samples=0).notes if "in feet, convert them to metres" in n]
    assert predictor.predict(feet[feet[:, 1] < 3], samples=0).notes == []
    brisk = walking.copy()
    brisk[:, 2:] *= 2
    assert predictor.predict(brisk, samples=0).notes == []
    # GPS degrees (Zurich, 1.25 m/s is about 1.1e-5 degrees of latitude a second): a note naming
    # degrees; the same people in metres, and people standing exactly still, none
    gps = walking.copy()
    gps[:, 2] = 8.54 + walking[:, 2] / (111_320 * np.cos(np.radians(47.37)))
    gps[:, 3] = 47.37 + walking[:, 3] / 111_320
    assert [n for n in predictor.predict(gps, samples=0).notes if "degrees of latitude and longitude" in n]
    assert predictor.predict(gps, samples=0, units="m").notes == []
    still = np.array([[f * 10, 1, 8.54, 47.37] for f in range(8)])
    assert predictor.predict(still, samples=0).notes == []
    # people standing in metres near the origin jitter at 0.001-0.01 m/s and stand metres apart: no
    # degrees note (before: 20 of 2,921 real ETH/UCY windows got one; re-check 9)
    rng = np.random.default_rng(1)
    crowd = np.array([[f * 10, p, 3.0 * p + rng.normal(0, 0.001), 5.0 + rng.normal(0, 0.001)]
                      for f in range(8) for p in (1, 2, 3)])
    assert predictor.predict(crowd, samples=0).notes == []


def test_5fps_is_resampled_like_the_2p5fps_tracks(predictor):
    fast = walkers(n_peds=3, n_frames=21, step=1)  # frames 0..20 at 5 fps
    slow = fast[(fast[:, 0].max() - fast[:, 0]) % 2 == 0]  # every 2nd frame counted back from the last
    a = predictor.predict(fast, samples=4, fps=5)
    b = predictor.predict(slow, samples=4, fps=5)  # frame numbers still count 5 per second
    np.testing.assert_array_equal(a.frames, b.frames)
    np.testing.assert_array_equal(a.frames, 20 + 2 * np.arange(1, 13))
    for k in ("mean", "sigma", "rho", "samples"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    assert any("keeping one frame in 2" in n for n in a.notes) and not b.notes
    assert predictor.predict(walkers(step=10), samples=0, fps=25).notes == []  # ETH/UCY: 10 frames at 25 fps


def test_a_video_trackers_frames_without_fps_get_a_note(predictor):
    """Frames 1 apart from a 25 fps tracker, given without --fps, are read as 0.4 s steps: walkers at
    1.0-1.8 m/s seem to crawl at a tenth of that, over a horizon of 0.48 s. A note says so (before:
    nothing; a frame step given says no rate); with fps=25 the tracks are resampled and the note is
    gone, and frames 1 apart that are 0.4 s steps (walkers at a walking pace) get none."""
    rng = np.random.default_rng(3)
    rows = []
    for p in range(5):
        heading = rng.uniform(0, 2 * np.pi)
        vel = rng.uniform(1.0, 1.8) * np.array([np.cos(heading), np.sin(heading)])
        rows += [[f, p + 1, *(vel * f / 25 + rng.normal(0, 0.005, 2))] for f in range(80)]
    video = np.array(rows)
    note = [n for n in predictor.predict(video, samples=0).notes if "frames are 1 apart" in n]
    assert len(note) == 1 and "give its frame rate (--fps, fps=)" in note[0], note
    fastest = float(note[0].split("fastest pedestrian moves ")[1].split(" m/s")[0])
    assert 0.1 <= fastest <= 0.2  # 1.8 m/s at a tenth of its pace (and the noise)
    assert not any("frames are 1 apart" in n for n in predictor.predict(video, samples=0, fps=25).notes)
    assert any("frames are 1 apart" in n for n in predictor.predict(video, samples=0, frame_step=1).notes)  # no rate
    paced = video.copy()
    paced[:, 2:] *= 10  # the same frames as 0.4 s steps: a walking pace
    assert predictor.predict(paced, samples=0).notes == []
    # seconds of a 10 Hz clock in a column named frame (trial 9: a 1.2 s forecast with no word): a
    # fractional step is noted whatever the pace; seconds at the model's own 2.5 Hz are read right
    clock = video[video[:, 0] % 10 == 0].copy()
    clock[:, 0] /= 100  # 0.1 apart
    tenths = [n for n in predictor.predict(clock, samples=0).notes if "the frames step by a fraction" in n]
    assert len(tenths) == 1 and "its step of 0.1 is taken as one model step of 0.4 s" in tenths[0]
    assert "give --fps 1" in tenths[0]
    assert [n for n in predictor.predict(clock, samples=0, fps=1).notes if "fraction" in n] == []  # resampled instead
    own = video[video[:, 0] % 10 == 0].copy()
    own[:, 0] /= 25  # 0.4 s apart, walking: each step is a model step
    assert predictor.predict(own, samples=0).notes == []


def test_3fps_is_rejected(predictor):
    with pytest.raises(ValueError, match="resample your tracks to 2.5 fps"):
        predictor.predict(walkers(step=1), fps=3)
    with pytest.raises(ValueError, match="resample"):
        predictor.predict(walkers(step=1), fps=1)


def test_displacement_model_reports_position_spread(model_files):
    pred = Predictor.from_checkpoint(model_files["displacement"])
    data = walkers(n_peds=2)
    fc = pred.predict(data, samples=0)
    obs = torch.from_numpy(fc.observed.transpose(1, 0, 2)).float()[None]
    with torch.no_grad():
        g = pred.model(obs, torch.ones(1, 2, dtype=torch.bool))
    var = (g.sigma[0] ** 2).cumsum(0).permute(1, 0, 2).numpy()  # (n, P, 2)
    np.testing.assert_allclose(fc.sigma**2, var, rtol=1e-4)
    np.testing.assert_allclose(fc.sigma[:, 0], g.sigma[0, 0].numpy(), rtol=1e-5)


def test_seed_and_sampler(predictor):
    data = walkers()
    a, b = predictor.predict(data, samples=6, seed=1), predictor.predict(data, samples=6, seed=1)
    np.testing.assert_array_equal(a.samples, b.samples)
    c = predictor.predict(data, samples=6, seed=2, sampler="independent")
    assert c.sampler == "independent" and not np.allclose(a.samples, c.samples)
    assert a.sampler == predictor.cfg.eval.sampler
    assert predictor.predict(data, samples=0).samples.shape == (4, 0, 12, 2)


def test_csv_and_json_round_trip(predictor, tmp_path):
    data = walkers()
    data = data[~((data[:, 1] == 2) & (data[:, 0] < 60))]  # ped 2 is too short
    fc = predictor.predict(data, samples=3)
    with open(fc.to_csv(tmp_path / "f.csv")) as fh:
        provenance = json.loads(fh.readline().removeprefix("# "))
        rows = list(csv.DictReader(fh))
    assert provenance == {**fc.provenance(), "units": "m", "time_step": 0.4, "seed": 0, "notes": [],
                          "last_frame": 110, "frame_step": 10, "num_samples": 3,
                          "skipped": [{"ped": 2, "reason": "only 6 of 8 observed steps"}]}  # as the JSON file's
    assert provenance["ssagcn_version"] and provenance["sampler"] == fc.sampler
    assert len(rows) == 3 * 12
    assert rows[0]["ped"] == "1" and rows[0]["frame"] == str(int(fc.frames[0]))  # integers stay integers
    assert list(rows[0])[:8] == ["ped", "step", "frame", "mean_x", "mean_y", "sigma_x", "sigma_y", "rho"]
    ped = np.array([float(r["ped"]) for r in rows]).reshape(3, 12)
    np.testing.assert_array_equal(ped[:, 0], fc.ped_ids)
    np.testing.assert_array_equal([float(r["frame"]) for r in rows[:12]], fc.frames)
    mean = np.array([[float(r["mean_x"]), float(r["mean_y"])] for r in rows]).reshape(3, 12, 2)
    np.testing.assert_array_equal(mean, fc.mean)
    samples = np.array([[float(r[f"sample_{k}_{c}"]) for k in range(3) for c in "xy"] for r in rows])
    np.testing.assert_array_equal(samples.reshape(3, 12, 3, 2).transpose(0, 2, 1, 3), fc.samples)
    doc = json.loads(fc.to_json(tmp_path / "f.json").read_text())
    assert doc["num_samples"] == 3 and doc["skipped"] == [{"ped": 2, "reason": "only 6 of 8 observed steps"}]
    assert isinstance(doc["skipped"][0]["ped"], int) and isinstance(doc["predictions"][0]["frame"], int)
    assert {k: doc[k] for k in fc.provenance()} == fc.provenance()
    p = doc["predictions"]
    np.testing.assert_array_equal(np.array([r["rho"] for r in p]).reshape(3, 12), fc.rho)
    np.testing.assert_array_equal(np.array([r["sigma_y"] for r in p]).reshape(3, 12), fc.sigma[..., 1])
    np.testing.assert_array_equal(np.array([r["samples"] for r in p]).reshape(3, 12, 3, 2).transpose(0, 2, 1, 3), fc.samples)


def test_outputs_never_replace_the_recording_and_keep_their_format(predictor, tmp_path):
    """Forecast.to_csv / to_json of a forecast made from a file refuse that file (also through
    another spelling of its path), and each refuses the other format's suffix; the recording is
    left as it was. sampler="" is refused by name, not taken as the model's own."""
    src = tmp_path / "tracks.csv"
    np.savetxt(src, walkers(), delimiter=",", fmt="%g")
    before = src.read_bytes()
    fc = predictor.predict(src, samples=0)
    for write in (fc.to_csv, fc.to_json):
        for same in (src, tmp_path / "." / "tracks.csv"):
            with pytest.raises(ValueError, match="is the recording forecast"):
                write(same)
    assert src.read_bytes() == before
    with pytest.raises(ValueError, match=r"a \.json file; write it with Forecast.to_json"):
        fc.to_csv(tmp_path / "o.json")
    with pytest.raises(ValueError, match=r"a \.csv file; write it with Forecast.to_csv"):
        fc.to_json(tmp_path / "o.CSV")
    assert not (tmp_path / "o.json").exists() and fc.to_csv(tmp_path / "o.txt").is_file()
    with pytest.raises(ValueError, match="sampler must be a sampler name"):
        predictor.predict(src, samples=2, sampler="")


def test_bad_tracks(tmp_path):
    with pytest.raises(DataFormatError, match="twice"):
        read_tracks([[0, 1, 0, 0], [0, 1, 1, 1]])
    with pytest.raises(DataFormatError, match="NaN"):
        read_tracks([[0, 1, np.nan, 0]])
    with pytest.raises(DataFormatError, match=r"\(M, 4\)"):
        read_tracks(np.zeros((3, 3)))
    bad = tmp_path / "bad.csv"
    bad.write_text("frame,ped,x,y\n0,1,0.5,0.5\n10,1,abc,0.6\n")
    with pytest.raises(DataFormatError, match="bad.csv:3"):
        read_tracks(bad)
    (tmp_path / "h.csv").write_text("frame,idx,x,y\n0,1,0,0\n")
    with pytest.raises(DataFormatError, match="lacks"):
        read_tracks(tmp_path / "h.csv")


def test_cli_predict(model_files, tmp_path, capsys):
    data = walkers()
    data = data[~((data[:, 1] == 4) & (data[:, 0] < 50))]
    src = tmp_path / "tracks.txt"
    np.savetxt(src, data)
    out = tmp_path / "out.json"
    assert cli_main(["predict", "--input", str(src), "--checkpoint", str(model_files["offset"]),
                     "--samples", "2", "--output", str(out)]) == 0
    text = capsys.readouterr().out
    assert "forecast 3 pedestrian(s)" in text and "ped 4: only 7 of 8 observed steps" in text
    assert len(json.loads(out.read_text())["predictions"]) == 36
    bad = tmp_path / "bad.txt"
    bad.write_text("0 1 0.0\n")
    assert cli_main(["predict", "--input", str(bad), "--checkpoint", str(model_files["offset"]), "--output", str(out)]) == 2
    assert "expected 4 columns" in capsys.readouterr().err
    assert cli_main(["predict", "--input", str(src), "--checkpoint", str(model_files["offset"]),
                     "--output", str(out), "--fps", "3"]) == 2
    assert "resample" in capsys.readouterr().err


@pytest.mark.parametrize("shift", [1e3, 4.2e5, 1e7])
@pytest.mark.parametrize("name", ["zara1", "zara1_purposive"])
def test_translating_a_scene_translates_the_forecast(shift, name):
    """UTM-like coordinates: the scene is re-centred in float64 before the float32 model, so a
    translation by up to 1e7 m moves the forecast (mean and samples) by exactly that, to 1 mm."""
    data = walkers(n_peds=5, seed=3)
    far = data.copy()
    far[:, 2] += shift
    far[:, 3] -= 0.7 * shift
    pred = Predictor.from_pretrained(name)
    k = pred.cfg.eval.samples
    a, b = pred.predict(data, samples=k, seed=4), pred.predict(far, samples=k, seed=4)
    offset = np.array([shift, -0.7 * shift])
    np.testing.assert_allclose(b.mean - offset, a.mean, atol=1e-3, rtol=0)
    np.testing.assert_allclose(b.samples - offset, a.samples, atol=1e-3, rtol=0)
    np.testing.assert_allclose(b.sigma, a.sigma, atol=1e-5, rtol=0)


def test_a_jittery_clock_is_read_on_the_nominal_grid_when_the_step_is_given():
    """Timestamps of a loop that runs every 0.4 s with +-30 ms of jitter: without a frame step they
    lie off any grid, and the refusal says so and how to read them (before: "gap ... 7 missing",
    though no step was missed); with ``frame_step=0.4`` they are read on its grid, the forecast of
    the same positions on exact times. Where an extra observation falls beside an exact one, the
    nearer wins; frames more than 0.35 of a step off are not read, with a note. A 25 fps file with
    fps=25 and frame_step=1 still uses every 10th frame only (its other frames are no jitter)."""
    pred = Predictor(SSAGCN(ModelConfig(), GraphConfig()).eval(), Config())
    rng = np.random.default_rng(0)
    exact = np.array([(0.4 * k, p, 1.2 * 0.4 * k + p, float(p)) for k in range(12) for p in (1, 2, 3)])
    jittered = exact.copy()  # one time per loop (frame), shared by its detections
    jittered[:, 0] += np.repeat(rng.uniform(-0.03, 0.03, 12), 3)
    with pytest.raises(ValueError, match=r"lie off the grid of frame steps .* give the nominal frame step \(--frame-step"):
        pred.predict(jittered, samples=0).require_pedestrians("jittered.csv")
    reference = pred.predict(exact, samples=0)
    read = pred.predict(jittered, samples=0, frame_step=0.4)
    assert list(read.ped_ids) == [1, 2, 3] and not read.notes
    np.testing.assert_array_equal(read.mean, reference.mean)
    extra = np.concatenate([exact, [(0.4 * 9 + 0.1, 1, 99.0, 99.0)]])  # a stray fix 0.25 step after step 9
    np.testing.assert_array_equal(pred.predict(extra, samples=0, frame_step=0.4).mean, reference.mean)
    late = exact.copy()
    late[(late[:, 1] == 2) & np.isclose(late[:, 0], 0.4 * 10), 0] += 0.18  # 0.45 of a step off
    fc = pred.predict(late, samples=0, frame_step=0.4)
    assert list(fc.ped_ids) == [1, 3] and "resample them" in fc.notes[0]
    video = np.array([(f, p, 0.048 * f + p, float(p)) for f in range(0, 111) for p in (1, 2)])
    ten = pred.predict(video[video[:, 0] % 10 == 0], samples=0, fps=25, frame_step=10)
    every = pred.predict(video, samples=0, fps=25, frame_step=1)
    assert not every.notes[1:] and every.frame_step == 10
    np.testing.assert_allclose(every.mean, ten.mean, atol=1e-12)


def test_outputs_are_written_a_row_at_a_time_and_read_back_whole(tmp_path, monkeypatch):
    """The CSV and JSON writers stream the rows (``iter_rows``), never the whole list of
    ``rows()`` (a crowd of thousands with 100 samples took gigabytes to write as JSON); what they
    write is every row, as ``rows()`` gives it, and strict JSON."""
    from ssagcn.inference.predict import Forecast

    pred = Predictor(SSAGCN(ModelConfig(), GraphConfig()).eval(), Config())
    rows = np.array([(t, p, 0.5 * t + p, float(p % 3)) for t in range(8) for p in range(5)])
    fc = pred.predict(rows, samples=3, seed=1)
    expected = fc.rows()
    monkeypatch.setattr(Forecast, "rows", lambda self: pytest.fail("a writer built the whole list of rows"))
    doc = json.loads(fc.to_json(tmp_path / "f.json").read_text())
    assert doc["predictions"] == expected and doc["num_samples"] == 3 and len(doc["observed"]) == 5
    assert doc["observed"][0]["xy"] == fc.observed[0].tolist() and doc["frame_step"] == 1
    table = pd.read_csv(fc.to_csv(tmp_path / "f.csv"), comment="#")
    assert len(table) == len(expected) and table["sample_2_y"].tolist() == [r["samples"][2][1] for r in expected]


def test_a_forecast_file_given_as_tracks_is_named_and_its_header_says_when(tmp_path):
    """A forecast written by predict, read back as tracks (a forecast left in a recordings folder):
    one line saying what it is (before: "lacks a column 'x'" and its 48 column names). Its CSV
    ``#`` line carries the last frame, the frame step and K, as the JSON does."""
    pred = Predictor(SSAGCN(ModelConfig(), GraphConfig()).eval(), Config())
    fc = pred.predict(np.array([(10 * t, p, 0.5 * t + p, 0.0) for t in range(8) for p in (1, 2)]), samples=2)
    path = fc.to_csv(tmp_path / "forecast.csv")
    head = json.loads(path.read_text().splitlines()[0][1:])
    assert (head["last_frame"], head["frame_step"], head["num_samples"]) == (70, 10, 2)
    assert head == {k: v for k, v in json.loads(fc.to_json(tmp_path / "f.json").read_text()).items()
                    if k not in ("predictions", "observed")}
    with pytest.raises(DataFormatError, match=r"forecast.csv.*a forecast of ssagcn predict .* not tracks"):
        read_tracks(path)


def test_advice_fits_the_cause_one_frame_and_a_step_twice_the_datas(predictor):
    """One frame cannot hold 8 steps whatever the frame step (before: "give it (--frame-step)");
    a frame step given as twice the data's own (20 on frames 10 apart) is named as such, with the
    step to give (before: only "resample them"; trial 8). Seven frames spanning eight steps are read."""
    with pytest.raises(ValueError, match=r"only 1 frame \(70\): a forecast needs each pedestrian's 8 most recent"):
        predictor.predict(np.array([[70.0, p, p, 0.0] for p in range(3)]), samples=0)
    with pytest.raises(ValueError, match=r"only 7 frames \(0 to 60\): .* so 8 frames at least"):
        predictor.predict(walkers(n_frames=7), samples=0)
    # 7 frames that span 8 steps (one frame lost entirely): fill_gaps fills it, as with more frames
    # (before: refused as "only 7 frames"; trial 9)
    holed = walkers(n_frames=8)
    holed = holed[holed[:, 0] != 30]
    fc = predictor.predict(holed, samples=0, fill_gaps=True)
    assert len(fc.ped_ids) == 4 and all("interpolated 1 missing step(s)" in n for n in fc.notes)
    unfilled = predictor.predict(holed, samples=0)
    assert len(unfilled.skipped) == 4  # without: skipped by name, not refused here
    with pytest.raises(ValueError, match=r"ped 1: gap in the last 8 steps \(1 missing\);.*\(fill gaps of up to 2 steps "
                                         r"with --fill-gaps; check the frame step"):
        unfilled.require_pedestrians("holed.csv")  # the command line's refusal leads with the fillable gaps
    fc = predictor.predict(walkers(n_frames=20), samples=0, frame_step=20)
    assert [n for n in fc.notes if "the frames step by 10, and the frame step given is 2 times that: give "
            "--frame-step 10" in n]
    assert not [n for n in predictor.predict(walkers(n_frames=20), samples=0, frame_step=10).notes
                if "times that" in n]


def test_metres_given_to_a_pixel_model_get_a_note(tmp_path):
    """The mirror of the metres model's units note: walkers at 1.3 m/s near the origin, given to a
    pixel model of 25 px per metre, crawl at 0.05 of its metres in an image's corner: a note naming
    metres (before: forecast with no word, trial 9); the same walkers in its pixels, or units="px",
    none. By hand: 1.3 units/s < 0.12 x 25 = 3 px/s, and every position within 4 x 25 = 100."""
    torch.manual_seed(0)
    cfg = Config.from_dict({"data": {"units": "px"}, "model": {"input_scale": 25.0}})
    save_model(SSAGCN(cfg.model, cfg.graph), cfg, tmp_path / "px.pt")
    px_model = Predictor.from_checkpoint(tmp_path / "px.pt")
    rows = np.array([[f * 10, p, 2.0 + 0.52 * f, 3.0 * p] for f in range(8) for p in (1, 2, 3)])  # 1.3 m/s
    notes = px_model.predict(rows, samples=0).notes
    assert len(notes) == 1 and "if the tracks are in metres, use a metres model" in notes[0] and "1.3 units/s" in notes[0]
    assert px_model.predict(rows, samples=0, units="px").notes == []
    pixels = rows.copy()
    pixels[:, 2:] = pixels[:, 2:] * 25 + 400  # the same walkers in the model's pixels, inside an image
    assert px_model.predict(pixels, samples=0).notes == []
    still = rows.copy()
    still[:, 2] = 2.0  # nobody moving at all says nothing of the units (re-check 9: SDD windows re-centred)
    assert px_model.predict(still, samples=0).notes == []


def test_ntsc_video_is_read_every_12th_frame_with_a_note(predictor):
    """29.97 fps (NTSC): every 12th frame is 0.4004 s, 0.1 % off the model's step, so it is read so,
    with a note saying how far off (before: refused, "resample to 2.5 fps"; trial 9); 24 fps (9.6
    frames a step) is still refused, and 30 fps reads the same frames with no such note."""
    data = walkers(n_peds=3, n_frames=100, step=1)
    ntsc = predictor.predict(data, samples=0, fps=29.97)
    exact = predictor.predict(data, samples=0, fps=30)
    np.testing.assert_array_equal(ntsc.mean, exact.mean)  # the same frames, the same forecast
    np.testing.assert_array_equal(ntsc.frames, 99 + 12 * np.arange(1, 13))
    assert [n for n in ntsc.notes if "one frame in 12" in n and "steps of 0.4004 s, 0.1% off, read as 0.4 s" in n]
    assert not [n for n in exact.notes if "off" in n]
    with pytest.raises(ValueError, match=r"not an integer multiple of 0.04167 s \(within 0.5%\)"):
        predictor.predict(data, samples=0, fps=24)
