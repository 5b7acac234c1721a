"""No silent wrong answers, no lost work (issue 19): resource guards, one compatibility check of
units and time step on every path, one-line messages for foreign files, the cache location, and
ordinary file permissions."""

import dataclasses
import os
import pickle
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from ssagcn.checkpoints import CheckpointError, save_model
from ssagcn.cli import main as cli_main
from ssagcn.config import Config, ConfigError, DataConfig, check_compatible
from ssagcn.limits import MEMORY_ENV, ResourceError, forecast_bytes, memory_limit, parse_size
from ssagcn.models.ssagcn import SSAGCN
from ssagcn.inference.predict import Predictor
from ssagcn.inference.streaming import StreamingPredictor


def walkers(n_peds: int, n_frames: int = 8, seed: int = 0) -> np.ndarray:
    """``frame ped x y`` rows of ``n_peds`` pedestrians walking straight, all present throughout."""
    rng = np.random.default_rng(seed)
    start, vel = rng.uniform(0, 30, (n_peds, 2)), rng.normal(0, 0.5, (n_peds, 2))
    f = np.arange(n_frames)
    xy = start[:, None] + vel[:, None] * f[None, :, None]
    ped = np.repeat(np.arange(1, n_peds + 1), n_frames)
    return np.column_stack([np.tile(f, n_peds), ped, xy.reshape(-1, 2)])


@pytest.fixture(scope="module")
def predictor():
    return Predictor.from_pretrained("zara1")


def _one_error_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("ssagcn: error: ") and "Traceback" not in err, err
    return lines[0]


# ----------------------------------------------------------------------------- resource guards


def test_memory_sizes_parse_or_are_refused():
    assert parse_size("8G") == 8 << 30 and parse_size("512m") == 512 << 20 and parse_size("1.5KiB") == 1536
    assert parse_size("1000") == 1000
    for bad in ("", "lots", "-1G", "0", "12x"):
        with pytest.raises(ResourceError, match="memory size"):
            parse_size(bad)


def test_the_memory_estimate_grows_with_n_squared_dense_linearly_sparse_and_with_k():
    crowd = forecast_bytes(8, 12, 1000, 0)
    assert forecast_bytes(8, 12, 2000, 0) > 3.9 * crowd and crowd > 1000 ** 2 * 8 * 4  # > one float32 graph
    sparse = forecast_bytes(8, 12, 1000, 0, dense=False)
    assert forecast_bytes(8, 12, 2000, 0, dense=False) == 2 * sparse and sparse < crowd / 5
    few = forecast_bytes(8, 12, 10, 20)
    assert forecast_bytes(8, 12, 10, 20_000) > 500 * few
    assert forecast_bytes(8, 12, 10, 20, scenes=4) == 4 * few


def test_a_crowd_too_large_is_refused_before_any_work(predictor, monkeypatch):
    """10,000 pedestrians on the dense graph (graph.neighbours=dense): refused with the estimate, the
    limit and the flag, and the model never runs. The default graph (auto: sparse above 100 agents)
    needs far less and passes the same limit."""
    from ssagcn.limits import check_memory

    monkeypatch.setenv(MEMORY_ENV, "8G")
    check_memory(forecast_bytes(8, 12, 10_000, 20, dense=False), "the sparse graph", "")  # within 8 GiB
    monkeypatch.setattr(predictor.model, "graph_cfg", dataclasses.replace(predictor.model.graph_cfg, neighbours="dense"))
    monkeypatch.setattr(type(predictor.model), "forward", lambda *a, **k: pytest.fail("the model ran"))
    with pytest.raises(ResourceError, match=r"10000 pedestrian.* needs about 2\d(\.\d)? GiB .* limit of 8 GiB.*"
                                            r"--max-memory SIZE \(or SSAGCN_MAX_MEMORY=SIZE\)"):
        predictor.predict(walkers(10_000), samples=20)


