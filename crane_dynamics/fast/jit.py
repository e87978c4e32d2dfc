"""The kernels (:mod:`crane_dynamics.kernels`) compiled by numba, once per source, cached on disk.

:func:`kernels` returns the kernel functions, compiled with ``numba.njit(cache=True)``, over the generated
dynamics of one model (:func:`~crane_dynamics.fast.codegen.generate_python_source`; the default model's
is the committed :mod:`crane_dynamics.fast.pinned_dynamics`, another model's is written into the cache
folder). The functions are copies of the kernel modules' own (:func:`compile_modules`), whose global names
(the other kernels, the dynamics) are bound to the compiled copies, so the kernel modules themselves stay
plain Python for the reference backend; :func:`kernels` with ``compiled=False`` gives the same copies
uncompiled (for tests). They compile with numba's ``error_model="numpy"`` (IEEE division, as in C: no
zero-division check, the same results) and inline the small functions their modules list in ``INLINE``.

numba's cache checks each function's own bytecode and source file, not the functions it calls in other
modules, so the compiled code is kept in a folder named by the hash of every source it depends on (the
kernel modules, the records, this module, the dynamics, numba's and Python's versions) under
``$CRANE_CACHE_DIR`` (default ``~/.cache/crane``): an edit anywhere compiles afresh. The first compile of a
source takes about :data:`COMPILE_ESTIMATE_S` seconds (27 s of CPU measured on the 2-core development
machine) and says so on stderr, once; a later process loads the cache in one to two seconds, most of it
numba's own start-up (its import alone is about 0.6 s there).
"""

from __future__ import annotations

import builtins
import hashlib
import importlib
import importlib.util
import inspect
import os
import sys
import tempfile
import time
import types
from collections.abc import Callable
from pathlib import Path

import numpy as np

from crane_dynamics.fast.build import FastBackendError, cache_dir
from crane_dynamics.fast.codegen import GENERATED_PY_FILE

#: The kernel modules, in the order their functions are bound (no two may define the same name).
KERNEL_MODULES = ("crane_dynamics.kernels.control", "crane_dynamics.kernels.single_support")
#: The committed dynamics of the default model.
DEFAULT_DYNAMICS = "crane_dynamics.fast.pinned_dynamics"
#: Further sources whose text the compiled code depends on.
OTHER_SOURCES = ("crane_dynamics.kernels.records",)
#: About what a cold compile of every entry point takes [s] (27-33 s measured on a loaded 2-core machine),
#: said on stderr.
COMPILE_ESTIMATE_S = 30

#: (source key, compiled) -> the kernel namespace; a failed build's error (not retried in the process).
_built: dict[tuple[str, bool], types.SimpleNamespace | FastBackendError] = {}


def _module_source(name: str) -> str:
    spec = importlib.util.find_spec(name)
    if spec is None or spec.origin is None:
        raise FastBackendError(f"the fast backend's module {name} is missing")
    return Path(spec.origin).read_text()


def _numba_version() -> str:
    try:
        import numba
    except ImportError:
        return "none"
    return numba.__version__


def source_key(dynamics_source: str, modules: tuple[str, ...] = KERNEL_MODULES) -> str:
    """The hash that names the cache folder of the kernel ``modules`` compiled over these dynamics."""
    sources = [_module_source(name) for name in (*modules, *OTHER_SOURCES)]
    return _hash([*modules, *sources, dynamics_source])


def _hash(sources: list[str]) -> str:
    parts = [_numba_version(), sys.version, Path(__file__).read_text(), *sources]
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()[:20]


def kernel_folder(dynamics_source: str, modules: tuple[str, ...] = KERNEL_MODULES) -> Path:
    """Where the kernel ``modules`` compiled over these dynamics are cached."""
    return cache_dir() / f"numba_{source_key(dynamics_source, modules)}"


def kernels_for(
    model,
    compiled: bool = True,
    modules: tuple[str, ...] = KERNEL_MODULES,
    warm_up: Callable[[types.SimpleNamespace], None] | None = None,
) -> types.SimpleNamespace:
    """:func:`kernels` over the generated dynamics of ``model`` (a Pinocchio model of a planar chain)."""
    from crane_dynamics.fast.codegen import generate_python_source

    return kernels(generate_python_source(model), compiled, modules, warm_up)


