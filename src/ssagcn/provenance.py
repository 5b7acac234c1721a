"""What made an output file: the package version and the command line, recorded in model files,
results and predictions."""

from __future__ import annotations

import shlex
import sys
from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _installed_version
from pathlib import Path
from typing import Sequence

try:
    VERSION = _installed_version("ssagcn")
except PackageNotFoundError:  # imported from a source tree that was never installed
    VERSION = "0+unknown"

_command: str | None = None


def set_command(argv: Sequence[str]) -> None:
    """Record ``ssagcn <argv>`` as the command of this process (the CLI calls it)."""
    global _command
    _command = "ssagcn " + " ".join(shlex.quote(a) for a in argv)


def command() -> str:
    """The ``ssagcn ...`` command being run, or this process's own command line (Python API use)."""
    if _command is not None:
        return _command
    return " ".join(shlex.quote(a) for a in [Path(sys.argv[0]).name, *sys.argv[1:]])


def version() -> str:
    """The installed package's version (``ssagcn.__version__``)."""
    return VERSION
