"""The foothold walker's per-tick maths as kernels, one source for the reference and the compiled walker.

* :mod:`~crane_rl.walking.kernels.reference`: the references on each side of the swing leg's IK (which
  :meth:`FootholdGait.reference <crane_rl.walking.walker.FootholdGait.reference>` runs as plain Python);
* :mod:`~crane_rl.walking.kernels.corrections`: HFCDDPG's and HFCDDPG-CL's corrections;
* :mod:`~crane_rl.walking.kernels.foothold`: the control period and the compiled tick loop of the
  simulator's fast backend.

:func:`foothold_kernels` compiles them with the simulator's, the IK's and the networks' kernels they call
(:data:`FOOTHOLD_MODULES`) over one model's generated dynamics.
"""

from __future__ import annotations

import types

import numpy as np

#: The walker's reference kernels with the IK kernels they call, in binding order.
KERNEL_MODULES = (
    "crane_ik.kernels.swing",
    "crane_ik.kernels.two_link",
    "crane_ik.kernels.leg_ik",
    "crane_rl.walking.kernels.reference",
)
#: Every kernel module the compiled foothold walker runs, in binding order (the dynamics come last).
FOOTHOLD_MODULES = (
    "crane_dynamics.kernels.control",
    "crane_dynamics.kernels.single_support",
    "crane_dynamics.kernels.qp",
    "crane_dynamics.kernels.contact_filter",
    *KERNEL_MODULES,
    "crane_rl.learning.kernels.mlp",
    "crane_rl.walking.kernels.corrections",
    "crane_rl.walking.kernels.foothold",
)


def kernels(compiled: bool = True) -> types.SimpleNamespace:
    """The walker's reference kernels (and the IK kernels they call) by name, compiled by numba
    (:func:`crane_dynamics.fast.jit.compile_modules`) or as uncompiled copies.

    Raises:
        FastBackendError: numba is not installed.
    """
    from crane_dynamics.fast.jit import compile_named_modules

    return compile_named_modules(KERNEL_MODULES, compiled)


def foothold_kernels(model, compiled: bool = True) -> types.SimpleNamespace:
    """Every kernel of the compiled foothold walker (:data:`FOOTHOLD_MODULES`) over the generated dynamics of
    ``model`` (a Pinocchio model of CRANE's pinned chain), compiled and cached on disk (or uncompiled
    copies).

    Raises:
        FastBackendError: numba is not installed, or a kernel does not compile.
    """
    from crane_dynamics.fast.jit import kernels_for

    return kernels_for(model, compiled, FOOTHOLD_MODULES, _call_entry_points)


def _call_entry_points(k: types.SimpleNamespace) -> None:
    """Call the entry points the compiled walker calls once, with the argument types it passes."""
    from crane_dynamics.kernels.records import JOINT_CTRL, SIM_PARAMS, TIMED_GAIT, WALKER, new_records
    from crane_ik.kernels.leg_ik import LEG_IK
    from crane_rl.learning.kernels.mlp import MAX_INPUTS, MAX_LAYERS
    from crane_rl.walking.kernels.foothold import FOOTHOLD_SETTINGS, FOOTHOLD_STATE
    from crane_rl.walking.kernels.reference import REFERENCE_STATE

    p, g, st = (new_records(dt) for dt in (SIM_PARAMS, TIMED_GAIT, WALKER))
    ctrls, ref, settings = (
        new_records(JOINT_CTRL, 3),
        new_records(REFERENCE_STATE),
        new_records(FOOTHOLD_SETTINGS),
    )
    fstate, leg_ik = new_records(FOOTHOLD_STATE, 2), new_records(LEG_IK, 2)
    fwords = fstate.view(np.float64).reshape(2, -1)
    nets = (np.zeros(1), np.zeros((5, MAX_LAYERS, 4), np.int64), np.ones((5, MAX_INPUTS)), np.zeros((5, 2)))
    breaks, heights = np.zeros(0), np.zeros(1)
    nv, nf = st["qp"].shape[1], 2 * k.NFRAMES
    rec = [np.zeros(1), np.zeros((1, nv)), np.zeros((1, nv)), np.zeros((1, 4)), np.zeros((1, 2))]
    rec += [np.zeros((1, 4)), np.zeros(1)]
    k.foothold_ticks(p, breaks, heights, g, ctrls, ref, settings, fstate, fwords, leg_ik, *nets, st, 0, *rec)
    w = np.zeros((k.SCRATCH_ROWS, nv))
    z = np.zeros(nv)
    p["control_dt_s"], p["substep_s"] = 1e-3, 1e-3
    k.locate_touchdown(p, breaks, heights, z, z, z, z, 0.0, 0.0, np.zeros(nv), np.zeros(nv), w, np.zeros(nf))


__all__ = ["FOOTHOLD_MODULES", "KERNEL_MODULES", "foothold_kernels", "kernels"]
