"""Resource guards: the memory a forecast will need, estimated before its tensors exist, checked
against a limit, and refused up front with one line naming the estimate, the limit and how to
raise it (``--max-memory`` / ``SSAGCN_MAX_MEMORY``) or need less (``--samples``)."""

from __future__ import annotations

import contextlib
import os
import re
from typing import Iterator

#: environment variable with the memory limit: bytes, or a number with K, M, G or T (powers of 1024)
MEMORY_ENV = "SSAGCN_MAX_MEMORY"
#: the default limit: this share of the machine's physical memory
DEFAULT_SHARE = 0.75
_UNITS = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}


class ResourceError(ValueError):
    """A computation would need more memory than the limit allows; nothing was started."""


def parse_size(text: str, where: str = MEMORY_ENV) -> int:
    """``"8G"``, ``"512M"``, ``"1.5T"`` or a byte count, as bytes; ValueError naming ``where``."""
    m = re.fullmatch(r"\s*([0-9]+(?:\.[0-9]*)?)\s*([KMGT]?)(?:i?B)?\s*", str(text), re.IGNORECASE)
    if not m or float(m.group(1)) <= 0:
        raise ResourceError(f"{where}={text!r}: give a memory size such as 8G, 512M or a number of bytes")
    return int(float(m.group(1)) * _UNITS[m.group(2).upper()])


@contextlib.contextmanager
def memory_limit_of(text: str | None, where: str = "--max-memory") -> Iterator[None]:
    """Within the block the limit is ``text`` (checked first, ValueError naming ``where``); None
    leaves it as it is."""
    if text is None:
        yield
        return
    parse_size(text, where)
    before = os.environ.get(MEMORY_ENV)
    os.environ[MEMORY_ENV] = text
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(MEMORY_ENV, None)
        else:
            os.environ[MEMORY_ENV] = before


def physical_memory() -> int:
    """Bytes of physical memory of this machine (0 where the OS does not say)."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return 0


def memory_limit() -> int:
    """The limit in bytes: ``$SSAGCN_MAX_MEMORY`` if set, else :data:`DEFAULT_SHARE` of the
    physical memory (no limit where that is unknown)."""
    text = os.environ.get(MEMORY_ENV, "").strip()
    if text:
        return parse_size(text)
    total = physical_memory()
    return int(total * DEFAULT_SHARE) if total else 1 << 62


def format_size(n: float) -> str:
    """``n`` bytes for a message: ``512 B``, ``1.5 GiB``."""
    if n < 1024:
        return f"{int(n)} B"
    for unit in ("KiB", "MiB", "GiB"):
        n /= 1024
        if n < 1024:
            return f"{n:.3g} {unit}"
    return f"{n / 1024:.3g} TiB"


#: bytes per agent and observed step of a sparse graph (graph.neighbours radius / knn): its candidate
#: pairs, kept edges and their weights at crowd densities (measured: 10,000 agents peak below 0.5 GB)
SPARSE_BYTES_PER_AGENT_STEP = 4096


def forecast_bytes(obs_len: int, pred_len: int, agents: int, samples: int, scenes: int = 1,
                   dense: bool = True) -> int:
    """Estimated peak memory of forecasting ``scenes`` scenes of ``agents`` pedestrians each with
    ``samples`` draws: on the ``dense`` graph the per-step adjacency and its intermediates grow with
    agents² (about 32 bytes per pair and observed step, measured on CPU), on a sparse one linearly
    (:data:`SPARSE_BYTES_PER_AGENT_STEP`); the samples grow with agents x samples (about 24 bytes per
    coordinate: noise, float32 draws, float64 output)."""
    graph = obs_len * agents * (agents * 32 if dense else SPARSE_BYTES_PER_AGENT_STEP)
    draws = samples * agents * pred_len * 2 * 24
    return scenes * (graph + draws + agents * (obs_len + pred_len) * 2 * 64)


def check_memory(need: int, what: str, smaller: str) -> None:
    """Refuse (:class:`ResourceError`) when ``need`` bytes exceed :func:`memory_limit`; ``what`` says
    what would need them, ``smaller`` how to need less."""
    limit = memory_limit()
    if need > limit:
        raise ResourceError(f"{what} needs about {format_size(need)} of memory, more than the limit of "
                            f"{format_size(limit)}: {smaller}, or raise the limit with --max-memory SIZE "
                            f"(or {MEMORY_ENV}=SIZE)")
