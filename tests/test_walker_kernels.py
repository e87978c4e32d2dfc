"""The foothold walker's reference maths as kernels (crane_rl.walking.kernels.reference): compiled by numba
they are the same functions FootholdGait.reference runs as plain Python, bit for bit but for the reach
clamp's ``math.hypot`` (CPython's algorithm in Python, the C library's when compiled: one ulp apart on a few
inputs in a thousand), and the plain Python is bit for bit the reference as it was written before it
called the kernels (written out here again, with the closed-form IK between the two kernels)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crane_ik.analytic import TwoLinkLeg
from crane_ik.swing_trajectory import SwingPlan, SwingShape, swing_point
from crane_rl.walking.kernels.reference import REFERENCE_STATE

pytest.importorskip("numba")

L1, L2 = 0.2, 0.2


@pytest.fixture(scope="module")
def k():
    from crane_rl.walking.kernels import kernels

    return kernels()


@pytest.fixture(scope="module")
def py():
    from crane_rl.walking.kernels import kernels

    return kernels(compiled=False)


def _state(rng, i):
    rec = np.zeros(1, REFERENCE_STATE)
    w = rec[0]
    start, target = rng.uniform(-0.3, 0.3, 2), rng.uniform(-0.3, 0.3, 2)
    w["x0"], w["z0"], w["xt"], w["zt"] = *start, *target
    w["top"] = max(start[1], target[1]) + rng.uniform(0.0, 0.1)
    w["hip_x0"], w["hip_travel"] = rng.uniform(-0.3, 0.0), rng.uniform(0.1, 0.4)
    w["xfrac"], w["apex_phase"], w["descent"] = (
        rng.uniform(0.5, 1.2),
        rng.uniform(0.1, 0.9),
        rng.uniform(0, 0.5),
    )
    w["smooth"], w["cubic"] = i % 3 == 0, i % 2
    w["lift_phase"], w["lift_time"] = rng.uniform(0.0, 0.5), rng.uniform(0.02, 0.2)
    w["reach"] = rng.uniform(0.2, 0.4)
    w["thigh"], w["shank"], w["jacobian_damping"] = L1, L2, rng.uniform(1e-6, 1e-2)
    w["lean"], w["knee_rad"], w["knee_extra"] = (
        rng.uniform(-0.2, 0.2),
        rng.uniform(0, 0.5),
        rng.uniform(0, 0.3),
    )
    w["knee_end"], w["knee_release"] = rng.uniform(0.2, 0.9), (0.0, rng.uniform(0.1, 1.0))[i % 2]
    return rec


def _old_reference(w, stance, joints, rates, hx, hz, vx, vz, t_in, leg):
    """FootholdGait.reference's maths as written before the kernels (closed-form IK, knee ≥ 0)."""
    pitch, pitch_rate = float(joints[0]), float(rates[0])
    hip_s, knee_s = 2 * stance, 2 * stance + 1
    hip_w, knee_w = 2 - hip_s, 3 - hip_s
    plan = SwingPlan(
        np.array((w["x0"], w["z0"])), np.array((w["xt"], w["zt"])), w["top"], w["hip_x0"], w["hip_travel"]
    )
    shape = SwingShape(
        w["xfrac"], w["apex_phase"], w["descent"], bool(w["smooth"]), ("sine", "cubic")[int(w["cubic"])]
    )
    s = (hx - plan.hip_x0_m) / plan.hip_travel_m
    s_dot = vx / plan.hip_travel_m
    timed = w["lift_phase"] * min(t_in / w["lift_time"], 1.0)
    s_z = max(s, timed)
    x, z, dx, dz = swing_point(plan, shape, s, s_z)
    foot_vx = dx * s_dot
    if s_z > s:
        foot_vz = dz * (w["lift_phase"] / w["lift_time"] if t_in < w["lift_time"] else 0.0)
    else:
        foot_vz = dz * s_dot
    rx, rz = x - hx, z - hz
    reach = w["reach"]
    dist = math.hypot(rx, rz)
    if dist > reach:
        rx, rz = rx * reach / dist, rz * reach / dist
    thigh, knee = leg.inverse((rx, rz)).q_rad.tolist()
    hip_rel = thigh - pitch
    (j11, j12), (j21, j22) = leg.jacobian((hip_rel + pitch, knee)).tolist()
    ex, ez = foot_vx - vx, foot_vz - vz
    lam = w["jacobian_damping"]
    a11 = j11 * j11 + j21 * j21 + lam
    a12 = j11 * j12 + j21 * j22
    a22 = j12 * j12 + j22 * j22 + lam
    b1 = j11 * ex + j21 * ez
    b2 = j12 * ex + j22 * ez
    det = a11 * a22 - a12 * a12
    dphi = (a22 * b1 - a12 * b2) / det
    dknee = (a11 * b2 - a12 * b1) / det
    q_ref, v_ref = np.empty(4), np.empty(4)
    q_ref[hip_s] = joints[1 + hip_s] + (pitch - w["lean"])
    v_ref[hip_s] = rates[1 + hip_s] + pitch_rate
    end, extra = w["knee_end"], w["knee_extra"]
    if s < end or w["knee_release"] == 0.0:
        blend = min(max(s / end, 0.0), 1.0)
        knee_bend = extra * blend * blend * (3.0 - 2.0 * blend)
        knee_rate = extra * 6.0 * blend * (1.0 - blend) * s_dot / end if 0.0 < s < end else 0.0
    else:
        span = max(1.0 - end, 1e-9)
        blend = min((s - end) / span, 1.0)
        drop = extra * w["knee_release"]
        knee_bend = extra - drop * blend * blend * (3.0 - 2.0 * blend)
        knee_rate = -drop * 6.0 * blend * (1.0 - blend) * s_dot / span if s < 1.0 else 0.0
    q_ref[knee_s] = w["knee_rad"] + knee_bend
    v_ref[knee_s] = knee_rate
    q_ref[hip_w], v_ref[hip_w] = hip_rel, dphi - pitch_rate
    q_ref[knee_w], v_ref[knee_w] = knee, dknee
    return q_ref, v_ref, s


