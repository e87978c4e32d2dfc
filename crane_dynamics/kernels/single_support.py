"""Kernels of the single-support control period and the compiled tick loop (restricted style:
:mod:`crane_dynamics.kernels`).

A tick is one control period of the reference simulator (:meth:`crane_dynamics.rollout.Rollout._period`):
controller torque, torque limits, pinned torques, the ground force at the start of the period, RK4 (or
semi-implicit Euler) on the generated ABA with the torque held, the swing foot's clearance and arming,
the ground force at the end, joint speeds, falls. The loop (:func:`timed_ticks`) commits only quiet
ticks: at the first tick where any guard could fire (a touchdown, a force, speed or fall check within a
small margin of its bound, a non-finite state or torque, the time limit) it stops *before* committing,
with a stop code in the walker record, and the reference code runs that tick and decides.

``p`` is a :data:`~crane_dynamics.kernels.records.SIM_PARAMS` record, ``breaks`` / ``heights`` the
terrain's table (:class:`crane_dynamics.terrain.Terrain`: ``heights[i]`` between ``breaks[i-1]`` and
``breaks[i]``, ``-inf`` over a gap), ``st`` a :data:`~crane_dynamics.kernels.records.WALKER` record.
Scratch arrays are allocated once per call, so a tick allocates nothing: ``w`` (:data:`SCRATCH_ROWS`, nv)
for the integrator, ``vec`` (:data:`VEC_ROWS`, nv) for the loop's vectors, ``xz`` (2 nframes) for the
frame positions, ``forces`` (2, 2).
"""

from __future__ import annotations

import math

import numpy as np

from crane_dynamics.fast.pinned_dynamics import NFRAMES, aba, frames, gravity
from crane_dynamics.kernels.control import (
    add_gravity_compensation,
    clip_torques,
    hip_velocity_x,
    joint_torque,
    matvec,
    timed_reference,
)

#: Small functions the compiled set inlines into their callers (numba's ``inline="always"``): called
#: every tick, they cost more as calls than as code.
INLINE = ("terrain_height", "force_near_violation", "speed_near_limit")

#: Stop codes of ``WALKER.stop``: the chunk was full, the next period is for the reference code, the
#: time limit is near.
STOP_NONE = 0
STOP_MAX_TICKS = 1
STOP_GUARD = 2
STOP_TIME = 3

#: Rows of the integrator's scratch ``w``: RK4's four stages, the stage state, three stage velocities, a
#: force (2 used).
SCRATCH_ROWS = 9
#: Rows of the loop's ``vec``: joints, rates, q_ref, v_ref, tau (4 used), tau_p, a_start, q, v (the state
#: at the period's end), gravity, then the walker's qp, vp (its state, copied out of the record so that the
#: dynamics are compiled for plain arrays only).
VEC_ROWS = 12


def terrain_height(breaks, heights, x):
    """The terrain's height at ``x`` [m] (``-inf`` over a gap): ``bisect_right`` on the breaks."""
    lo = 0
    hi = len(breaks)
    while lo < hi:
        mid = (lo + hi) // 2
        if breaks[mid] <= x:
            lo = mid + 1
        else:
            hi = mid
    return heights[lo]


def rk4_step(q, v, tau, h, a1, have_a1, w):
    """One RK4 step of length ``h`` [s] under constant pinned torques, ``q`` / ``v`` in place; ``a1`` the
    accelerations at the start when ``have_a1`` (else computed into it)."""
    a2 = w[1]
    a3 = w[2]
    a4 = w[3]
    qs = w[4]
    v2 = w[5]
    v3 = w[6]
    v4 = w[7]
    f = w[8]
    n = len(q)
    if not have_a1:
        aba(q, v, tau, a1, f)
    hh = 0.5 * h
    h6 = h / 6.0
    for i in range(n):
        v2[i] = v[i] + hh * a1[i]
        qs[i] = q[i] + hh * v[i]
    aba(qs, v2, tau, a2, f)
    for i in range(n):
        v3[i] = v[i] + hh * a2[i]
        qs[i] = q[i] + hh * v2[i]
    aba(qs, v3, tau, a3, f)
    for i in range(n):
        v4[i] = v[i] + h * a3[i]
        qs[i] = q[i] + h * v3[i]
    aba(qs, v4, tau, a4, f)
    for i in range(n):
        q[i] = q[i] + h6 * (v[i] + 2.0 * (v2[i] + v3[i]) + v4[i])
        v[i] = v[i] + h6 * (a1[i] + 2.0 * (a2[i] + a3[i]) + a4[i])