def test_huge_sample_counts_are_refused_on_the_command_line(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv(MEMORY_ENV, raising=False)
    tracks = tmp_path / "t.txt"
    np.savetxt(tracks, walkers(3))
    out = tmp_path / "o.csv"
    argv = ["predict", "--pretrained", "zara1", "--input", str(tracks), "--output", str(out)]
    assert cli_main([*argv, "--samples", "100000000"]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "100000000 sample(s)" in line and "--samples" in line and "--max-memory" in line and "GiB" in line
    assert cli_main(["--max-memory", "1K", *argv, "--samples", "20"]) == 2
    assert "limit of 1 KiB" in _one_error_line(capsys.readouterr().err)
    assert MEMORY_ENV not in os.environ  # --max-memory holds for that command only
    assert cli_main(["--max-memory", "lots", *argv]) == 2
    assert "--max-memory='lots'" in _one_error_line(capsys.readouterr().err)
    assert not out.exists()
    assert cli_main([*argv, "--samples", "20"]) == 0 and out.is_file()


def test_evaluation_with_too_many_samples_is_refused_up_front(tiny_windows, monkeypatch):
    from ssagcn.evaluation.evaluate import evaluate
    from ssagcn.evaluation.predictors import ModelPredictor

    cfg = Config()
    model = SSAGCN(cfg.model, cfg.graph)
    monkeypatch.setattr(SSAGCN, "forward", lambda *a, **k: pytest.fail("the model ran"))
    monkeypatch.setenv(MEMORY_ENV, "1G")
    with pytest.raises(ResourceError, match=r"evaluating batches of .* with 10000000 sample\(s\).*--samples"):
        evaluate(ModelPredictor(model), tiny_windows, 8, 10_000_000, "independent", 0)


def test_the_default_limit_is_a_share_of_physical_memory(monkeypatch):
    from ssagcn.limits import DEFAULT_SHARE, physical_memory

    monkeypatch.delenv(MEMORY_ENV, raising=False)
    assert memory_limit() == int(physical_memory() * DEFAULT_SHARE) > 0
    monkeypatch.setenv(MEMORY_ENV, "3M")
    assert memory_limit() == 3 << 20


# ----------------------------------------------------------------------------- units and time step


def test_one_check_refuses_other_units_or_time_step_unless_allowed():
    data = DataConfig(units="m", time_step=0.4)
    check_compatible(data, "m", 0.4, "x")
    check_compatible(data, None, None, "x")  # not known: not checked
    with pytest.raises(ConfigError, match=r"units 'm' but the file says 'px'.*\(or, knowingly, --flag\)"):
        check_compatible(data, "px", None, "the file", "--flag")
    with pytest.raises(ConfigError, match=r"time_step 0.4 but the file says 0.2"):
        check_compatible(data, None, 0.2, "the file")
    check_compatible(data, "px", 0.2, "the file", allow=True)


def test_predict_refuses_tracks_of_other_units_unless_told(predictor, tmp_path, capsys):
    data = walkers(3)
    with pytest.raises(ConfigError, match=r"units 'm' but --units / units= for the tracks says 'px'.*allow_mismatch=True"):
        predictor.predict(data, samples=2, units="px")
    assert len(predictor.predict(data, samples=2, units="px", allow_mismatch=True).ped_ids) == 3
    assert len(predictor.predict(data, samples=2, units="m").ped_ids) == 3
    tracks = tmp_path / "t.txt"
    np.savetxt(tracks, data)
    argv = ["predict", "--pretrained", "zara1", "--input", str(tracks), "--output", str(tmp_path / "o.json")]
    assert cli_main([*argv, "--units", "px"]) == 2
    assert "--units / units= for " in (line := _one_error_line(capsys.readouterr().err)) and "t.txt says 'px'" in line
    assert cli_main([*argv, "--units", "px", "--allow-mismatch"]) == 0


def test_streaming_refuses_other_units_or_rate_unless_told(predictor):
    with pytest.raises(ConfigError, match="units 'm' but the stream says 'px'"):
        StreamingPredictor(predictor, units="px")
    with pytest.raises(ConfigError, match="time_step 0.4 but the stream says 0.1"):
        StreamingPredictor(predictor, time_step=0.1)
    StreamingPredictor(predictor, units="px", time_step=0.1, allow_mismatch=True)
    StreamingPredictor(predictor, units="m", time_step=0.4)


@pytest.mark.parametrize("name, other", [("eth_ucy", "sdd"), ("sdd", "zara1")])
def test_evaluating_a_model_of_other_units_is_refused_before_any_work(monkeypatch, name, other):
    """Every dataset: a pixel model on a metre dataset (and the reverse) is refused before a window is read."""
    from ssagcn.data.datasets import build_dataset
    from ssagcn.evaluation.benchmark import evaluate_dataset

    ds = build_dataset(name)

    def loaded(*args, **kwargs):
        raise AssertionError("the check must come before the split's windows are loaded")

    monkeypatch.setattr(type(ds), "windows", loaded)
    with pytest.raises(ConfigError, match=f"but the dataset {name} says '{ds.units}'"):
        evaluate_dataset(ds, {"other": other}, [ds.default_split], seeds=[0], samples=2)


# ----------------------------------------------------------------------------- messages, cache, permissions


@pytest.mark.parametrize("content", [os.urandom(2000), pickle.dumps(Fraction(1, 3)), b"PK\x03\x04truncated zip"])
def test_a_foreign_pt_file_is_one_line_naming_it_never_weights_only_advice(tmp_path, capsys, content):
    bad = tmp_path / "foreign.pt"
    bad.write_bytes(content)
    with pytest.raises(CheckpointError) as err:
        Predictor.from_checkpoint(bad)
    assert "\n" not in str(err.value) and "weights_only" not in str(err.value) and "foreign.pt" in str(err.value)
    tracks = tmp_path / "t.txt"
    np.savetxt(tracks, walkers(2))
    for argv in (["predict", "--input", str(tracks), "--output", str(tmp_path / "o.csv")],
                 ["export", "--format", "onnx", "--output", str(tmp_path / "o.onnx")]):
        assert cli_main([*argv, "--checkpoint", str(bad)]) == 2
        line = _one_error_line(capsys.readouterr().err)
        assert "foreign.pt" in line and "weights_only" not in line


def test_an_empty_cache_variable_means_the_default_cache(tmp_path, monkeypatch):
    from conftest import write_tracks
    from ssagcn.config import GraphConfig
    from ssagcn.data.windows import default_cache_dir, load_windows

    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setenv("SSAGCN_CACHE", "")
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert default_cache_dir() == tmp_path / "home" / ".cache" / "ssagcn"
    f = write_tracks(tmp_path / "a.txt")
    load_windows([f], DataConfig(), GraphConfig())
    assert list(work.iterdir()) == [] and list((tmp_path / "home" / ".cache" / "ssagcn").glob("windows-*.npz"))


def test_models_checkpoints_caches_and_outputs_get_the_umask_permissions(tmp_path, predictor):
    from conftest import write_tracks
    from ssagcn.config import GraphConfig
    from ssagcn.data.windows import load_windows
    from ssagcn.inference.export import export_model
    from ssagcn.training.trainer import AtomicCheckpointIO

    old = os.umask(0o027)
    try:
        cfg = Config()
        save_model(SSAGCN(cfg.model, cfg.graph), cfg, tmp_path / "model.pt")
        AtomicCheckpointIO().save_checkpoint({"epoch": 0}, tmp_path / "last.ckpt")
        load_windows([write_tracks(tmp_path / "a.txt")], DataConfig(), GraphConfig(), cache_dir=tmp_path / "cache")
        fc = predictor.predict(walkers(2), samples=1)
        fc.to_csv(tmp_path / "f.csv")
        fc.to_json(tmp_path / "f.json")
        export_model(predictor.model, tmp_path / "m.onnx", "onnx")
    finally:
        os.umask(old)
    made = [tmp_path / n for n in ("model.pt", "last.ckpt", "f.csv", "f.json", "m.onnx")]
    made += list((tmp_path / "cache").glob("*.npz"))
    assert len(made) == 6
    assert {p.name: oct(p.stat().st_mode & 0o777) for p in made} == {p.name: oct(0o640) for p in made}


# ----------------------------------------------------------------------------- numerics: the API


@settings(max_examples=10, deadline=None)
@given(dx=st.floats(-1e7, 1e7), dy=st.floats(-1e7, 1e7))
def test_a_translated_scene_gives_the_translated_forecast(predictor, dx, dy):
    data = walkers(4, n_frames=10, seed=2)
    far = data.copy()
    far[:, 2:] += [dx, dy]
    a, b = predictor.predict(data, samples=5, seed=1), predictor.predict(far, samples=5, seed=1)
    np.testing.assert_array_equal(a.ped_ids, b.ped_ids)
    np.testing.assert_allclose(b.mean - [dx, dy], a.mean, atol=1e-3, rtol=0)
    np.testing.assert_allclose(b.samples - [dx, dy], a.samples, atol=1e-3, rtol=0)
    assert np.isfinite(b.mean).all() and np.isfinite(b.sigma).all()


def test_a_non_finite_forecast_is_an_error_not_a_file(predictor, monkeypatch, tmp_path):
    import ssagcn.inference.predict as predict_module
    from ssagcn.evaluation.evaluate import save_predictions

    real = predict_module.position_spread
    monkeypatch.setattr(predict_module, "position_spread", lambda *a: (real(*a)[0] * float("inf"), real(*a)[1]))
    with pytest.raises(ValueError, match="not finite"):
        predictor.predict(walkers(3), samples=0)
    monkeypatch.undo()

    class Windows:  # what save_predictions reads of a window set
        traj = np.zeros((1, 20, 2))
        offsets, ped_ids, start_frames, file_index, files = np.array([0, 1]), np.zeros(1), np.zeros(1), np.zeros(1), ["a"]

    with pytest.raises(ValueError, match="hold NaN or inf"):
        save_predictions(tmp_path / "p.npz", Windows(), 8, {"mean": np.full((1, 12, 2), np.nan)}, {})
    assert not (tmp_path / "p.npz").exists()


def test_every_row_of_the_robustness_table_names_a_real_test():
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    doc = (root / "docs" / "robustness.md").read_text()
    refs = re.findall(r"`(tests/[\w/]+\.py)::(\w+)`", doc)
    rows = [line for line in doc.splitlines() if line.startswith("| ") and not line.startswith("| Hostile")]
    assert len(rows) >= 30 and all("`tests/" in row for row in rows)
    for path, name in refs:
        assert re.search(rf"^def {name}\(", (root / path).read_text(), re.MULTILINE), f"{path}::{name}"


# ----------------------------------------------------------------------------- inputs that gave a wrong answer or a traceback


def _tracks_file(path, rows) -> str:
    np.savetxt(path, rows, fmt="%.15g", delimiter=",", header="frame,ped,x,y", comments="")
    return str(path)


def test_unix_time_frames_are_one_grid_and_write_back_on_it(predictor, tmp_path, capsys):
    """Frames that are Unix times 0.4 s apart (float64 noise of about 1e-7 in their differences):
    every pedestrian is forecast, as with frames 0, 0.4, ...; the output frames are written on the
    input's decimals."""
    rows = walkers(3)
    rows[:, 0] = rows[:, 0] * 0.4
    shifted = rows.copy()
    shifted[:, 0] += 1_700_000_000.0
    a, b = predictor.predict(rows, samples=0), predictor.predict(shifted, samples=0)
    assert len(b.ped_ids) == 3 and b.frame_step == 0.4
    np.testing.assert_allclose(b.mean, a.mean, atol=0)
    np.testing.assert_array_equal(b.frames, np.round(1_700_000_000.0 + 0.4 * np.arange(8, 20), 1))
    out = tmp_path / "f.csv"
    assert cli_main(["predict", "--pretrained", "zara1", "--input", _tracks_file(tmp_path / "t.csv", shifted),
                     "--output", str(out), "--samples", "0"]) == 0
    frames = [line.split(",")[2] for line in out.read_text().splitlines()[2:14]]
    assert frames == [f"{1_700_000_000 + 0.4 * k:.1f}".rstrip("0").rstrip(".") for k in range(8, 20)]


def test_nothing_to_forecast_is_an_error_on_the_command_line(tmp_path, capsys):
    """A file in which no pedestrian reaches the last frame with 8 steps (a frame step that does
    not fit, a last frame off the grid) writes nothing and exits 2 with the reasons; the API
    returns the empty forecast with them."""
    rows = walkers(2)
    rows = np.vstack([rows[:, :], [[7.5, 9, 0.0, 0.0]]])  # a last frame off the grid of the others
    out = tmp_path / "f.csv"
    assert cli_main(["predict", "--pretrained", "zara1", "--input", _tracks_file(tmp_path / "t.csv", rows),
                     "--output", str(out), "--samples", "0"]) == 2
    err = _one_error_line(capsys.readouterr().err)
    assert "no pedestrian has the 8 consecutive steps that end at the last frame (7.5" in err and "nothing was written" in err
    assert not out.exists()
    assert len(Predictor.from_pretrained("zara1").predict(rows, samples=0).ped_ids) == 0
    for bad in ("inf", "nan", "0"):
        assert cli_main(["predict", "--pretrained", "zara1", "--input", str(tmp_path / "t.csv"), "--output", str(out),
                         "--frame-step", bad]) == 2
        assert "frame_step must be a finite number > 0" in _one_error_line(capsys.readouterr().err)


@pytest.mark.parametrize("kwargs, message", [
    ({"samples": 2.5}, "samples must be a whole number"), ({"samples": "3"}, "samples must be a whole number"),
    ({"seed": 1.7}, "seed must be a whole number"), ({"seed": 2**64}, "seed must be at most 2\\^63 - 1"),
    ({"fps": "25"}, "fps must be a finite number > 0"), ({"fps": True}, "fps must be a finite number > 0"),
    ({"fill_gaps": "no"}, "fill_gaps must be True or False"), ({"units": "meters"}, "units must be one of m, px"),
    ({"units": "feet", "allow_mismatch": True}, "units must be one of m, px"),
    ({"allow_mismatch": True}, "allow_mismatch=True applies with the units"),
    ({"samples": 0, "sampler": "halton"}, "samples=0 asks for none"),
    ({"samples": 0, "seed": 3}, "seed=3 fixes the samples, and samples=0 asks for none"),
])
def test_predict_arguments_are_checked_by_name(predictor, kwargs, message):
    with pytest.raises(ConfigError, match=message):
        predictor.predict(walkers(2), **kwargs)


@pytest.mark.parametrize("kwargs, message", [
    ({"units": "feet", "allow_mismatch": True}, "units must be one of m, px"),
    ({"time_step": float("nan")}, r"time_step \(seconds\) must be a finite number > 0"),
    ({"time_step": -1.0, "allow_mismatch": True}, r"time_step \(seconds\) must be a finite number > 0"),
    ({"allow_mismatch": True}, "applies with the units"),
])
def test_streaming_units_and_rate_are_checked_even_when_allowed(predictor, kwargs, message):
    with pytest.raises(ConfigError, match=message):
        StreamingPredictor(predictor, **kwargs)


@pytest.mark.parametrize("extra, message", [
    (["--samples", "0", "--seed", "3"], "--seed fixes the samples, and --samples 0 asks for none"),
    (["--samples", "0", "--sampler", "halton"], "--sampler halton draws samples, and --samples 0 asks for none"),
    (["--allow-mismatch"], "--allow-mismatch / allow_mismatch=True applies with the units"),
    (["--seed", "99999999999999999999"], "seed must be at most 2^63 - 1"),
])
def test_predict_flags_that_do_not_apply_are_errors(tmp_path, capsys, extra, message):
    src = _tracks_file(tmp_path / "t.csv", walkers(2))
    assert cli_main(["predict", "--pretrained", "zara1", "--input", src, "--output", str(tmp_path / "o.csv"), *extra]) == 2
    assert message in _one_error_line(capsys.readouterr().err)


def test_an_output_never_replaces_its_input(tmp_path, capsys):
    src = _tracks_file(tmp_path / "t.csv", walkers(2))
    before = (tmp_path / "t.csv").read_bytes()
    assert cli_main(["predict", "--pretrained", "zara1", "--input", src, "--output", src]) == 2
    assert "is the --input file" in _one_error_line(capsys.readouterr().err)
    assert cli_main(["predict", "--pretrained", "zara1", "--input", str(tmp_path), "--out-dir", str(tmp_path),
                     "--no-resume"]) == 2
    assert "would replace it" in _one_error_line(capsys.readouterr().err)
    assert (tmp_path / "t.csv").read_bytes() == before


def test_unwritable_places_are_one_line_before_or_after_the_work(tmp_path, capsys, monkeypatch):
    """An --out-dir that cannot be written is refused before the work; an OSError at write time
    (here a full disk) is one line naming the file asked for, not its hidden temporary."""
    src = _tracks_file(tmp_path / "t.csv", walkers(2))
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert cli_main(["predict", "--pretrained", "zara1", "--input", src, "--out-dir", str(blocker / "out")]) == 2
    assert "--out-dir" in _one_error_line(capsys.readouterr().err)
    import errno
    import tempfile

    real = tempfile.mkstemp

    def full(*args, **kwargs):
        if ".ssagcn-probe." in kwargs.get("prefix", ""):
            return real(*args, **kwargs)
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(tempfile, "mkstemp", full)
    out = tmp_path / "o.csv"
    assert cli_main(["predict", "--pretrained", "zara1", "--input", src, "--output", str(out)]) == 2
    err = _one_error_line(capsys.readouterr().err)
    assert f"{out}: cannot write it (No space left on device)" in err and ".tmp" not in err


def _read_only(monkeypatch, folder):
    """Make ``folder`` behave as a read-only mount (EROFS, which stops root too): no file can be made
    in it or below it. The tests run as root here, where permission bits would not stop a write."""
    import errno
    import tempfile

    real, real_mkdir = tempfile.mkstemp, Path.mkdir

    def mkstemp(*args, dir=None, **kwargs):
        if dir is not None and Path(dir).resolve().is_relative_to(folder.resolve()):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS))
        return real(*args, dir=dir, **kwargs)

    def mkdir(self, *args, **kwargs):
        if self.resolve().is_relative_to(folder.resolve()) and not self.exists():
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(self))
        return real_mkdir(self, *args, **kwargs)

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    monkeypatch.setattr(Path, "mkdir", mkdir)