def kernels(
    dynamics_source: str | None = None,
    compiled: bool = True,
    modules: tuple[str, ...] = KERNEL_MODULES,
    warm_up: Callable[[types.SimpleNamespace], None] | None = None,
) -> types.SimpleNamespace:
    """The kernel functions over these dynamics (default: the committed ones), by name, with the kernel
    modules' constants (``SCRATCH_ROWS``, ``NFRAMES``, ``FRAME_NAMES``, ...).

    Args:
        dynamics_source: a generated dynamics module
            (:func:`~crane_dynamics.fast.codegen.generate_python_source`).
        compiled: numba-compiled (default; with ``NUMBA_DISABLE_JIT=1`` numba hands the Python back), or the
            same copies uncompiled.
        modules: the kernel modules (default: the simulator's, :data:`KERNEL_MODULES`; a layer above passes
            its own with the simulator's it calls, e.g. the foothold walker's,
            :func:`crane_rl.walking.kernels.kernels`).
        warm_up: calls every entry point the caller uses once, with the argument types it passes (default:
            the simulator's entry points).

    Raises:
        FastBackendError: numba is not installed, or a kernel does not compile (its message included).
    """
    if dynamics_source is None:
        dynamics_source = GENERATED_PY_FILE.read_text()
    key = source_key(dynamics_source, modules)
    known = _built.get((key, compiled))
    if isinstance(known, FastBackendError):
        raise known
    if known is not None:
        return known
    folder = cache_dir() / f"numba_{key}"
    try:
        loaded = [importlib.import_module(name) for name in modules]
        try:
            loaded.append(_dynamics_module(dynamics_source, folder))
        except OSError as exc:
            raise _unusable(folder, exc) from exc
        namespace = compile_modules(loaded, folder, compiled, warm_up or _call_entry_points)
    except FastBackendError as exc:
        _built[(key, compiled)] = exc
        raise
    _built[(key, compiled)] = namespace
    return namespace


def _dynamics_module(dynamics_source: str, folder: Path) -> types.ModuleType:
    """The committed dynamics module when the source is its text, else the source written into the
    cache folder and imported from there (numba caches only functions backed by a file)."""
    if dynamics_source == GENERATED_PY_FILE.read_text():
        return importlib.import_module(DEFAULT_DYNAMICS)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "pinned_dynamics.py"
    if not path.exists() or path.read_text() != dynamics_source:
        with tempfile.NamedTemporaryFile("w", dir=folder, suffix=".tmp", delete=False) as tmp:
            tmp.write(dynamics_source)
        os.replace(tmp.name, path)
    name = f"crane_fast_dynamics_{folder.name}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def compile_modules(
    modules: list[types.ModuleType],
    folder: Path | None = None,
    compiled: bool = True,
    warm_up: Callable[[types.SimpleNamespace], None] | None = None,
) -> types.SimpleNamespace:
    """Copies of the functions defined in ``modules`` that call one another by their names, compiled
    with ``njit(cache=True)`` into ``folder`` (default: named by the hash of the modules' sources under
    the cache directory) or left uncompiled.

    A module's functions are those it defines (``__module__``); a function it imports from another of
    the modules is bound to that module's copy, and so is a name a later module defines again (the
    dynamics, last, win). Names in a module's ``INLINE`` tuple are inlined into their callers.
    ``warm_up(namespace)`` calls the entry points once; when ``folder`` has not been compiled into
    before, one line on stderr says the compile is under way.

    Raises:
        FastBackendError: numba is not installed, two modules define one name, or a compile fails.
    """
    if folder is None:
        folder = cache_dir() / f"numba_{_hash([inspect.getsource(m) for m in modules])}"
    # One globals dict for every copy: constants and modules by name (a later module's win), then each
    # function under its name, compiled or not.
    scope: dict = {"__builtins__": builtins, "__name__": "crane_dynamics.kernels"}
    functions: dict[str, types.FunctionType] = {}
    inlined = {name for module in modules for name in getattr(module, "INLINE", ())}
    for module in modules:
        for name, value in vars(module).items():
            if name.startswith("__"):
                continue
            if inspect.isfunction(value):
                if value.__module__ != module.__name__:
                    continue  # imported: bound by name to the copy of its defining module
                if name in functions:
                    raise FastBackendError(f"two kernels are named {name}: {module.__name__} and another")
                functions[name] = value
            else:
                scope[name] = value
    if not compiled:
        for name, fn in functions.items():
            scope[name] = _copy(fn, scope)
        return _namespace(scope, functions, folder, compiled=False)
    try:
        import numba
        from numba.core import config as numba_config
    except ImportError as exc:
        raise FastBackendError(
            f"the fast backend needs numba ({exc}); install it (pip install numba), "
            "or use backend='reference' (crane walk --backend reference)"
        ) from exc
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _unusable(folder, exc) from exc
    saved = numba_config.CACHE_DIR
    numba_config.CACHE_DIR = str(folder)  # read when each dispatcher's cache is set up, just below
    try:
        for name, fn in functions.items():
            inline = "always" if name in inlined else "never"
            # IEEE division as in C (inf / NaN, no zero check): the same results, less code per tick.
            scope[name] = numba.njit(cache=True, error_model="numpy", inline=inline)(_copy(fn, scope))
    finally:
        numba_config.CACHE_DIR = saved
    namespace = _namespace(scope, functions, folder, compiled=True)
    if warm_up is not None:
        _warm_up(namespace, folder, warm_up, jit=not numba_config.DISABLE_JIT)
    return namespace


