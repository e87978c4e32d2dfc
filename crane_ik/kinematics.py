"""Sagittal-plane foot kinematics over any Pinocchio model: position (x, z) and its 2×n Jacobian.

A :class:`FootKinematics` maps a subset of a model's 1-DoF joints, ``q ∈ R^n`` [rad], to the position of a
foot frame relative to the origin of an optional base frame, in world axes:

    p(q) = (x, z) = S (o_foot(q) − o_base(q))                                  [m]
    J(q) = ∂p/∂q = S (J_foot(q) − J_base(q))[:, joints]                        [m/rad]

with ``S`` selecting the world x and z rows and ``J_·`` Pinocchio's ``LOCAL_WORLD_ALIGNED`` frame Jacobians
(linear part: the velocity of the frame origin in world axes). Every other coordinate is held at a
reference configuration (for CRANE: the torso pitch, which sets the world axes relative to the hip).

The CRANE factories give the two problems of the paper's §3.2:

* :func:`crane_swing_foot_from_hip`: swing foot relative to the hip, joints (swing hip, swing knee);
* :func:`crane_swing_foot_from_stance_foot`: swing foot relative to the stance foot, joints q1..q4.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from crane_dynamics.limits import JointLimits
from crane_dynamics.model import JOINT_NAMES, default_crane
from crane_ik.exceptions import InvalidConfigurationError, KinematicsError

#: Index of the torso pitch in CRANE's floating configuration ``(x, z, pitch, q1..q4)``.
CRANE_PITCH_INDEX = 2


class FootKinematics:
    """Foot position (x, z) [m] and Jacobian [m/rad] over a joint subset of a Pinocchio model.

    The object owns one ``pin.Data`` and one full configuration buffer; it is not thread-safe but is
    cheap to call repeatedly (one ``computeJointJacobians`` per evaluation).

    Args:
        model: any Pinocchio model.
        foot_frame: name of the foot frame (the end effector).
        joint_names: the 1-DoF joints the IK moves, in the order of ``q``.
        base_frame: frame whose origin the position is measured from; the world origin when None.
        q_reference: full configuration (``model.nq``) for the coordinates not in ``joint_names``;
            ``pin.neutral(model)`` when None.

    Raises:
        KinematicsError: a frame or joint is missing, or a joint is not 1-DoF.
    """

    def __init__(
        self,
        model: pin.Model,
        foot_frame: str,
        joint_names: Sequence[str],
        base_frame: str | None = None,
        q_reference: np.ndarray | None = None,
    ) -> None:
        for frame in (foot_frame, base_frame):
            if frame is not None and not model.existFrame(frame):
                names = ", ".join(f.name for f in model.frames)
                raise KinematicsError(f"model {model.name!r} has no frame {frame!r}; frames: {names}")
        if len(joint_names) == 0:
            raise KinematicsError("joint_names is empty; name at least one 1-DoF joint")
        idx_q, idx_v = [], []
        for name in joint_names:
            if not model.existJointName(name):
                names = ", ".join(model.names[1:])
                raise KinematicsError(f"model {model.name!r} has no joint {name!r}; joints: {names}")
            joint = model.joints[model.getJointId(name)]
            if joint.nq != 1 or joint.nv != 1:
                raise KinematicsError(f"joint {name!r} has nq={joint.nq}, nv={joint.nv}; only 1-DoF joints")
            idx_q.append(joint.idx_q)
            idx_v.append(joint.idx_v)
        self.model = model
        self.data = model.createData()
        self.foot_frame = foot_frame
        self.base_frame = base_frame
        self.joint_names: tuple[str, ...] = tuple(joint_names)
        self._foot_id = model.getFrameId(foot_frame)
        self._base_id = model.getFrameId(base_frame) if base_frame is not None else None
        self._idx_q = np.array(idx_q, dtype=int)
        self._idx_v = np.array(idx_v, dtype=int)
        # Consecutive joints (the usual case) are addressed by slices: views instead of fancy indexing.
        if np.array_equal(self._idx_q, np.arange(idx_q[0], idx_q[0] + len(idx_q))):
            self._idx_q = slice(idx_q[0], idx_q[0] + len(idx_q))
        if np.array_equal(self._idx_v, np.arange(idx_v[0], idx_v[0] + len(idx_v))):
            self._idx_v = slice(idx_v[0], idx_v[0] + len(idx_v))
        self._q_full = pin.neutral(model)
        if q_reference is not None:
            self.set_reference_configuration(q_reference)

    @property
    def n_joints(self) -> int:
        """Number of joints the IK moves."""
        return len(self.joint_names)

    def set_reference_configuration(self, q_reference: np.ndarray) -> None:
        """Set the full configuration (``model.nq``) used for the coordinates the IK does not move."""
        q = np.asarray(q_reference, dtype=float)
        if q.shape != (self.model.nq,) or not np.all(np.isfinite(q)):
            raise InvalidConfigurationError(
                f"q_reference must be {self.model.nq} finite values, got shape {q.shape}: {q}"
            )
        keep = self._q_full[self._idx_q].copy()
        self._q_full = q.copy()
        self._q_full[self._idx_q] = keep

    def full_configuration(self, q_rad: np.ndarray) -> np.ndarray:
        """The full model configuration for joint values ``q_rad`` [rad] (a copy)."""
        q_full = self._q_full.copy()
        q_full[self._idx_q] = q_rad
        return q_full

    def joint_limits(self) -> JointLimits:
        """The model's position limits of the IK joints [rad]."""
        return JointLimits(
            lower_rad=np.array(self.model.lowerPositionLimit[self._idx_q]),
            upper_rad=np.array(self.model.upperPositionLimit[self._idx_q]),
        )

    def position(self, q_rad: np.ndarray) -> np.ndarray:
        """Foot position ``p(q) = (x, z)`` [m] relative to the base-frame origin, world axes."""
        self._q_full[self._idx_q] = q_rad
        pin.framesForwardKinematics(self.model, self.data, self._q_full)
        p = self.data.oMf[self._foot_id].translation
        if self._base_id is not None:
            p = p - self.data.oMf[self._base_id].translation
        return np.array((p[0], p[2]))

    def position_and_jacobian(self, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Foot position (x, z) [m] and Jacobian ``J = ∂p/∂q`` (2×n) [m/rad] in one kinematics pass."""
        model, data = self.model, self.data
        self._q_full[self._idx_q] = q_rad
        pin.computeJointJacobians(model, data, self._q_full)
        pin.updateFramePlacement(model, data, self._foot_id)
        jac = pin.getFrameJacobian(model, data, self._foot_id, pin.LOCAL_WORLD_ALIGNED)
        p = data.oMf[self._foot_id].translation.copy()
        if self._base_id is not None:
            pin.updateFramePlacement(model, data, self._base_id)
            jac = jac - pin.getFrameJacobian(model, data, self._base_id, pin.LOCAL_WORLD_ALIGNED)
            p = p - data.oMf[self._base_id].translation
        return p[0:3:2], jac[0:3:2, self._idx_v]

    def __repr__(self) -> str:
        base = self.base_frame or "world"
        return (
            f"FootKinematics({self.model.name!r}, foot={self.foot_frame!r}, base={base!r}, "
            f"joints={self.joint_names})"
        )


def _crane_other_leg(swing_leg: str) -> str:
    if swing_leg not in ("left", "right"):
        raise KinematicsError(f"swing_leg must be 'left' or 'right', got {swing_leg!r}")
    return "left" if swing_leg == "right" else "right"


def _crane_reference(model: pin.Model, torso_pitch_rad: float) -> np.ndarray:
    q = np.zeros(model.nq)
    q[CRANE_PITCH_INDEX] = torso_pitch_rad
    return q


def crane_swing_foot_from_hip(
    swing_leg: str = "right", torso_pitch_rad: float = 0.0, model: pin.Model | None = None
) -> FootKinematics:
    """CRANE swing foot relative to the hip, joints (swing hip, swing knee) [rad].

    The floating root sits at the hip, so with the root at the origin the world position of the foot
    is its position relative to the hip. With ``torso_pitch_rad = 0`` world and torso axes coincide and
    ``p = (−l1 sin q_h − l2 sin(q_h + q_k), −l1 cos q_h − l2 cos(q_h + q_k))`` [m].

    Args:
        swing_leg: "right" (the paper's q3, q4) or "left" (q1, q2).
        torso_pitch_rad: torso pitch held fixed [rad]; targets are then in world axes.
        model: floating CRANE model; the shipped one when None.
    """
    _crane_other_leg(swing_leg)
    model = default_crane().floating if model is None else model
    kin = FootKinematics(model, f"{swing_leg}_foot", (f"{swing_leg}_hip", f"{swing_leg}_knee"))
    kin.set_reference_configuration(_crane_reference(model, torso_pitch_rad))
    return kin


def crane_swing_foot_from_stance_foot(
    swing_leg: str = "right", torso_pitch_rad: float = 0.0, model: pin.Model | None = None
) -> FootKinematics:
    """CRANE swing foot relative to the stance foot, joints q1..q4 (the paper's order) [rad].

    Args:
        swing_leg: "right" (stance on the left foot) or "left".
        torso_pitch_rad: torso pitch held fixed [rad]; positions are in world axes.
        model: floating CRANE model; the shipped one when None.
    """
    stance = _crane_other_leg(swing_leg)
    model = default_crane().floating if model is None else model
    kin = FootKinematics(model, f"{swing_leg}_foot", JOINT_NAMES, base_frame=f"{stance}_foot")
    kin.set_reference_configuration(_crane_reference(model, torso_pitch_rad))
    return kin
