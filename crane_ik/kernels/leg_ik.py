"""The swing leg's box-QP IK iteration as a kernel (restricted style: :mod:`crane_dynamics.kernels`): the
iteration of :func:`crane_ik.solve.solve_ik` with the ``qp-daqp`` method on CRANE's two-joint swing leg
relative to the hip (Levenberg–Marquardt ratio control, stall and stationarity checks, the ``reached``
verdict), the 2-variable box QP solved exactly: the compiled solve of :mod:`crane_ik.compiled` and of the
walker's compiled tick (:mod:`crane_rl.walking.kernels.foothold`).

A solve that needs the saddle probe (or meets a non-finite step) returns 1: the Python iteration decides.
"""

from __future__ import annotations

import math

import numpy as np

#: The settings of one leg's solve (filled by :func:`crane_ik.compiled.leg_ik_record`).
LEG_IK = np.dtype(
    [
        ("thigh_m", "f8"), ("shank_m", "f8"), ("max_iterations", "i8"), ("damping", "f8"),
        ("lm_damping", "f8"), ("tolerance_m", "f8"), ("stall_rad", "f8"), ("reach_tolerance_m", "f8"),
        ("lower", "f8", (2,)), ("upper", "f8", (2,)),
    ]
)  # fmt: skip


def leg_fk(thigh, shank, pitch, q0, q1, p, jac):
    """Foot ``p`` (x, z) [m] relative to the hip and its Jacobian ``jac`` (row order, 4) for the hip
    ``q0`` relative to the torso at ``pitch`` and the knee ``q1`` [rad]."""
    phi = pitch + q0
    psi = phi + q1
    s1 = math.sin(phi)
    c1 = math.cos(phi)
    s2 = math.sin(psi)
    c2 = math.cos(psi)
    p[0] = -thigh * s1 - shank * s2
    p[1] = -thigh * c1 - shank * c2
    jac[0] = -thigh * c1 - shank * c2
    jac[1] = -shank * c2
    jac[2] = thigh * s1 + shank * s2
    jac[3] = shank * s2
    return 0


def box_qp2(h00, h01, h10, h11, f0, f1, lo0, lo1, hi0, hi1):
    """``argmin ½ xᵀHx + fᵀx`` over ``lo ≤ x ≤ hi`` for a 2×2 positive definite ``H``, exactly: the
    interior optimum, else the best of the four edges (each a clipped 1-D minimum); returns ``(x0, x1)``."""
    det = h00 * h11 - h01 * h10
    x0 = (-f0 * h11 + f1 * h01) / det
    x1 = (-f1 * h00 + f0 * h10) / det
    if x0 >= lo0 and x0 <= hi0 and x1 >= lo1 and x1 <= hi1:
        return x0, x1
    best = math.inf
    for i in range(2):
        for side in range(2):
            if i == 0:
                y0 = hi0 if side else lo0
                yo = -(f1 + h10 * y0) / h11
                y1 = lo1 if yo < lo1 else (hi1 if yo > hi1 else yo)
            else:
                y1 = hi1 if side else lo1
                yo = -(f0 + h01 * y1) / h00
                y0 = lo0 if yo < lo0 else (hi0 if yo > hi0 else yo)
            obj = 0.5 * (h00 * y0 * y0 + 2.0 * h01 * y0 * y1 + h11 * y1 * y1) + f0 * y0 + f1 * y1
            if obj < best:
                best = obj
                x0 = y0
                x1 = y1
    return x0, x1


def leg_ik_stationary(jac, e0, e1, q0, q1, lo, hi, err):
    """:func:`crane_ik.solve._is_stationary` for two joints: 1 when the box allows no descent."""
    m = 0.0
    for j in range(2):
        d = jac[j] * e0 + jac[2 + j] * e1
        qj = q0 if j == 0 else q1
        at_lo = qj - lo[j] <= 1e-12
        at_hi = hi[j] - qj <= 1e-12
        if (at_lo and d < 0.0) or (at_hi and d > 0.0):
            d = 0.0
        if abs(d) > m:
            m = abs(d)
    fro = 0.0
    for r in range(4):
        fro += jac[r] * jac[r]
    return 1 if m <= 1e-9 * (math.sqrt(fro) * err) else 0


