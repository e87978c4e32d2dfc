"""The foothold walker's joint references as kernels (restricted style: :mod:`crane_dynamics.kernels`):
the maths of :meth:`crane_rl.walking.walker.FootholdGait.reference` on each side of its swing-leg IK call,
which stays in Python until the IK back-ends are kernels too.

* :func:`swing_target`: the hip-travel phase and its rate, the vertical phase with the timed lift, the
  swing point (:func:`crane_ik.kernels.swing.swing_point_kernel`), the foot velocity, the reach clamp;
* :func:`joint_references`: the damped leg-Jacobian velocity feedforward, the stance leg's hip and knee
  (the step-down knee blend) and the swing leg's joints;
* :func:`low_pass_hip_velocity`: the hip velocity's first-order filter (``ik.feedforward_filter_s``);
* :func:`transition_offset`: the post-impact offset's cubic Hermite fade (``control.transition_time_s``).

Both read the walker's settings and the current swing by name from ``ws[0]`` (:data:`REFERENCE_STATE`: a
one-element numpy record array when compiled; a list of one mapping with those keys in plain Python).
"""

from __future__ import annotations

import math

import numpy as np

from crane_ik.kernels.swing import swing_point_kernel
from crane_ik.kernels.two_link import two_link_jacobian

#: The walker's reference state: the swing plan (``SwingPlan``), its shape (``SwingShape``; the switches
#: ``smooth`` and ``cubic`` are 1.0 or 0.0), the settings the reference reads and the step's lean and
#: step-down knee. Every field is an 8-byte float, so a record is written as one float array.
REFERENCE_STATE = np.dtype(
    [
        ("x0", "f8"), ("z0", "f8"), ("xt", "f8"), ("zt", "f8"), ("top", "f8"),
        ("hip_x0", "f8"), ("hip_travel", "f8"),
        ("xfrac", "f8"), ("apex_phase", "f8"), ("descent", "f8"), ("smooth", "f8"), ("cubic", "f8"),
        ("lift_phase", "f8"), ("lift_time", "f8"), ("reach", "f8"),
        ("thigh", "f8"), ("shank", "f8"), ("jacobian_damping", "f8"),
        ("lean", "f8"), ("knee_rad", "f8"), ("knee_extra", "f8"), ("knee_end", "f8"), ("knee_release", "f8"),
    ]
)  # fmt: skip


def swing_target(ws, hx, hz, vx, vz, t_in, out):
    """Into ``out[0..5]``: the phase ``s``, its rate ``ṡ`` [1/s], the foot target relative to the hip
    ``(rx, rz)`` [m] (clamped to the reach) and the foot's velocity relative to the hip ``(ex, ez)`` [m/s];
    returns 0.

    Args:
        ws: the reference state (:data:`REFERENCE_STATE`) in a one-element array (plain Python: a list of
            one mapping).
        hx, hz: swing hip position [m].
        vx, vz: its (filtered) velocity [m/s].
        t_in: time in the step [s].
        out: six floats (the first four also hold the swing point on the way).
    """
    w = ws[0]
    travel = w["hip_travel"]
    s = (hx - w["hip_x0"]) / travel
    s_dot = vx / travel
    lift_phase = w["lift_phase"]
    lift_time = w["lift_time"]
    timed = lift_phase * min(t_in / lift_time, 1.0)
    s_z = max(s, timed)
    swing_point_kernel(
        w["x0"], w["z0"], w["xt"], w["zt"], w["top"], w["xfrac"], w["apex_phase"], w["descent"],
        w["smooth"], w["cubic"], s, s_z, out,
    )  # fmt: skip
    x = out[0]
    z = out[1]
    dx = out[2]
    dz = out[3]
    foot_vx = dx * s_dot
    if s_z > s:
        foot_vz = dz * (lift_phase / lift_time if t_in < lift_time else 0.0)
    else:
        foot_vz = dz * s_dot
    rx = x - hx
    rz = z - hz
    reach = w["reach"]
    dist = math.hypot(rx, rz)
    if dist > reach:
        rx = rx * reach / dist
        rz = rz * reach / dist
    out[0] = s
    out[1] = s_dot
    out[2] = rx
    out[3] = rz
    out[4] = foot_vx - vx
    out[5] = foot_vz - vz
    return 0


