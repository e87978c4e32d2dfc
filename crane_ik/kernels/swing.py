"""The swing point as a kernel (restricted style: :mod:`crane_dynamics.kernels`): the maths of
:func:`crane_ik.swing_trajectory.swing_point`, which calls :func:`swing_point_kernel` with its plan and
shape unpacked."""

from __future__ import annotations

import math


def swing_point_kernel(x0, z0, xt, zt, top, xf, sa, descent, smooth, cubic, s, s_z, out):
    """Foot reference ``(x, z, dx/ds, dz/ds_z)`` written into ``out[0..3]``; returns 0.

    Args:
        x0, z0: lift-off point [m].
        xt, zt: foothold [m].
        top: apex height [m].
        xf: phase at which the foot reaches the foothold's x [-].
        sa: apex phase [-].
        descent: descent rate past ``s_z = 1`` [m per unit phase].
        smooth: nonzero: minimum-jerk x and a cosine rise.
        cubic: nonzero: the cubic rise (when not ``smooth``), else the quarter sine.
        s: horizontal phase [-].
        s_z: vertical phase [-].
    """
    u = min(max(s / xf, 0.0), 1.0)
    if smooth:  # minimum jerk: zero velocity and acceleration at both ends
        x = x0 + (xt - x0) * u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
        dx = (xt - x0) * 30.0 * u * u * (1.0 - u) ** 2 / xf if 0.0 < s < xf else 0.0
    else:
        x = x0 + (xt - x0) * u * u * (3.0 - 2.0 * u)
        dx = (xt - x0) * 6.0 * u * (1.0 - u) / xf if 0.0 < s < xf else 0.0
    if s_z < sa and smooth:  # a rise from rest: zero velocity at lift-off and at the apex
        w = max(s_z, 0.0) / sa
        z = z0 + (top - z0) * 0.5 * (1.0 - math.cos(math.pi * w))
        dz = (top - z0) * 0.5 * math.pi * math.sin(math.pi * w) / sa
    elif s_z < sa and cubic:
        w = max(s_z, 0.0) / sa
        z = z0 + (top - z0) * w * w * (3.0 - 2.0 * w)
        dz = (top - z0) * 6.0 * w * (1.0 - w) / sa
    elif s_z < sa:
        w = max(s_z, 0.0) / sa
        z = z0 + (top - z0) * math.sin(0.5 * math.pi * w)
        dz = (top - z0) * 0.5 * math.pi * math.cos(0.5 * math.pi * w) / sa
    elif s_z <= 1.0 and smooth:
        # Hermite from the apex (slope 0) to the foothold with the descent's slope: the reference velocity
        # stays continuous into the descent past s = 1.
        w = (s_z - sa) / (1.0 - sa)
        end_slope = -descent * (1.0 - sa)
        w2 = w * w
        w3 = w * w * w
        z = top + (zt - top) * (3.0 * w2 - 2.0 * w3) + end_slope * (w3 - w2)
        dz = ((zt - top) * (6.0 * w - 6.0 * w2) + end_slope * (3.0 * w2 - 2.0 * w)) / (1.0 - sa)
    elif s_z <= 1.0:
        w = (s_z - sa) / (1.0 - sa)
        z = top + (zt - top) * w * w * (3.0 - 2.0 * w)
        dz = (zt - top) * 6.0 * w * (1.0 - w) / (1.0 - sa)
    else:
        z = zt - descent * (s_z - 1.0)
        dz = -descent
    out[0] = x
    out[1] = z
    out[2] = dx
    out[3] = dz
    return 0