def _reference(kern, ws, stance, joints, rates, hx, hz, vx, vz, t_in):
    """The two kernels with the closed-form IK kernel between them, as FootholdGait.reference chains them."""
    out, q, jac = np.zeros(6), np.zeros(2), np.zeros(4)
    kern.swing_target(ws, hx, hz, vx, vz, t_in, out)
    s, s_dot, rx, rz, ex, ez = out
    kern.two_link_inverse(rx, rz, L1, L2, 1.0, q)
    q_ref, v_ref = np.empty(4), np.empty(4)
    kern.joint_references(
        ws, stance, joints, rates, q[0] - joints[0], q[1], s, s_dot, ex, ez, jac, q_ref, v_ref
    )
    return q_ref, v_ref, s, out


def test_reference_compiled_uncompiled_and_before(k, py):
    import numba

    libm_hypot = numba.njit(lambda x, z: math.hypot(x, z))
    rng = np.random.default_rng(3)
    leg = TwoLinkLeg(L1, L2)
    hypot_differs, worst, clamped = 0, 0.0, 0
    for i in range(2000):
        rec = _state(rng, i)
        w = rec[0]
        stance = i % 2
        joints, rates = rng.uniform(-0.8, 0.8, 5), rng.uniform(-3.0, 3.0, 5)
        hx = float(w["hip_x0"] + rng.uniform(-0.2, 1.4) * w["hip_travel"])
        hz, vx, vz, t_in = (
            float(v) for v in (rng.uniform(0.3, 0.45), *rng.uniform(-1, 1, 2), rng.uniform(0, 0.4))
        )
        before = _old_reference(
            {n: w[n].item() for n in REFERENCE_STATE.names}, stance, joints, rates, hx, hz, vx, vz, t_in, leg
        )
        dicts = [{n: w[n].item() for n in REFERENCE_STATE.names}]
        dicts[0]["smooth"], dicts[0]["cubic"] = bool(w["smooth"]), bool(w["cubic"])
        slow = _reference(py, dicts, stance, joints, rates, hx, hz, vx, vz, t_in)
        fast = _reference(k, rec, stance, joints, rates, hx, hz, vx, vz, t_in)
        for a, b in zip(slow[:3], before, strict=True):
            assert np.array_equal(a, b), (i, slow, before)
        # The target before the clamp: the hypot the clamp takes.
        x, z = swing_point(
            SwingPlan(np.array((w["x0"], w["z0"])), np.array((w["xt"], w["zt"])), w["top"].item(), 0, 1),
            SwingShape(
                w["xfrac"].item(),
                w["apex_phase"].item(),
                w["descent"].item(),
                bool(w["smooth"]),
                ("sine", "cubic")[int(w["cubic"])],
            ),
            (hx - w["hip_x0"].item()) / w["hip_travel"].item(),
            max(
                (hx - w["hip_x0"].item()) / w["hip_travel"].item(),
                w["lift_phase"].item() * min(t_in / w["lift_time"].item(), 1.0),
            ),
        )[:2]
        clamped += math.hypot(x - hx, z - hz) > w["reach"]
        ik_hypot_same = libm_hypot(slow[3][2], slow[3][3]) == math.hypot(slow[3][2], slow[3][3])
        if libm_hypot(x - hx, z - hz) == math.hypot(x - hx, z - hz) and ik_hypot_same:
            for a, b in zip(fast, slow, strict=True):
                assert np.array_equal(a, b), (i, fast, slow)
        else:
            hypot_differs += 1
            worst = max(
                worst, *(float(np.max(np.abs(np.subtract(a, b)))) for a, b in zip(fast, slow, strict=True))
            )
    assert 200 < clamped < 1800
    assert hypot_differs < 60 and worst < 1e-12, (hypot_differs, worst)


