"""TorchScript and ONNX export (ssagcn.export) against the PyTorch model on real zara1 windows."""

import json

import numpy as np
import onnx
import pytest
import torch

from ssagcn.checkpoints import save_model
from ssagcn.cli import main as cli_main
from ssagcn.config import Config, load_config
from ssagcn.data.batches import collate
from ssagcn.data.datasets import load_split
from ssagcn.inference.export import ExportModule, export_model, onnx_session
from ssagcn.models.ssagcn import SSAGCN


@pytest.fixture(scope="module")
def model():
    torch.manual_seed(0)
    cfg = Config()
    return SSAGCN(cfg.model, cfg.graph).eval()


@pytest.fixture(scope="module")
def batches(model):
    """Two padded batches of real zara1 test windows of different sizes (and a different B and N
    from the ones traced with)."""
    ws = load_split(load_config(split="zara1").data, "test", model.graph_cfg, use_cache=False)
    sizes = ws.sizes
    pick = lambda s: int(np.nonzero(sizes == s)[0][0])  # noqa: E731
    return [collate(ws, [pick(s) for s in (2, 5, 9, int(sizes.max()))], 8), collate(ws, [pick(3)], 8)]


def _inputs(batch, mode: str) -> tuple[torch.Tensor, ...]:
    obs, mask = batch.traj[:, :8], batch.mask.float()
    return (obs, mask) if mode == "inside" else (obs, mask, batch.adj)


@pytest.mark.parametrize("mode", ["inside", "input"])
def test_exports_match_pytorch_on_real_windows(model, batches, mode, tmp_path):
    ts = torch.jit.load(str(export_model(model, tmp_path / "m.pt", "torchscript", mode)))
    sess = onnx_session(export_model(model, tmp_path / "m.onnx", "onnx", mode))
    assert [i.name for i in sess.get_inputs()] == ["obs", "mask", "adj"][: 2 + (mode == "input")]
    for batch in batches:
        args = _inputs(batch, mode)
        obs, mask = batch.traj[:, :8], batch.mask
        with torch.no_grad():
            g = model(obs, mask, batch.adj if mode == "input" else None)
            ref = (model.to_positions(obs, g.mu), g.sigma, g.rho)
            np.testing.assert_allclose(ExportModule(model)(*args)[0], ref[0], atol=1e-6)
            got_ts = ts(*args)
            got_ts_bool = ts(obs, mask, *args[2:])  # bool mask works in TorchScript
        got_onnx = sess.run(None, {k: a.numpy() for k, a in zip(["obs", "mask", "adj"], args)})
        for r, t, tb, o in zip(ref, got_ts, got_ts_bool, got_onnx):
            np.testing.assert_allclose(t.numpy(), r.numpy(), atol=1e-5, rtol=0)
            np.testing.assert_allclose(tb.numpy(), r.numpy(), atol=1e-5, rtol=0)
            np.testing.assert_allclose(o, r.numpy(), atol=1e-5, rtol=0)
    assert ref[0].shape == (1, 12, 3, 2)


@pytest.mark.parametrize("mode", ["inside", "input"])
def test_an_empty_scene_gives_empty_outputs(model, batches, mode, tmp_path):
    """N = 0 (an empty frame of a live feed): the TorchScript file and ``onnx_forecast`` return
    (B, 12, 0, ...) outputs, as the package does (before: both failed inside the runtime), and the
    next scene is forecast as before."""
    from ssagcn.inference.export import onnx_forecast

    ts = torch.jit.load(str(export_model(model, tmp_path / "m.pt", "torchscript", mode)))
    sess = onnx_session(export_model(model, tmp_path / "m.onnx", "onnx", mode))
    obs, mask = torch.zeros(2, 8, 0, 2), torch.zeros(2, 0)
    adj = () if mode == "inside" else (torch.zeros(2, 8, 0, 0),)
    for got in (ts(obs, mask, *adj), onnx_forecast(sess, obs.numpy(), mask.numpy(), *[a.numpy() for a in adj])):
        assert [tuple(g.shape) for g in got] == [(2, 12, 0, 2), (2, 12, 0, 2), (2, 12, 0)]
    args = _inputs(batches[1], mode)
    with torch.no_grad():
        np.testing.assert_allclose(ts(*args)[0].numpy(), ExportModule(model)(*args)[0].numpy(), atol=1e-5)


