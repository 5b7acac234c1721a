"""Rewrite model files of format ``ssagcn-model-v1`` as ``ssagcn-model-v2`` in place, weights
unchanged: the learned samplers' settings move from ``model.purposive_*`` / ``model.goal_*`` (and
``data.augment_mirror`` / ``data.augment_reverse``) to the config sections ``purposive`` / ``goal``,
and their weights from ``purposive.*`` / ``goal.*`` to ``sampler_heads.purposive.*`` /
``sampler_heads.goal.*``. Run once over the shipped models (commit 'samplers: heads with their
sampler'):

    python experiments/scripts/migrate_models_v2.py src/ssagcn/assets/checkpoints
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import torch

from ssagcn.io.torchio import atomic_torch_save

SECTION_KEYS = {"purposive": ("samples", "hidden"),
                "goal": ("grid", "box", "hidden", "temperature", "refine", "members", "map_size", "classes",
                         "label_sigma", "context", "path")}


def migrate(obj: dict[str, Any]) -> dict[str, Any]:
    config = {sec: dict(values) for sec, values in obj["config"].items()}
    for section, keys in SECTION_KEYS.items():  # a key the file lacks keeps its default
        config[section] = {key: config["model"].pop(f"{section}_{key}") for key in keys
                           if f"{section}_{key}" in config["model"]}
    for key in ("augment_mirror", "augment_reverse"):
        if key in config["data"]:
            config["goal"][key] = config["data"].pop(key)
    state = {}
    for name, value in obj["state_dict"].items():
        head = name.split(".", 1)[0]
        state[f"sampler_heads.{name}" if head in SECTION_KEYS else name] = value
    return {**obj, "format": "ssagcn-model-v2", "config": config, "state_dict": state}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path)
    args = ap.parse_args()
    for path in sorted(args.folder.rglob("*.pt")):
        obj = torch.load(path, map_location="cpu", weights_only=True)
        if obj.get("format") != "ssagcn-model-v1":
            continue
        atomic_torch_save(migrate(obj), path)
        print(f"{path}: v1 -> v2")


if __name__ == "__main__":
    main()
