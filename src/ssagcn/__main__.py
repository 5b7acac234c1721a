"""``python -m ssagcn``: the same as the ``ssagcn`` command."""

import sys

from ssagcn._entry import run

sys.exit(run())