def euler_step(q, v, tau, h, a, have_a, w):
    """One semi-implicit Euler step (velocity first, then the position with the new velocity)."""
    if not have_a:
        aba(q, v, tau, a, w[8])
    for i in range(len(q)):
        v[i] = v[i] + h * a[i]
        q[i] = q[i] + h * v[i]


def integrate(q, v, tau, h, n, integrator, a_start, have_a_start, w):
    """``n`` steps of ``h`` [s] under constant pinned torques, in place (``HybridSimulator.integrate``);
    ``integrator`` 0 RK4, 1 semi-implicit Euler; ``a_start`` the accelerations at the start when
    ``have_a_start``."""
    a = w[0]
    for i in range(len(q)):
        a[i] = a_start[i] if have_a_start else 0.0
    for k in range(n):
        have = have_a_start and k == 0
        if integrator == 0:
            rk4_step(q, v, tau, h, a, have, w)
        else:
            euler_step(q, v, tau, h, a, have, w)


def integrate_duration(p, q, v, tau, duration, a_start, have_a_start, w):
    """``duration`` [s] in the fewest equal steps no longer than the substep, in place."""
    n = int(math.ceil(duration / p["substep_s"] - 1e-9))
    if n < 1:
        n = 1
    integrate(q, v, tau, duration / n, n, p["integrator"], a_start, have_a_start, w)


def swing_clearance(p, breaks, heights, q, foot_x, foot_z, xz):
    """The swing foot's height above the terrain under it [m] (``xz``: scratch for the frames)."""
    frames(q, xz)
    i = 2 * p["swing_foot_frame"]
    return foot_z + xz[i + 1] - terrain_height(breaks, heights, foot_x + xz[i])


def locate_touchdown(params, breaks, heights, q0, v0, tau_p, a_start, foot_x, foot_z, q_out, v_out, w, xz):
    """``HybridSimulator._locate_touchdown``: bisection on the step length for the smallest ``h`` in
    ``(0, control_dt_s]`` with a clearance <= 0; writes the state at ``h`` and returns ``h``
    (``params``: the ``SIM_PARAMS`` record in a one-element array, as every entry point takes records)."""
    p = params[0]
    lo = 0.0
    hi = p["control_dt_s"]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        for i in range(len(q0)):
            q_out[i] = q0[i]
            v_out[i] = v0[i]
        integrate_duration(p, q_out, v_out, tau_p, mid, a_start, True, w)
        if swing_clearance(p, breaks, heights, q_out, foot_x, foot_z, xz) > 0.0:
            lo = mid
        else:
            hi = mid
    for i in range(len(q0)):
        q_out[i] = q0[i]
        v_out[i] = v0[i]
    integrate_duration(p, q_out, v_out, tau_p, hi, a_start, True, w)
    return hi


def force_near_violation(p, f):
    """Whether a ground force ``(f_x, f_z)`` is within the margin of leaving the cone or the minimum normal
    force (the reference code decides)."""
    if not p["stop_on_physics"]:
        return False
    if not (f[1] >= p["min_normal_force_n"] + p["force_margin_n"]):
        return True
    return abs(f[0]) > p["friction_mu"] * f[1] - p["force_margin_n"]


def speed_near_limit(p, rates):
    """Whether a joint speed (``rates``: pitch rate, dq1..dq4) is within the margin of its limit."""
    if not p["stop_on_physics"]:
        return False
    limits = p["speed_limit_radps"]
    for j in range(4):
        if abs(rates[1 + j]) > limits[j] - p["speed_margin_radps"]:
            return True
    return False


def fall_near(p, breaks, heights, qp, foot_x, foot_z, xz):
    """``HybridSimulator._check_failure`` with margins: a fall or a miss is near (``xz``: the frames)."""
    m = p["length_margin_m"]
    pitch = qp[0] + qp[1] + qp[2]
    if abs(pitch) > p["max_pitch_rad"] - p["angle_margin_rad"]:
        return True
    hip = 2 * p["hip_frame"]
    if xz[hip + 1] < p["min_hip_height_m"] + m:
        return True
    for knee in (2 * p["stance_knee_frame"], 2 * p["swing_knee_frame"]):
        if foot_z + xz[knee + 1] < terrain_height(breaks, heights, foot_x + xz[knee]) + m:
            return True
    sw = 2 * p["swing_foot_frame"]
    sx = foot_x + xz[sw]
    if foot_z + xz[sw + 1] < p["lowest_support_m"] - p["miss_depth_m"] + m:
        # A gap near the foot (either side of the margin) is for the reference code to judge.
        if not math.isfinite(terrain_height(breaks, heights, sx - m)):
            return True
        if not math.isfinite(terrain_height(breaks, heights, sx + m)):
            return True
    return False