@pytest.mark.parametrize("flag", ["--output", "--out-dir", "--save-predictions"])
def test_a_read_only_output_folder_is_refused_before_the_work(tmp_path, capsys, monkeypatch, flag):
    """Each output flag pointing into a read-only folder: exit 2 in one line naming the flag and the
    folder, before any forecast or evaluation runs, and nothing is written there."""
    from ssagcn.inference import predict as predict_mod

    src = _tracks_file(tmp_path / "t.csv", walkers(2))
    ro = tmp_path / "ro"
    ro.mkdir()
    _read_only(monkeypatch, ro)
    monkeypatch.setattr(predict_mod.Predictor, "predict", lambda *a, **k: pytest.fail("the work ran"))
    target = str(ro / ("out" if flag == "--out-dir" else "sub/p.npz" if flag == "--save-predictions" else "o.csv"))
    if flag == "--save-predictions":
        argv = ["evaluate", "--split", "zara1", "--seed", "0", flag, target]
    else:
        argv = ["predict", "--pretrained", "zara1", "--input", src, flag, target]
    assert cli_main(argv) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert flag in line and str(ro) in line and "cannot write" in line, line
    assert list(ro.iterdir()) == []


@pytest.mark.parametrize("command", ["select-cv-noise", "train"])
def test_a_default_output_in_a_read_only_folder_is_refused_before_the_work(tmp_path, capsys, monkeypatch, command):
    """Run from a read-only folder, a command whose output defaults to a path below it
    (select-cv-noise's results/<dataset>_cv_noise.json, train's runs/<split>) is refused before its
    work, in one line naming the default flag, as an explicit --output / --out-dir is."""
    import ssagcn.evaluation.benchmark as benchmark
    import ssagcn.training as training

    ro = tmp_path / "ro"
    ro.mkdir()
    monkeypatch.chdir(ro)
    _read_only(monkeypatch, ro)
    monkeypatch.setattr(benchmark, "select_dataset_cv_noise", lambda *a, **k: pytest.fail("the work ran"))
    monkeypatch.setattr(training, "train", lambda *a, **k: pytest.fail("the work ran"))
    assert cli_main([command, "--split", "zara1"]) == 2
    line = _one_error_line(capsys.readouterr().err)
    flag = "--output (default) results/eth_ucy_cv_noise.json" if command == "select-cv-noise" else "--out-dir (default) runs/zara1"
    assert line.startswith(f"ssagcn: error: {flag}: cannot write in {ro}"), line


