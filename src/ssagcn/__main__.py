"""``python -m ssagcn``: the same as the ``ssagcn`` command."""

import sys

from .cli import main

sys.exit(main())
