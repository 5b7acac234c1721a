"""Evaluation, baselines, predictions file, configs and the CLI."""

import json

import numpy as np
import pytest
import torch

from ssagcn.checkpoints import save_model
from ssagcn.cli import main as cli_main
from ssagcn.config import Config, ConfigError, load_config, parse_override
from ssagcn.data.batches import collate
from ssagcn.evaluation.evaluate import evaluate, evaluate_seeds, save_predictions
from ssagcn.models.ssagcn import SSAGCN
from ssagcn.evaluation.predictors import ConstantVelocity, ModelPredictor


def test_constant_velocity_is_exact_on_straight_lines(tiny_windows):
    ws = tiny_windows
    # replace tracks by exact straight lines: CV must have zero error
    t = np.arange(20, dtype=np.float32)[None, :, None]
    rng = np.random.default_rng(0)
    ws.traj = (rng.normal(size=(ws.num_agents, 1, 2)) + t * rng.normal(size=(ws.num_agents, 1, 2)) * 0.3).astype(np.float32)
    m, _ = evaluate(ConstantVelocity(12), ws, 8, 1, "independent", 0)
    assert m["ade"] == pytest.approx(0, abs=1e-5) and m["fde"] == pytest.approx(0, abs=1e-5)
    m, _ = evaluate(ConstantVelocity(12, heading_std=0.2, speed_std=0.2), ws, 8, 20, "independent", 0)
    assert m["min_ade"] > 0 and m["min_ade"] <= m["joint_ade"]


def test_sampled_cv_spreads_with_noise(tiny_windows):
    b = collate(tiny_windows, [0, 1], 8)
    gen = torch.Generator().manual_seed(0)
    mean, samples, _ = ConstantVelocity(12, heading_std=0.3, speed_std=0.0).predict(b, 8, 20, "independent", gen)
    assert samples.shape == (20,) + tuple(mean.shape)
    # heading noise only: every sample keeps the speed of the mean prediction
    step_mean = (mean[:, 1] - mean[:, 0]).norm(dim=-1)
    step_samp = (samples[:, :, 1] - samples[:, :, 0]).norm(dim=-1)
    torch.testing.assert_close(step_samp, step_mean.expand_as(step_samp), atol=1e-5, rtol=1e-5)


def _model_file(tmp_path):
    torch.manual_seed(0)
    cfg = Config()
    path = tmp_path / "m.pt"
    save_model(SSAGCN(cfg.model, cfg.graph), cfg, path, {"k": 1})
    return path


def test_seeds_and_predictions_round_trip(tiny_windows, tmp_path):
    from ssagcn.checkpoints import load_model

    model, cfg, _ = load_model(_model_file(tmp_path))
    pred = ModelPredictor(model)
    a, preds = evaluate(pred, tiny_windows, 8, 20, "scene_halton", 3, batch_size=4, keep_predictions=True)
    b, _ = evaluate(pred, tiny_windows, 8, 20, "scene_halton", 3, batch_size=16)
    assert a == pytest.approx(b)  # batching does not change results
    c, _ = evaluate(pred, tiny_windows, 8, 20, "scene_halton", 4)
    assert c["min_ade"] != a["min_ade"] and c["ade"] == pytest.approx(a["ade"])
    out = tmp_path / "p.npz"
    save_predictions(out, tiny_windows, 8, preds, {"seed": 3})
    z = np.load(out)
    assert z["samples"].shape == (tiny_windows.num_agents, 20, 12, 2)
    err = np.linalg.norm(z["point"] - z["future"], axis=-1)
    assert err.mean() == pytest.approx(a["ade"], rel=1e-5)
    np.testing.assert_array_equal(z["mean"], z["point"])  # eval.point=mean: the K=1 forecast is the mean
    serr = np.linalg.norm(z["samples"] - z["future"][:, None], axis=-1)
    assert serr.mean(-1).min(-1).mean() == pytest.approx(a["min_ade"], rel=1e-5)
    np.testing.assert_array_equal(z["window_offsets"], tiny_windows.offsets)
    assert json.loads(str(z["meta"]))["seed"] == 3
    s = evaluate_seeds(pred, tiny_windows, 8, 20, "independent", [0, 1, 2])
    assert len(s["per_seed"]) == 3 and s["std"]["min_ade"] > 0 and s["std"]["ade"] == 0
    assert "deterministic" not in s


