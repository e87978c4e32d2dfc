"""Compile the fast backend's C once per source and load it with ctypes.

The library is built from ``tick.c`` (which includes ``foothold.c``) and the dynamics generated for the
model in use (:func:`~crane_dynamics.fast.codegen.generate_source`) by the C compiler ``$CC`` (default
``cc``) with ``-O2 -ffp-contract=off`` (no fused multiply-adds, so results do not depend on the CPU), in
about a second. It is cached under ``$CRANE_CACHE_DIR`` (default ``~/.cache/crane``) in a file named by
the hash of its sources and flags, written under a temporary name and renamed, so concurrent processes
never load a half-written library.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

from crane_dynamics.exceptions import CraneError

#: The hand-written sources (tick.c includes the others and the generated pinned_dynamics.c).
HAND_WRITTEN = ("tick.c", "foothold.c")
SOURCE_DIR = Path(__file__).parent
CFLAGS = ("-O2", "-ffp-contract=off", "-fno-fast-math", "-shared", "-fPIC", "-std=c11", "-D_DEFAULT_SOURCE")
#: ABI of tick.c's structures; the Python side checks the library reports the same.
ABI_VERSION = 1

_loaded: dict[str, ctypes.CDLL] = {}
_warned = False


class FastBackendError(CraneError, RuntimeError):
    """The fast backend cannot be built or loaded (no C compiler, a compile error)."""


def cache_dir() -> Path:
    """Where compiled libraries are kept: ``$CRANE_CACHE_DIR`` or ``~/.cache/crane``."""
    root = os.environ.get("CRANE_CACHE_DIR")
    return Path(root) if root else Path.home() / ".cache" / "crane"


def _compiler() -> str:
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise FastBackendError(
            f"the fast backend needs a C compiler and {cc!r} was not found; install gcc (or set CC), "
            "or use backend='reference' (crane walk --backend reference)"
        )
    return cc


def load_library(dynamics_source: str) -> ctypes.CDLL:
    """The compiled library for these generated dynamics (built on first use, then cached).

    Raises:
        FastBackendError: no compiler, or the compile failed (its message is included).
    """
    sources = {name: (SOURCE_DIR / name).read_text() for name in HAND_WRITTEN}
    cc = _compiler()
    key = hashlib.sha256("\0".join([*sources.values(), dynamics_source, cc, *CFLAGS]).encode()).hexdigest()[
        :20
    ]
    if key in _loaded:
        return _loaded[key]
    target = cache_dir() / f"crane_fast_{key}.so"
    try:
        if not target.exists():
            _compile(cc, sources, dynamics_source, target)
        lib = ctypes.CDLL(str(target))
    except OSError as exc:
        raise FastBackendError(f"the fast backend could not be built in {target.parent}: {exc}") from exc
    if lib.crane_abi_version() != ABI_VERSION:
        raise FastBackendError(f"{target} reports ABI {lib.crane_abi_version()}, expected {ABI_VERSION}")
    _loaded[key] = lib
    return lib


def _compile(cc: str, sources: dict[str, str], dynamics_source: str, target: Path) -> None:
    """Build into a temporary folder beside ``target``, then rename (atomic for concurrent builders)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        (Path(tmp) / "pinned_dynamics.c").write_text(dynamics_source)
        for name, text in sources.items():
            (Path(tmp) / name).write_text(text)
        out = Path(tmp) / "lib.so"
        proc = subprocess.run(
            [cc, *CFLAGS, "-o", str(out), str(Path(tmp) / "tick.c"), "-lm"], capture_output=True, text=True
        )
        if proc.returncode != 0:
            raise FastBackendError(
                f"compiling the fast backend failed ({cc}, exit {proc.returncode}):\n{proc.stderr[-2000:]}"
            )
        os.replace(out, target)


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


__all__ = ["FastBackendError", "cache_dir", "load_library", "warn_unavailable"]
