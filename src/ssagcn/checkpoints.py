"""Shipped model files: ``{"format", "config", "state_dict", "meta", "package_paths"}`` saved
atomically and loaded with ``torch.load(weights_only=True)`` (plain tensors and builtins only, no
pickled objects). Data folders inside the package (``data.root``, ``data.scene_root``) are stored
relative to it and listed in ``package_paths``, so a model file works from any clone or install."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import torch

from ssagcn.resources import ASSETS
from ssagcn.zoo import describe as describe_zoo_entry, resolve, zoo_name_of
from ssagcn.config import TEST_TIME_KEYS, Config, ConfigError, deep_merge, display_path, parse_override, validate
from ssagcn.provenance import version as _version
from ssagcn.io.checksums import sha256_file
from ssagcn.io.torchio import CheckpointError, atomic_torch_save, read_checkpoint
from ssagcn.models.ssagcn import SSAGCN, count_parameters, scene_parameters
from ssagcn.sampling import get_sampler, learned_samplers
from ssagcn.sampling.bridge import fit_goal_bridge
from ssagcn.data.datasets import dataset_of
from ssagcn.data.scenes import needs_scenes

#: v2: the learned samplers' heads in ``sampler_heads`` with their own config sections (v1 held
#: them as ``model.purposive`` / ``model.goal`` with ``model.purposive_*`` / ``model.goal_*`` settings)
FORMAT = "ssagcn-model-v2"


#: the data-config keys holding folders, stored relative to the package assets folder when inside it
DATA_PATH_KEYS = ("root", "scene_root")


def build_model(cfg: Config) -> SSAGCN:
    """The untrained network ``cfg`` describes: the SSAGCN of ``cfg.model`` / ``cfg.graph`` with the
    head of each learned sampler whose section ``cfg`` enables, in ``model.sampler_heads``."""
    model = SSAGCN(cfg.model, cfg.graph)
    for sampler in learned_samplers():
        if sampler.has_head(cfg):
            model.sampler_heads[sampler.section] = sampler.build_head(cfg)
    return model


def save_model(model: SSAGCN, cfg: Config, path: str | Path, meta: dict[str, Any] | None = None) -> None:
    state = {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}
    config, package_paths = cfg.to_dict(), []
    for key in DATA_PATH_KEYS:
        folder = Path(config["data"][key])
        if folder.is_absolute() and folder.is_relative_to(ASSETS):
            config["data"][key] = folder.relative_to(ASSETS).as_posix()
            package_paths.append(key)
    atomic_torch_save({"format": FORMAT, "config": config, "state_dict": state, "meta": meta or {},
                       "package_paths": package_paths}, path)


def _with_package_paths(config: dict[str, Any], keys: list[str]) -> dict[str, Any]:
    """``config`` with the data folders saved relative to the package (``keys``) made absolute under
    this package's assets folder."""
    data = dict(config.get("data", {}))
    for key in keys:
        if key not in DATA_PATH_KEYS or not isinstance(data.get(key), str):
            raise ConfigError(f"unexpected package path {key!r}")
        data[key] = str(ASSETS / data[key])
    return {**config, "data": data}


def _from_lightning(obj: dict[str, Any], path: Path) -> tuple[Config, dict[str, torch.Tensor], dict[str, Any]]:
    hp = obj.get("hyper_parameters", {})
    if "config" not in hp:
        raise CheckpointError(f"{path}: Lightning checkpoint without an ssagcn config in hyper_parameters")
    state = {k.removeprefix("model."): v for k, v in obj["state_dict"].items() if k.startswith("model.")}
    return Config.from_dict(hp["config"]), state, {"epoch": obj.get("epoch"), "global_step": obj.get("global_step")}


def load_model(path: str | Path) -> tuple[SSAGCN, Config, dict[str, Any]]:
    """Load a model by zoo name (``ssagcn models``), a model file or a Lightning training
    checkpoint; clear errors on mismatch."""
    path = resolve(path)
    return _model_of(read_checkpoint(path), path)