def test_evaluate_checks_the_table_beside_its_output_before_the_work(tmp_path, capsys, monkeypatch):
    """`evaluate --output r.json` also writes r.md: where r.md is a folder, the command is refused
    before evaluating, naming it, and r.json is not written."""
    import ssagcn.evaluation.benchmark as benchmark

    (tmp_path / "r.md").mkdir()
    monkeypatch.setattr(benchmark, "evaluate_dataset", lambda *a, **k: pytest.fail("the work ran"))
    out = tmp_path / "r.json"
    assert cli_main(["evaluate", "--split", "zara1", "--pretrained", "zara1", "--output", str(out)]) == 2
    assert _one_error_line(capsys.readouterr().err) == (f"ssagcn: error: --output {out}: its table {tmp_path / 'r.md'}: "
                                                        "is a folder; give a file name")
    assert not out.exists()


def test_matplotlibs_config_folder_notices_stay_quiet(tmp_path):
    """A config folder matplotlib cannot use (here MPLCONFIGDIR names a file, as a read-only home
    does for root-less users): a plot prints no matplotlib notice (its two lines) unless -vv."""
    import subprocess
    import sys

    blocker = tmp_path / "not_a_folder"
    blocker.write_text("")
    env = {**os.environ, "MPLCONFIGDIR": str(blocker)}
    for verbose, shown in (([], False), (["-vv"], True)):
        run = subprocess.run([sys.executable, "-m", "ssagcn", *verbose, "plot", "graph", "--split", "zara1", "--window",
                              "2", "--output", str(tmp_path / "g.png")], env=env, capture_output=True, text=True,
                             timeout=300)
        assert run.returncode == 0, run.stderr
        assert ("Matplotlib created a temporary cache directory" in run.stderr) == shown, run.stderr


