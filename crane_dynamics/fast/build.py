"""Compile the fast backend's C once per source and load it with ctypes.

The library is built from ``tick.c`` (which includes ``foothold.c``) and the dynamics generated for the
model in use (:func:`~crane_dynamics.fast.codegen.generate_source`) by the C compiler ``$CC`` (default
``cc``) with ``-O2 -ffp-contract=off`` (no fused multiply-adds, so results do not depend on the CPU), in
about a second, or at most ``$CRANE_CC_TIMEOUT_S`` seconds (default 120). It is cached under
``$CRANE_CACHE_DIR`` (default ``~/.cache/crane``) in a file named by the hash of its sources and flags,
written under a temporary name and renamed, so concurrent processes never load a half-written library.

Beside each library lies its metadata (``crane_fast_<key>.json``: the sha256 of the library's bytes, the
source key, compiler, flags and ABI), written the same way. A cached library is loaded only if its bytes
have that hash; one that does not (truncated, foreign, garbage, no metadata) or that will not load (a
missing symbol, another ABI, structures out of step) is rebuilt once, with a one-line warning, and only a
rebuilt library that fails too is a :class:`FastBackendError`.
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import os
import shutil
import signal
import subprocess
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path

from crane_dynamics.exceptions import CraneError

#: The hand-written sources (tick.c includes the others and the generated pinned_dynamics.c).
HAND_WRITTEN = ("tick.c", "foothold.c")
SOURCE_DIR = Path(__file__).parent
CFLAGS = ("-O2", "-ffp-contract=off", "-fno-fast-math", "-shared", "-fPIC", "-std=c11", "-D_DEFAULT_SOURCE")
#: ABI of tick.c's structures; the Python side checks the library reports the same.
ABI_VERSION = 2
#: Seconds a compile may take (``$CRANE_CC_TIMEOUT_S`` overrides it).
CC_TIMEOUT_S = 120.0

#: Per source key: the loaded library, or the error of this process's failed build (not retried).
_loaded: dict[str, ctypes.CDLL | FastBackendError] = {}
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


def load_library(dynamics_source: str, validate: Callable[[ctypes.CDLL], None] | None = None) -> ctypes.CDLL:
    """The compiled library for these generated dynamics (built on first use, then cached).

    Args:
        dynamics_source: the generated ``pinned_dynamics.c``.
        validate: a further check of a loaded library (raises :class:`FastBackendError`), e.g. that its
            structures are those of the ctypes mirrors; a cached library that fails it is rebuilt.

    Raises:
        FastBackendError: no compiler, the compile failed or timed out (its message is included), or the
            library failed its checks even when freshly built.
    """
    sources = {name: (SOURCE_DIR / name).read_text() for name in HAND_WRITTEN}
    cc = _compiler()
    key = hashlib.sha256("\0".join([*sources.values(), dynamics_source, cc, *CFLAGS]).encode()).hexdigest()[
        :20
    ]
    if key in _loaded:
        known = _loaded[key]
        if isinstance(known, FastBackendError):  # this process tried and failed: not again
            raise known
        return known
    target = cache_dir() / f"crane_fast_{key}.so"
    meta = _meta_path(target)
    if target.exists():
        try:
            lib = _load_verified(target, key, validate)
        except FastBackendError as exc:
            warnings.warn(f"{exc}; rebuilding it", RuntimeWarning, stacklevel=3)
            _remove(target, meta)
        else:
            _loaded[key] = lib
            return lib
    try:
        try:
            _compile(cc, sources, dynamics_source, target, key)
        except OSError as exc:
            raise FastBackendError(f"the fast backend could not be built in {target.parent}: {exc}") from exc
        lib = _load_verified(target, key, validate)
    except FastBackendError as exc:
        _loaded[key] = exc
        raise
    _loaded[key] = lib
    return lib


def _meta_path(target: Path) -> Path:
    return target.with_suffix(".json")


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _remove(*paths: Path) -> None:
    for path in paths:
        try:
            path.unlink()
        except FileNotFoundError:
            pass


def _load_verified(target: Path, key: str, validate) -> ctypes.CDLL:
    """Load ``target`` if its bytes have the hash its metadata records and it passes the checks.

    Raises:
        FastBackendError: no or unreadable metadata, another hash, a load failure, a missing symbol,
            another ABI, or ``validate`` failed.
    """
    meta = _meta_path(target)
    try:
        recorded = json.loads(meta.read_text())
        expected = recorded["sha256"]
    except (OSError, ValueError, KeyError, TypeError):
        raise FastBackendError(f"the cached library {target} has no readable metadata {meta.name}") from None
    try:
        actual = _sha256(target)
    except OSError as exc:
        raise FastBackendError(f"the cached library {target} cannot be read: {exc}") from exc
    if actual != expected or recorded.get("key") != key:
        raise FastBackendError(f"the cached library {target} is not the one its metadata records")
    try:
        lib = ctypes.CDLL(str(target))
    except OSError as exc:
        raise FastBackendError(f"the cached library {target} does not load: {exc}") from exc
    try:
        try:
            version = lib.crane_abi_version()
        except AttributeError as exc:
            raise FastBackendError(f"the library {target} lacks crane_abi_version: {exc}") from exc
        if version != ABI_VERSION:
            raise FastBackendError(f"the library {target} reports ABI {version}, expected {ABI_VERSION}")
        if validate is not None:
            try:
                validate(lib)
            except AttributeError as exc:  # a symbol the checks call is missing
                raise FastBackendError(f"the library {target} lacks a symbol: {exc}") from exc
    except FastBackendError:
        _unload(lib)
        raise
    return lib


def _unload(lib: ctypes.CDLL) -> None:
    """Close a rejected library, so that loading the rebuilt one under the same path does not get the old
    handle back."""
    try:
        import _ctypes

        _ctypes.dlclose(lib._handle)
    except (ImportError, AttributeError, OSError):
        pass


def _cc_timeout_s() -> float:
    raw = os.environ.get("CRANE_CC_TIMEOUT_S")
    if raw is None:
        return CC_TIMEOUT_S
    try:
        value = float(raw)
    except ValueError:
        value = float("nan")
    if not value > 0:
        raise FastBackendError(f"CRANE_CC_TIMEOUT_S must be a positive number of seconds, not {raw!r}")
    return value


def _run_compiler(cc: str, args: list[str], cwd: str) -> subprocess.CompletedProcess:
    """Run the compiler with a time limit; on timeout its whole process group is killed."""
    timeout = _cc_timeout_s()
    proc = subprocess.Popen(
        [cc, *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own group: a wrapper script's children are killed with it
    )
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except OSError:
            proc.kill()
        proc.communicate()
        raise FastBackendError(
            f"the C compiler {cc!r} did not finish within {timeout:g} s (CRANE_CC_TIMEOUT_S); "
            "the fast backend was not built"
        ) from None
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def _compile(cc: str, sources: dict[str, str], dynamics_source: str, target: Path, key: str) -> None:
    """Build into a temporary folder beside ``target``, then rename the metadata and the library
    (atomic for concurrent builders; the metadata first, so a reader never trusts a library it does not
    describe)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        (Path(tmp) / "pinned_dynamics.c").write_text(dynamics_source)
        for name, text in sources.items():
            (Path(tmp) / name).write_text(text)
        out = Path(tmp) / "lib.so"
        # Relative names in the build folder: the library's bytes do not depend on the folder's name.
        proc = _run_compiler(cc, [*CFLAGS, "-o", out.name, "tick.c", "-lm"], cwd=tmp)
        if proc.returncode != 0:
            raise FastBackendError(
                f"compiling the fast backend failed ({cc}, exit {proc.returncode}):\n{proc.stderr[-2000:]}"
            )
        meta = Path(tmp) / "lib.json"
        record = {"sha256": _sha256(out), "key": key, "cc": cc, "cflags": list(CFLAGS), "abi": ABI_VERSION}
        meta.write_text(json.dumps(record, indent=1) + "\n")
        os.replace(meta, _meta_path(target))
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
