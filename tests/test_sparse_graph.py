"""Sparse neighbourhoods (ssagcn.sparse_graph, issue 20): the same graph as the dense path where no
pair is cut, cut pairs absent, invariances, batching, export, config checks, bounded memory."""

from __future__ import annotations

import dataclasses
import itertools
import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from ssagcn.cli import main as cli_main
from ssagcn.config import SPARSE_NORMALISATIONS, ConfigError, GraphConfig, ModelConfig, load_config
from ssagcn.inference.export import export_model
from ssagcn.models.graph import KERNELS, NORMALISATIONS, adjacency
from ssagcn.models.ssagcn import SSAGCN
from ssagcn.models.graph import (SparseAdjacency, nearest_of_each, neighbour_pairs, social_graph, sparse_adjacency, uses_sparse)

DT = torch.float64
SWITCHES = [{}, {"use_speed": False}, {"use_direction": False}, {"use_distance": False}]


def crowd(B: int = 3, T: int = 8, N: int = 30, side: float = 12.0, seed: int = 0, dtype=DT) -> torch.Tensor:
    """Random walkers (B, T, N, 2) in a ``side`` metre square, about 0.5 m per step."""
    g = torch.Generator().manual_seed(seed)
    start = torch.rand(B, 1, N, 2, generator=g, dtype=dtype) * side
    return start + (torch.randn(B, T, N, 2, generator=g, dtype=dtype) * 0.4).cumsum(1)


def padded_mask(B: int, N: int) -> torch.Tensor:
    mask = torch.ones(B, N, dtype=torch.bool)
    mask[1, -3:] = False
    return mask


def dense_distances(pos: torch.Tensor) -> torch.Tensor:
    return (pos[..., None, :, :] - pos[..., :, None, :]).norm(dim=-1)


def truncated_dense(pos: torch.Tensor, mask: torch.Tensor, cfg: GraphConfig, keep: torch.Tensor) -> torch.Tensor:
    """The dense path with the kernel set to 0 outside ``keep`` (B, T, N, N): what a cut means."""
    a = KERNELS[cfg.kernel](pos, mask, cfg)
    return NORMALISATIONS[cfg.normalization](torch.where(keep, a, torch.zeros_like(a)), mask, cfg.theta)


def sparse_cfg(**kw) -> GraphConfig:
    return GraphConfig(**{"neighbours": "radius", **kw})


@pytest.mark.parametrize("kernel,norm", list(itertools.product(sorted(KERNELS), SPARSE_NORMALISATIONS)))
@pytest.mark.parametrize("switches", SWITCHES)
def test_sparse_equals_dense_when_the_radius_covers_every_pair(kernel, norm, switches):
    pos, mask = crowd(), padded_mask(3, 30)
    dense = adjacency(pos, mask, GraphConfig(kernel=kernel, normalization=norm, neighbours="dense", **switches))
    sparse = sparse_adjacency(pos, mask, sparse_cfg(kernel=kernel, normalization=norm, radius=1e4, **switches))
    torch.testing.assert_close(sparse.to_dense(), dense, atol=1e-9, rtol=0)
    assert sparse.row.max() < 3 * 8 * 30 and not mask[1, -3:].any()
    assert (sparse.diag[1, :, -3:] == 0).all()


@pytest.mark.parametrize("radius", [0.3, 1.0, 2.5, 7.0])
def test_neighbour_pairs_are_exactly_the_pairs_within_the_radius(radius):
    pos, mask = crowd(seed=1), padded_mask(3, 30)
    i, j, d2 = neighbour_pairs(pos, mask, radius)
    got = {(min(a, b), max(a, b)) for a, b in zip(i.tolist(), j.tolist())}
    assert len(got) == len(i)  # each unordered pair once
    d = dense_distances(pos)
    want = (d <= radius) & mask[:, None, :, None] & mask[:, None, None, :]
    want = want & torch.ones(30, 30, dtype=torch.bool).triu(1)
    b, t, r, c = want.nonzero().unbind(1)
    flat = (b * 8 + t) * 30
    assert got == set(zip((flat + r).tolist(), (flat + c).tolist()))
    torch.testing.assert_close(d2, (pos.reshape(-1, 2)[j] - pos.reshape(-1, 2)[i]).pow(2).sum(-1))