def quiet_period(p, breaks, heights, st, qp, vp, tau, vec, xz, forces, w, start_known):
    """One control period of joint torque ``tau`` (4, clipped here to the limits) from the state ``qp``,
    ``vp`` (the rest of it in ``st``), if nothing can happen in it. ``start_known``: the caller has put
    the pinned torque, the accelerations and the ground force at the start in ``vec[5]``, ``vec[6]``,
    ``forces[0]`` (the contact filter computed them for this very torque), else they are computed here.

    Returns the arming flag after the period (0 / 1; the state at its end in ``vec[7]`` / ``vec[8]``, the
    start force in ``forces[0]``), or -1 when a guard is near and the period is the reference code's
    (nothing committed).
    """
    stance = st["stance"]
    n = len(qp)
    foot_x = st["stance_foot_xz"][0]
    foot_z = st["stance_foot_xz"][1]
    tau_p = vec[5]
    a_start = vec[6]
    q = vec[7]
    v = vec[8]
    f_start = forces[0]
    if p["enforce_torque_limits"]:
        clip_torques(tau, p["torque_limit_nm"])
    if not start_known:
        matvec(p["torque_map"][stance], tau, tau_p)
        aba(qp, vp, tau_p, a_start, f_start)
    if force_near_violation(p, f_start):
        return -1
    for i in range(n):
        q[i] = qp[i]
        v[i] = vp[i]
    for s in range(p["substeps"]):
        if s == 0:
            a1 = a_start
        else:
            a1 = w[0]
        if p["integrator"] == 0:
            rk4_step(q, v, tau_p, p["substep_s"], a1, s == 0, w)
        else:
            euler_step(q, v, tau_p, p["substep_s"], a1, s == 0, w)
    total = 0.0
    for i in range(n):
        total += q[i] + v[i]
    if not math.isfinite(total):
        return -1
    frames(q, xz)
    sw = 2 * p["swing_foot_frame"]
    gap = foot_z + xz[sw + 1] - terrain_height(breaks, heights, foot_x + xz[sw])
    armed = st["armed"]
    m = p["length_margin_m"]
    if not armed:
        if gap < -p["scuff_depth_m"] + m:
            return -1
        if abs(gap - p["arm_height_m"]) <= m:
            return -1
        armed = 1 if gap > p["arm_height_m"] else 0
    if armed and gap <= m:
        return -1
    if p["stop_on_physics"]:
        aba(q, v, tau_p, w[0], forces[1])
        if force_near_violation(p, forces[1]):
            return -1
    rates = vec[1]
    matvec(p["relabel_inv"][stance], v, rates)
    if speed_near_limit(p, rates):
        return -1
    if fall_near(p, breaks, heights, q, foot_x, foot_z, xz):
        return -1
    return armed


def timed_torque(p, g, ctrl, st, qp, vp, vec):
    """The timed gait's joint torque (``vec[4]``) and references (``vec[2]``, ``vec[3]``) at the state
    ``qp``, ``vp`` (the rest of it in ``st``) (``TimedGait.torque``); the joint controller's status (0:
    done)."""
    stance = st["stance"]
    joints = vec[0]
    rates = vec[1]
    q_ref = vec[2]
    v_ref = vec[3]
    tau = vec[4]
    relabel = p["relabel_inv"][stance]
    matvec(relabel, qp, joints)
    matvec(relabel, vp, rates)
    hip_vx = hip_velocity_x(g["shank_m"], g["thigh_m"], qp, vp)
    time_in_step = st["t_s"] - st["step_start_s"]
    thigh0 = st["swing_thigh_start_rad"]
    knee0 = st["swing_knee_start_rad"]
    timed_reference(g, stance, time_in_step, thigh0, knee0, joints, rates, hip_vx, q_ref, v_ref)
    status = joint_torque(ctrl, joints[1:], rates[1:], q_ref, v_ref, tau)
    if status == 0 and g["gravity_compensation"]:
        grav = vec[9]
        gravity(qp, grav)
        add_gravity_compensation(grav, p["joint_from_pinned"][stance], tau)
    return status


