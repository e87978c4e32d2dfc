"""The foothold walker's control period and its compiled tick loop (restricted style:
:mod:`crane_dynamics.kernels`).

:func:`foothold_torque` is :meth:`crane_rl.walking.walker.FootholdGait.torque` for the walker's own classes:
the timed start-up steps (:func:`crane_dynamics.kernels.single_support.timed_torque`), then per foothold
tick the hip state and its low-pass, the swing target (:func:`~crane_rl.walking.kernels.reference.
swing_target`), the swing leg's IK (the box-QP iteration :func:`crane_ik.kernels.leg_ik.leg_ik_solve`, or the
closed form), the joint references (:func:`~crane_rl.walking.kernels.reference.joint_references`), the
post-impact transition, HFCDDPG's or HFCDDPG-CL's correction (:mod:`crane_rl.walking.kernels.corrections`),
the joint controller, gravity compensation and the contact filter (its QP included). It returns 1 — the tick
is the Python walker's — when the IK would need its saddle probe, the contact filter's command lies on a
row's tolerance, the residual's decision comes from outside, or HF meets a non-finite error;
``FOOTHOLD_STATE.handover`` says which (:data:`HANDOVER_IK` ...).

:func:`foothold_ticks` runs quiet periods of it (:func:`crane_dynamics.kernels.single_support.quiet_period`)
until the first one where anything can happen, which the reference code runs.

Records (all fields 8-byte floats, so the Python side writes a record as one float array):
:data:`FOOTHOLD_SETTINGS` (what the period reads of the walker's configuration and corrections),
:data:`FOOTHOLD_STATE` (what it changes tick by tick: in a two-element array, the committed state and the
tentative one of the tick under way) and
:data:`~crane_rl.walking.kernels.reference.REFERENCE_STATE` (the step's plan and the reference settings).
"""

from __future__ import annotations

import math

import numpy as np

from crane_dynamics.fast.pinned_dynamics import NFRAMES, gravity
from crane_dynamics.kernels.contact_filter import (
    FILTER_ACTIVE,
    FILTER_COLS,
    FILTER_INFEASIBLE,
    FILTER_INTS,
    FILTER_ROWS,
    contact_filter_torque,
)
from crane_dynamics.kernels.control import add_gravity_compensation, hip_velocity_x, joint_torque, matvec
from crane_dynamics.kernels.single_support import (
    SCRATCH_ROWS,
    STOP_GUARD,
    STOP_MAX_TICKS,
    STOP_TIME,
    commit_period,
    quiet_period,
    timed_torque,
)
from crane_ik.kernels.leg_ik import leg_ik_solve
from crane_ik.kernels.two_link import two_link_inverse
from crane_rl.learning.kernels.mlp import MAX_WIDTH, mlp_raw
from crane_rl.walking.kernels.corrections import (
    constrain_increment,
    correct_swing_leg,
    residual_decision_due,
)
from crane_rl.walking.kernels.reference import (
    joint_references,
    low_pass_hip_velocity,
    swing_target,
    transition_offset,
)

#: What the period reads besides the reference state: the start-up's length, the transition and filter
#: times, switches (1.0 on), the contact filter's margins, the corrections' settings and joint limits.
FOOTHOLD_SETTINGS = np.dtype(
    [
        ("startup_steps", "f8"), ("transition_time_s", "f8"), ("feedforward_filter_s", "f8"),
        ("gravity_compensation", "f8"), ("ik_closed_form", "f8"),
        ("filter_on", "f8"), ("filter_min_normal_force_n", "f8"), ("filter_mu", "f8"),
        ("filter_speed_fraction", "f8"), ("filter_weighted", "f8"),
        ("correction_on", "f8"), ("residual_on", "f8"), ("residual_external", "f8"),
        ("residual_period_ticks", "f8"), ("residual_max_phase", "f8"),
        ("residual_dq_max", "f8", (2,)), ("residual_obs_scale", "f8", (7,)),
        ("lower_rad", "f8", (4,)), ("upper_rad", "f8", (4,)),
    ]
)  # fmt: skip

