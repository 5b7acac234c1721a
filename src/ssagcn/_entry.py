"""The ``ssagcn`` command's entry point (and ``python -m ssagcn``): Ctrl-C while the package is
still loading (torch takes seconds) ends as any other interrupt does, one line and exit 130; a lone
``--version`` is answered without loading torch."""

from __future__ import annotations

import sys


def run() -> int:
    """Load the command line and run it (:func:`ssagcn.cli.main`); ``ssagcn --version`` alone prints
    what the parser's ``--version`` prints, in a tenth of a second instead of seconds."""
    if sys.argv[1:] == ["--version"]:
        from ssagcn.provenance import VERSION

        print(f"ssagcn {VERSION}")
        return 0
    try:
        from ssagcn.cli import main
    except KeyboardInterrupt:
        print("ssagcn: interrupted while loading; nothing was done", file=sys.stderr)
        return 130  # the code of ssagcn.cli.INTERRUPTED, which cannot be imported yet
    return main()
