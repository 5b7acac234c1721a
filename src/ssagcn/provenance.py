"""What made an output file: the package version and the command line, recorded in model files,
results and predictions."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import Sequence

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
    from ssagcn import __version__

    return __version__
