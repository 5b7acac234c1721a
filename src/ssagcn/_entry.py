"""The ``ssagcn`` command's entry point (and ``python -m ssagcn``): Ctrl-C while the package is
still loading (torch takes seconds) ends as any other interrupt does, one line and exit 130."""

from __future__ import annotations

import sys


def run() -> int:
    """Load the command line and run it (:func:`ssagcn.cli.main`)."""
    try:
        from ssagcn.cli import main
    except KeyboardInterrupt:
        print("ssagcn: interrupted while loading; nothing was done", file=sys.stderr)
        return 130  # the code of ssagcn.cli.INTERRUPTED, which cannot be imported yet
    return main()