def test_an_unwritable_cache_folder_only_costs_the_cache(tmp_path, monkeypatch):
    """A cache folder that cannot be written (a read-only home): the windows and the forecast are the
    same as with a cache, with one warning naming the folder and SSAGCN_CACHE, not an error."""
    from ssagcn.data.windows import load_windows

    f = _tracks_file(tmp_path / "t.csv", walkers(3, n_frames=24))
    ro = tmp_path / "ro"
    ro.mkdir()
    ref = load_windows([f], DataConfig(), None, use_cache=False)
    _read_only(monkeypatch, ro)
    with pytest.warns(UserWarning, match=rf"cache folder {ro}/cache cannot be written .*SSAGCN_CACHE") as shown:
        got = load_windows([f], DataConfig(), None, cache_dir=ro / "cache")
    assert len(shown) == 1
    np.testing.assert_array_equal(got.traj, ref.traj)
    np.testing.assert_array_equal(got.offsets, ref.offsets)
    assert list(ro.iterdir()) == []


def test_the_export_file_name_says_its_format(tmp_path, capsys):
    assert cli_main(["export", "--pretrained", "zara1", "--format", "torchscript", "--output", str(tmp_path / "m.onnx")]) == 2
    assert "an onnx file ends in .onnx" in _one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "m.onnx").exists()


