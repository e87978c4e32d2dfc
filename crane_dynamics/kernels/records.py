"""The numpy structured records the compiled kernels read (settings) and write (per-walker state).

The thin Python layer (:mod:`crane_dynamics.fast.timed`) packs them from the Python objects (the timed
gait's again before every compiled chunk, so a setting changed between two chunks is honoured); the kernels
read their fields by name. The compiled entry points take
each record in a one-element array (numba types an array argument in well under a microsecond, a record
scalar in about five). The layouts are aligned as C structures would be (``align=True``), so a record is
typed the same in every process.
"""

from __future__ import annotations

import numpy as np

#: Joints of the planar chain (pinned coordinates) and actuated joints.
NV, NJ = 5, 4

#: The simulator's settings a quiet control period needs (:func:`crane_dynamics.fast.timed.sim_record`).
SIM_PARAMS = np.dtype(
    [
        ("control_dt_s", "f8"),
        ("substep_s", "f8"),
        ("substeps", "i8"),
        ("integrator", "i8"),  # 0 RK4, 1 semi-implicit Euler
        ("max_time_s", "f8"),
        ("arm_height_m", "f8"),
        ("min_hip_height_m", "f8"),
        ("max_pitch_rad", "f8"),
        ("miss_depth_m", "f8"),
        ("scuff_depth_m", "f8"),
        ("friction_mu", "f8"),
        ("min_normal_force_n", "f8"),
        ("enforce_torque_limits", "i8"),
        ("stop_on_physics", "i8"),
        ("torque_limit_nm", "f8", NJ),
        ("speed_limit_radps", "f8", NJ),
        ("lowest_support_m", "f8"),
        # Within these margins of a bound the compiled loop hands the period to the reference code.
        ("force_margin_n", "f8"),
        ("length_margin_m", "f8"),
        ("angle_margin_rad", "f8"),
        ("speed_margin_radps", "f8"),
        # Coordinate maps per stance: joints = relabel_inv @ qp, tau_p = torque_map @ tau,
        # tau = joint_from_pinned @ g (crane_dynamics.coordinates).
        ("relabel_inv", "f8", (2, NV, NV)),
        ("torque_map", "f8", (2, NV, NJ)),
        ("joint_from_pinned", "f8", (2, NJ, NV)),
        # Indices into the generated frames() output (FRAME_NAMES).
        ("swing_foot_frame", "i8"),
        ("stance_knee_frame", "i8"),
        ("hip_frame", "i8"),
        ("swing_knee_frame", "i8"),
    ],
    align=True,
)

#: The timed gait's settings (:class:`crane_dynamics.gait.GaitConfig`'s fields and the leg lengths).
TIMED_GAIT = np.dtype(
    [
        ("step_time_s", "f8"),
        ("torso_lean_rad", "f8"),
        ("stance_knee_rad", "f8"),
        ("step_angle_rad", "f8"),
        ("swing_knee_peak_rad", "f8"),
        ("swing_knee_end_rad", "f8"),
        ("target_speed_mps", "f8"),
        ("speed_gain_rad_per_mps", "f8"),
        ("gravity_compensation", "i8"),
        ("shank_m", "f8"),
        ("thigh_m", "f8"),
    ],
    align=True,
)

#: Joint controller kinds of :data:`JOINT_CTRL`.
PD_KIND, HF_KIND = 0, 1

#: A joint-level controller: PD (``kind`` 0: kp, kd, limit_nm) or HF's bilinear law (``kind`` 1: the grid
#: scales and outside slopes per joint, the cell coefficients ``coef[joint][4 i + k]``, limit_nm).
JOINT_CTRL = np.dtype(
    [
        ("kind", "i8"),
        ("kp", "f8", NJ),
        ("kd", "f8", NJ),
        ("limit_nm", "f8", NJ),
        ("scale_e", "f8", NJ),
        ("scale_de", "f8", NJ),
        ("slope_e", "f8", NJ),
        ("slope_de", "f8", NJ),
        ("coef", "f8", (NJ, 16, 4)),
    ],
    align=True,
)

#: One walker's state between compiled calls (``stop``: why the last call stopped).
WALKER = np.dtype(
    [
        ("qp", "f8", NV),
        ("vp", "f8", NV),
        ("t_s", "f8"),
        ("step_start_s", "f8"),
        ("stance_foot_xz", "f8", 2),
        ("swing_thigh_start_rad", "f8"),
        ("swing_knee_start_rad", "f8"),
        ("stance", "i8"),
        ("armed", "i8"),
        ("stop", "i8"),
    ],
    align=True,
)


def new_records(dtype: np.dtype, n: int = 1) -> np.ndarray:
    """``n`` zeroed, writeable records of ``dtype`` (``out[0]`` is a view: writes to its fields stick)."""
    return np.zeros(n, dtype)


__all__ = [
    "HF_KIND",
    "JOINT_CTRL",
    "NJ",
    "NV",
    "PD_KIND",
    "SIM_PARAMS",
    "TIMED_GAIT",
    "WALKER",
    "new_records",
]