@pytest.mark.parametrize("norm", SPARSE_NORMALISATIONS)
@pytest.mark.parametrize("radius", [1.5, 4.0])
def test_a_radius_cut_is_the_dense_path_with_those_pairs_set_to_zero(norm, radius):
    pos, mask = crowd(seed=2), padded_mask(3, 30)
    cfg = sparse_cfg(normalization=norm, radius=radius)
    near = dense_distances(pos) <= radius
    got = sparse_adjacency(pos, mask, cfg).to_dense()
    torch.testing.assert_close(got, truncated_dense(pos, mask, cfg, near), atol=1e-9, rtol=0)
    off = ~torch.eye(30, dtype=torch.bool)
    assert (got[~near & off] == 0).all()  # the cut pairs are really absent
    a = KERNELS["ssa"](pos, mask, cfg)
    assert (got[near & off & (a > 0)] != 0).all()  # and the kept interacting pairs present
    assert (dense_distances(pos)[(got != 0) & off] <= radius).all()
    assert ((a > 0) & ~near).any()  # the test cuts something


def test_knn_keeps_each_agents_k_nearest_within_the_radius():
    pos, mask = crowd(B=2, N=25, seed=3), torch.ones(2, 25, dtype=torch.bool)
    k, radius = 3, 4.0
    i, j, d2 = neighbour_pairs(pos, mask, radius)
    keep = nearest_of_each(i, j, d2, k)
    d = dense_distances(pos).reshape(-1, 25, 25) + torch.eye(25) * 1e9  # (B*T, i, j), no self
    d = torch.where(d <= radius, d, torch.full_like(d, 1e9))
    ranked = d.argsort(-1)[..., :k]
    want = set()
    for g, row in itertools.product(range(d.shape[0]), range(25)):
        for c in ranked[g, row].tolist():
            if d[g, row, c] < 1e9:
                want.add((g * 25 + min(row, c), g * 25 + max(row, c)))
    got = {(min(a, b), max(a, b)) for a, b in zip(i[keep].tolist(), j[keep].tolist())}
    assert got == want and len(got) < len(i)
    cfg = sparse_cfg(neighbours="knn", k=k, radius=radius)
    kept = torch.zeros(2 * 8 * 25 * 25, dtype=torch.bool)
    for a, b in got:
        kept[(a // 25) * 625 + (a % 25) * 25 + b % 25] = kept[(a // 25) * 625 + (b % 25) * 25 + a % 25] = True
    ref = truncated_dense(pos, mask, cfg, kept.reshape(2, 8, 25, 25))
    torch.testing.assert_close(sparse_adjacency(pos, mask, cfg).to_dense(), ref, atol=1e-9, rtol=0)


@pytest.mark.parametrize("cfg", [sparse_cfg(radius=3.0), sparse_cfg(neighbours="knn", k=4, radius=3.0),
                                 sparse_cfg(radius=3.0, normalization="softmax_positive")])
def test_permutation_equivariance(cfg):
    pos, mask = crowd(seed=4), torch.ones(3, 30, dtype=torch.bool)
    perm = torch.randperm(30, generator=torch.Generator().manual_seed(0))
    a = sparse_adjacency(pos, mask, cfg).to_dense()
    b = sparse_adjacency(pos[:, :, perm], mask, cfg).to_dense()
    torch.testing.assert_close(b, a[:, :, perm][:, :, :, perm], atol=1e-12, rtol=0)


def test_a_batch_equals_its_windows_one_by_one():
    cfg = sparse_cfg(radius=3.0)
    sizes = [30, 12, 21]
    pos, mask = crowd(seed=5), torch.zeros(3, 30, dtype=torch.bool)
    for b, n in enumerate(sizes):
        mask[b, :n] = True
    pos = torch.where(mask[:, None, :, None], pos, torch.full_like(pos, 1e3))  # padding far away and finite
    batch = sparse_adjacency(pos, mask, cfg).to_dense()
    for b, n in enumerate(sizes):
        alone = sparse_adjacency(pos[b : b + 1, :, :n], mask[b : b + 1, :n], cfg).to_dense()[0]
        torch.testing.assert_close(batch[b, :, :n, :n], alone, atol=1e-12, rtol=0)
        assert (batch[b, :, n:] == 0).all() and (batch[b, :, :, n:] == 0).all()


def _model(graph: GraphConfig) -> SSAGCN:
    torch.manual_seed(0)
    return SSAGCN(ModelConfig(), graph).eval().double()


def test_model_forward_sparse_equals_dense_and_uses_the_edge_list():
    pos, mask = crowd(seed=6), padded_mask(3, 30)
    dense = _model(GraphConfig(neighbours="dense"))(pos, mask)
    sparse_model = _model(sparse_cfg(radius=1e4))
    assert isinstance(social_graph(pos, mask, sparse_model.graph_cfg), SparseAdjacency)
    sparse = sparse_model(pos, mask)
    for x, y in zip((dense.mu, dense.sigma, dense.rho), (sparse.mu, sparse.sigma, sparse.rho)):
        torch.testing.assert_close(y[:, :, :27], x[:, :, :27], atol=1e-6, rtol=0)
    cut = _model(sparse_cfg(radius=1.0))(pos, mask)
    assert (cut.mu - dense.mu).abs().max() > 1e-6  # a real cut changes the forecast


def test_auto_switches_above_sparse_above():
    cfg = GraphConfig(neighbours="auto", sparse_above=20, radius=2.0)
    assert not uses_sparse(cfg, 20) and uses_sparse(cfg, 21)
    assert not uses_sparse(dataclasses.replace(cfg, normalization="softmax_row"), 10_000)
    assert uses_sparse(GraphConfig(neighbours="radius"), 2) and not uses_sparse(GraphConfig(neighbours="dense"), 10**6)
    small, big = crowd(N=20, seed=7), crowd(N=21, seed=7)
    ones = lambda x: torch.ones(3, x.shape[2], dtype=torch.bool)  # noqa: E731
    torch.testing.assert_close(adjacency(small, ones(small), cfg),
                               adjacency(small, ones(small), dataclasses.replace(cfg, neighbours="dense")))
    torch.testing.assert_close(adjacency(big, ones(big), cfg),
                               sparse_adjacency(big, ones(big), dataclasses.replace(cfg, neighbours="radius")).to_dense())


def test_torchscript_export_of_radius_and_auto(tmp_path):
    graph = GraphConfig(neighbours="auto", sparse_above=20, radius=2.0)
    torch.manual_seed(0)
    model = SSAGCN(ModelConfig(), graph).eval()
    ts_auto = torch.jit.load(str(export_model(model, tmp_path / "auto.pt", "torchscript")))
    radius = SSAGCN(ModelConfig(), dataclasses.replace(graph, neighbours="radius"))
    radius.load_state_dict(model.state_dict())
    ts_radius = torch.jit.load(str(export_model(radius.eval(), tmp_path / "radius.pt", "torchscript")))
    dense = SSAGCN(ModelConfig(), dataclasses.replace(graph, neighbours="dense"))
    dense.load_state_dict(model.state_dict())
    for n in (12, 45):  # below and above sparse_above; B and N differ from the traced inputs
        obs, mask = crowd(B=2, N=n, seed=8, dtype=torch.float32), torch.ones(2, n)
        mask[0, -2:] = 0
        with torch.no_grad():
            ref = model(obs, mask != 0)
            mu = model.to_positions(obs, ref.mu)
            got = ts_auto(obs, mask)
            real = mask[0] != 0
            np.testing.assert_allclose(got[0][0, :, real], mu[0, :, real], atol=1e-5)
            np.testing.assert_allclose(got[1][1], ref.sigma[1], atol=1e-5)
            if n > 20:
                np.testing.assert_allclose(ts_radius(obs, mask)[0][1], mu[1], atol=1e-5)
                assert (dense(obs, mask != 0).mu - ref.mu).abs().max() > 1e-5  # the sparse path ran


def test_onnx_builds_the_radius_and_auto_graphs_as_the_package_does(tmp_path):
    """ONNX has no sorted search, so the radius and auto graphs are exported as dense matrices with the
    far pairs cut (``dense_neighbour_adjacency``): the same forecast as the package below and above
    ``sparse_above`` (before: auto was exported dense, 0.44 m off at 200 walkers); knn is refused."""
    pytest.importorskip("onnxruntime")
    import onnx

    from ssagcn.inference.export import onnx_forecast, onnx_session
    from ssagcn.models.graph import dense_neighbour_adjacency

    torch.manual_seed(0)
    with pytest.raises(ValueError, match="ONNX cannot build the graph.neighbours=knn graph"):
        export_model(SSAGCN(ModelConfig(), GraphConfig(neighbours="knn", k=3)).eval(), tmp_path / "k.onnx", "onnx")
    graph = GraphConfig(neighbours="auto", sparse_above=20, radius=2.0)
    for neighbours in ("auto", "radius"):
        cfg = dataclasses.replace(graph, neighbours=neighbours)
        model = SSAGCN(ModelConfig(), cfg).eval()
        path = export_model(model, tmp_path / f"{neighbours}.onnx", "onnx")
        meta = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
        assert json.loads(meta["ssagcn.graph"])["neighbours"] == neighbours
        session = onnx_session(path)
        for n in (12, 45):  # below and above sparse_above; N differs from the traced inputs
            obs, mask = crowd(B=2, N=n, seed=8, dtype=torch.float32), torch.ones(2, n)
            mask[0, -2:] = 0
            torch.testing.assert_close(dense_neighbour_adjacency(obs.double(), mask, cfg), adjacency(obs.double(), mask, cfg),
                                       atol=1e-12, rtol=0)
            with torch.no_grad():
                ref = model(obs, mask != 0)
                mu = model.to_positions(obs, ref.mu).numpy()
            got, sigma, _ = onnx_forecast(session, obs.numpy(), mask.numpy())
            real = mask.numpy() != 0
            np.testing.assert_allclose(got[:, :, real[1]][1], mu[1], atol=2e-5)
            np.testing.assert_allclose(got[0][:, real[0]], mu[0][:, real[0]], atol=2e-5)
            np.testing.assert_allclose(sigma[1], ref.sigma[1].numpy(), atol=1e-5)
            if n > 20 and neighbours == "auto":  # the cut ran: the dense graph would differ
                dense = SSAGCN(ModelConfig(), dataclasses.replace(cfg, neighbours="dense"))
                dense.load_state_dict(model.state_dict())
                assert (dense.eval()(obs, mask != 0).mu - ref.mu).abs().max() > 1e-2


@pytest.mark.parametrize("sets,message", [
    (["graph.neighbours=grid"], "graph.neighbours must be one of dense, radius, knn, auto"),
    (["graph.neighbours=knn"], "graph.k must be >= 1 with graph.neighbours=knn"),
    (["graph.radius=0"], "graph.radius must be a finite number > 0"),
    (["graph.radius=.inf"], "graph.radius must be a finite number > 0"),
    (["graph.sparse_above=-1"], "graph.sparse_above must be >= 0"),
    (["graph.neighbours=radius", "graph.normalization=softmax_row"], "softmax_row weights every pair"),
])
def test_config_refuses_bad_neighbourhoods_and_the_cli_exits_2(sets, message, capsys):
    with pytest.raises(ConfigError, match=message):
        load_config(overrides=sets)
    assert cli_main(["params", *[x for s in sets for x in ("--set", s)]]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_cli_set_selects_the_sparse_graph():
    cfg = load_config(overrides=["graph.neighbours=knn", "graph.k=8", "graph.radius=3"])
    assert (cfg.graph.neighbours, cfg.graph.k, cfg.graph.radius) == ("knn", 8, 3.0)


PEAK_SCRIPT = """
import resource, sys, numpy as np, torch
from ssagcn.config import GraphConfig, ModelConfig
from ssagcn.models.ssagcn import SSAGCN
torch.set_num_threads(1)
n = int(sys.argv[1])
rng = np.random.default_rng(0)
side = 30 * np.sqrt(n / 200)  # 0.22 pedestrians per square metre
start = rng.uniform(0, side, (1, 1, n, 2))
obs = torch.tensor(start + rng.normal(0, 0.4, (1, 8, n, 2)).cumsum(1), dtype=torch.float32)
model = SSAGCN(ModelConfig(), GraphConfig()).eval()
with torch.no_grad():
    g = model(obs, torch.ones(1, n, dtype=torch.bool))
assert g.mu.shape == (1, 12, n, 2) and bool(torch.isfinite(g.mu).all())
try:  # this process's own high-water mark: ru_maxrss also carries the (pytest) parent's across fork + exec
    print(int(next(x for x in open("/proc/self/status") if x.startswith("VmHWM")).split()[1]) / 1024)
except (OSError, StopIteration):
    print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
"""


def test_twenty_thousand_agents_run_in_bounded_memory():
    """Dense, one (8, N, N) float32 matrix alone would be 12.8 GB at N = 20,000."""
    out = subprocess.run([sys.executable, "-c", PEAK_SCRIPT, "20000"], capture_output=True, text=True, check=True,
                         env={"OMP_NUM_THREADS": "1", "PATH": ""})
    peak_mb = float(out.stdout.split()[-1])
    assert peak_mb < 1500, f"peak RSS {peak_mb:.0f} MB"


def test_a_config_without_a_radius_gets_five_network_units_in_its_data_units():
    from ssagcn.checkpoints import load_model
    from ssagcn.config import DEFAULT_RADIUS, Config

    assert Config.from_dict({}).graph.radius == DEFAULT_RADIUS == 5.0
    assert Config.from_dict({"model": {"input_scale": 25.0}}).graph.radius == 125.0  # SDD pixels, 25 px ~ 1 m
    assert Config.from_dict({"model": {"input_scale": 25.0}, "graph": {"radius": 40}}).graph.radius == 40.0
    assert load_model("sdd")[1].graph.radius == 125.0 and load_model("zara1")[1].graph.radius == 5.0


def test_a_padded_batch_gives_each_scene_the_graph_it_gets_alone(tmp_path):
    """The switch is per scene, by its real agents: a 12-agent scene padded into a batch with a
    45-agent one (switch at 20) keeps the dense graph in the TorchScript and ONNX files (before:
    both took the radius graph from the padded size) and in evaluation's chunks, which never mix
    windows of both sides."""
    pytest.importorskip("onnxruntime")
    from ssagcn.data.batches import size_sorted_chunks
    from ssagcn.inference.export import onnx_forecast, onnx_session
    from ssagcn.models.graph import sparse_switch

    torch.manual_seed(0)
    cfg = GraphConfig(neighbours="auto", sparse_above=20, radius=2.0)
    model = SSAGCN(ModelConfig(), cfg).eval()
    ts = torch.jit.load(str(export_model(model, tmp_path / "m.pt", "torchscript")))
    session = onnx_session(export_model(model, tmp_path / "m.onnx", "onnx"))
    small, big = crowd(B=1, N=12, seed=3, dtype=torch.float32), crowd(B=1, N=45, seed=4, dtype=torch.float32)
    for order in ((big, small), (small, big)):  # either order in the batch
        obs = torch.zeros(2, 8, 45, 2)
        mask = torch.zeros(2, 45)
        for b, scene in enumerate(order):
            obs[b, :, : scene.shape[2]], mask[b, : scene.shape[2]] = scene[0], 1
        with torch.no_grad():
            got_ts = ts(obs, mask)[0].numpy()
        got_onnx = onnx_forecast(session, obs.numpy(), mask.numpy())[0]
        for b, scene in enumerate(order):
            n = scene.shape[2]
            with torch.no_grad():
                alone = model.to_positions(scene, model(scene, torch.ones(1, n, dtype=torch.bool)).mu)[0].numpy()
            np.testing.assert_allclose(got_ts[b, :, :n], alone, atol=2e-5)
            np.testing.assert_allclose(got_onnx[b, :, :n], alone, atol=2e-5)
    assert sparse_switch(cfg) == 20 and sparse_switch(dataclasses.replace(cfg, neighbours="dense")) is None

    class Sizes:
        sizes = np.array([30, 5, 21, 20, 19, 60, 2, 20])

    chunks = size_sorted_chunks(Sizes(), 3, split_above=20)
    assert all((Sizes.sizes[c] <= 20).all() or (Sizes.sizes[c] > 20).all() for c in chunks)
    assert sorted(np.concatenate(chunks).tolist()) == list(range(8))
    assert [len(c) for c in size_sorted_chunks(Sizes(), 3)] == [3, 3, 2]