def test_inside_adjacency_equals_the_cached_graphs(model, batches, tmp_path):
    """The ONNX graph built inside (with the export-only eye/diag_embed rewrite) reproduces the
    float64-built cached adjacency path."""
    sess = onnx_session(export_model(model, tmp_path / "m.onnx", "onnx", "inside"))
    b = batches[0]
    with torch.no_grad():
        g = model(b.traj[:, :8], b.mask, b.adj)
    mu = sess.run(["mu"], {"obs": b.traj[:, :8].numpy(), "mask": b.mask.float().numpy()})[0]
    m = b.mask[:, None, :, None].numpy()
    np.testing.assert_allclose(mu * m, (model.to_positions(b.traj[:, :8], g.mu).numpy()) * m, atol=1e-4)


def test_metadata_and_cli(tmp_path, model, capsys):
    path = tmp_path / "m.pt"
    cfg = Config()
    save_model(model, cfg, path)
    out = tmp_path / "e.onnx"
    assert cli_main(["export", "--checkpoint", str(path), "--format", "onnx", "--output", str(out), "--adjacency", "input"]) == 0
    assert "adj (B, 8, N, N)" in capsys.readouterr().out
    props = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert props["ssagcn.adjacency"] == "input" and json.loads(props["ssagcn.graph"])["normalization"] == "public"
    ts_out = tmp_path / "e.ts"
    assert cli_main(["export", "--checkpoint", str(path), "--format", "torchscript", "--output", str(ts_out)]) == 0
    extra = {"ssagcn.json": ""}
    torch.jit.load(str(ts_out), _extra_files=extra)
    assert json.loads(extra["ssagcn.json"])["ssagcn.target"] == cfg.model.target == "offset"
    with pytest.raises(ValueError, match="adjacency"):
        export_model(model, tmp_path / "x.onnx", "onnx", "outside")


from hypothesis import given, settings, strategies as st  # noqa: E402


@pytest.fixture(scope="module")
def ts_file(model, tmp_path_factory):
    path = tmp_path_factory.mktemp("ts") / "m.pt"
    export_model(model, path, "torchscript")
    return path


@pytest.fixture(scope="module")
def onnx_file(model, tmp_path_factory):
    path = tmp_path_factory.mktemp("onnx") / "m.onnx"
    export_model(model, path, "onnx")
    return path


@settings(max_examples=25, deadline=None)
@given(dx=st.floats(-1e7, 1e7), dy=st.floats(-1e7, 1e7))
def test_onnx_forecast_of_a_translated_scene_is_the_translated_forecast(model, batches, onnx_file, dx, dy):
    """onnx_forecast re-centres in float64: a scene moved by up to 1e7 m gives mu moved by the same
    to within 1 mm, the same sigma and rho."""
    from ssagcn.inference.export import onnx_forecast

    session = onnx_session(onnx_file)
    batch = batches[0]
    obs, mask = batch.traj[:, :8].numpy().astype(np.float64), batch.mask.numpy()
    shift = np.array([dx, dy])
    mu, sigma, rho = onnx_forecast(session, obs, mask)
    mu_far, sigma_far, rho_far = onnx_forecast(session, obs + shift, mask)
    real = mask[:, None, :]
    np.testing.assert_allclose((mu_far - shift)[np.broadcast_to(real, mu.shape[:3])],
                               mu[np.broadcast_to(real, mu.shape[:3])], atol=1e-3, rtol=0)
    np.testing.assert_allclose(sigma_far[np.broadcast_to(real, mu.shape[:3])],
                               sigma[np.broadcast_to(real, mu.shape[:3])], atol=1e-4, rtol=0)
    with torch.no_grad():  # and it is the PyTorch model's forecast
        ref = ExportModule(model)(batch.traj[:, :8], batch.mask.float())[0].numpy()
    np.testing.assert_allclose(mu[np.broadcast_to(real, mu.shape[:3])], ref[np.broadcast_to(real, mu.shape[:3])],
                               atol=1e-4, rtol=0)