def test_saved_predictions_of_a_goal_model_keep_the_mean_and_the_goal_forecast_apart(tmp_path):
    """A model whose K=1 forecast is the path toward its goal (``eval.point=goal``): the saved
    ``point`` is what the K=1 metrics scored, ``mean`` is the Gaussians' mean (the plain predictor's
    forecast), the two differ, the meta names the point, and a plotted window carries both."""
    from ssagcn.checkpoints import load_model
    from ssagcn.data.datasets import build_dataset
    from ssagcn.evaluation.plots import load_window

    model, mcfg, _ = load_model("zara1_goal")
    assert mcfg.eval.point == "goal"
    ds = build_dataset("eth_ucy")
    ws, scenes = ds.windows(ds.model_config(mcfg, "zara1"), "test")
    metrics, preds = evaluate(ModelPredictor(model, point="goal"), ws, 8, 1, "goal", 0, keep_predictions=True,
                              scenes=scenes)
    _, plain = evaluate(ModelPredictor(model), ws, 8, 1, "goal", 0, keep_predictions=True, scenes=scenes)
    future = ws.traj[:, 8:]
    assert np.linalg.norm(preds["point"] - future, axis=-1).mean() == pytest.approx(metrics["ade"], rel=1e-5)
    np.testing.assert_allclose(preds["mean"], plain["point"], atol=1e-5)
    assert np.abs(preds["point"] - preds["mean"]).max() > 0.1
    out = tmp_path / "goal.npz"
    save_predictions(out, ws, 8, preds, {"point": "goal", "units": "m"})
    w = load_window(out, 3)
    lo, hi = ws.offsets[3], ws.offsets[4]
    np.testing.assert_array_equal(w["point"], preds["point"][lo:hi])
    np.testing.assert_array_equal(w["mean"], preds["mean"][lo:hi])
    assert "mean_label" not in w
    # a file of an earlier ssagcn: "mean" held the K=1 forecast, no "point" array, no point in the meta
    old = tmp_path / "old.npz"
    save_predictions(old, ws, 8, {"mean": preds["point"]}, {"units": "m", "sampler": "goal"})
    w = load_window(old, 3)
    assert w["mean_label"] == "K=1 forecast" and "point" not in w
    plt = pytest.importorskip("matplotlib.pyplot")
    from ssagcn.evaluation.plots import draw_window

    for window, labels in ((load_window(out, 3), {"mean", "K=1 forecast"}), (w, {"K=1 forecast"})):
        fig, ax = plt.subplots()
        draw_window(ax, window, "m")
        assert labels <= set(ax.get_legend_handles_labels()[1]) and ("mean" in labels) == \
            ("mean" in ax.get_legend_handles_labels()[1])
        plt.close(fig)


def test_a_deterministic_predictor_is_run_once_for_every_seed(tiny_windows, tmp_path, monkeypatch):
    """K=1 (and a learned sampler's fixed points) does not depend on the seed: evaluate_seeds runs it
    once, equal to a run with any other seed; K=1 names no seed, a deterministic K=20 reports its one
    run for each seed."""
    import ssagcn.evaluation.evaluate as ev
    from ssagcn.checkpoints import load_model

    pred = ModelPredictor(load_model(_model_file(tmp_path))[0])
    assert pred.deterministic(1, "scene_halton") and not pred.deterministic(20, "scene_halton")
    assert pred.deterministic(20, "goal") and pred.deterministic(20, "purposive")
    assert ConstantVelocity(12).deterministic(20, "independent")
    assert not ConstantVelocity(12, heading_std=0.1).deterministic(20, "independent")
    calls = []
    real = ev.evaluate
    monkeypatch.setattr(ev, "evaluate", lambda *a, **kw: calls.append(a[5]) or real(*a, **kw))
    s = ev.evaluate_seeds(pred, tiny_windows, 8, 1, "scene_halton", [0, 1, 2])
    assert calls == [0] and s["deterministic"] and s["seeds"] == [] and len(s["per_seed"]) == 1  # K=1 draws nothing
    calls.clear()
    cv = ev.evaluate_seeds(ConstantVelocity(12), tiny_windows, 8, 20, "independent", [0, 1, 2])
    assert calls == [0] and cv["deterministic"] and cv["seeds"] == [0, 1, 2] and len(cv["per_seed"]) == 3
    assert cv["std"]["ade"] == 0 and cv["per_seed"][0] == cv["per_seed"][2]
    assert s["std"]["ade"] == 0 and s["mean"] == pytest.approx(real(pred, tiny_windows, 8, 1, "scene_halton", 7)[0])