def test_transition_and_hip_filter_compiled_uncompiled_and_before(k, py):
    rng = np.random.default_rng(4)
    for _ in range(2000):
        duration, u = float(rng.uniform(0.01, 0.2)), float(rng.uniform(0.0, 1.0))
        delta, eps, q_ref, v_ref = (rng.uniform(-1.0, 1.0, 4) for _ in range(4))
        # The numpy form FootholdGait._transition had.
        u2, u3 = u * u, u * u * u
        h00, h10 = 2.0 * u3 - 3.0 * u2 + 1.0, (u3 - 2.0 * u2 + u) * duration
        d00, d10 = (6.0 * u2 - 6.0 * u) / duration, 3.0 * u2 - 4.0 * u + 1.0
        before = (q_ref + h00 * delta + h10 * eps, v_ref + d00 * delta + d10 * eps)
        for kern in (k, py):
            q_out, v_out = np.empty(4), np.empty(4)
            kern.transition_offset(u, duration, delta, eps, q_ref, v_ref, q_out, v_out)
            assert np.array_equal(q_out, before[0]) and np.array_equal(v_out, before[1])
        alpha, previous = float(rng.uniform(0.0, 1.0)), tuple(float(v) for v in rng.uniform(-1, 1, 2))
        vx, vz = (float(v) for v in rng.uniform(-1, 1, 2))
        fast, slow = np.zeros(2), [0.0, 0.0]
        k.low_pass_hip_velocity(alpha, np.array(previous), vx, vz, fast)
        py.low_pass_hip_velocity(alpha, previous, vx, vz, slow)
        expected = [previous[0] + alpha * (vx - previous[0]), previous[1] + alpha * (vz - previous[1])]
        assert fast.tolist() == slow == expected