def _model_of(obj: dict[str, Any], path: Path) -> tuple[SSAGCN, Config, dict[str, Any]]:
    """The checked model, config and meta of ``obj``, the checkpoint read from ``path``."""
    try:
        if obj.get("format") == FORMAT:
            config = _with_package_paths(obj["config"], list(obj.get("package_paths", [])))
            cfg, state, meta = Config.from_dict(config), obj["state_dict"], obj.get("meta", {})
        elif "state_dict" in obj and "hyper_parameters" in obj:
            cfg, state, meta = _from_lightning(obj, path)
        elif str(obj.get("format", "")).startswith("ssagcn-model-"):
            raise CheckpointError(f"{path}: a model file of format {obj['format']!r}, which this ssagcn {_version()} "
                                  f"does not read (it reads {FORMAT!r}); retrain it, or load it with the version that "
                                  "wrote it")
        else:
            raise CheckpointError(f"{path}: not an ssagcn checkpoint (no '{FORMAT}' format tag)")
    except (ConfigError, TypeError, KeyError, AttributeError) as err:
        raise CheckpointError(f"{path}: checkpoint config is invalid: {err}") from None
    model = build_model(cfg)
    expected = model.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    shapes = [k for k in expected if k in state and tuple(state[k].shape) != tuple(expected[k].shape)]
    if missing or unexpected or shapes:
        raise CheckpointError(
            f"{path}: weights do not match the model its config describes "
            f"(missing {missing[:5]}, unexpected {unexpected[:5]}, wrong shape {shapes[:5]})"
        )
    bad = [k for k, v in state.items() if v.is_floating_point() and not torch.isfinite(v).all()]
    if bad:
        unfitted = " (an unfitted goal bridge: ssagcn set-sampler --set goal.bridge=conditional fits it)" \
            if any(k.endswith("goal.bridge") for k in bad) else ""
        raise CheckpointError(f"{path}: weights contain NaN/inf ({bad[:5]}){unfitted}")
    model.load_state_dict(state)
    return model.eval(), cfg, meta


#: the provenance a model file's meta may hold, in the order :func:`describe_model` gives it
PROVENANCE_KEYS = ("command", "base_checkpoint", "base_command", "merged_from", "sampler_settings", "goal_bridge", "note")


def describe_model(path: str | Path) -> dict[str, Any]:
    """What a model file holds (``ssagcn models FILE``), after loading and checking it as
    :func:`load_model` does: its file and, for a copy of a shipped model, its zoo entry (name, use,
    the val score it was chosen on, test numbers), the data it was trained on (units, time step,
    dataset, split), the network (frame, scene branch, parameters), the sampler and K=1 forecast it
    uses with the test-time settings ``set-sampler`` may change, how it was selected, and the
    commands that made it."""
    file = resolve(path)
    raw = read_checkpoint(file)
    model, cfg, meta = _model_of(raw, file)
    heads = {section: count_parameters(head) for section, head in model.sampler_heads.items()}
    network = count_parameters(model) - sum(heads.values())
    d, m = cfg.data, cfg.model
    digest = sha256_file(file)
    training = raw.get("format") != FORMAT
    name = zoo_name_of(digest)
    zoo = None if name is None else {k: describe_zoo_entry(name)[k] for k in ("name", "use", "val", "test", "test_source")}
    return {
        "file": display_path(file), "sha256": digest, "bytes": file.stat().st_size, "zoo": zoo,
        "kind": "training checkpoint (Lightning)" if training else "model file",
        "written_by": meta.get("ssagcn_version"),
        "data": {"dataset": d.dataset, "split": d.split, "root": display_path(d.root), "units": d.units,
                 "time_step": d.time_step, "obs_len": d.obs_len, "pred_len": d.pred_len},
        "network": {"frame": m.frame, "target": m.target, "scene": m.scene, "graph": cfg.graph.kernel,
                    "hidden": m.hidden, "tcn_layers": m.tcn_layers, "parameters": network,
                    "scene_parameters": scene_parameters(model)},
        "reads_scene": needs_scenes(cfg),
        # K only where a learned sampler's stage chose its epoch on best-of-K (else no command reads it)
        "sampler": {"name": cfg.eval.sampler, "samples": cfg.eval.samples if heads else None, "point": cfg.eval.point,
                    "heads": heads,
                    "settings": {key: getattr(getattr(cfg, key.split(".")[0]), key.split(".")[1])
                                 for key in TEST_TIME_KEYS if key.split(".")[0] in {"eval", *heads}}},
        "selection": {"fit": meta.get("fit"), "select": meta.get("select", cfg.train.select),
                      "monitor": meta.get("monitor", cfg.train.monitor), "best_score": meta.get("best_score"),
                      "best_epoch": meta.get("best_epoch"), "epochs": cfg.train.epochs, "seed": cfg.train.seed,
                      **(_lightning_selection(raw) if training else {})},
        "provenance": {key: meta[key] for key in PROVENANCE_KEYS if key in meta},
    }