#: What the period changes: the step, the hip-velocity low-pass, the post-impact offset (δ, ε), the IK's
#: warm start, the corrections' increments and the residual's held decision, the IK outcome counts
#: (converged, max-iterations, reached), the contact filter's counts (torques changed, rows relaxed), the
#: residual's decision handed in from outside (1.0 when ready, and its raw increment [rad]), why the last
#: declined tick went back (with the residual's scaled observation when it went back for a decision), the
#: logged phase.
FOOTHOLD_STATE = np.dtype(
    [
        ("step_index", "f8"), ("desired_speed_mps", "f8"),
        ("has_lp", "f8"), ("lp_x", "f8"), ("lp_z", "f8"),
        ("has_offset", "f8"), ("delta", "f8", (4,)), ("eps", "f8", (4,)),
        ("ik_q", "f8", (2,)), ("last_increment", "f8", (2,)),
        ("residual_ticks", "f8"), ("residual_stance", "f8"), ("raw_increment", "f8", (2,)),
        ("ik_outcomes", "f8", (3,)), ("filter_active", "f8"), ("filter_infeasible", "f8"),
        ("action_ready", "f8"), ("action", "f8", (2,)),
        ("handover", "f8"), ("observation", "f8", (7,)), ("phase", "f8"),
    ]
)  # fmt: skip

#: ``FOOTHOLD_STATE.handover``: the IK needs the Python iteration, the contact filter's command lies on a
#: row's tolerance, the residual's decision comes from outside, HF met a non-finite error.
HANDOVER_IK = 1
HANDOVER_FILTER = 2
HANDOVER_DECISION = 3
HANDOVER_CONTROLLER = 4

#: What :func:`foothold_torque` returns: the torque is in ``vec[4]``; the tick is the Python walker's; the
#: torque is in ``vec[4]`` and the period's start (pinned torque, accelerations, ground force) in ``vec[5]``,
#: ``vec[6]``, ``forces[0]`` already (the contact filter computed them).
TORQUE_READY = 0
HANDOVER = 1
START_KNOWN = 2

#: Rows of the period's vectors (nv floats each): joints, rates, q_ref, v_ref, tau (the rows
#: ``timed_torque`` and ``quiet_period`` use, up to 11), then the command and gravity.
VEC_ROWS = 14
ROW_COMMAND = 12
ROW_GRAVITY = 13
#: Small vectors in the period's ``work`` floats: the swing target (6), the IK's target (2), its answer (2),
#: outcome (5) and scratch (12), the low-pass (2 + 2), the Jacobian (4), the residual's observation (7).
SWING, TARGET, LEG_Q, OUTCOME, IK_SCRATCH, LOW_PASS, JACOBIAN, OBSERVATION = 0, 6, 8, 10, 16, 28, 32, 36
WORK = 44
#: The words of ``FOOTHOLD_STATE.handover`` and ``.observation``, kept from a declined tick: why it went
#: back, and the observation a decision from outside is asked for.
HANDOVER_WORD = FOOTHOLD_STATE.fields["handover"][1] // 8
OBSERVATION_WORDS = 7


