"""Kernels of the joint-level controllers and the timed gait (restricted style:
:mod:`crane_dynamics.kernels`).

* :func:`pd_torque`, :func:`hf_torque` (and :func:`joint_torque`, which picks one from a
  :data:`~crane_dynamics.kernels.records.JOINT_CTRL` record): the laws of
  :class:`~crane_dynamics.controllers.pd.PDController` and
  :class:`~crane_dynamics.controllers.hf.HFController`;
* :func:`minimum_jerk`, :func:`timed_reference`, :func:`timed_step_start`: the references of
  :class:`~crane_dynamics.gait.TimedGait`;
* :func:`add_gravity_compensation`: the actuated rows of the pinned gravity vector, in joint torques;
* :func:`hip_velocity_x`, :func:`matvec`: small pieces the loop and the Python classes share.

Joint order: ``q1..q4`` = (hip, knee) of the left leg, then of the right leg; ``joints`` / ``rates`` are
``(pitch, q1..q4)`` and their rates (:meth:`crane_dynamics.simulator.HybridState.joint_positions`).
"""

from __future__ import annotations

import math

#: Small functions the compiled set inlines into their callers (numba's ``inline="always"``): called
#: every tick, they cost more as calls than as code.
INLINE = (
    "matvec",
    "add_gravity_compensation",
    "hip_velocity_x",
    "clip",
    "clip_torques",
    "pd_torque",
    "hf_torque",
    "joint_torque",
    "minimum_jerk",
)


def matvec(m, x, y):
    """``y = m @ x`` in row order, ``m`` indexed ``m[r][c]``."""
    for r in range(len(m)):
        row = m[r]
        s = 0.0
        for c in range(len(row)):
            s += row[c] * x[c]
        y[r] = s


def add_gravity_compensation(grav, joint_from_pinned, tau):
    """``tau += joint_from_pinned @ grav`` with the pivot's row of ``grav`` (index 0) taken as zero: the
    point foot is unactuated, so gravity about it is not compensated (every row has one non-zero entry
    besides the pivot's, so the sum is exact in any order)."""
    for r in range(len(joint_from_pinned)):
        row = joint_from_pinned[r]
        s = 0.0
        for c in range(1, len(row)):
            s += row[c] * grav[c]
        tau[r] = tau[r] + s


def hip_velocity_x(shank_m, thigh_m, qp, vp):
    """Forward hip velocity [m/s] relative to the stance foot, from pinned coordinates."""
    a = qp[0]
    da = vp[0]
    return shank_m * math.cos(a) * da + thigh_m * math.cos(a + qp[1]) * (da + vp[1])


def clip(t, limit):
    """``t`` clipped to ``[-limit, limit]`` (NaN stays NaN, as ``np.clip``)."""
    if t > limit:
        return limit
    if t < -limit:
        return -limit
    return t


def clip_torques(tau, limits):
    """Each joint torque (4) clipped to ``[-limit, limit]``, in place."""
    for j in range(4):
        lim = limits[j]
        tau[j] = -lim if tau[j] < -lim else (lim if tau[j] > lim else tau[j])


def pd_torque(kp, kd, limit_nm, q, v, q_ref, v_ref, tau):
    """``tau = clip(kp (q_ref - q) + kd (v_ref - v), -limit, limit)`` per joint (4)."""
    for j in range(4):
        tau[j] = clip(kp[j] * (q_ref[j] - q[j]) + kd[j] * (v_ref[j] - v[j]), limit_nm[j])


def hf_torque(scale_e, scale_de, slope_e, slope_de, limit_nm, coef, q, v, q_ref, v_ref, tau):
    """The HF law's exact bilinear evaluation per joint (4) (:mod:`crane_dynamics.controllers.hf`).

    ``scale_*``: grid units per rad (rad/s) of the error (rate) universe; ``slope_*``: the linear
    continuation outside it [N m per grid unit]; ``coef[j][4 i + k]``: ``(c0, c1, c2, c3)`` of cell
    ``(i, k)`` of joint ``j`` on the 5 x 5 grid. Returns 0, or ``1 + j`` for the first joint whose state or
    reference is not finite (``tau`` is then incomplete).
    """
    for j in range(4):
        u = (q_ref[j] - q[j]) * scale_e[j] + 2.0  # grid coordinate of e, in [0, 4] inside the universe
        w = (v_ref[j] - v[j]) * scale_de[j] + 2.0  # grid coordinate of de
        if u - u != 0.0 or w - w != 0.0:  # NaN or inf (x - x is 0 only for finite x)
            return 1 + j
        uc = 0.0 if u < 0.0 else (4.0 if u > 4.0 else u)
        wc = 0.0 if w < 0.0 else (4.0 if w > 4.0 else w)
        i = int(uc)
        k = int(wc)
        if i > 3:
            i = 3
        if k > 3:
            k = 3
        fu = uc - i
        fw = wc - k
        cell = coef[j][4 * i + k]
        t = (
            cell[0]
            + cell[1] * fu
            + fw * (cell[2] + cell[3] * fu)
            + slope_e[j] * (u - uc)
            + slope_de[j] * (w - wc)
        )
        tau[j] = clip(t, limit_nm[j])
    return 0


