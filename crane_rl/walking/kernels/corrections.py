"""The swing-leg reference corrections as kernels (restricted style: :mod:`crane_dynamics.kernels`):
HFCDDPG's quadrant corrector (:class:`crane_rl.walking.hfcddpg.SwingLegCorrection` with a
:class:`~crane_rl.walking.hfcddpg.QuadrantCorrector`) and HFCDDPG-CL's residual
(:class:`crane_rl.walking.residual.ResidualCorrection` with a
:class:`~crane_rl.walking.residual.ResidualPolicy`), both through the constraint layer (eq. 16-17).

The networks are evaluated by :func:`crane_rl.learning.kernels.mlp.mlp_raw` (networks 0-3: the quadrant
correctors of training states 1-4; network 4: the residual policy).
"""

from __future__ import annotations

from crane_rl.learning.kernels.mlp import MAX_WIDTH, mlp_raw

#: The residual policy's network in the packed set: the last, after the four quadrant correctors.
RESIDUAL_NET = 4


def constrain_increment(state, raw, dq, low, high):
    """:func:`crane_rl.learning.constraint_layer.constrain_increment_np` for one joint: ``raw`` clipped to
    ``±dq``, then ``state + increment`` to ``[low, high]``; the increment [rad] (NaN stays NaN, as in
    numpy)."""
    if raw != raw:
        return raw
    limited = raw if raw > -dq else -dq
    limited = dq if dq < limited else limited
    x = state + limited
    x = low if low > x else x
    x = high if high < x else x
    return x - state


def quadrant_state(d_hip, d_knee):
    """The training state (1-4) of a swing-leg deviation's quadrant
    (:func:`crane_rl.walking.hfcddpg.quadrant_of`)."""
    if d_hip >= 0.0:
        return 1 if d_knee >= 0.0 else 4
    return 2 if d_knee >= 0.0 else 3


def correct_swing_leg(
    weights, layout, obs_scale, dq_max, lower, upper, joints, hip_w, q_ref, command, increment, scratch
):
    """HFCDDPG's corrected reference: ``command`` = ``q_ref`` with the swing leg (``hip_w``,
    ``hip_w + 1``) moved by the constrained increment of its quadrant's corrector (into ``increment``,
    2) [rad]; returns 0.

    Args:
        weights, layout, obs_scale, dq_max: the packed networks.
        lower, upper: joint limits q1..q4 [rad].
        joints: ``(pitch, q1..q4)`` [rad].
        scratch: ``4 + 2 MAX_WIDTH`` floats.
    """
    d = scratch[0:2]
    raw = scratch[2:4]
    for k in range(2):
        d[k] = joints[1 + hip_w + k] - q_ref[hip_w + k]
    net = quadrant_state(d[0], d[1]) - 1
    mlp_raw(
        weights, layout, obs_scale, dq_max, net, d, raw, scratch[4 : 4 + MAX_WIDTH],
        scratch[4 + MAX_WIDTH : 4 + 2 * MAX_WIDTH],
    )  # fmt: skip
    for j in range(4):
        command[j] = q_ref[j]
    for k in range(2):
        ref = q_ref[hip_w + k]
        low = lower[hip_w + k] - ref + d[k]
        high = upper[hip_w + k] - ref + d[k]
        increment[k] = constrain_increment(d[k], raw[k], dq_max[net, k], low, high)
        command[hip_w + k] = ref + increment[k]
    return 0


def residual_decision_due(period_ticks, ticks, last_stance, stance):
    """:meth:`ResidualCorrection.decision_due <crane_rl.walking.residual.ResidualCorrection.decision_due>`:
    a new decision every ``period_ticks`` ticks, and when the swing leg changes (``last_stance`` -1: none
    yet)."""
    return stance != last_stance or ticks % period_ticks == 0