def foothold_torque(
    p, g, ctrls, r, c, f, leg_ik, weights, layout, obs_scale, dq_max, st, qp, vp, vec, work, scratch, fw, fi,
    forces,
):  # fmt: skip
    """The walker's joint torque (``vec[4]``) and its logged reference (``vec[2]``) and phase
    (``f["phase"]``) at the state ``qp``, ``vp`` (the rest of it in ``st``): :data:`TORQUE_READY`,
    :data:`START_KNOWN` (the period's start dynamics written too) or :data:`HANDOVER` (the tick is the
    Python walker's; ``f["handover"]`` says why).

    Args:
        p, g: the ``SIM_PARAMS`` and start-up ``TIMED_GAIT`` records.
        ctrls: three ``JOINT_CTRL`` records: left stance, right stance, the start-up's.
        r: the ``REFERENCE_STATE`` record in a one-element array.
        c, f: the ``FOOTHOLD_SETTINGS`` and (tentative) ``FOOTHOLD_STATE`` records.
        leg_ik: two ``LEG_IK`` records (left, right swing leg).
        weights, layout, obs_scale, dq_max: the packed networks (:mod:`crane_rl.learning.kernels.mlp`).
        st: the ``WALKER`` record.
        vec: ``(VEC_ROWS, nv)`` scratch; ``work``: ``WORK`` floats; ``scratch``: ``4 + 2 MAX_WIDTH``
            floats (the networks'); ``fw``, ``fi``: the contact filter's scratch.
    """
    f["handover"] = 0.0
    stance = st["stance"]
    tau = vec[4]
    if f["step_index"] < c["startup_steps"]:
        if timed_torque(p, g, ctrls[2], st, qp, vp, vec) != 0:
            f["handover"] = HANDOVER_CONTROLLER
            return 1
        f["phase"] = math.nan
    else:
        if foothold_reference(p, r, c, f, leg_ik, st, qp, vp, vec, work) != 0:
            f["handover"] = HANDOVER_IK
            return 1
        if c["residual_on"] != 0.0 and c["residual_external"] != 0.0 and f["action_ready"] == 0.0:
            if residual_decision_due(
                c["residual_period_ticks"], f["residual_ticks"], f["residual_stance"], stance
            ):
                # The decision comes from outside: the tick goes back with the observation it asks for.
                hip_vx = hip_velocity_x(r[0]["shank"], r[0]["thigh"], qp, vp)
                obs = f["observation"]
                residual_observation(r, c, f, stance, vec[0], vec[1], vec[2], vec[3], hip_vx, obs)
                f["handover"] = HANDOVER_DECISION
                return 1
        joints = vec[0]
        rates = vec[1]
        q_ref = vec[2]
        v_ref = vec[3]
        command = vec[ROW_COMMAND]
        hip_w = 2 - 2 * stance
        if c["correction_on"] != 0.0:
            correct_swing_leg(
                weights, layout, obs_scale, dq_max, c["lower_rad"], c["upper_rad"], joints, hip_w, q_ref,
                command, f["last_increment"], scratch,
            )  # fmt: skip
        elif c["residual_on"] != 0.0:
            residual_swing_leg(
                r, c, f, weights, layout, obs_scale, dq_max, stance, joints, rates, q_ref, v_ref,
                hip_velocity_x(r[0]["shank"], r[0]["thigh"], qp, vp), command, work[OBSERVATION:WORK],
                scratch,
            )  # fmt: skip
        else:
            for j in range(4):
                command[j] = q_ref[j]
        if joint_torque(ctrls[stance], joints[1:], rates[1:], command, v_ref, tau) != 0:
            f["handover"] = HANDOVER_CONTROLLER
            return 1
        if c["gravity_compensation"] != 0.0:
            grav = vec[ROW_GRAVITY]
            gravity(qp, grav)
            add_gravity_compensation(grav, p["joint_from_pinned"][stance], tau)
    if c["filter_on"] != 0.0:
        filtered = contact_filter_torque(
            p, c["filter_min_normal_force_n"], c["filter_mu"], c["filter_speed_fraction"],
            c["filter_weighted"], stance, qp, vp, tau, fw, fi,
        )  # fmt: skip
        if filtered < 0:
            f["handover"] = HANDOVER_FILTER
            return HANDOVER
        if filtered & FILTER_ACTIVE:
            f["filter_active"] += 1.0
        if filtered & FILTER_INFEASIBLE:
            f["filter_infeasible"] += 1.0
        if filtered == 0:  # the command as it was: the filter's one ABA at it is the period's start
            for i in range(len(qp)):
                vec[5][i] = fw[2][i]
                vec[6][i] = fw[3][i]
            forces[0, 0] = fw[36][0]
            forces[0, 1] = fw[36][1]
            return START_KNOWN
    return 0


