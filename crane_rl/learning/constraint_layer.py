"""The constraint layer of CDDPG (paper eq. 16–17), in torch and in numpy.

Given a state ``s`` (the swing leg's (hip, knee) joint-angle deviation [rad]) and a proposed increment
``Δq`` [rad], the layer returns the increment that is actually executed:

* eq. 16, increment limit:  ``Δq ← max(-Δq_max, min(Δq_max, Δq))``;
* eq. 17, state limit:      ``s' = max(q_min, min(q_max, s + Δq))`` — expressed as an increment,
  ``Δq ← s' - s``, so the layer can sit at the output of the actor.

For a state inside ``[q_min, q_max]`` the result satisfies ``|Δq| <= Δq_max`` and
``q_min <= s + Δq <= q_max`` (up to one float rounding of ``s + (s' - s)``; the environment clips once
more, so the executed state is exactly inside). Exploration noise must be added **before** this layer
— otherwise an executed action can leave the bounds again.

The gradient of a clip is zero where it is active; that is the paper's layer taken literally. The
deterministic actor is pushed towards the target (the box's interior), so the clip is rarely active on
its own output.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn


def constrain_increment(
    state: torch.Tensor,
    increment: torch.Tensor,
    dq_max: torch.Tensor,
    low: torch.Tensor,
    high: torch.Tensor,
) -> torch.Tensor:
    """Apply eq. 16 then eq. 17 and return the executable increment [rad].

    Args:
        state: current deviation ``s`` [rad], shape (..., n).
        increment: proposed increment ``Δq`` [rad], shape (..., n).
        dq_max: largest increment per step [rad], shape (n,), > 0.
        low: lower state bound ``q_min`` [rad], shape (n,).
        high: upper state bound ``q_max`` [rad], shape (n,).

    Returns:
        The constrained increment [rad], same shape as ``increment``.
    """
    limited = torch.maximum(-dq_max, torch.minimum(dq_max, increment))  # eq. 16
    next_state = torch.maximum(low, torch.minimum(high, state + limited))  # eq. 17
    return next_state - state


def constrain_increment_np(
    state: np.ndarray,
    increment: np.ndarray,
    dq_max: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
) -> np.ndarray:
    """Numpy twin of :func:`constrain_increment` (same arguments and units [rad])."""
    limited = np.minimum(dq_max, np.maximum(-dq_max, increment))
    return np.minimum(high, np.maximum(low, state + limited)) - state


class ConstraintLayer(nn.Module):
    """Eq. 16–17 as a module: ``forward(state, increment) -> constrained increment`` [rad].

    Args:
        dq_max_rad: largest increment per step [rad], shape (n,).
        low_rad: lower state bound [rad], shape (n,).
        high_rad: upper state bound [rad], shape (n,).
    """

    def __init__(self, dq_max_rad, low_rad, high_rad) -> None:
        super().__init__()
        dq = torch.as_tensor(dq_max_rad, dtype=torch.float32)
        low = torch.as_tensor(low_rad, dtype=torch.float32)
        high = torch.as_tensor(high_rad, dtype=torch.float32)
        if not (dq.shape == low.shape == high.shape and dq.ndim == 1):
            raise ValueError(
                f"dq_max, low and high must be 1-D of one shape, got {dq.shape}, {low.shape}, {high.shape}"
            )
        if torch.any(dq <= 0) or torch.any(low > high):
            raise ValueError(f"need dq_max > 0 and low <= high, got dq_max={dq}, low={low}, high={high}")
        self.register_buffer("dq_max", dq)
        self.register_buffer("low", low)
        self.register_buffer("high", high)

    def forward(self, state: torch.Tensor, increment: torch.Tensor) -> torch.Tensor:
        return constrain_increment(state, increment, self.dq_max, self.low, self.high)
