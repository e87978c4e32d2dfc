"""The contact filter as a kernel (restricted style: :mod:`crane_dynamics.kernels`): the torque
:class:`crane_dynamics.controllers.contact_filter.ContactTorqueFilter` returns, for the compiled walker.

The stance force and the joint accelerations are affine in the joint torque; the kernel builds the same
rows as the Python filter (the normal-force floor, the friction cone, the joint speeds at the period's end,
the torque box) from the generated ABA, returns the command (clipped to the box) when it satisfies every
row, and otherwise solves the filter's QP with :func:`crane_dynamics.kernels.qp.dense_qp` (the Python filter
solves it with DAQP), relaxing the rows in the same order when they cannot all hold. A command that lies
within :data:`FILTER_MARGIN` of a row's tolerance is left for the Python filter to decide, so both backends
take the same branch.
"""

from __future__ import annotations

import numpy as np

from crane_dynamics.fast.pinned_dynamics import aba
from crane_dynamics.kernels.control import clip_torques
from crane_dynamics.kernels.qp import dense_qp

#: A command this close [N, rad/s per period] to a row's tolerance goes to the Python filter.
FILTER_MARGIN = 1e-7
#: DAQP's primal tolerance (its default, which the Python filter uses): DAQP takes a row broken by less as
#: holding, so a command breaking a row by up to this much goes to the Python filter too.
DAQP_PRIMAL_TOL = 1e-6
#: Rows of the filter's float scratch (each :data:`FILTER_COLS` long), and its int scratch.
FILTER_ROWS = 80
FILTER_COLS = 22
FILTER_INTS = 8
#: What :func:`contact_filter_torque` returns (bits): the torque changed, the rows had to be relaxed.
FILTER_ACTIVE = 1
FILTER_INFEASIBLE = 2


