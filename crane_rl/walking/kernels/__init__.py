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


def kernels(compiled: bool = True) -> types.SimpleNamespace:
    """The walker's kernel functions (and the IK kernels they call) by name, compiled by numba
    (:func:`crane_dynamics.fast.jit.compile_modules`) or as uncompiled copies.

    Raises:
        FastBackendError: numba is not installed.
    """
    from crane_dynamics.fast.jit import compile_named_modules

    return compile_named_modules(KERNEL_MODULES, compiled)


__all__ = ["KERNEL_MODULES", "kernels"]