@settings(max_examples=10, deadline=None)
@given(dx=st.floats(-1e7, 1e7), dy=st.floats(-1e7, 1e7))
def test_torchscript_forecast_of_a_translated_scene_is_the_translated_forecast(model, batches, ts_file, dx, dy):
    """torchscript_forecast re-centres in float64 as onnx_forecast does: a scene moved by up to 1e7 m
    gives mu moved by the same to within 1 mm, and where it is not moved the PyTorch model's forecast
    (the loaded file called on raw UTM positions is off by metres: trial 8, the docs' snippet)."""
    from ssagcn.inference.export import torchscript_forecast

    module = torch.jit.load(str(ts_file))
    batch = batches[0]
    obs, mask = batch.traj[:, :8].numpy().astype(np.float64), batch.mask.numpy()
    real = np.broadcast_to(mask[:, None, :], (obs.shape[0], 12, obs.shape[2]))
    shift = np.array([dx, dy])
    mu, sigma, rho = torchscript_forecast(module, obs, mask)
    mu_far, sigma_far, rho_far = torchscript_forecast(module, obs + shift, mask)
    np.testing.assert_allclose((mu_far - shift)[real], mu[real], atol=1e-3, rtol=0)
    np.testing.assert_allclose(sigma_far[real], sigma[real], atol=1e-4, rtol=0)
    np.testing.assert_allclose(rho_far[real], rho[real], atol=1e-4, rtol=0)
    with torch.no_grad():
        ref = ExportModule(model)(batch.traj[:, :8], batch.mask.float())[0].numpy()
    np.testing.assert_allclose(mu[real], ref[real], atol=1e-4, rtol=0)
    if max(abs(dx), abs(dy)) > 1e5:  # float32 has rounded such coordinates by more than 1 mm: refused
        with pytest.raises(ValueError, match="obs is float32 with coordinates up to .* pass the positions as float64"):
            torchscript_forecast(module, (obs + shift).astype(np.float32), mask)
    with pytest.raises(ValueError, match=r"obs must be \(B, T, N, 2\) positions and mask \(B, N\)"):
        torchscript_forecast(module, obs[0], mask)


def test_exported_files_say_how_to_recentre(model, tmp_path):
    from ssagcn.inference.export import RECENTRE

    export_model(model, tmp_path / "m.onnx", "onnx")
    props = {p.key: p.value for p in onnx.load(str(tmp_path / "m.onnx")).metadata_props}
    assert props["ssagcn.recentre"] == RECENTRE and "float64" in RECENTRE
    export_model(model, tmp_path / "m.ts", "torchscript")
    extra = {"ssagcn.json": ""}
    torch.jit.load(str(tmp_path / "m.ts"), _extra_files=extra)
    assert json.loads(extra["ssagcn.json"])["ssagcn.recentre"] == RECENTRE


def test_the_export_says_what_of_a_model_it_leaves_out(tmp_path, capsys):
    """The exported file holds the Gaussians only: exporting a model with a learned sampler (and a
    K=1 forecast of its own) says which of them is left out; a plain model gets no note."""
    for name, dropped in (("zara1", None), ("zara1_purposive", "its learned purposive sampler is not exported"),
                          ("zara1_goal", "its K=1 forecast (eval.point=goal) and its learned goal sampler are not "
                                         "exported")):
        assert cli_main(["export", "--pretrained", name, "--format", "torchscript", "--output", str(tmp_path / f"{name}.pt")]) == 0
        err = capsys.readouterr().err
        assert (dropped is None and "not exported" not in err) or f"the export gives the Gaussians only; {dropped}" in err, err


def test_models_file_reads_the_metadata_of_exported_files(model, tmp_path, capsys):
    """``ssagcn models FILE`` on an exported file gives the metadata the file carries (read from the
    archive or the ONNX properties, nothing run); a model file is no exported file; a broken .onnx
    is one line, exit 2."""
    from ssagcn.inference.export import export_metadata

    source = {"model": "mine", "units": "m", "time_step": 0.4}
    ts = export_model(model, tmp_path / "m.pt", "torchscript", source=source)
    ox = export_model(model, tmp_path / "m.onnx", "onnx", source=source)
    meta_ts, meta_ox = export_metadata(ts), export_metadata(ox)
    assert meta_ts["format"] == "torchscript" and meta_ox["format"] == "onnx"
    assert meta_ts["ssagcn.units"] == meta_ox["ssagcn.units"] == "m" and meta_ox["ssagcn.model"] == "mine"
    assert json.loads(meta_ox["ssagcn.graph"])["neighbours"] == model.graph_cfg.neighbours
    save_model(model, Config(), tmp_path / "model.pt")
    assert export_metadata(tmp_path / "model.pt") is None
    assert cli_main(["models", str(ts), str(ox)]) == 0
    out = capsys.readouterr().out
    assert "(exported torchscript file," in out and "(exported onnx file," in out and "  units               m" in out
    (tmp_path / "bad.onnx").write_bytes(b"not a model")
    assert cli_main(["models", str(tmp_path / "bad.onnx")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
