"""Export a trained model to TorchScript or ONNX with a fixed tensor interface.

Inputs (float32 unless noted):

- ``obs`` (B, 8, N, 2): observed world positions, oldest step first; padded agents must hold finite
  values (zeros), they are masked out. The exported graph does not check for NaN/inf.
- ``mask`` (B, N): nonzero (or True) for real agents, 0 for padding. ONNX: float32 only;
  TorchScript: float32 or bool.
- ``adj`` (B, 8, N, N), only with ``adjacency="input"``: the normalised per-step adjacency, as
  :func:`ssagcn.models.graph.adjacency` computes it with the model's graph config (stored in the file's
  metadata). With ``adjacency="inside"`` the model builds it from ``obs``.

Outputs, for each of the 12 future steps:

- ``mu`` (B, 12, N, 2): the predicted mean in WORLD positions (``model.to_positions`` applied).
- ``sigma`` (B, 12, N, 2), ``rho`` (B, 12, N): the Gaussian exactly as the model outputs it, in
  target space: for ``target="offset"`` (the shipped models) the spread of the position itself;
  for ``target="displacement"`` that of the per-step displacement.

Padded agents get outputs that mean nothing. Batch and agent axes are dynamic.

Large coordinates: the exported graph computes in float32, which rounds positions of 1e7 m (UTM)
to about a metre before the graph sees them. Re-centre each scene in float64 first: subtract a
centre (e.g. the mean last observed position of its real agents) from ``obs``, cast to float32, run,
and add the centre back to ``mu`` in float64 (``sigma`` and ``rho`` need nothing).
:func:`onnx_forecast` does exactly this for an ONNX session, :func:`torchscript_forecast` for a
loaded TorchScript file; the metadata key ``ssagcn.recentre`` says it in the file. ONNX uses the
TorchScript-based exporter (``dynamo=False``, opset 17): the dynamo exporter needs ``onnxscript``.

Sparse neighbourhoods (``graph.neighbours``, :mod:`ssagcn.models.graph`), adjacency built inside:
TorchScript exports ``radius`` and ``knn`` as they are and ``auto`` as both paths with the switch
at ``graph.sparse_above`` agents. ONNX has no operator for the cell list's sorted search
(``aten::searchsorted``, opset 17): ``radius`` and ``auto`` are exported as dense matrices with the
pairs beyond ``graph.radius`` cut (for ``auto`` above ``graph.sparse_above`` agents), the same graph
as the package's at N^2 memory; ``knn`` is refused.

An empty scene (N = 0): the TorchScript file returns empty outputs; ONNX runtimes fail on a
zero-sized reshape, so :func:`onnx_forecast` returns the empty outputs without running the session.
"""

from __future__ import annotations

import copy
import dataclasses
import io
import json
import warnings
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from ssagcn.io.atomic import atomic_open
from ssagcn.models.ssagcn import SSAGCN
from ssagcn.provenance import version

ADJACENCY_MODES = ("inside", "input")
#: how to feed large coordinates, stored in every exported file (``ssagcn.recentre``)
RECENTRE = ("float32 inside: subtract a float64 centre per scene (e.g. the mean last observed position of its real "
            "agents) from obs before casting to float32, and add it back to mu in float64 "
            "(ssagcn.inference.export.onnx_forecast, torchscript_forecast)")
FORMATS = ("torchscript", "onnx")
OPSET = 17


class ExportModule(nn.Module):
    """``(obs, mask[, adj]) -> (mu, sigma, rho)`` with ``mu`` in world positions."""

    def __init__(self, model: SSAGCN):
        super().__init__()
        self.model = model.eval()

    def forward(self, obs: torch.Tensor, mask: torch.Tensor, adj: torch.Tensor | None = None):
        g = self.model(obs, mask != 0, adj)
        return self.model.to_positions(obs, g.mu), g.sigma, g.rho


class DenseNeighbourExport(ExportModule):
    """``graph.neighbours`` radius or auto for ONNX: the graph built inside as dense matrices with the
    far pairs cut (:func:`ssagcn.models.graph.dense_neighbour_adjacency`), the same graph as the
    package's edge-list path, without its sorted search (no ONNX operator)."""

    def forward(self, obs: torch.Tensor, mask: torch.Tensor, adj: torch.Tensor | None = None):
        from ssagcn.models.graph import dense_neighbour_adjacency

        return super().forward(obs, mask, dense_neighbour_adjacency(obs, mask, self.model.graph_cfg))