def joint_references(ws, stance, joints, rates, hip_rel, knee, s, s_dot, ex, ez, jac, q_ref, v_ref):
    """The joint references ``q_ref``, ``v_ref`` (q1..q4) [rad, rad/s] from the swing leg's IK solution;
    returns 0.

    Args:
        ws: the reference state, as for :func:`swing_target`.
        stance: the stance leg (0 left, 1 right).
        joints, rates: ``(pitch, q1..q4)`` and their rates.
        hip_rel, knee: the swing hip (relative to the torso) and knee the IK gave [rad].
        s, s_dot, ex, ez: :func:`swing_target`'s phase, its rate and the foot velocity relative to the hip.
        jac: four floats of scratch (the leg's Jacobian).
        q_ref, v_ref: four floats each, written.
    """
    w = ws[0]
    pitch = joints[0]
    pitch_rate = rates[0]
    hip_s = 2 * stance
    knee_s = hip_s + 1
    hip_w = 2 - hip_s
    knee_w = hip_w + 1
    # Velocity feedforward: foot velocity relative to the hip through the damped leg-Jacobian inverse (the
    # leg's Jacobian at the thigh's world angle).
    two_link_jacobian(hip_rel + pitch, knee, w["thigh"], w["shank"], jac)
    j11 = jac[0]
    j12 = jac[1]
    j21 = jac[2]
    j22 = jac[3]
    lam = w["jacobian_damping"]
    a11 = j11 * j11 + j21 * j21 + lam
    a12 = j11 * j12 + j21 * j22
    a22 = j12 * j12 + j22 * j22 + lam
    b1 = j11 * ex + j21 * ez
    b2 = j12 * ex + j22 * ez
    det = a11 * a22 - a12 * a12
    dphi = (a22 * b1 - a12 * b2) / det
    dknee = (a11 * b2 - a12 * b1) / det
    q_ref[hip_s] = joints[1 + hip_s] + (pitch - w["lean"])
    v_ref[hip_s] = rates[1 + hip_s] + pitch_rate
    end = w["knee_end"]
    extra = w["knee_extra"]
    release = w["knee_release"]
    if s < end or release == 0.0:
        blend = min(max(s / end, 0.0), 1.0)
        knee_bend = extra * blend * blend * (3.0 - 2.0 * blend)
        knee_rate = extra * 6.0 * blend * (1.0 - blend) * s_dot / end if 0.0 < s < end else 0.0
    else:
        span = max(1.0 - end, 1e-9)
        blend = min((s - end) / span, 1.0)
        drop = extra * release
        knee_bend = extra - drop * blend * blend * (3.0 - 2.0 * blend)
        knee_rate = -drop * 6.0 * blend * (1.0 - blend) * s_dot / span if s < 1.0 else 0.0
    q_ref[knee_s] = w["knee_rad"] + knee_bend
    v_ref[knee_s] = knee_rate
    q_ref[hip_w] = hip_rel
    v_ref[hip_w] = dphi - pitch_rate
    q_ref[knee_w] = knee
    v_ref[knee_w] = dknee
    return 0


def low_pass_hip_velocity(alpha, previous, vx, vz, out):
    """The hip velocity low-passed: ``previous + alpha (v − previous)`` into ``out[0..1]`` [m/s]; returns 0.

    Args:
        alpha: ``min(dt / τ, 1)`` [-].
        previous: the filter's last output (2) [m/s].
        vx, vz: the measured hip velocity [m/s].
    """
    out[0] = previous[0] + alpha * (vx - previous[0])
    out[1] = previous[1] + alpha * (vz - previous[1])
    return 0


def transition_offset(u, duration, delta, eps, q_ref, v_ref, q_out, v_out):
    """The reference plus the post-impact offset at ``u = t / T`` (< 1) of the transition time ``T`` [s]:
    ``q_ref + h00(u) δ + h10(u) T ε`` and its rate, for the four joints into ``q_out``, ``v_out``; returns 0.

    Args:
        u: phase of the transition [-].
        duration: ``T`` [s].
        delta, eps: the offset at the step start ``q − q_ref`` [rad], ``v − v_ref`` [rad/s] (4 each).
        q_ref, v_ref: the planned reference (4 each).
    """
    u2 = u * u
    u3 = u * u * u
    h00 = 2.0 * u3 - 3.0 * u2 + 1.0
    h10 = (u3 - 2.0 * u2 + u) * duration
    d00 = (6.0 * u2 - 6.0 * u) / duration
    d10 = 3.0 * u2 - 4.0 * u + 1.0
    for j in range(4):
        q_out[j] = q_ref[j] + h00 * delta[j] + h10 * eps[j]
        v_out[j] = v_ref[j] + d00 * delta[j] + d10 * eps[j]
    return 0
