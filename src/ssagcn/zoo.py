"""The model zoo: the trained models shipped inside the package (``ssagcn/assets/checkpoints``),
listed in ``zoo.yaml`` and loaded by name: ``load_model("eth_ucy")``, ``--pretrained sdd_goal``,
``ssagcn models``. Units, time step, sampler and the val score come from each file itself."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import yaml

from ssagcn.io.torchio import CheckpointError, read_checkpoint
from ssagcn.resources import CHECKPOINT_DIR, display_path

ZOO_FILE = CHECKPOINT_DIR / "zoo.yaml"


@dataclass(frozen=True)
class ZooEntry:
    """One shipped model: its file, what it was trained on and when to use it, and its headline test
    numbers (``{"k1" | "per_agent" | "joint": (ade, fde)}``, none for a model with no held-out test)."""

    name: str
    file: str
    sha256: str
    dataset: str
    trained_on: str
    use: str
    test: dict[str, tuple[float, float]] | None
    source: dict[str, str] | None
    #: the val score of a file whose meta holds none (``{"monitor", "score"}``; how it was measured:
    #: docs/experiments.md)
    val: dict[str, Any] | None = None

    @property
    def path(self) -> Path:
        return CHECKPOINT_DIR / self.file

    def verify(self) -> None:
        """Raise :class:`~ssagcn.io.torchio.CheckpointError` if the file is missing or differs from
        the hash the zoo records."""
        if not self.path.is_file():
            raise CheckpointError(f"pretrained model {self.name!r} is missing: no file {self.path}; reinstall ssagcn")
        digest = hashlib.sha256(self.path.read_bytes()).hexdigest()
        if digest != self.sha256:
            raise CheckpointError(f"{self.path}: SHA-256 {digest[:12]}... differs from the zoo's {self.sha256[:12]}...; "
                                  "the file was modified, reinstall ssagcn")


@lru_cache(maxsize=1)
def _entries() -> dict[str, ZooEntry]:
    raw = yaml.safe_load(ZOO_FILE.read_text())
    out = {}
    for name, e in raw.items():
        test = {k: (float(v[0]), float(v[1])) for k, v in e["test"].items()} if e.get("test") else None
        out[name] = ZooEntry(name=name, file=e["file"], sha256=e["sha256"], dataset=e["dataset"],
                             trained_on=e["trained_on"], use=e["use"], test=test, source=e.get("source"),
                             val=e.get("val"))
    return out


def list_models() -> list[str]:
    """Names of every shipped model, in the zoo's order (the new-scene model first)."""
    return list(_entries())


def get_entry(name: str) -> ZooEntry:
    entries = _entries()
    if name not in entries:
        raise ValueError(f"unknown pretrained model {name!r}; choose from {', '.join(entries)} (`ssagcn models` lists them)")
    return entries[name]


def resolve(name_or_path: str | Path) -> Path:
    """A zoo name's verified file, or ``name_or_path`` itself as a path."""
    text = str(name_or_path)
    if text in _entries():
        entry = get_entry(text)
        entry.verify()
        return entry.path
    return Path(name_or_path)


def zoo_name_of(sha256: str) -> str | None:
    """The zoo name of the shipped model file with this SHA-256 (a copy of it anywhere), else None."""
    return next((e.name for e in _entries().values() if e.sha256 == sha256), None)


def model_label(ref: str | Path) -> str:
    """How results name a model: its zoo name, else its path (:func:`ssagcn.resources.display_path`)."""
    return str(ref) if str(ref) in _entries() else display_path(ref)


def describe(name: str) -> dict[str, Any]:
    """One row of ``ssagcn models``: the zoo's fields plus what the file records (units, time step,
    sampler, the val score it was selected on)."""
    entry = get_entry(name)
    obj = read_checkpoint(entry.path)
    data, meta = obj["config"]["data"], obj.get("meta", {})
    fitted_on_val = meta.get("fit") == "train+val"
    monitor = meta.get("monitor")
    score = meta.get("best_score")
    if entry.val is not None:  # a merged or re-set file, whose own meta holds no single val score
        monitor, score = entry.val["monitor"], entry.val["score"]
    return {
        "name": name, "dataset": entry.dataset, "units": data.get("units", "m"), "time_step": data.get("time_step", 0.4),
        "sampler": obj["config"].get("eval", {}).get("sampler"), "trained_on": entry.trained_on, "use": entry.use,
        "val": None if fitted_on_val or score is None else {"monitor": monitor, "score": float(score)},
        "test": entry.test, "test_source": entry.source["file"] if entry.source else None,
        "file": f"ssagcn/assets/checkpoints/{entry.file}", "sha256": entry.sha256,
    }
