"""Atomic file writes: a temporary file in the target's folder, flushed and fsynced, then renamed
over the target, so a crash or a kill never leaves a partial file or destroys the old one."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import IO, Iterator


#: how the temporary file of a write to ``NAME`` is named: ``.NAME.<random>.tmp``
TMP_SUFFIX = ".tmp"


@contextlib.contextmanager
def atomic_open(path: str | Path, mode: str = "w", **kwargs) -> Iterator[IO]:
    """``open(path, mode)`` for writing ("w" or "wb"), made atomic; the file is created 0644 (less
    the umask), not the 0600 of a bare temporary file."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open writes whole files: mode 'w' or 'wb', got {mode!r}")
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=TMP_SUFFIX)
    except OSError as err:  # named by the file asked for, not by its hidden temporary
        raise OSError(err.errno, f"cannot write it ({err.strerror})", str(path)) from None
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def remove_partial_writes(folder: str | Path) -> list[Path]:
    """Delete the temporary files that writes killed mid-way left in ``folder`` (``.NAME.*.tmp``
    beside the file ``NAME`` they would have replaced); returns what was deleted."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    stale = [p for p in folder.iterdir() if p.is_file() and p.name.startswith(".") and p.name.endswith(TMP_SUFFIX)
             and p.name.count(".") >= 3]
    for p in stale:
        p.unlink(missing_ok=True)
    return stale


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(text)
    return Path(path)


def check_writable(path: str | Path, flag: str = "--output") -> Path:
    """Check, before any work, that ``path`` can be written: not a folder, its parent a folder (or
    creatable) that we may write to. Raises ValueError naming the flag and the path."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{flag} {path}: is a folder; give a file name")
    _check_folder(path.parent, f"{flag} {path}")
    return path


def check_writable_folder(path: str | Path, flag: str = "--out-dir") -> Path:
    """Check, before any work, that the folder ``path`` exists or can be made, and can be written
    in. Raises ValueError naming the flag and the path."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{flag} {path}: is a file, not a folder")
    _check_folder(path, f"{flag} {path}")
    return path


def _check_folder(folder: Path, what: str) -> None:
    """ValueError naming ``what`` unless ``folder``, or the nearest of its parents that exists (the
    rest is made on writing), is a folder we can write in."""
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise ValueError(f"{what}: {folder} is a file, not a folder")
    _probe(folder, what)


def _probe(folder: Path, what: str) -> None:
    """ValueError naming ``what`` unless a file can be made in ``folder`` (tried: permission bits do
    not tell a read-only mount or a virtual file system). The current folder is named by its path."""
    where = Path.cwd() if str(folder) in ("", ".") else folder
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ValueError(f"{what}: cannot write in {where}")
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".ssagcn-probe.", suffix=TMP_SUFFIX)
    except OSError as err:
        raise ValueError(f"{what}: cannot write in {where} ({err.strerror})") from None
    os.close(fd)
    os.remove(tmp)
