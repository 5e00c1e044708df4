"""Torch plumbing shared by the trained models (inpainter, detector): device choice, the
optimiser and its schedule, and checkpoints written atomically."""

from __future__ import annotations

import io
from pathlib import Path

import torch

from .io import atomic_write_bytes


def device(name: str = "auto") -> torch.device:
    """``"auto"``: CUDA when present, else the CPU; otherwise the named device."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def optimiser(params, lr: float, steps: int):
    """AdamW (weight decay 1e-4) with a one-cycle schedule over ``steps``; the warm-up is 10 %
    of the steps but at least 3 (fewer would divide by zero in OneCycleLR) and at most 30 %."""
    opt = torch.optim.AdamW(params, lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, lr, total_steps=steps,
                                                pct_start=min(0.3, max(0.1, 3 / steps)))
    return opt, sched


def save_checkpoint(path: str | Path, obj: dict) -> None:
    """``torch.save`` of ``obj`` to ``path``, written atomically."""
    buf = io.BytesIO()
    torch.save(obj, buf)
    atomic_write_bytes(Path(path), buf.getvalue())


def load_checkpoint(path: str | Path, missing: type[Exception], what: str) -> dict:
    """The dict saved by :func:`save_checkpoint`, on the CPU; ``missing(f"no {what} at ...")``
    when the file does not exist."""
    path = Path(path)
    if not path.exists():
        raise missing(f"no {what} at {path}")
    return torch.load(path, map_location="cpu", weights_only=False)
