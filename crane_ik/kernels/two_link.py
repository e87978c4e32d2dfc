"""The closed-form planar two-link leg as kernels (restricted style: :mod:`crane_dynamics.kernels`): the
maths of :class:`crane_ik.analytic.TwoLinkLeg` (``forward``, ``jacobian``, ``inverse``), which calls
these functions. Conventions: :mod:`crane_ik.analytic`."""

from __future__ import annotations

import math

#: 2π [rad].
TWO_PI = 2.0 * math.pi


def wrap_angle(angle):
    """Angle wrapped into (−π, π] [rad]: ``π − ((π − a) mod 2π)`` with Python's floor-mod (C's ``fmod``,
    plus 2π when negative; numba compiles ``%`` the same way, and has no ``math.fmod``)."""
    return math.pi - (math.pi - angle) % TWO_PI


def two_link_forward(h, k, l1, l2, out):
    """Foot (x, z) [m] relative to the hip for hip ``h`` and knee ``k`` [rad] into ``out[0..1]``."""
    out[0] = -l1 * math.sin(h) - l2 * math.sin(h + k)
    out[1] = -l1 * math.cos(h) - l2 * math.cos(h + k)
    return 0


def two_link_jacobian(h, k, l1, l2, out):
    """∂(x, z)/∂(h, k) [m/rad] into ``out[0..3]`` in row order (``J11, J12, J21, J22``)."""
    c1 = math.cos(h)
    s1 = math.sin(h)
    c12 = math.cos(h + k)
    s12 = math.sin(h + k)
    out[0] = -l1 * c1 - l2 * c12
    out[1] = -l2 * c12
    out[2] = l1 * s1 + l2 * s12
    out[3] = l2 * s12
    return 0


def two_link_inverse(x, z, l1, l2, knee_sign, out):
    """Closed-form IK without limits on the branch ``sign(k) = knee_sign``: (hip wrapped into (−π, π],
    knee) [rad] into ``out[0..1]``; returns 1 when the target is within reach (``|cos k| ≤ 1``), else 0
    (the leg straight or folded, pointing at the target)."""
    r = math.hypot(x, z)
    cos_k = (r * r - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    k = (-1.0 if knee_sign < 0 else 1.0) * math.acos(min(max(cos_k, -1.0), 1.0))
    phi = math.atan2(-x, -z)
    h = phi - math.atan2(l2 * math.sin(k), l1 + l2 * math.cos(k))
    out[0] = wrap_angle(h)
    out[1] = k
    return 1 if -1.0 <= cos_k <= 1.0 else 0