def leg_ik_solve(ks, pitch, target, q_io, outcome, scratch):
    """One solve from the warm start ``q_io`` (2, the answer written back) towards ``target`` (2, relative
    to the hip) [m]; returns 0, or 1 when the Python iteration must decide (a saddle probe, a non-finite
    step; ``q_io`` then untouched).

    Args:
        ks: the settings (:data:`LEG_IK`) in a one-element array (plain Python: a list of one mapping).
        pitch: torso pitch [rad].
        outcome: five floats written: status (0 converged, 1 max-iterations, 2 reached), iterations, the
            error [m], the foot (x, z) [m].
        scratch: twelve floats.
    """
    k = ks[0]
    lo = k["lower"]
    hi = k["upper"]
    thigh = k["thigh_m"]
    shank = k["shank_m"]
    foot = scratch[0:2]
    jac = scratch[2:6]
    foot_new = scratch[6:8]
    jac_new = scratch[8:12]
    q0 = q_io[0]
    q1 = q_io[1]
    leg_fk(thigh, shank, pitch, q0, q1, foot, jac)
    e0 = target[0] - foot[0]
    e1 = target[1] - foot[1]
    err2 = e0 * e0 + e1 * e1
    nu = 1.0
    tol2 = k["tolerance_m"] * k["tolerance_m"]
    damping = k["damping"]
    lm_damping = k["lm_damping"]
    max_iterations = k["max_iterations"]
    stall = k["stall_rad"]
    iterations = 0
    status = 1
    while True:
        if err2 <= tol2:
            status = 0
            break
        if iterations >= max_iterations:
            break
        lam2 = nu * (damping * damping + lm_damping * err2)
        h00 = jac[0] * jac[0] + jac[2] * jac[2] + lam2
        h01 = jac[0] * jac[1] + jac[2] * jac[3]
        h11 = jac[1] * jac[1] + jac[3] * jac[3] + lam2
        f0 = -(jac[0] * e0 + jac[2] * e1)
        f1 = -(jac[1] * e0 + jac[3] * e1)
        lower0 = lo[0] - q0
        lower1 = lo[1] - q1
        upper0 = hi[0] - q0
        upper1 = hi[1] - q1
        step0, step1 = box_qp2(h00, h01, h01, h11, f0, f1, lower0, lower1, upper0, upper1)
        step0 = lower0 if step0 < lower0 else (upper0 if step0 > upper0 else step0)
        step1 = lower1 if step1 < lower1 else (upper1 if step1 > upper1 else step1)
        iterations += 1
        step2 = step0 * step0 + step1 * step1
        if not math.isfinite(step2):
            return 1
        largest = math.sqrt(step2)
        if (
            nu > 1e12
            or largest <= stall
            or (largest <= 1e-6 and leg_ik_stationary(jac, e0, e1, q0, q1, lo, hi, math.sqrt(err2)))
        ):
            return 1  # the saddle probe and the unreachable verdict stay with the Python iteration
        n0 = q0 + step0
        n1 = q1 + step1
        leg_fk(thigh, shank, pitch, n0, n1, foot_new, jac_new)
        en0 = target[0] - foot_new[0]
        en1 = target[1] - foot_new[1]
        err2_new = en0 * en0 + en1 * en1
        if not math.isfinite(err2_new):
            return 1
        actual = err2 - err2_new
        if actual <= 0.0:
            nu *= 4.0
            continue
        if actual < 0.75 * err2:
            r0 = e0 - (jac[0] * step0 + jac[1] * step1)
            r1 = e1 - (jac[2] * step0 + jac[3] * step1)
            predicted = err2 - (r0 * r0 + r1 * r1)
            if predicted > 0.0:
                ratio = actual / predicted
                if ratio < 0.25:
                    nu *= 4.0
                elif ratio > 0.75:
                    nu = 0.25 * nu if 0.25 * nu > 1.0 else 1.0
        else:
            nu = 0.25 * nu if 0.25 * nu > 1.0 else 1.0
        q0 = n0
        q1 = n1
        for r in range(4):
            jac[r] = jac_new[r]
        e0 = en0
        e1 = en1
        foot[0] = foot_new[0]
        foot[1] = foot_new[1]
        err2 = err2_new
    err = math.sqrt(err2)
    if status != 0 and err <= k["reach_tolerance_m"]:
        status = 2
    q_io[0] = q0
    q_io[1] = q1
    outcome[0] = status
    outcome[1] = iterations
    outcome[2] = err
    outcome[3] = foot[0]
    outcome[4] = foot[1]
    return 0