def test_a_resumed_batch_redoes_an_input_that_changed(tmp_path, capsys):
    """``predict --out-dir`` records each input's SHA-256 in its output: a rerun skips the unchanged
    inputs and forecasts again the one that changed; a failed input leaves no stale output."""
    folder = tmp_path / "rec"
    folder.mkdir()
    for name in ("a", "b"):
        _tracks_file(folder / f"{name}.csv", walkers(2))
    out = tmp_path / "out"
    args = ["predict", "--pretrained", "zara1", "--input", str(folder), "--out-dir", str(out), "--samples", "0"]
    assert cli_main(args) == 0
    old = (out / "a.csv").read_text()
    moved = walkers(2)
    moved[:, 2] += 100.0
    _tracks_file(folder / "a.csv", moved)
    assert cli_main(args) == 0
    assert "1 written, 1 skipped" in capsys.readouterr().out
    new = (out / "a.csv").read_text()
    assert new != old and float(new.splitlines()[2].split(",")[3]) > 100
    (folder / "a.csv").write_text("frame,ped,x,y\n0,1,2\n")  # now malformed
    assert cli_main(args + ["--no-resume"]) == 1
    assert not (out / "a.csv").exists() and (out / "b.csv").exists()


def test_a_model_row_may_not_take_a_baseline_or_count_name(capsys):
    """--name cv (or cv_sampled, windows, agents, files) is refused in one line: before, the CLI crashed
    on the table and the Python API replaced the model's results with the baseline's."""
    from ssagcn.data.datasets import build_dataset
    from ssagcn.evaluation.benchmark import RESERVED_ROWS, evaluate_dataset

    assert RESERVED_ROWS == ("cv", "cv_sampled", "windows", "agents", "files")
    for name in RESERVED_ROWS:
        assert cli_main(["evaluate", "--split", "hotel", "--pretrained", "hotel", "--name", name, "--seed", "0"]) == 2
        assert _one_error_line(capsys.readouterr().err) == (
            f"ssagcn: error: model row name {name!r} is taken by the results' own rows and counts (cv, cv_sampled, "
            "windows, agents, files): name the model otherwise (--name, or the key of models)")
    with pytest.raises(ConfigError, match="model row name 'cv' is taken"):
        evaluate_dataset(build_dataset("eth_ucy"), {"cv": "hotel"}, ["hotel"], "test", [0], 20)


