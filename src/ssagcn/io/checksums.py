"""SHA-256 checks of shipped data files against a folder's ``SHA256SUMS``."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Iterable


class ChecksumError(RuntimeError):
    """A shipped data file does not match its recorded SHA-256."""


def sha256_file(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def read_checksums(root: Path) -> dict[str, str]:
    """``root/SHA256SUMS`` as {relative path: digest} (empty when there is none)."""
    sums = root / "SHA256SUMS"
    if not sums.is_file():
        return {}
    out = {}
    for line in sums.read_text().splitlines():
        if line.strip():
            digest, name = line.split(maxsplit=1)
            out[os.path.normpath(name.strip())] = digest
    return out


def verify_checksums(root: Path, files: Iterable[Path]) -> None:
    """Check each file listed in ``root/SHA256SUMS`` against its recorded digest."""
    sums = read_checksums(root)
    for f in files:
        expected = sums.get(os.path.normpath(str(f.relative_to(root))))
        if expected is not None and sha256_file(f) != expected:
            raise ChecksumError(f"{f}: SHA-256 does not match {root / 'SHA256SUMS'}; the file was modified")
