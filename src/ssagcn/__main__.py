"""``python -m ssagcn``: the same as the ``ssagcn`` command."""

import sys

from ssagcn.cli import main

sys.exit(main())
