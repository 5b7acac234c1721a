"""Progress of long loops (evaluation batches, reproduce tables): a tqdm bar on a terminal, a log
line every few seconds elsewhere, nothing unless the ``ssagcn`` logger shows INFO (the CLI's
default; ``-q`` hides it). Library users see nothing unless they configure logging."""

from __future__ import annotations

import logging
import sys
import time
from typing import Iterable, Iterator, TypeVar

T = TypeVar("T")
log = logging.getLogger("ssagcn")

#: seconds between two progress lines when stderr is not a terminal
LINE_EVERY = 10.0


def progress(items: Iterable[T], desc: str, total: int | None = None) -> Iterator[T]:
    """Yield ``items``, reporting how far the loop has come."""
    if not log.isEnabledFor(logging.INFO):
        yield from items
        return
    if total is None and hasattr(items, "__len__"):
        total = len(items)  # type: ignore[arg-type]
    if sys.stderr.isatty():
        try:
            from tqdm.auto import tqdm
        except ImportError:
            pass
        else:
            yield from tqdm(items, desc=desc, total=total, leave=False, file=sys.stderr)
            return
    start = last = time.monotonic()
    for i, item in enumerate(items, 1):
        yield item
        now = time.monotonic()
        if now - last >= LINE_EVERY:
            last = now
            log.info("%s: %d%s (%.0f s)", desc, i, f"/{total}" if total else "", now - start)
