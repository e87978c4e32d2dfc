"""The foothold walker's per-tick maths as kernels, one source for the reference and the compiled walker."""

from __future__ import annotations

import types

#: The walker's kernel modules with the IK kernels they call, in binding order.
KERNEL_MODULES = (
    "crane_ik.kernels.swing",
    "crane_ik.kernels.two_link",
    "crane_ik.kernels.leg_ik",
    "crane_rl.walking.kernels.reference",
)

_built: dict[bool, types.SimpleNamespace] = {}


def kernels(compiled: bool = True) -> types.SimpleNamespace:
    """The walker's kernel functions (and the IK kernels they call) by name, compiled by numba
    (:func:`crane_dynamics.fast.jit.compile_modules`) or as uncompiled copies.

    Raises:
        FastBackendError: numba is not installed.
    """
    known = _built.get(compiled)
    if known is not None:
        return known
    import importlib

    from crane_dynamics.fast.jit import compile_modules

    modules = [importlib.import_module(name) for name in KERNEL_MODULES]
    namespace = compile_modules(modules, compiled=compiled)
    _built[compiled] = namespace
    return namespace


__all__ = ["KERNEL_MODULES", "kernels"]