def commit_period(st, qp, vp, vec, tau, forces, dt, armed, k, rec_t, rec_qp, rec_vp, rec_tau, rec_force):
    """Commit a quiet period (:func:`quiet_period`'s end state ``vec[7]``, ``vec[8]``, start force
    ``forces[0]``, arming flag ``armed``) as tick ``k``: the walker record, the loop's ``qp``, ``vp`` and
    the records."""
    q = vec[7]
    v = vec[8]
    walker_qp = st["qp"]
    walker_vp = st["vp"]
    for i in range(len(qp)):
        qp[i] = q[i]
        vp[i] = v[i]
        walker_qp[i] = q[i]
        walker_vp[i] = v[i]
        rec_qp[k, i] = q[i]
        rec_vp[k, i] = v[i]
    for j in range(4):
        rec_tau[k, j] = tau[j]
    rec_force[k, 0] = forces[0, 0]
    rec_force[k, 1] = forces[0, 1]
    st["t_s"] = st["t_s"] + dt
    st["armed"] = armed
    rec_t[k] = st["t_s"]


def timed_ticks(
    params, breaks, heights, gait, ctrl, walker, max_ticks, rec_t, rec_qp, rec_vp, rec_tau, rec_force
):
    """Up to ``max_ticks`` quiet ticks of the timed gait from the walker's state (updated in place).

    The records come in one-element arrays (``params``: ``SIM_PARAMS``, ``gait``: ``TIMED_GAIT``,
    ``ctrl``: ``JOINT_CTRL``, ``walker``: ``WALKER``): numba types an array argument in well under a
    microsecond, a record in about five. Per committed tick ``k``: ``rec_t[k]``, ``rec_qp[k]``,
    ``rec_vp[k]`` (the sample at its end), ``rec_tau[k]`` (the joint torque held over it),
    ``rec_force[k]`` (the ground force at its start). Returns the number committed;
    ``walker[0]["stop"]`` says why it stopped.
    """
    return timed_run(
        params[0],
        breaks,
        heights,
        gait[0],
        ctrl[0],
        walker[0],
        max_ticks,
        rec_t,
        rec_qp,
        rec_vp,
        rec_tau,
        rec_force,
    )


def timed_run(p, breaks, heights, g, ctrl, st, max_ticks, rec_t, rec_qp, rec_vp, rec_tau, rec_force):
    """:func:`timed_ticks` over the records themselves (``st``: the walker's, updated in place)."""
    n = len(st["qp"])
    vec = np.zeros((VEC_ROWS, n))
    w = np.zeros((SCRATCH_ROWS, n))
    xz = np.zeros(2 * NFRAMES)
    forces = np.zeros((2, 2))
    qp = vec[10]
    vp = vec[11]
    for i in range(n):
        qp[i] = st["qp"][i]
        vp[i] = st["vp"][i]
    st["stop"] = STOP_MAX_TICKS
    dt = p["control_dt_s"]
    k = 0
    while k < max_ticks:
        if not (st["t_s"] < p["max_time_s"] - 1e-12 - 1e-9):
            st["stop"] = STOP_TIME
            break
        if timed_torque(p, g, ctrl, st, qp, vp, vec) != 0:
            st["stop"] = STOP_GUARD
            break
        tau = vec[4]
        armed = quiet_period(p, breaks, heights, st, qp, vp, tau, vec, xz, forces, w, False)
        if armed < 0:
            st["stop"] = STOP_GUARD
            break
        commit_period(st, qp, vp, vec, tau, forces, dt, armed, k, rec_t, rec_qp, rec_vp, rec_tau, rec_force)
        k += 1
    return k


def timed_ticks_batch(
    params, breaks, heights, gait, ctrl, states, max_ticks, rec_t, rec_qp, rec_vp, rec_tau, rec_force
):
    """:func:`timed_ticks` for ``len(states)`` walkers side by side (``states``: their ``WALKER``
    records; ``rec_*[i]``: walker ``i``'s records); returns the ticks committed in all."""
    p = params[0]
    g = gait[0]
    c = ctrl[0]
    total = 0
    for i in range(len(states)):
        total += timed_run(
            p,
            breaks,
            heights,
            g,
            c,
            states[i],
            max_ticks,
            rec_t[i],
            rec_qp[i],
            rec_vp[i],
            rec_tau[i],
            rec_force[i],
        )
    return total