def foothold_reference(p, r, c, f, leg_ik, st, qp, vp, vec, work):
    """A foothold tick's references after the post-impact transition into ``vec[2]`` (q_ref) and ``vec[3]``
    (v_ref), the joints and rates into ``vec[0]``, ``vec[1]`` and the phase into ``f["phase"]``
    (:meth:`FootholdGait.tick_reference <crane_rl.walking.walker.FootholdGait.tick_reference>`); 0, or 1 when
    the IK needs the Python iteration."""
    stance = st["stance"]
    w = r[0]
    joints = vec[0]
    rates = vec[1]
    q_ref = vec[2]
    v_ref = vec[3]
    relabel = p["relabel_inv"][stance]
    matvec(relabel, qp, joints)
    matvec(relabel, vp, rates)
    pitch = joints[0]
    # The hip's state relative to the ground (coordinates.hip_from_pinned).
    shank = w["shank"]
    thigh = w["thigh"]
    a = qp[0]
    ab = qp[0] + qp[1]
    da = vp[0]
    dab = vp[0] + vp[1]
    hx = shank * math.sin(a) + thigh * math.sin(ab) + st["stance_foot_xz"][0]
    hz = shank * math.cos(a) + thigh * math.cos(ab) + st["stance_foot_xz"][1]
    vx = shank * math.cos(a) * da + thigh * math.cos(ab) * dab
    vz = -shank * math.sin(a) * da - thigh * math.sin(ab) * dab
    tau_s = c["feedforward_filter_s"]
    if tau_s != 0.0 and f["has_lp"] != 0.0:
        alpha = min(p["control_dt_s"] / tau_s, 1.0)
        lp = work[LOW_PASS : LOW_PASS + 2]
        lp[0] = f["lp_x"]
        lp[1] = f["lp_z"]
        out = work[LOW_PASS + 2 : LOW_PASS + 4]
        low_pass_hip_velocity(alpha, lp, vx, vz, out)
        vx = out[0]
        vz = out[1]
    f["has_lp"] = 1.0
    f["lp_x"] = vx
    f["lp_z"] = vz
    t_in = st["t_s"] - st["step_start_s"]
    sw = work[SWING:TARGET]
    swing_target(r, hx, hz, vx, vz, t_in, sw)
    s = sw[0]
    s_dot = sw[1]
    target = work[TARGET:LEG_Q]
    target[0] = sw[2]
    target[1] = sw[3]
    ex = sw[4]
    ez = sw[5]
    leg_q = work[LEG_Q:OUTCOME]
    if c["ik_closed_form"] != 0.0:
        two_link_inverse(target[0], target[1], thigh, shank, 1, leg_q)
        leg_q[0] = leg_q[0] - pitch
    else:
        leg = 1 - stance
        ik_q = f["ik_q"]
        leg_q[0] = ik_q[0]
        leg_q[1] = ik_q[1]
        outcome = work[OUTCOME:IK_SCRATCH]
        if leg_ik_solve(leg_ik[leg : leg + 1], pitch, target, leg_q, outcome, work[IK_SCRATCH:LOW_PASS]) != 0:
            return 1
        status = int(outcome[0])
        f["ik_outcomes"][status] += 1.0
        k = leg_ik[leg]
        for j in range(2):
            lo = k["lower"][j]
            hi = k["upper"][j]
            ik_q[j] = lo if leg_q[j] < lo else (hi if leg_q[j] > hi else leg_q[j])
    jac = work[JACOBIAN:OBSERVATION]
    joint_references(r, stance, joints, rates, leg_q[0], leg_q[1], s, s_dot, ex, ez, jac, q_ref, v_ref)
    duration = c["transition_time_s"]
    if duration > 0.0:
        delta = f["delta"]
        eps = f["eps"]
        if f["has_offset"] == 0.0:
            for j in range(4):
                delta[j] = joints[1 + j] - q_ref[j]
                eps[j] = rates[1 + j] - v_ref[j]
            f["has_offset"] = 1.0
        u = t_in / duration
        if u < 1.0:
            q_out = vec[ROW_COMMAND]
            v_out = vec[ROW_GRAVITY]
            transition_offset(u, duration, delta, eps, q_ref, v_ref, q_out, v_out)
            for j in range(4):
                q_ref[j] = q_out[j]
                v_ref[j] = v_out[j]
    f["phase"] = s
    return 0


def residual_swing_leg(
    r, c, f, weights, layout, obs_scale, dq_max, stance, joints, rates, q_ref, v_ref, hip_vx, command, obs,
    scratch,
):  # fmt: skip
    """HFCDDPG-CL's corrected reference (:class:`crane_rl.walking.residual.ResidualCorrection` with its
    policy's network, :data:`~crane_rl.walking.kernels.corrections.RESIDUAL_NET`): a decision on the
    scaled observation when one is due, held between decisions, through the constraint layer every tick;
    returns 0."""
    hip_w = 2 - 2 * stance
    d0 = joints[1 + hip_w] - q_ref[hip_w]
    d1 = joints[2 + hip_w] - q_ref[hip_w + 1]
    raw = f["raw_increment"]
    if residual_decision_due(c["residual_period_ticks"], f["residual_ticks"], f["residual_stance"], stance):
        f["residual_ticks"] = 0.0
        f["residual_stance"] = stance
        if c["residual_external"] != 0.0:  # the action handed in for this decision, used once
            raw[0] = f["action"][0]
            raw[1] = f["action"][1]
            f["action_ready"] = 0.0
        else:
            residual_observation(r, c, f, stance, joints, rates, q_ref, v_ref, hip_vx, obs)
            # The network's index from the layout, not the constant: one compiled mlp_raw for both callers.
            net = len(layout) - 1
            mlp_raw(
                weights, layout, obs_scale, dq_max, net, obs, raw, scratch[4 : 4 + MAX_WIDTH],
                scratch[4 + MAX_WIDTH : 4 + 2 * MAX_WIDTH],
            )  # fmt: skip
    f["residual_ticks"] += 1.0
    for j in range(4):
        command[j] = q_ref[j]
    dq = c["residual_dq_max"]
    inc = f["last_increment"]
    for k in range(2):
        d = d0 if k == 0 else d1
        ref = q_ref[hip_w + k]
        low = c["lower_rad"][hip_w + k] - ref + d
        high = c["upper_rad"][hip_w + k] - ref + d
        inc[k] = constrain_increment(d, raw[k], dq[k], low, high)
        command[hip_w + k] = ref + inc[k]
    return 0


