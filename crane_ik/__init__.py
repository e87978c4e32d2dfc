"""crane_ik: swing-foot planning and constrained inverse kinematics for the CRANE biped (paper §2.2.2, §3.2).

Modules: :mod:`~crane_ik.kinematics` (foot position and Jacobian over any Pinocchio model),
:mod:`~crane_ik.analytic` (closed-form 2-link IK, the oracle), :mod:`~crane_ik.methods` (``dls``,
``dls-phi``, ``dls-barrier``, ``dls-clip``, ``qp-daqp``, ``qp-proxsuite``, ``qp-osqp``, ``qp-<backend>``),
:mod:`~crane_ik.solve` (``ik_step``, ``solve_ik``, ``make_method``, ``IKSolver``),
:mod:`~crane_ik.swing_trajectory` (cubic swing-foot path), :mod:`~crane_ik.experiments` (§4.1, Fig. 3–6),
:mod:`~crane_ik.benchmark` (``crane ik-bench``).

Walking controller at 1 kHz (swing-foot target relative to the hip [m] → swing hip/knee references
[rad]); build once, call every tick. The default method is the exact box QP on DAQP, whose workspace
persists inside the method object and is hot-started from the previous active set::

    from crane_dynamics.limits import PAPER_SWING_LEG_LIMITS
    from crane_ik.kinematics import crane_swing_foot_from_hip
    from crane_ik.solve import IKSolver, make_method

    ik = IKSolver(
        crane_swing_foot_from_hip("right"),                       # joints (q3 hip, q4 knee)
        make_method("qp-daqp", limits=PAPER_SWING_LEG_LIMITS, damping=1e-4),
        q_start_rad=[-0.3, 0.4],
    )
    # each tick; warm-started from the previous tick's solution:
    result = ik.solve(target_xz_m)        # result.q_rad, result.converged, result.error_m, result.reachable

``result.q_rad`` always lies inside the limits (to 1e-9 rad); an unreachable target gives the closest
feasible foot position and ``result.reachable is False``. For the other leg use
``crane_swing_foot_from_hip("left")``; for a pitched torso pass ``torso_pitch_rad`` (targets in world axes)
or call ``kinematics.set_reference_configuration``.
"""


def __getattr__(name: str):
    # ``__version__`` on first use: reading the installed metadata is not worth paying on every import.
    if name == "__version__":
        from crane_dynamics.version import package_version

        return package_version()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