def test_seeds_are_checked_alike_everywhere(capsys):
    """A negative seed is refused by evaluate as by predict (before: accepted, "seeds [-1]"); a seed
    that is no whole number is named as an int (before: "invalid parse value")."""
    assert cli_main(["evaluate", "--split", "hotel", "--pretrained", "hotel", "--seed", "-1"]) == 2
    assert "seed must be >= 0, got -1" in _one_error_line(capsys.readouterr().err)
    with pytest.raises(SystemExit) as exit_:  # argparse's own refusal: exit 2, one line
        cli_main(["evaluate", "--split", "hotel", "--pretrained", "hotel", "--seed", "1.5"])
    assert exit_.value.code == 2
    assert capsys.readouterr().err == ("ssagcn evaluate: error: argument --seed: invalid int value: '1.5' "
                                       "(see ssagcn evaluate --help)\n")


def test_config_keys_that_nothing_reads_are_refused(capsys):
    """eval.seeds is read by no command, and eval.samples only by a learned sampler's stage: setting
    them is refused (before: train accepted and recorded them, `models` reported K=5, and evaluate
    and predict used 20 and seeds 0-2); a model file that records eval.seeds as every older one does
    still loads. Graph settings are checked when a config is read, so `params` refuses them too
    (before: only train did), and a self weight the normalisation divides by must be > 0."""
    from ssagcn.config import load_config

    for item, message in (("eval.seeds=[7]", "eval.seeds=[7]: no command reads the seeds from a config"),
                          ("eval.samples=5", "eval.samples=5: it is the K a learned sampler's stage chooses its epoch on"),
                          ("graph.kernel=foo", "graph.kernel must be one of ssa, stgcnn, plain, got 'foo'"),
                          ("graph.normalization=foo", "graph.normalization must be one of softmax_row"),
                          ("graph.theta=-5", "graph.theta must be a finite number > 0 (the self weight of "
                                             "graph.normalization=public), got -5.0"),
                          ("graph.theta=0", "graph.theta must be a finite number > 0")):
        for cmd in (["params"], ["train", "--split", "hotel", "--set", "train.epochs=1"]):
            assert cli_main([*cmd, "--set", item]) == 2, (cmd, item)
            assert message in _one_error_line(capsys.readouterr().err)
    assert load_config(None, ["graph.normalization=softmax_row", "graph.theta=-1"]).graph.theta == -1  # a logit there
    legacy = Config.from_dict({"eval": {"seeds": [0, 1, 2], "samples": 20}})
    assert legacy == Config() and not hasattr(legacy.eval, "seeds")
    stage = load_config(None, ["purposive.samples=5", "eval.samples=5"])  # a purposive stage of K=5
    assert stage.eval.samples == 5