def joint_torque(ctrl, q, v, q_ref, v_ref, tau):
    """The joint controller of a ``JOINT_CTRL`` record (PD: kind 0, HF: kind 1); its status (0: done)."""
    if ctrl["kind"] == 0:
        pd_torque(ctrl["kp"], ctrl["kd"], ctrl["limit_nm"], q, v, q_ref, v_ref, tau)
        return 0
    return hf_torque(
        ctrl["scale_e"],
        ctrl["scale_de"],
        ctrl["slope_e"],
        ctrl["slope_de"],
        ctrl["limit_nm"],
        ctrl["coef"],
        q,
        v,
        q_ref,
        v_ref,
        tau,
    )


def minimum_jerk(s):
    """Minimum-jerk blend ``b(s) = 10 s^3 - 15 s^4 + 6 s^5`` on [0, 1] and its derivative db/ds."""
    if s >= 1.0:
        return 1.0, 0.0
    if s <= 0.0:
        return 0.0, 0.0
    s2 = s * s
    d = 1.0 - s
    return s2 * s * (10.0 - 15.0 * s + 6.0 * s2), 30.0 * s2 * (d * d)


def timed_step_start(stance, joints):
    """The swing thigh's absolute angle and the swing knee [rad] at the start of a step: where the
    timed gait's swing references start from."""
    hip_w = 2 - 2 * stance
    return joints[0] + joints[1 + hip_w], joints[2 + hip_w]


def timed_reference(g, stance, time_in_step_s, thigh0, knee0, joints, rates, hip_vx, q_ref, v_ref):
    """The timed gait's joint references ``q_ref``, ``v_ref`` (4) [rad, rad/s]
    (:class:`~crane_dynamics.gait.TimedGait`).

    Args:
        g: the gait's settings by name (a ``TIMED_GAIT`` record, or ``vars(GaitConfig)``).
        stance: 0 left, 1 right.
        time_in_step_s: time since the step started [s].
        thigh0, knee0: the swing thigh's absolute angle and the swing knee at the step's start
            (:func:`timed_step_start`) [rad].
        joints, rates: ``(pitch, q1..q4)`` [rad] and their rates [rad/s].
        hip_vx: forward hip velocity [m/s] (:func:`hip_velocity_x`).
    """
    pitch = joints[0]
    pitch_rate = rates[0]
    hip_s = 2 * stance
    knee_s = hip_s + 1
    hip_w = 2 - hip_s
    knee_w = hip_w + 1
    T = g["step_time_s"]
    s = time_in_step_s / T
    blend, dblend = minimum_jerk(s)
    end_angle = -(g["step_angle_rad"] + g["speed_gain_rad_per_mps"] * (hip_vx - g["target_speed_mps"]))
    thigh_ref = thigh0 + (end_angle - thigh0) * blend
    thigh_rate_ref = (end_angle - thigh0) * dblend / T
    bump = 0.0
    dbump = 0.0
    if s < 1.0:
        sn = math.sin(math.pi * s)
        bump = sn * sn
        dbump = math.pi * math.sin(2 * math.pi * s)
    k1 = g["swing_knee_end_rad"]
    peak = g["swing_knee_peak_rad"]
    knee_ref = knee0 + (k1 - knee0) * blend + peak * bump
    knee_rate_ref = ((k1 - knee0) * dblend + peak * dbump) / T
    # Stance hip: holding the torso at the lean means hip_ref = hip + (pitch - lean).
    q_ref[hip_s] = joints[1 + hip_s] + (pitch - g["torso_lean_rad"])
    v_ref[hip_s] = rates[1 + hip_s] + pitch_rate
    q_ref[knee_s] = g["stance_knee_rad"]
    v_ref[knee_s] = 0.0
    q_ref[hip_w] = thigh_ref - pitch
    v_ref[hip_w] = thigh_rate_ref - pitch_rate
    q_ref[knee_w] = knee_ref
    v_ref[knee_w] = knee_rate_ref
