"""The IK layer's kernels (crane_ik.kernels): compiled by numba they are bit for bit the same functions
run as plain Python (what swing_point and TwoLinkLeg call), and the plain Python is bit for bit the
formulas those functions held before they called the kernels (written out here again).

One exception, measured here: ``math.hypot`` is CPython's own algorithm (3.10+) in plain Python and the C
library's ``hypot`` when compiled; they differ by one ulp on a few inputs in a thousand, and there the
closed-form inverse's joints differ by at most 1e-12 rad (the acos near a straight leg amplifies it)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crane_ik.analytic import TwoLinkLeg
from crane_ik.swing_trajectory import SwingPlan, SwingShape, swing_point

pytest.importorskip("numba")


@pytest.fixture(scope="module")
def k():
    from crane_ik.kernels import kernels

    return kernels()


@pytest.fixture(scope="module")
def py():
    from crane_ik.kernels import kernels

    return kernels(compiled=False)


def _old_swing_point(plan, shape, s, s_z):
    """swing_point as it was written before it called the kernel."""
    x0, z0 = float(plan.start_xz[0]), float(plan.start_xz[1])
    xt, zt = float(plan.target_xz[0]), float(plan.target_xz[1])
    xf = shape.xfrac
    u = min(max(s / xf, 0.0), 1.0)
    smooth = shape.smooth
    if smooth:
        x = x0 + (xt - x0) * u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
        dx = (xt - x0) * 30.0 * u * u * (1.0 - u) ** 2 / xf if 0.0 < s < xf else 0.0
    else:
        x = x0 + (xt - x0) * u * u * (3.0 - 2.0 * u)
        dx = (xt - x0) * 6.0 * u * (1.0 - u) / xf if 0.0 < s < xf else 0.0
    sa = shape.apex_phase
    top = plan.apex_z_m
    if s_z < sa and smooth:
        w = max(s_z, 0.0) / sa
        z = z0 + (top - z0) * 0.5 * (1.0 - math.cos(math.pi * w))
        dz = (top - z0) * 0.5 * math.pi * math.sin(math.pi * w) / sa
    elif s_z < sa and shape.rise == "cubic":
        w = max(s_z, 0.0) / sa
        z = z0 + (top - z0) * w * w * (3.0 - 2.0 * w)
        dz = (top - z0) * 6.0 * w * (1.0 - w) / sa
    elif s_z < sa:
        w = max(s_z, 0.0) / sa
        z = z0 + (top - z0) * math.sin(0.5 * math.pi * w)
        dz = (top - z0) * 0.5 * math.pi * math.cos(0.5 * math.pi * w) / sa
    elif s_z <= 1.0 and smooth:
        w = (s_z - sa) / (1.0 - sa)
        end_slope = -shape.descent_m_per_phase * (1.0 - sa)
        w2, w3 = w * w, w * w * w
        z = top + (zt - top) * (3.0 * w2 - 2.0 * w3) + end_slope * (w3 - w2)
        dz = ((zt - top) * (6.0 * w - 6.0 * w2) + end_slope * (3.0 * w2 - 2.0 * w)) / (1.0 - sa)
    elif s_z <= 1.0:
        w = (s_z - sa) / (1.0 - sa)
        z = top + (zt - top) * w * w * (3.0 - 2.0 * w)
        dz = (zt - top) * 6.0 * w * (1.0 - w) / (1.0 - sa)
    else:
        z = zt - shape.descent_m_per_phase * (s_z - 1.0)
        dz = -shape.descent_m_per_phase
    return x, z, dx, dz


def _old_wrap(angle):
    w = math.fmod(math.pi - angle, 2.0 * np.pi)
    if w < 0.0:
        w += 2.0 * np.pi
    return math.pi - w


def _old_inverse(l1, l2, x, z, knee_sign):
    """TwoLinkLeg.inverse's joints and reach flag as written before it called the kernel."""
    r = math.hypot(x, z)
    cos_k = (r * r - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    k = (-1.0 if knee_sign < 0 else 1.0) * math.acos(min(max(cos_k, -1.0), 1.0))
    phi = math.atan2(-x, -z)
    h = phi - math.atan2(l2 * math.sin(k), l1 + l2 * math.cos(k))
    return (_old_wrap(h), k), -1.0 <= cos_k <= 1.0


def _old_forward(l1, l2, h, k):
    return (-l1 * math.sin(h) - l2 * math.sin(h + k), -l1 * math.cos(h) - l2 * math.cos(h + k))


def _old_jacobian(l1, l2, h, k):
    c1, s1, c12, s12 = math.cos(h), math.sin(h), math.cos(h + k), math.sin(h + k)
    return (-l1 * c1 - l2 * c12, -l2 * c12, l1 * s1 + l2 * s12, l2 * s12)


def _swing_cases(n, seed):
    """Seeded plans, shapes and phases covering every branch (rise before, descent to and past 1)."""
    rng = np.random.default_rng(seed)
    for i in range(n):
        start = rng.uniform(-0.3, 0.3, 2)
        target = rng.uniform(-0.3, 0.3, 2)
        plan = SwingPlan(start, target, float(max(start[1], target[1]) + rng.uniform(0, 0.1)), 0.0, 1.0)
        shape = SwingShape(
            xfrac=float(rng.uniform(0.5, 1.2)),
            apex_phase=float(rng.uniform(0.1, 0.9)),
            descent_m_per_phase=float(rng.uniform(0.0, 0.5)),
            smooth=bool(i % 3 == 0),
            rise=("sine", "cubic")[i % 2],
        )
        s = float(rng.uniform(-0.2, 1.4))
        s_z = max(s, float(rng.uniform(-0.2, 1.4))) if i % 4 else s
        yield plan, shape, s, s_z


def _flat(plan, shape):
    return (
        float(plan.start_xz[0]), float(plan.start_xz[1]), float(plan.target_xz[0]), float(plan.target_xz[1]),
        plan.apex_z_m, shape.xfrac, shape.apex_phase, shape.descent_m_per_phase, shape.smooth,
        shape.rise == "cubic",
    )  # fmt: skip


def test_swing_point_compiled_uncompiled_and_before_are_bit_for_bit(k, py):
    fast, slow = np.zeros(4), np.zeros(4)
    branches = set()
    for plan, shape, s, s_z in _swing_cases(3000, 0):
        args = _flat(plan, shape)
        assert k.swing_point_kernel(*args, s, s_z, fast) == 0
        py.swing_point_kernel(*args, s, s_z, slow)
        now = swing_point(plan, shape, s, s_z)
        before = _old_swing_point(plan, shape, s, s_z)
        assert np.array_equal(fast, slow) and tuple(slow.tolist()) == now == before, (plan, shape, s, s_z)
        branches.add((shape.smooth, shape.rise, s_z < shape.apex_phase, s_z <= 1.0))
    assert len(branches) == 12  # every branch of z, both of x


def test_two_link_compiled_uncompiled_and_before_are_bit_for_bit(k, py):
    rng = np.random.default_rng(1)
    l1, l2 = 0.2, 0.2
    leg = TwoLinkLeg(l1, l2)
    fast, slow = np.zeros(4), np.zeros(4)
    reach = set()
    import numba

    libm_hypot = numba.njit(lambda x, z: math.hypot(x, z))
    hypot_differs, worst = 0, 0.0
    for i in range(3000):
        x, z = (float(v) for v in rng.uniform(-0.5, 0.5, 2))
        sign = (1.0, -1.0)[i % 2]
        r_fast = k.two_link_inverse(x, z, l1, l2, sign, fast)
        r_slow = py.two_link_inverse(x, z, l1, l2, sign, slow)
        q_before, r_before = _old_inverse(l1, l2, x, z, sign)
        solution = leg.inverse(np.array((x, z)), knee_sign=sign)
        assert r_fast == r_slow == int(r_before) == int(solution.reachable)
        assert tuple(slow[:2].tolist()) == q_before
        if libm_hypot(x, z) == math.hypot(x, z):
            assert np.array_equal(fast[:2], slow[:2]), (x, z, sign)
        else:
            hypot_differs += 1
            worst = max(worst, float(np.max(np.abs(fast[:2] - slow[:2]))))
        assert tuple(solution.q_rad.tolist()) == q_before
        assert tuple(solution.foot_xz_m.tolist()) == _old_forward(l1, l2, *q_before)
        reach.add(r_fast)
        h, kn = (float(v) for v in rng.uniform(-3.0, 3.0, 2))
        k.two_link_forward(h, kn, l1, l2, fast)
        py.two_link_forward(h, kn, l1, l2, slow)
        assert np.array_equal(fast[:2], slow[:2]) and tuple(slow[:2].tolist()) == _old_forward(l1, l2, h, kn)
        k.two_link_jacobian(h, kn, l1, l2, fast)
        py.two_link_jacobian(h, kn, l1, l2, slow)
        assert np.array_equal(fast, slow) and tuple(slow.tolist()) == _old_jacobian(l1, l2, h, kn)
        assert tuple(leg.jacobian(np.array((h, kn))).ravel().tolist()) == _old_jacobian(l1, l2, h, kn)
        a = float(rng.uniform(-20.0, 20.0))
        assert k.wrap_angle(a) == py.wrap_angle(a) == _old_wrap(a)
    assert reach == {0, 1}
    assert hypot_differs < 60 and worst < 1e-12, (hypot_differs, worst)
