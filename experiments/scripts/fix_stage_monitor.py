"""Give the shipped sampler-stage files the ``train.monitor`` they were selected on, in place,
nothing else changed. Files written by the sampler stage before it recorded its monitor in the
config carry the base model's ``val/ade`` there, while the stage chose its epoch on its meta's
``monitor`` (``val/min_fde``; the zoo's ``val.monitor`` for a merged file, whose meta has none).
``ssagcn merge-goal`` compares the configs, so such a file could not be merged with a new run.
Run once over the zoo (commit 'zoo: sampler files record the monitor they were selected on'):

    python experiments/scripts/fix_stage_monitor.py
"""

from __future__ import annotations

import torch

from ssagcn.io.torchio import atomic_torch_save
from ssagcn.resources import display_path
from ssagcn.zoo import get_entry, list_models


def main() -> None:
    for name in list_models():
        entry = get_entry(name)
        obj = torch.load(entry.path, map_location="cpu", weights_only=True)
        sampler = obj["config"]["eval"]["sampler"]
        if sampler not in obj["config"] or not any(k.startswith(f"sampler_heads.{sampler}.") for k in obj["state_dict"]):
            continue  # no learned sampler: the base model's own monitor is right
        monitor = obj["meta"].get("monitor") or (entry.val or {}).get("monitor")
        if not monitor:
            raise SystemExit(f"{name}: no monitor in its meta or the zoo")
        if obj["config"]["train"]["monitor"] != monitor:
            print(f"{name}: train.monitor {obj['config']['train']['monitor']} -> {monitor} ({display_path(entry.path)})")
            obj["config"]["train"]["monitor"] = monitor
            atomic_torch_save(obj, entry.path)


if __name__ == "__main__":
    main()