_named: dict[tuple[tuple[str, ...], bool], types.SimpleNamespace] = {}


def compile_named_modules(module_names: tuple[str, ...], compiled: bool = True) -> types.SimpleNamespace:
    """:func:`compile_modules` of the modules named ``module_names`` (imported here), built once per
    process for each ``(module_names, compiled)``: the kernels of a layer above the dynamics
    (:mod:`crane_ik.kernels`, :mod:`crane_rl.walking.kernels`).

    Raises:
        FastBackendError: numba is not installed, two modules define one name, or a compile fails.
    """
    key = (tuple(module_names), bool(compiled))
    known = _named.get(key)
    if known is None:
        modules = [importlib.import_module(name) for name in module_names]
        known = _named[key] = compile_modules(modules, compiled=compiled)
    return known


def _unusable(folder: Path, exc: OSError) -> FastBackendError:
    return FastBackendError(
        f"the fast backend's cache folder {folder} is unusable ({exc.strerror or exc}); "
        "set CRANE_CACHE_DIR to a writable folder"
    )


def _copy(fn: types.FunctionType, scope: dict) -> types.FunctionType:
    clone = types.FunctionType(fn.__code__, scope, fn.__name__, fn.__defaults__, fn.__closure__)
    clone.__qualname__ = fn.__qualname__
    clone.__doc__ = fn.__doc__
    clone.__module__ = fn.__module__
    return clone


def _namespace(scope: dict, functions: dict, folder: Path, compiled: bool) -> types.SimpleNamespace:
    values = {
        name: value
        for name, value in scope.items()
        if name in functions or (name.isupper() and isinstance(value, int | float | str | tuple))
    }
    namespace = types.SimpleNamespace(**values)
    namespace.folder = folder
    namespace.compiled = compiled
    return namespace


#: Marks a folder whose entry points have been compiled (the next process loads them silently).
_MARKER = "compiled.txt"


def _warm_up(k: types.SimpleNamespace, folder: Path, calls, jit: bool) -> None:
    """Compile (or load) the entry points, saying so on stderr when it compiles."""
    marker = folder / _MARKER
    fresh = jit and not marker.exists()
    if fresh:
        print(
            f"compiling the fast backend (numba), once: ~{COMPILE_ESTIMATE_S} s", file=sys.stderr, flush=True
        )
    start = time.perf_counter()
    try:
        calls(k)
    except FastBackendError:
        raise
    except Exception as exc:  # a numba typing or lowering error: a bug of the kernels, reported whole
        text = str(exc).strip().splitlines()
        raise FastBackendError(
            f"compiling the fast backend (numba) failed: {type(exc).__name__}: " + " / ".join(text[-6:])
        ) from exc
    if fresh:
        seconds = time.perf_counter() - start
        try:
            with tempfile.NamedTemporaryFile("w", dir=folder, suffix=".tmp", delete=False) as tmp:
                tmp.write(f"compiled in {seconds:.1f} s\n")
            os.replace(tmp.name, marker)
        except OSError:
            pass  # a read-only cache: compiled again next time, said again


def _call_entry_points(k: types.SimpleNamespace) -> None:
    """Call every entry point the Python layer calls once, with arguments of the types it passes."""
    from crane_dynamics.kernels.records import JOINT_CTRL, SIM_PARAMS, TIMED_GAIT, WALKER, new_records

    p, g, c, st = (new_records(dt) for dt in (SIM_PARAMS, TIMED_GAIT, JOINT_CTRL, WALKER))
    breaks, heights = np.zeros(0), np.zeros(1)
    nv, nf = st["qp"].shape[1], 2 * k.NFRAMES
    rec = [np.zeros(1), np.zeros((1, nv)), np.zeros((1, nv)), np.zeros((1, 4)), np.zeros((1, 2))]
    k.timed_ticks(p, breaks, heights, g, c, st, 0, *rec)
    k.timed_ticks_batch(p, breaks, heights, g, c, st, 0, *(x[None] for x in rec))
    w = np.zeros((k.SCRATCH_ROWS, nv))
    z = np.zeros(nv)
    p["control_dt_s"], p["substep_s"] = 1e-3, 1e-3
    k.locate_touchdown(p, breaks, heights, z, z, z, z, 0.0, 0.0, np.zeros(nv), np.zeros(nv), w, np.zeros(nf))


__all__ = [
    "compile_named_modules",
    "COMPILE_ESTIMATE_S",
    "KERNEL_MODULES",
    "compile_modules",
    "kernel_folder",
    "kernels",
    "kernels_for",
    "source_key",
]
