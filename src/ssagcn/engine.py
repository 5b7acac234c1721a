"""Lightning's device settings (``--accelerator``, ``--devices``, ``--strategy``, ``--num-nodes``),
checked at the boundary: before a run writes anything, a setting Lightning cannot honour here is
one :class:`ValueError` naming it (Lightning itself raises its own exception types, or a
``TypeError``, deep in a traceback). Needs the ``train`` extra."""

from __future__ import annotations

from typing import Any

import torch


def available_accelerators() -> str:
    """What this machine offers Lightning, for the messages: "cpu", with "cuda (N GPUs)" where seen."""
    n = torch.cuda.device_count() if torch.cuda.is_available() else 0
    return "cpu" + (f", cuda ({n} GPU{'s' if n > 1 else ''})" if n else "")


def check_devices(accelerator: str | None = "cpu", devices: int | str = 1, strategy: str = "auto", num_nodes: int = 1,
                  **trainer_args: Any) -> None:
    """Raise :class:`ValueError` (one line, naming the settings and their flags) if Lightning refuses
    them on this machine, e.g. ``accelerator="gpu"`` without a GPU, ``devices=0``, a strategy whose
    package is missing; ``accelerator=None``: a command that computes on CPU and has no
    ``--accelerator``. Builds a throwaway ``Trainer`` (no logger, no checkpoints: it writes nothing,
    starts no process)."""
    import lightning as L

    try:
        L.Trainer(accelerator=accelerator or "cpu", devices=devices, strategy=strategy, num_nodes=num_nodes,
                  logger=False, enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False,
                  **trainer_args)
    except Exception as err:  # Lightning's MisconfigurationException, TypeError and ValueError alike
        reason = " ".join(str(err).split()) or type(err).__name__
        named = f"accelerator={accelerator!r}, " if accelerator else ""
        flags = ("--accelerator, " if accelerator else "") + "--devices, --strategy, --num-nodes"
        raise ValueError(f"Lightning cannot run {named}devices={devices!r}, strategy={strategy!r}, "
                         f"num_nodes={num_nodes} ({flags}): {reason} This machine offers: "
                         f"{available_accelerators()}.") from None
