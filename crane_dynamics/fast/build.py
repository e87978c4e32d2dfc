"""Where the fast backend keeps its compiled code, and its error.

numba writes the compiled kernels (:mod:`crane_dynamics.fast.jit`) under :func:`cache_dir`
(``$CRANE_CACHE_DIR``, default ``~/.cache/crane``), in folders named by the hash of their sources.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

from crane_dynamics.exceptions import CraneError

_warned = False


class FastBackendError(CraneError, RuntimeError):
    """The fast backend cannot run (numba is missing, a kernel does not compile)."""


def cache_dir() -> Path:
    """Where compiled code is kept: ``$CRANE_CACHE_DIR`` or ``~/.cache/crane``."""
    root = os.environ.get("CRANE_CACHE_DIR")
    return Path(root) if root else Path.home() / ".cache" / "crane"


def warn_unavailable(error: FastBackendError) -> None:
    """Say once per process that the fast backend is unavailable and the reference loop runs instead."""
    global _warned
    if not _warned:
        _warned = True
        warnings.warn(
            f"{error}; running the reference backend instead (same results, slower)",
            RuntimeWarning,
            stacklevel=3,
        )


__all__ = ["FastBackendError", "cache_dir", "warn_unavailable"]