def test_config_errors_and_layers(tmp_path):
    with pytest.raises(ConfigError, match="unknown key"):
        load_config(overrides=["train.learning_rate=1"])
    with pytest.raises(ConfigError, match="unknown config section"):
        Config.from_dict({"optim": {}})
    with pytest.raises(ConfigError, match="must be an integer"):
        load_config(overrides=["train.epochs=1.5"])
    with pytest.raises(ConfigError, match="section.key=value"):
        parse_override("lr0.1")
    base = tmp_path / "base.yaml"
    base.write_text("train:\n  lr: 0.5\n  epochs: 3\n")
    child = tmp_path / "child.yaml"
    child.write_text("inherit: base.yaml\ntrain:\n  epochs: 7\n")
    cfg = load_config(child, ["graph.theta=0.2"], split="eth")
    assert (cfg.train.lr, cfg.train.epochs, cfg.graph.theta, cfg.data.split) == (0.5, 7, 0.2, "eth")


def test_shipped_presets_load():
    from ssagcn.config import CONFIG_DIR, SPLITS

    for split in SPLITS:
        for preset in (None, "paper", "public"):
            layers = [] if preset is None else [CONFIG_DIR / "presets" / f"{preset}.yaml"]
            cfg = load_config(CONFIG_DIR / f"{split}.yaml", layers=layers)
            assert cfg.data.split == split
    paper = load_config(CONFIG_DIR / "eth.yaml", layers=[CONFIG_DIR / "presets" / "paper.yaml"])
    assert (paper.train.optimizer, paper.train.lr, paper.train.epochs, paper.graph.theta) == ("sgd", 0.001, 200, 0.10)
    public = load_config(CONFIG_DIR / "eth.yaml", layers=[CONFIG_DIR / "presets" / "public.yaml"])
    assert (public.train.lr, public.train.step_size, public.train.epochs, public.graph.theta) == (0.01, 150, 500, 0.15)


def test_cli_clear_errors(tmp_path, capsys):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    assert cli_main(["evaluate", "--split", "zara1", "--checkpoint", str(bad)]) == 2
    assert "not a readable checkpoint" in capsys.readouterr().err
    assert cli_main(["params", "--split", "eth"]) == 0
    assert "2,672" in capsys.readouterr().out
    assert cli_main(["params", "--split", "eth", "--set", "model.nope=1"]) == 2


def test_cli_evaluate_writes_results(tmp_path, capsys):
    ckpt = _model_file(tmp_path)
    out = tmp_path / "r.json"
    npz = tmp_path / "p.npz"
    code = cli_main(["evaluate", "--split", "zara1", "--checkpoint", str(ckpt), "--phase", "val", "--seed", "0",
                     "--output", str(out), "--save-predictions", str(npz)])
    assert code == 0
    r = json.loads(out.read_text())
    assert r["splits"]["zara1"]["windows"] == 605
    assert {"ssagcn", "cv"} <= set(r["splits"]["zara1"])
    assert out.with_suffix(".md").read_text().count("| ssagcn |") == 3
    assert np.load(npz)["mean"].shape == (r["splits"]["zara1"]["agents"], 12, 2)