def _lightning_selection(raw: dict[str, Any]) -> dict[str, Any]:
    """A Lightning checkpoint's epoch and step, and the monitored val score of the epoch it was
    saved at (its ModelCheckpoint's ``current_score``: for ``best.ckpt`` the score it was kept for)."""
    out = {"checkpoint_epoch": raw.get("epoch"), "global_step": raw.get("global_step")}
    for key, state in (raw.get("callbacks") or {}).items():
        score = state.get("current_score") if isinstance(state, dict) else None
        if str(key).startswith("ModelCheckpoint") and score is not None:
            out["checkpoint_score"] = float(score)
            break
    return out


def with_sampler_settings(path: str | Path, overrides: list[str], dataset: Any = None
                          ) -> tuple[SSAGCN, Config, dict[str, Any]]:
    """The model of ``path`` with test-time settings changed (``section.key=value`` of
    :data:`ssagcn.config.TEST_TIME_KEYS`), its network weights untouched; the meta records the source file and its
    command, the new and the previous values (the meta's val score was measured with the previous ones).
    Setting ``goal.bridge=conditional`` fits the bridge on the model's training windows
    (:func:`ssagcn.sampling.bridge.fit_goal_bridge`, recorded as the meta's ``goal_bridge``), read
    from ``dataset`` (a :class:`~ssagcn.data.datasets.Dataset`) where given: the model's own data
    moved elsewhere."""
    if not overrides:
        raise ConfigError("set-sampler needs at least one --set SECTION.KEY=VALUE")
    model, cfg, meta = load_model(path)
    raw, changed = cfg.to_dict(), {}
    for text in overrides:
        override = parse_override(text)
        (section, values), = override.items()
        (key, value), = values.items()
        name = f"{section}.{key}"
        if name not in TEST_TIME_KEYS:
            raise ConfigError(f"{name} is not a test-time setting; set-sampler changes only {', '.join(TEST_TIME_KEYS)} "
                              "(retrain for anything else)")
        if section != "eval" and section not in model.sampler_heads:
            raise ConfigError(f"{path}: {name} needs a model with a {section} sampler; this one has none")
        changed[name] = {"from": changed.get(name, {"from": raw[section][key]})["from"], "to": value}
        raw = deep_merge(raw, override)
    new = Config.from_dict(raw)
    validate(new)
    sampler = new.eval.sampler
    spec = get_sampler(sampler)
    if spec.section is not None and spec.section not in model.sampler_heads:
        raise ConfigError(f"{path}: eval.sampler={sampler} needs a model trained with that sampler; this one has none")
    record = {"from": display_path(path), "set": changed, "source_command": meta.get("command"),
              "earlier": meta.get("sampler_settings")}
    meta = {**meta, "sampler_settings": {k: v for k, v in record.items() if v is not None}}
    for section, head in model.sampler_heads.items():  # a head holds its section's settings
        get_sampler(section).configure(head, new)
    fitted = meta.pop("goal_bridge", None)
    refits = new.goal.bridge == "conditional" and (fitted is None or "goal.bridge" in changed)
    if dataset is not None and not refits:
        raise ConfigError("--dataset applies where set-sampler fits the goal bridge (--set goal.bridge=conditional); "
                          "drop it")
    if new.goal.bridge == "conditional":
        meta["goal_bridge"] = fitted if not refits else _fit_bridge(model, new, dataset)
    return model, new, meta


def _fit_bridge(model: SSAGCN, cfg: Config, dataset: Any = None) -> dict[str, Any]:
    """The goal bridge fitted on the training windows of ``cfg``'s data (the files the model was
    trained on), or of ``dataset`` where given; its fit record."""
    if dataset is not None:  # where the files lie now; how they are cut stays the model's
        dataset.check_model(cfg)
        home = dataset.split_config(cfg.data.split if dataset.has_splits else dataset.default_split).data
        cfg = dataclasses.replace(cfg, data=dataclasses.replace(cfg.data, dataset=home.dataset, root=home.root,
                                                                split=home.split, scene_root=home.scene_root))
    try:
        ws, scenes = (dataset or dataset_of(cfg.data)).fit_windows(cfg)
    except FileNotFoundError as err:
        raise ConfigError(f"goal.bridge=conditional is fitted on the model's training data, which cannot be read "
                          f"({err}); give --dataset NAME|PATH where it lies now") from None
    return {**fit_goal_bridge(model, ws, cfg.data.obs_len, scenes), "files": len(ws.files)}
