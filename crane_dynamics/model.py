"""Loading the CRANE model from ``urdf/crane.urdf`` into Pinocchio.

Two models are built from the same URDF:

* the **floating** model: a composite root ``PX, PZ, RY`` at the hip, so ``q = (x, z, pitch, q1..q4)``
  with ``nq = nv = 7`` and plain vectors (no Lie-group bookkeeping);
* the **pinned** (stance-rooted) model: a 5-DoF chain rooted at the stance foot, with coordinates
  ``(stance shank absolute angle, -stance knee, -stance hip, swing hip, swing knee)``. It is an exact ODE
  for single support; one model serves both legs by relabelling (see :mod:`crane_dynamics.coordinates`).

Joint order everywhere: q1 left hip, q2 left knee, q3 right hip, q4 right knee.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pinocchio as pin

from crane_dynamics.exceptions import ModelError

JOINT_NAMES: tuple[str, str, str, str] = ("left_hip", "left_knee", "right_hip", "right_knee")
FOOT_FRAMES: tuple[str, str] = ("left_foot", "right_foot")
GRAVITY_MPS2 = 9.81


def default_urdf_path() -> Path:
    """Path of the shipped ``crane.urdf`` (source tree first, then the installed data files)."""
    candidates = [
        Path(__file__).resolve().parent.parent / "urdf" / "crane.urdf",
        Path(sys.prefix) / "share" / "crane" / "urdf" / "crane.urdf",
    ]
    for path in candidates:
        if path.is_file():
            return path
    raise ModelError(f"crane.urdf not found; looked in: {', '.join(str(p) for p in candidates)}")


def planar_root_joint() -> pin.JointModelComposite:
    """Composite root joint ``PX, PZ, RY``: sagittal-plane floating base with plain coordinates."""
    root = pin.JointModelComposite()
    root.addJoint(pin.JointModelPX())
    root.addJoint(pin.JointModelPZ())
    root.addJoint(pin.JointModelRY())
    return root


def _check_urdf_file(path: Path) -> None:
    if not path.is_file():
        raise ModelError(f"URDF file not found: {path}")
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise ModelError(f"URDF {path} is not valid XML: {err}") from err
    if root.tag != "robot":
        raise ModelError(f"URDF {path} has root element <{root.tag}>, expected <robot>")
    joints = {j.get("name"): j for j in root.findall("joint")}
    missing = [n for n in JOINT_NAMES if n not in joints]
    if missing:
        raise ModelError(
            f"URDF {path} lacks {', '.join(missing)}; a CRANE model needs joints {', '.join(JOINT_NAMES)}"
        )
    links = {link.get("name") for link in root.findall("link")}
    children = {j.find("child").get("link") for j in joints.values() if j.find("child") is not None}
    roots = sorted(links - children)
    if len(roots) != 1:
        raise ModelError(f"URDF {path} must have exactly one root link, found {roots or 'none'}")
    # urdfdom reads an unparsable number as 0 and only prints to stderr: check the numbers here.
    numeric = {
        "mass": ("value",),
        "inertia": ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"),
        "limit": ("lower", "upper", "effort", "velocity"),
    }
    for owner in [*root.findall("link"), *root.findall("joint")]:
        for element in owner.iter():
            for attribute in numeric.get(element.tag, ()):
                text = element.get(attribute)
                try:
                    finite = text is None or math.isfinite(float(text))
                except ValueError:
                    finite = False
                if not finite:
                    raise ModelError(
                        f"URDF {path}: {owner.tag} {owner.get('name')!r}: "
                        f'<{element.tag} {attribute}="{text}"> is not a finite number'
                    )


def load_floating_model(urdf_path: str | Path | None = None) -> pin.Model:
    """Load the floating planar model (nq = nv = 7).

    Args:
        urdf_path: URDF file; the shipped ``crane.urdf`` when None.

    Returns:
        Pinocchio model with gravity (0, 0, -9.81) [m/s^2] and configuration ``(x, z, pitch, q1..q4)``.

    Raises:
        ModelError: the file is missing or malformed, or lacks the CRANE joints and foot frames.
    """
    path = Path(urdf_path) if urdf_path is not None else default_urdf_path()
    _check_urdf_file(path)
    try:
        model = pin.buildModelFromUrdf(str(path), planar_root_joint())
    except (RuntimeError, ValueError) as err:
        raise ModelError(f"Pinocchio could not build a model from {path}: {err}") from err
    missing = [n for n in JOINT_NAMES if not model.existJointName(n)]
    missing += [f for f in FOOT_FRAMES if not model.existFrame(f)]
    if missing:
        raise ModelError(
            f"URDF {path} lacks {', '.join(missing)}; a CRANE model needs joints {', '.join(JOINT_NAMES)} "
            f"and foot frames {', '.join(FOOT_FRAMES)}"
        )
    if model.nq != 7 or model.nv != 7:
        raise ModelError(
            f"URDF {path} gives nq={model.nq}, nv={model.nv}; expected a 4-joint planar biped (7)"
        )
    check_planar_structure(model, path)
    model.gravity.linear = np.array([0.0, 0.0, -GRAVITY_MPS2])
    return model


#: Tolerance of the structural checks (rotations, off-axis offsets) [m, -].
STRUCTURE_TOLERANCE = 1e-9


def check_planar_structure(model: pin.Model, path: Path | str = "the URDF") -> None:
    """Refuse a floating model that the planar chain cannot represent.

    The simulator's pinned chain and the planar kinematics assume: every CRANE joint is revolute about +y
    (Pinocchio's ``JointModelRY``: ``<axis xyz="0 1 0"/>``), each hip hangs from the root, each knee
    from its hip, each foot frame from its knee; the hips sit at the root's origin, and every other joint
    and foot frame sits straight below its parent joint along -z, unrotated; every link's centre of mass
    lies on its link's z axis. A knee turning about x, a prismatic knee, a tilted or offset joint would
    load and then be simulated as if it were none of these.

    Raises:
        ModelError: naming the joint or frame, what it is, and what the planar model needs.
    """
    tol = STRUCTURE_TOLERANCE
    root = model.getJointId("root_joint") if model.existJointName("root_joint") else 1
    for side in ("left", "right"):
        hip, knee = model.getJointId(f"{side}_hip"), model.getJointId(f"{side}_knee")
        for name, jid, parent in ((f"{side}_hip", hip, root), (f"{side}_knee", knee, hip)):
            kind = model.joints[jid].shortname()
            if kind != "JointModelRY":
                raise ModelError(
                    f"URDF {path}: joint {name} is a {kind.removeprefix('JointModel')} joint; the planar "
                    'CRANE model needs a revolute joint about +y (type="revolute", <axis xyz="0 1 0"/>)'
                )
            if model.parents[jid] != parent:
                raise ModelError(
                    f"URDF {path}: joint {name} hangs from {model.names[model.parents[jid]]}; the planar "
                    f"CRANE model needs it on {model.names[parent]}"
                )
        foot = model.frames[model.getFrameId(f"{side}_foot")]
        if foot.parentJoint != knee:
            raise ModelError(
                f"URDF {path}: frame {side}_foot is on joint {model.names[foot.parentJoint]}; the planar "
                f"CRANE model needs it at the end of the shank, on {side}_knee"
            )
        for name, placement, below in (
            (f"joint {side}_hip", model.jointPlacements[hip], False),
            (f"joint {side}_knee", model.jointPlacements[knee], True),
            (f"frame {side}_foot", foot.placement, True),
        ):
            offset = placement.translation
            rotated = not np.allclose(placement.rotation, np.eye(3), rtol=0.0, atol=tol)
            off_axis = abs(offset[0]) > tol or abs(offset[1]) > tol
            wrong_z = (offset[2] >= -tol) if below else (abs(offset[2]) > tol)
            if rotated or off_axis or wrong_z:
                where = "below its parent joint along -z" if below else "at the root's origin"
                raise ModelError(
                    f"URDF {path}: {name} is placed at xyz={offset.round(6).tolist()}"
                    f"{' with a rotation' if rotated else ''}; the planar CRANE model needs it {where}, "
                    'with rpy="0 0 0"'
                )
        for name, jid in ((f"{side}_hip", hip), (f"{side}_knee", knee)):
            lever = model.inertias[jid].lever
            if abs(lever[0]) > tol or abs(lever[1]) > tol:
                raise ModelError(
                    f"URDF {path}: the link moved by joint {name} has its centre of mass at "
                    f"xyz={lever.round(6).tolist()}; the planar CRANE model needs it on the link's z axis "
                    "(x = y = 0)"
                )
    lever = model.inertias[root].lever
    if abs(lever[0]) > tol or abs(lever[1]) > tol:
        raise ModelError(
            f"URDF {path}: the torso's centre of mass is at xyz={lever.round(6).tolist()}; the planar CRANE "
            "model needs it on the torso's z axis (x = y = 0)"
        )


@dataclass(frozen=True)
class LinkParameters:
    """One link's planar parameters.

    Attributes:
        mass_kg: mass [kg].
        length_m: joint-to-joint (or joint-to-foot) length [m].
        com_m: distance of the COM from the proximal joint along the link axis [m].
        inertia_kgm2: in-plane inertia about the COM [kg m^2].
    """

    mass_kg: float
    length_m: float
    com_m: float
    inertia_kgm2: float


@dataclass(frozen=True)
class CraneParameters:
    """Planar parameters of CRANE as read from the URDF (Table 2 of the paper for the shipped file)."""

    torso: LinkParameters
    thigh: LinkParameters
    shank: LinkParameters
    lower_limits_rad: np.ndarray  # (4,) q1..q4
    upper_limits_rad: np.ndarray  # (4,)
    effort_limits_nm: np.ndarray  # (4,)
    velocity_limits_radps: np.ndarray  # (4,)

    @property
    def total_mass_kg(self) -> float:
        """Total mass [kg]."""
        return self.torso.mass_kg + 2.0 * (self.thigh.mass_kg + self.shank.mass_kg)

    @property
    def leg_length_m(self) -> float:
        """Straight-leg length hip to foot [m]."""
        return self.thigh.length_m + self.shank.length_m


def parameters_from_model(model: pin.Model) -> CraneParameters:
    """Read link masses, lengths, COMs, inertias and limits from a floating CRANE model.

    The legs must be identical (one pinned model serves both by relabelling).
    """

    def link(joint_name: str, child_joint_or_frame: str) -> LinkParameters:
        jid = model.getJointId(joint_name)
        inertia = model.inertias[jid]
        if model.existJointName(child_joint_or_frame):
            length = -model.jointPlacements[model.getJointId(child_joint_or_frame)].translation[2]
        else:
            length = -model.frames[model.getFrameId(child_joint_or_frame)].placement.translation[2]
        return LinkParameters(
            mass_kg=float(inertia.mass),
            length_m=float(length),
            com_m=float(-inertia.lever[2]),
            inertia_kgm2=float(inertia.inertia[1, 1]),
        )

    torso_inertia = model.inertias[model.getJointId("root_joint")]
    thigh = link("left_hip", "left_knee")
    shank = link("left_knee", "left_foot")
    if (thigh, shank) != (link("right_hip", "right_knee"), link("right_knee", "right_foot")):
        raise ModelError("left and right legs differ; the pinned model assumes identical legs")
    # The torso length is not a joint distance; the URDF stores it as the visual box height (2 x COM).
    torso = LinkParameters(
        mass_kg=float(torso_inertia.mass),
        length_m=float(2.0 * torso_inertia.lever[2]),
        com_m=float(torso_inertia.lever[2]),
        inertia_kgm2=float(torso_inertia.inertia[1, 1]),
    )
    idx = [model.joints[model.getJointId(n)].idx_q for n in JOINT_NAMES]
    params = CraneParameters(
        torso=torso,
        thigh=thigh,
        shank=shank,
        lower_limits_rad=np.array(model.lowerPositionLimit[idx]),
        upper_limits_rad=np.array(model.upperPositionLimit[idx]),
        effort_limits_nm=np.array(model.effortLimit[idx]),
        velocity_limits_radps=np.array(model.velocityLimit[idx]),
    )
    check_parameters(params)
    return params


def check_parameters(params: CraneParameters) -> None:
    """Refuse parameters no physical CRANE has: every mass and length finite and > 0, every COM on its
    link, every inertia finite and >= 0, every joint range finite with lower < upper, every effort and
    velocity limit finite and > 0.

    Raises:
        ModelError: naming the first bad value and what would be valid.
    """
    for name, link in (("torso", params.torso), ("thigh", params.thigh), ("shank", params.shank)):
        if not (math.isfinite(link.mass_kg) and link.mass_kg > 0):
            raise ModelError(f"{name} mass must be a finite number > 0 [kg], got {link.mass_kg}")
        if not (math.isfinite(link.length_m) and link.length_m > 0):
            raise ModelError(f"{name} length must be a finite number > 0 [m], got {link.length_m}")
        if not (math.isfinite(link.com_m) and 0 <= link.com_m <= link.length_m):
            raise ModelError(
                f"{name} centre of mass must lie on the link, in [0, {link.length_m:g}] m, got {link.com_m}"
            )
        if not (math.isfinite(link.inertia_kgm2) and link.inertia_kgm2 >= 0):
            raise ModelError(f"{name} inertia must be a finite number >= 0 [kg m^2], got {link.inertia_kgm2}")
    lower, upper = params.lower_limits_rad, params.upper_limits_rad
    for i, joint in enumerate(JOINT_NAMES):
        if not (math.isfinite(lower[i]) and math.isfinite(upper[i]) and lower[i] < upper[i]):
            raise ModelError(
                f"joint {joint}: limits must be finite with lower < upper [rad], got [{lower[i]}, {upper[i]}]"
            )
        for kind, value, unit in (
            ("effort", params.effort_limits_nm[i], "N m"),
            ("velocity", params.velocity_limits_radps[i], "rad/s"),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ModelError(
                    f"joint {joint}: {kind} limit must be a finite number > 0 [{unit}], got {value}"
                )


def _inertia(mass: float, com_z: float, iyy: float) -> pin.Inertia:
    return pin.Inertia(mass, np.array([0.0, 0.0, com_z]), np.diag([iyy, iyy, iyy]))


def build_pinned_model(params: CraneParameters) -> pin.Model:
    """Build the 5-DoF stance-rooted chain for single support.

    Coordinates ``qp = (a, b, c, d, e)``:
    ``a`` absolute angle of the stance shank (the unactuated point-foot pivot), ``b = -stance knee``,
    ``c = -stance hip``, ``d = swing hip``, ``e = swing knee``. All rotations are about +y; the stance
    shank and thigh extend along +z from their proximal (lower) joint, the torso along +z from the hip,
    the swing leg along -z from the hip.

    Frames: ``hip``, ``swing_foot``, ``stance_knee``, ``swing_knee``, ``torso_top``.
    """
    model = pin.Model()
    model.name = "crane_pinned"
    model.gravity.linear = np.array([0.0, 0.0, -GRAVITY_MPS2])
    th, sh, to = params.thigh, params.shank, params.torso
    eye = pin.SE3.Identity()

    def up(z: float) -> pin.SE3:
        return pin.SE3(np.eye(3), np.array([0.0, 0.0, z]))

    j_pivot = model.addJoint(0, pin.JointModelRY(), eye, "stance_pivot")
    # Stance shank: COM at (length - com) above the foot, since com_m is measured from the knee.
    model.appendBodyToJoint(j_pivot, _inertia(sh.mass_kg, sh.length_m - sh.com_m, sh.inertia_kgm2), eye)
    j_knee = model.addJoint(j_pivot, pin.JointModelRY(), up(sh.length_m), "stance_knee")
    model.appendBodyToJoint(j_knee, _inertia(th.mass_kg, th.length_m - th.com_m, th.inertia_kgm2), eye)
    j_hip = model.addJoint(j_knee, pin.JointModelRY(), up(th.length_m), "stance_hip")
    model.appendBodyToJoint(j_hip, _inertia(to.mass_kg, to.com_m, to.inertia_kgm2), eye)
    j_swing_hip = model.addJoint(j_hip, pin.JointModelRY(), eye, "swing_hip")
    model.appendBodyToJoint(j_swing_hip, _inertia(th.mass_kg, -th.com_m, th.inertia_kgm2), eye)
    j_swing_knee = model.addJoint(j_swing_hip, pin.JointModelRY(), up(-th.length_m), "swing_knee")
    model.appendBodyToJoint(j_swing_knee, _inertia(sh.mass_kg, -sh.com_m, sh.inertia_kgm2), eye)
    for name, parent, placement in (
        ("stance_knee", j_knee, eye),
        ("hip", j_hip, eye),
        ("torso_top", j_hip, up(to.length_m)),
        ("swing_knee", j_swing_knee, eye),
        ("swing_foot", j_swing_knee, up(-sh.length_m)),
    ):
        model.addFrame(pin.Frame(name, parent, placement, pin.FrameType.OP_FRAME))
    return model


@dataclass(frozen=True)
class CraneModel:
    """Everything loaded from one URDF: floating model, pinned model and planar parameters."""

    floating: pin.Model
    pinned: pin.Model
    params: CraneParameters
    urdf_path: Path


def load_crane(urdf_path: str | Path | None = None) -> CraneModel:
    """Load the floating model, its parameters and the matching pinned model.

    Args:
        urdf_path: URDF file; the shipped ``crane.urdf`` when None.
    """
    path = Path(urdf_path) if urdf_path is not None else default_urdf_path()
    floating = load_floating_model(path)
    params = parameters_from_model(floating)
    return CraneModel(floating=floating, pinned=build_pinned_model(params), params=params, urdf_path=path)


@lru_cache(maxsize=1)
def default_crane() -> CraneModel:
    """The shipped model, loaded once per process."""
    return load_crane()
