"""The IK layer's per-tick maths written once for both backends (the restricted style of
:mod:`crane_dynamics.kernels`): the swing point (:mod:`crane_ik.kernels.swing`), the closed-form
two-link leg (:mod:`crane_ik.kernels.two_link`) and the swing leg's box-QP IK iteration
(:mod:`crane_ik.kernels.leg_ik`, which :mod:`crane_ik.compiled` runs compiled).

The Python functions (:func:`crane_ik.swing_trajectory.swing_point`,
:class:`crane_ik.analytic.TwoLinkLeg`) call these modules' functions as plain Python, so the reference
backend runs this source; :func:`kernels` gives the same functions compiled by numba
(:func:`crane_dynamics.fast.jit.compile_modules`, ``njit(cache=True)``, a cache folder named by the hash
of their sources), or uncompiled copies, for the compiled walker loop and the tests.
"""

from __future__ import annotations

import types

#: The IK kernel modules, in binding order (no two may define the same name).
KERNEL_MODULES = ("crane_ik.kernels.swing", "crane_ik.kernels.two_link", "crane_ik.kernels.leg_ik")


def kernels(compiled: bool = True) -> types.SimpleNamespace:
    """The IK kernel functions by name, compiled by numba (default) or as uncompiled copies.

    Raises:
        FastBackendError: numba is not installed.
    """
    from crane_dynamics.fast.jit import compile_named_modules

    return compile_named_modules(KERNEL_MODULES, compiled)


__all__ = ["KERNEL_MODULES", "kernels"]