def test_a_windowless_file_is_named_also_when_the_windows_come_from_the_cache(tmp_path, monkeypatch):
    """The warning for a file that gives no window (where others give some) is shown on a cache hit
    too, as datasets.md says (before: only when the windows were first built); once per process."""
    import warnings as w

    import ssagcn.data.windows as windows
    from ssagcn.config import DataConfig
    from ssagcn.data.windows import load_windows

    good, short = tmp_path / "good.txt", tmp_path / "short.txt"
    np.savetxt(good, walkers(3, 20))
    np.savetxt(short, walkers(2, 5))
    data = DataConfig(min_peds=1)
    for hit in (False, True):  # built, then read from the cache (in a "new process": the once-set cleared)
        monkeypatch.setattr(windows, "_WARNED_WINDOWLESS", set())
        with w.catch_warnings(record=True) as caught:
            w.simplefilter("always")
            ws = load_windows([good, short], data, cache_dir=tmp_path / "cache")
            again = load_windows([good, short], data, cache_dir=tmp_path / "cache")
        assert len(ws) == len(again) > 0 and (tmp_path / "cache").is_dir() == True  # noqa: E712
        shown = [str(c.message) for c in caught]
        assert shown == [f"{short}: no window of 20 frames with >= 1 pedestrians"], (hit, shown)