from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])  # not mutated
@given(dx=st.floats(-1e7, 1e7), dy=st.floats(-1e7, 1e7))
def test_evaluating_a_translated_window_set_gives_the_same_metrics_and_translated_predictions(tiny_windows, dx, dy):
    """The evaluate path keeps positions in float64 and re-centres each window before the float32
    batch: windows moved by up to 1e7 m give the same metrics and the predictions moved by the
    same, to 1 mm."""
    import dataclasses

    torch.manual_seed(0)
    cfg = Config()
    predictor = ModelPredictor(SSAGCN(cfg.model, cfg.graph))
    shift = np.array([dx, dy])
    far = dataclasses.replace(tiny_windows, traj=tiny_windows.traj + shift)
    near_m, near_p = evaluate(predictor, tiny_windows, 8, 3, "independent", 0, keep_predictions=True)
    far_m, far_p = evaluate(predictor, far, 8, 3, "independent", 0, keep_predictions=True)
    assert far_p["mean"].dtype == np.float64
    for key, value in near_m.items():
        assert far_m[key] == pytest.approx(value, abs=1e-5), key
    np.testing.assert_allclose(far_p["mean"] - shift, near_p["mean"], atol=1e-3, rtol=0)
    np.testing.assert_allclose(far_p["samples"] - shift, near_p["samples"], atol=1e-3, rtol=0)


def test_collate_centre_keeps_precision_far_from_the_origin(tiny_windows):
    import dataclasses

    far = dataclasses.replace(tiny_windows, traj=tiny_windows.traj + np.array([6.5e6, -4.1e6]))
    near_b, far_b = collate(tiny_windows, [0, 3], 8, centre=True), collate(far, [0, 3], 8, centre=True)
    np.testing.assert_allclose(far_b.traj.numpy(), near_b.traj.numpy(), atol=1e-5)
    np.testing.assert_allclose(far_b.origin.numpy() - near_b.origin.numpy(), [[6.5e6, -4.1e6]] * 2, atol=1e-6)
    world = far_b.world(far_b.traj.permute(0, 1, 2, 3))  # (B, T, N, 2) back to world positions
    n = int(far_b.mask[0].sum())
    np.testing.assert_allclose(world[0, :, :n].transpose(1, 0, 2), far.tracks(0), atol=1e-3, rtol=0)


def test_results_rows_describe_every_set_sampler_step_and_the_paper_row():
    """A results row names each `ssagcn set-sampler` step of its file, oldest first, its K=1 point,
    and the paper-faithful row says so."""
    from ssagcn.evaluation.benchmark import _describe

    info = {"checkpoint": "goal.pt", "parameters": 10, "best_epoch": 3, "sampler_parameters": 5,
            "sampler_settings": {"from": "b.pt", "set": {"eval.point": {"from": "mean", "to": "goal"},
                                                         "goal.point": {"from": "expected", "to": "expected"}},
                                 "earlier": {"from": "a.pt", "set": {"goal.refine": {"from": 1, "to": 3}}}}}
    line = _describe("ssagcn_goal", info, "goal", "goal")
    assert "an SSAGCN of 10 parameters" in line and "a learned sampler of 5 parameters" in line
    assert "its stage selected on val at epoch 3" in line  # the epoch is the stage's, not the SSAGCN's
    assert "from `a.pt`: goal.refine 1 -> 3; then from `b.pt`: eval.point mean -> goal" in line
    assert line.endswith("its K=1 forecast is `eval.point=goal`.") and "goal.point" not in line  # no-op not listed
    paper = _describe("ssagcn", {"checkpoint": "sdd", "parameters": 10, "best_epoch": 3, "paper_faithful": True},
                      "scene_halton")
    assert "the paper-faithful SSAGCN (no learned sampler)" in paper and "set-sampler" not in paper


def test_k1_only_evaluation_reports_no_seeds(tmp_path, capsys):
    """`evaluate --samples 0` draws nothing: the results name no seeds, at the top and per split, and
    the table says it is deterministic (before: the unused default seeds 0, 1, 2 and their "std")."""
    out = tmp_path / "r.json"
    assert cli_main(["evaluate", "--split", "zara1", "--pretrained", "zara1", "--samples", "0", "--output", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["seeds"] == [] and r["samples"] == 0
    for row in ("ssagcn", "cv"):  # one run per split, naming no seed (before: three identical per_seed entries)
        assert r["splits"]["zara1"][row]["seeds"] == [] and len(r["splits"]["zara1"][row]["per_seed"]) == 1
    head = out.with_suffix(".md").read_text()
    assert "K=1 only, deterministic (no samples, so no seeds)" in head and "(test split, K=1 only)" in head
    assert "seeds [" not in head and "std over seeds" not in head