def residual_observation(r, c, f, stance, joints, rates, q_ref, v_ref, hip_vx, obs):
    """The residual policy's scaled observation (:func:`crane_rl.walking.residual.residual_observation`
    divided by ``obs_scale``) into ``obs`` (7); returns 0."""
    hip_w = 2 - 2 * stance
    phase = min(max(f["phase"], 0.0), c["residual_max_phase"])
    scale = c["residual_obs_scale"]
    obs[0] = (joints[1 + hip_w] - q_ref[hip_w]) / scale[0]
    obs[1] = (joints[2 + hip_w] - q_ref[hip_w + 1]) / scale[1]
    obs[2] = (rates[1 + hip_w] - v_ref[hip_w]) / scale[2]
    obs[3] = (rates[2 + hip_w] - v_ref[hip_w + 1]) / scale[3]
    obs[4] = phase / scale[4]
    obs[5] = (hip_vx - f["desired_speed_mps"]) / scale[5]
    obs[6] = (joints[0] - r[0]["lean"]) / scale[6]
    return 0


def foothold_ticks(
    params, breaks, heights, gait, ctrls, ref, settings, fstate, fwords, leg_ik, weights, layout, obs_scale,
    dq_max, walker, max_ticks, rec_t, rec_qp, rec_vp, rec_tau, rec_force, rec_qref, rec_phase,
):  # fmt: skip
    """Up to ``max_ticks`` quiet ticks of the foothold walker from the walker's state (updated in place).

    The records come in arrays (``params``, ``gait``, ``ref``, ``settings``, ``walker``: one element;
    ``ctrls``: three; ``leg_ik``: two; ``fstate``: two ``FOOTHOLD_STATE`` records — the committed state and
    the tick's tentative one — whose words ``fwords`` (2, fields) views). Per committed tick ``k``:
    ``rec_t[k]``, ``rec_qp[k]``, ``rec_vp[k]`` (the sample at its end), ``rec_tau[k]`` (the joint torque
    held over it), ``rec_force[k]`` (the ground force at its start), ``rec_qref[k]`` and ``rec_phase[k]``
    (the walker's log). Returns the number committed; ``walker[0]["stop"]`` says why it stopped.
    """
    p = params[0]
    g = gait[0]
    c = settings[0]
    st = walker[0]
    f = fstate[1]
    n = len(st["qp"])
    words = fwords.shape[1]
    vec = np.zeros((VEC_ROWS, n))
    w = np.zeros((SCRATCH_ROWS, n))
    xz = np.zeros(2 * NFRAMES)
    forces = np.zeros((2, 2))
    work = np.zeros(WORK)
    scratch = np.zeros(4 + 2 * MAX_WIDTH)
    fw = np.zeros((FILTER_ROWS, FILTER_COLS))
    fi = np.zeros(FILTER_INTS, np.int64)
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
        for i in range(words):
            fwords[1, i] = fwords[0, i]
        status = foothold_torque(
            p, g, ctrls, ref, c, f, leg_ik, weights, layout, obs_scale, dq_max, st, qp, vp, vec, work,
            scratch, fw, fi, forces,
        )  # fmt: skip
        if status == HANDOVER:
            for i in range(HANDOVER_WORD, HANDOVER_WORD + 1 + OBSERVATION_WORDS):
                fwords[0, i] = fwords[1, i]  # why it went back, and the observation a decision asks for
            st["stop"] = STOP_GUARD
            break
        tau = vec[4]
        q_ref = vec[2]
        for j in range(4):
            rec_qref[k, j] = q_ref[j]
        rec_phase[k] = f["phase"]
        armed = quiet_period(p, breaks, heights, st, qp, vp, tau, vec, xz, forces, w, status == START_KNOWN)
        if armed < 0:
            st["stop"] = STOP_GUARD
            break
        for i in range(words):
            fwords[0, i] = fwords[1, i]
        commit_period(st, qp, vp, vec, tau, forces, dt, armed, k, rec_t, rec_qp, rec_vp, rec_tau, rec_force)
        k += 1
    return k