def contact_filter_torque(p, min_normal_force_n, mu, speed_fraction, weighted, stance, qp, vp, tau, fw, fi):
    """The filtered joint torque, in place of ``tau`` (4); returns 0 (unchanged but clipped to the box),
    a combination of :data:`FILTER_ACTIVE` and :data:`FILTER_INFEASIBLE` (filtered), or -1 when the
    Python filter must decide (``tau`` then clipped only).

    Args:
        p: the ``SIM_PARAMS`` record.
        min_normal_force_n, mu, speed_fraction: the filter's margins (``ContactFilterConfig``).
        weighted: nonzero: minimise the change of the joint accelerations (``acceleration_weighted``).
        stance: 0 left, 1 right.
        qp, vp: the pinned state.
        fw: ``(FILTER_ROWS, FILTER_COLS)`` float scratch; ``fi``: ``FILTER_INTS`` ints of scratch.
    """
    nv = len(qp)
    limits = p["torque_limit_nm"]
    tau_c = fw[35]
    clip_torques(tau, limits)
    for j in range(4):
        tau_c[j] = tau[j]
    ap0 = fw[0]
    f0 = fw[1]
    tau_p = fw[2]
    a = fw[3]
    f = fw[36]
    torque_map = p["torque_map"][stance]
    relabel = p["relabel_inv"][stance]
    dt = p["control_dt_s"]
    speed_limits = p["speed_limit_radps"]
    # The command as it is, from one ABA at it: every row holds (the Python filter's tolerances: 1e-9 on
    # the force rows, 1e-12 on the speed rows), or some row clearly does not.
    for i in range(nv):
        s = 0.0
        for j in range(4):
            s += torque_map[i][j] * tau_c[j]
        tau_p[i] = s
    aba(qp, vp, tau_p, a, f)
    margin = FILTER_MARGIN
    holds = True
    for r in range(7):
        if r == 0:
            slack = f[1] - min_normal_force_n + 1e-9
        elif r == 1:
            slack = mu * f[1] - f[0] + 1e-9
        elif r == 2:
            slack = mu * f[1] + f[0] + 1e-9
        else:
            row = relabel[r - 2]
            v_end = 0.0
            for i in range(nv):
                v_end += row[i] * (vp[i] + dt * a[i])
            slack = speed_fraction * speed_limits[r - 3] + 1e-12 - abs(v_end)
        if -DAQP_PRIMAL_TOL - margin <= slack <= margin:
            return -1
        if slack < 0.0:
            holds = False
    if holds:
        return 0
    # The affine model of the force and the accelerations in the torque, for the QP.
    for i in range(nv):
        tau_p[i] = 0.0
    aba(qp, vp, tau_p, ap0, f0)
    bx = fw[8]
    bz = fw[9]
    for j in range(4):
        for i in range(nv):
            tau_p[i] = torque_map[i][j]
        aba(qp, vp, tau_p, a, f)
        per = fw[4 + j]
        for i in range(nv):
            per[i] = a[i] - ap0[i]
        bx[j] = f[0] - f0[0]
        bz[j] = f[1] - f0[1]
    # Joint rows q1..q4 of the relabelling: accelerations, their per-torque rates, joint speeds.
    acc0 = fw[14]
    rate = fw[15]
    for r in range(4):
        row = relabel[1 + r]
        s0 = 0.0
        sv = 0.0
        for i in range(nv):
            s0 += row[i] * ap0[i]
            sv += row[i] * vp[i]
        acc0[r] = s0
        rate[r] = sv
        accb = fw[10 + r]
        for j in range(4):
            s = 0.0
            per = fw[4 + j]
            for i in range(nv):
                s += row[i] * per[i]
            accb[j] = s
    # The rows: the torque box (0-3), the normal force (4), friction (5, 6), the joint speeds (7-10).
    c = fw[16:27]
    lo = fw[27]
    hi = fw[28]
    big = 1e30
    for r in range(4):
        for j in range(4):
            c[r, j] = 1.0 if r == j else 0.0
        lo[r] = -limits[r]
        hi[r] = limits[r]
    for j in range(4):
        c[4, j] = bz[j]
        c[5, j] = bx[j] - mu * bz[j]
        c[6, j] = -bx[j] - mu * bz[j]
    lo[4] = min_normal_force_n - f0[1]
    hi[4] = big
    lo[5] = -big
    hi[5] = mu * f0[1] - f0[0]
    lo[6] = -big
    hi[6] = mu * f0[1] + f0[0]
    for r in range(4):
        v_max = speed_fraction * speed_limits[r]
        for j in range(4):
            c[7 + r, j] = dt * fw[10 + r][j]
        lo[7 + r] = -v_max - rate[r] - dt * acc0[r]
        hi[7 + r] = v_max - rate[r] - dt * acc0[r]
    # The QP, with the rows relaxed in the Python filter's order: speed, then friction.
    h = fw[29:33]
    g = fw[33]
    x = fw[34, :4]
    for i in range(4):
        for k in range(4):
            if weighted:
                s = 0.0
                for r in range(4):
                    s += fw[10 + r][i] * fw[10 + r][k]
                h[i, k] = s + (1e-6 if i == k else 0.0)
            else:
                h[i, k] = 1.0 if i == k else 0.0
    for i in range(4):
        s = 0.0
        for k in range(4):
            s += h[i, k] * tau_c[k]
        g[i] = -s
    rows = fw[44:55]
    rlo = fw[55]
    rhi = fw[56]
    for attempt in range(3):
        m = np.int64(0)  # not the literal 0: numba would compile dense_qp once more for it
        for r in range(11):
            if (r == 5 or r == 6) and attempt == 2:
                continue
            if r >= 7 and attempt >= 1:
                continue
            for j in range(4):
                rows[m, j] = c[r, j]
            rlo[m] = lo[r]
            rhi[m] = hi[r]
            m += 1
        status = dense_qp(h, g, rows, rlo, rhi, m, x, fw[37:43], fw[57:77], fi)
        if status < -1:
            return -1  # not a proof of infeasibility but a numerical failure: the Python filter decides
        if status >= 0:
            out = 0
            if attempt > 0:
                out = out | FILTER_INFEASIBLE
            change = 0.0
            for j in range(4):
                change = max(change, abs(x[j] - tau_c[j]))
                tau[j] = x[j]
            if change > 1e-9:
                out = out | FILTER_ACTIVE
            return out
    # Not even the normal-force floor can be met: the torque in the box with the largest f_z.
    for j in range(4):
        tau[j] = limits[j] if bz[j] >= 0.0 else -limits[j]
    return FILTER_ACTIVE | FILTER_INFEASIBLE
