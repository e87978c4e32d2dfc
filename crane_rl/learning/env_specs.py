"""TorchRL specs the project's environments share."""

from __future__ import annotations

import torch
from torchrl.data import Categorical, Composite


def done_spec(batch_size: torch.Size) -> Composite:
    """``done`` / ``terminated`` / ``truncated``, one bool each per environment of ``batch_size``."""
    flag = Categorical(2, shape=(*batch_size, 1), dtype=torch.bool)
    return Composite(done=flag, terminated=flag.clone(), truncated=flag.clone(), shape=batch_size)


__all__ = ["done_spec"]