class AutoGraphExport(nn.Module):
    """``graph.neighbours=auto`` for TorchScript: the traced dense path for the scenes of up to
    ``sparse_above`` real agents, the traced sparse one for the others (scripted, so the switch
    stays a branch; a padded batch of both kinds runs each part on its own path)."""

    def __init__(self, dense: nn.Module, sparse: nn.Module, sparse_above: int):
        super().__init__()
        self.dense, self.sparse, self.sparse_above = dense, sparse, sparse_above

    def forward(self, obs: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        crowd = (mask != 0).sum(1) > self.sparse_above
        if not bool(crowd.any()):
            return self.dense(obs, mask)
        if bool(crowd.all()):
            return self.sparse(obs, mask)
        big, small = crowd.nonzero().squeeze(1), (~crowd).nonzero().squeeze(1)
        mu_b, sigma_b, rho_b = self.sparse(obs.index_select(0, big), mask.index_select(0, big))
        mu_s, sigma_s, rho_s = self.dense(obs.index_select(0, small), mask.index_select(0, small))
        order = torch.cat([big, small]).argsort()  # back to the batch's order
        return (torch.cat([mu_b, mu_s]).index_select(0, order), torch.cat([sigma_b, sigma_s]).index_select(0, order),
                torch.cat([rho_b, rho_s]).index_select(0, order))


class EmptySceneGuard(nn.Module):
    """Empty outputs for a scene without agents (N = 0), which a traced graph cannot run (TorchScript;
    scripted, so the check stays a branch on N)."""

    def __init__(self, inner: nn.Module, pred_len: int):
        super().__init__()
        self.inner, self.pred_len = inner, pred_len

    def empty(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``mu``, ``sigma`` (B, 12, 0, 2) and ``rho`` (B, 12, 0) of a scene without agents."""
        mu = obs.new_zeros(obs.shape[0], self.pred_len, 0, 2)
        return mu, mu.clone(), obs.new_zeros(obs.shape[0], self.pred_len, 0)

    def forward(self, obs: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        return self.empty(obs) if obs.shape[2] == 0 else self.inner(obs, mask)


class EmptySceneGuardWithAdjacency(EmptySceneGuard):
    """:class:`EmptySceneGuard` for ``adjacency="input"`` files, ``(obs, mask, adj)``."""

    def forward(self, obs: torch.Tensor, mask: torch.Tensor, adj: torch.Tensor  # type: ignore[override]
                ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        return self.empty(obs) if obs.shape[2] == 0 else self.inner(obs, mask, adj)


def with_neighbours(model: SSAGCN, neighbours: str) -> SSAGCN:
    """A shallow copy of ``model`` (the same weights) whose graph uses ``neighbours``."""
    out = copy.copy(model)
    out.graph_cfg = dataclasses.replace(model.graph_cfg, neighbours=neighbours)
    return out


def _trace(model: SSAGCN, adjacency: str) -> torch.jit.ScriptModule:
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        return torch.jit.trace(ExportModule(model), example_inputs(model, adjacency), check_trace=False)


def example_inputs(model: SSAGCN, adjacency: str, batch: int = 2, agents: int = 3) -> tuple[torch.Tensor, ...]:
    """Random-walk inputs to trace with (the traced graph keeps B and N dynamic)."""
    if adjacency not in ADJACENCY_MODES:
        raise ValueError(f"adjacency must be one of {ADJACENCY_MODES}, got {adjacency!r}")
    gen = torch.Generator().manual_seed(0)
    obs = torch.randn(batch, model.cfg.obs_len, agents, 2, generator=gen).cumsum(1) * 0.4
    mask = torch.ones(batch, agents)
    mask[-1, -1] = 0
    if adjacency == "inside":
        return obs, mask
    from ssagcn.models.graph import adjacency as build_adjacency

    return obs, mask, build_adjacency(obs, mask != 0, model.graph_cfg)


def metadata(model: SSAGCN, adjacency: str, source: dict[str, Any] | None = None) -> dict[str, str]:
    """What a consumer needs to feed the exported model, stored in the file; ``source`` (the model's
    name, units and time step) is recorded as ``ssagcn.<key>``, with the package version."""
    return {
        "ssagcn.obs_len": str(model.cfg.obs_len), "ssagcn.pred_len": str(model.cfg.pred_len),
        "ssagcn.target": model.cfg.target, "ssagcn.adjacency": adjacency,
        "ssagcn.graph": json.dumps(model.graph_cfg.__dict__),
        "ssagcn.outputs": "mu: world positions; sigma, rho: model target space",
        "ssagcn.recentre": RECENTRE,
        "ssagcn.version": version(), **{f"ssagcn.{k}": str(v) for k, v in (source or {}).items()},
    }


def export_torchscript(model: SSAGCN, path: str | Path, adjacency: str = "inside",
                       source: dict[str, Any] | None = None) -> Path:
    """Trace :class:`ExportModule` and save it; the metadata is in the extra file ``ssagcn.json``."""
    path = Path(path)
    if adjacency == "inside" and model.graph_cfg.neighbours == "auto":
        traced = torch.jit.script(AutoGraphExport(_trace(with_neighbours(model, "dense"), adjacency),
                                                  _trace(with_neighbours(model, "radius"), adjacency),
                                                  model.graph_cfg.sparse_above))
    else:
        traced = _trace(model, adjacency)
    guard = EmptySceneGuard if adjacency == "inside" else EmptySceneGuardWithAdjacency
    traced = torch.jit.script(guard(traced, model.cfg.pred_len))
    with atomic_open(path, "wb") as fh:
        torch.jit.save(traced, fh, _extra_files={"ssagcn.json": json.dumps(metadata(model, adjacency, source))})
    return path


def export_onnx(model: SSAGCN, path: str | Path, adjacency: str = "inside", opset: int = OPSET,
                source: dict[str, Any] | None = None) -> Path:
    """Export :class:`ExportModule` to ONNX with dynamic B and N, check it, and store the metadata."""
    import onnx

    if adjacency == "inside" and model.graph_cfg.neighbours == "knn":
        raise ValueError("ONNX cannot build the graph.neighbours=knn graph inside (no ONNX operator for its "
                         "sorted search, aten::searchsorted): export to torchscript, or to onnx with --adjacency input")
    module = (DenseNeighbourExport if adjacency == "inside" and model.graph_cfg.neighbours in ("radius", "auto")
              else ExportModule)(model)
    path = Path(path)
    buffer = io.BytesIO()
    inputs = example_inputs(model, adjacency)
    names = ["obs", "mask", "adj"][: len(inputs)]
    dims = {"obs": {0: "batch", 2: "agents"}, "mask": {0: "batch", 1: "agents"},
            "adj": {0: "batch", 2: "agents", 3: "agents"}, "mu": {0: "batch", 2: "agents"},
            "sigma": {0: "batch", 2: "agents"}, "rho": {0: "batch", 2: "agents"}}
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            module, inputs, buffer, dynamo=False, opset_version=opset,
            input_names=names, output_names=["mu", "sigma", "rho"],
            dynamic_axes={k: v for k, v in dims.items() if k != "adj" or "adj" in names},
        )
    proto = onnx.load_from_string(buffer.getvalue())
    onnx.checker.check_model(proto)
    onnx.helper.set_model_props(proto, metadata(model, adjacency, source))
    with atomic_open(path, "wb") as fh:
        fh.write(proto.SerializeToString())
    return path


def export_model(model: SSAGCN, path: str | Path, fmt: str, adjacency: str = "inside",
                 source: dict[str, Any] | None = None) -> Path:
    """Export to ``fmt`` (torchscript | onnx); ``source`` is recorded in the metadata."""
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {FORMATS}, got {fmt!r}")
    if model.cfg.scene_dim:
        raise ValueError("models with a scene branch cannot be exported yet")
    fn = export_torchscript if fmt == "torchscript" else export_onnx
    return fn(model, path, adjacency, source=source)


def export_metadata(path: str | Path) -> dict[str, str] | None:
    """The ``ssagcn.*`` metadata of a file ``export`` wrote (``{"format": "onnx" | "torchscript",
    key: value, ...}``), read without running or unpickling anything; None for any other file.
    ONNX needs the ``export`` extra (the ``onnx`` package)."""
    path = Path(path)
    if not path.is_file():
        return None
    if zipfile.is_zipfile(path):  # TorchScript: the metadata is the archive's extra/ssagcn.json
        with zipfile.ZipFile(path) as archive:
            extra = [n for n in archive.namelist() if n.endswith("/extra/ssagcn.json")]
            return {"format": "torchscript", **json.loads(archive.read(extra[0]))} if extra else None
    if path.suffix.lower() != ".onnx":
        return None
    import onnx

    try:
        proto = onnx.load(str(path), load_external_data=False)
    except Exception:  # not an ONNX model after all (onnx raises DecodeError and others)
        return None
    props = {p.key: p.value for p in proto.metadata_props if p.key.startswith("ssagcn.")}
    return {"format": "onnx", **props} if props else None


def onnx_session(path: str | Path, threads: int = 1) -> Any:
    """An onnxruntime CPU session with ``threads`` intra- and inter-op threads."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = threads
    return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])


def _recentred(obs: Any, mask: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World positions ``obs`` (B, 8, N, 2) and ``mask`` (B, N) as :data:`RECENTRE` says: each scene
    less the mean last position of its real agents, in float64, then float32; the float32 mask and
    the (B, 2) float64 centres, to add back to ``mu``."""
    given = np.asarray(obs)
    real = np.asarray(mask) != 0
    if given.ndim != 4 or given.shape[-1] != 2 or real.shape != (given.shape[0], given.shape[2]):
        raise ValueError(f"obs must be (B, T, N, 2) positions and mask (B, N); got obs {given.shape}, "
                         f"mask {real.shape}")
    top = float(np.abs(given[np.isfinite(given)]).max(initial=0.0))
    if given.dtype.kind == "f" and given.dtype.itemsize < 8 and np.spacing(given.dtype.type(top)) > 1e-3:
        raise ValueError(f"obs is {given.dtype} with coordinates up to {top:.3g}, which {given.dtype} has already "
                         f"rounded to {float(np.spacing(given.dtype.type(top))):.2g} units: pass the positions as "
                         "float64 (their re-centring in float64 is what keeps them exact)")
    obs = given.astype(np.float64)
    count = np.maximum(real.sum(axis=1, keepdims=True), 1)
    centre = (obs[:, -1] * real[..., None]).sum(axis=1) / count  # (B, 2)
    return (obs - centre[:, None, None]).astype(np.float32), real.astype(np.float32), centre


def onnx_forecast(session: Any, obs: np.ndarray, mask: np.ndarray, adj: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run an exported ONNX model on world positions ``obs`` (B, 8, N, 2, any float dtype) with
    ``mask`` (B, N), re-centred in float64 as :data:`RECENTRE` says: ``mu`` comes back in float64
    world positions, ``sigma`` and ``rho`` as the model gives them."""
    if np.shape(obs)[2] == 0:  # no agents: the runtimes fail on a zero-sized reshape
        steps = int(session.get_modelmeta().custom_metadata_map["ssagcn.pred_len"])
        B = np.shape(obs)[0]
        return (np.zeros((B, steps, 0, 2)), np.zeros((B, steps, 0, 2), np.float32), np.zeros((B, steps, 0), np.float32))
    centred, real, centre = _recentred(obs, mask)
    feed = {"obs": centred, "mask": real}
    if adj is not None:
        feed["adj"] = np.asarray(adj, np.float32)
    mu, sigma, rho = session.run(["mu", "sigma", "rho"], feed)
    return mu.astype(np.float64) + centre[:, None, None], sigma, rho


def torchscript_forecast(module: Any, obs: Any, mask: Any, adj: Any = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`onnx_forecast` for an exported TorchScript file (``torch.jit.load``): world positions
    ``obs`` (B, 8, N, 2; an array or tensor of any float dtype) with ``mask`` (B, N), re-centred in
    float64; ``mu`` comes back in float64 world positions, ``sigma`` and ``rho`` as numpy arrays."""
    centred, real, centre = _recentred(obs, mask)
    args = [torch.from_numpy(centred), torch.from_numpy(real)]
    if adj is not None:
        args.append(torch.as_tensor(np.asarray(adj, np.float32)))
    with torch.inference_mode():
        mu, sigma, rho = module(*args)
    return mu.double().numpy() + centre[:, None, None], sigma.numpy(), rho.numpy()
