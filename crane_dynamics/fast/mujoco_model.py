"""CRANE as MuJoCo models (MJCF text), written from the same Pinocchio model as crane's own dynamics.

One body writer serves two models:

* :func:`mjcf`: the **pinned chain** (the stance-rooted 5-DoF model), the outside anchor of
  ``crane sim-bench`` (MuJoCo's RK4 on the same chain; its mass matrix is tested equal to ``pin.crba``).
  The stance pivot is a hinge at the world origin and contact is disabled: the benchmark row measures
  MuJoCo's integrator and a numpy PD on the single-support chain.
* :func:`walker_mjcf`: the **floating robot of** ``urdf/crane.urdf`` **on a terrain**, the model of
  ``crane walk --engine mujoco``. Its floating base is crane's: a slide along x, a slide along z and a
  hinge about y at the hip, in that order, so ``qpos = qvel-space = (x, z, pitch, q1..q4)`` exactly as the
  Pinocchio floating model's ``q`` (PX, PZ, RY root); the tests hold the mass matrix, the bias forces
  (``pin.nonLinearEffects``) and the foot positions to Pinocchio's to 1e-12. The four joints have
  limited motors (the URDF's effort limits) and no position limits (crane's simulator does not enforce
  them either: the metrics count excursions).

Contact geometry of the walker model (:func:`terrain_boxes`):

* **Feet**: a sphere of radius ``foot_radius_m`` (3 mm) centred on each foot frame, with a site of the
  same name there.
* **Terrain**: every supporting segment of the terrain (flat ground, stair treads, stones, the start and
  run-out platforms) is a box whose top is lowered by the foot radius and whose sides facing a lower
  neighbour or a gap are moved inwards by it (it reaches the same distance into a higher neighbour): the
  terrain *eroded* by the foot sphere. The sphere then touches a box exactly where the foot frame, a
  point, touches crane's terrain (tops, risers, stone sides), up to a rounding of radius
  ``foot_radius_m`` at the outer edges. Gaps have no floor.
* **Links**: capsules on the torso, thighs and shanks (the URDF's visual radii), so a knee, shank, thigh
  or torso on the ground is a contact and a fall can be told. The shank capsule stops
  ``shank_clearance_m`` above the foot, so it does not touch the ground beside a standing foot.
  Robot geoms collide with the terrain only (``contype``/``conaffinity``), not with each other.

Friction is Coulomb ``mu`` (sliding only, ``condim 3``) on an elliptic cone; every contact has the
config's ``solref`` / ``solimp`` (:class:`MujocoConfig`: by default a 1 ms, twice critically damped
contact, the stiffest MuJoCo integrates stably at 0.5 ms steps).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import pinocchio as pin

from crane_dynamics.config_paths import Range, check_ranges
from crane_dynamics.exceptions import ModelError
from crane_dynamics.fast.codegen import _y_rotation_angle, planar_chain

#: MuJoCo integrators a walk may use (``implicitfast`` is the default: stable with stiff contacts).
MUJOCO_INTEGRATORS = ("implicitfast", "implicit", "Euler", "RK4")
#: Friction cones MuJoCo offers.
MUJOCO_CONES = ("elliptic", "pyramidal")

#: Capsule radii of the links [m]: the URDF's visual cylinders (thigh 0.02, shank 0.015) and half the
#: torso box's 0.06 m depth.
TORSO_RADIUS_M = 0.03
THIGH_RADIUS_M = 0.02
SHANK_RADIUS_M = 0.015
#: Terrain boxes reach this far below the lowest support [m], and this far beyond the first and last
#: height change along x [m] (a 1000-step walk covers ≈ 350 m).
TERRAIN_DEPTH_M = 1.0
TERRAIN_REACH_M = 1000.0

# Collision bits: robot geoms collide with the terrain only.
_ROBOT_BITS = 'contype="1" conaffinity="2"'
_TERRAIN_BITS = 'contype="2" conaffinity="1"'


@dataclass(frozen=True)
class MujocoConfig:
    """Settings of the MuJoCo walker model and of stepping it (``crane walk --engine mujoco``).

    Attributes:
        timestep_s: MuJoCo's time step [s]; the control period must be a whole number of them (the
            walker's torque is held over the period, as in crane's simulator).
        integrator: MuJoCo integrator (:data:`MUJOCO_INTEGRATORS`).
        cone: friction cone (:data:`MUJOCO_CONES`).
        solref_timeconst_s: contact ``solref[0]``, the time constant of the soft contact's
            spring-damper [s]; MuJoCo raises anything below twice the time step to that. The default,
            1 ms, is that floor at 0.5 ms steps: the stiffest contact MuJoCo integrates stably, the
            nearest to crane's rigid impact (measured on the flat HF walk's first three touchdowns: the
            hip's forward speed drops 0.642 -> 0.468, 0.766 -> 0.494, 0.942 -> 0.588 m/s against the
            rigid impact's 0.648 -> 0.450, 0.770 -> 0.488, 0.953 -> 0.597; at 4 ms it drops only to
            0.566, 0.650, 0.780: the softer landing lasts long enough for the joint controller to push
            through it).
        solref_dampratio: contact ``solref[1]``, its damping ratio [-] (1: critically damped; the
            default 2 keeps the 1 ms contact from bouncing: the flat HF walk's feet were airborne 91 ms
            over 20 steps at 1, none at 2).
        solimp_dmin, solimp_dmax: contact ``solimp[0:2]``, the impedance at zero and at full
            penetration [-] (closer to 1: harder contact).
        solimp_width_m: contact ``solimp[2]``, the penetration over which the impedance goes from
            ``dmin`` to ``dmax`` [m].
        foot_radius_m: radius of the sphere on each foot frame [m]; the terrain is eroded by it so the
            foot frame is the contact point.
        link_collisions: capsules on the torso, thighs and shanks collide with the terrain (a knee or
            the body on the ground is a fall).
        shank_clearance_m: the shank capsule ends this far above the foot frame [m].
        min_swing_time_s: a touchdown counts only this long after the last one [s] (besides the swing
            foot having risen ``SimConfig.arm_height_m`` above the terrain): a guard against a swing
            foot that brushes the ground right after lifting off.
        landing_settle_speed_mps: None (default): the legs swap (the walker's touchdown) at the end of
            the control period in which the swing foot's contact became active. A speed [m/s]: they
            swap at the end of the first period from then on in which the landing foot moves slower
            than it (the soft impact is over), at most ``max_landing_time_s`` later; meanwhile the
            walker still runs its swing step.
        max_landing_time_s: the longest wait for ``landing_settle_speed_mps`` [s].
        stick_speed_mps: a foot in contact slower than this along the ground sticks, a faster one
            slides [m/s] (MuJoCo's regularised friction lets a sticking foot creep at mm/s).
    """

    timestep_s: float = 5e-4
    integrator: str = "implicitfast"
    cone: str = "elliptic"
    solref_timeconst_s: float = 0.001
    solref_dampratio: float = 2.0
    solimp_dmin: float = 0.95
    solimp_dmax: float = 0.99
    solimp_width_m: float = 0.001
    foot_radius_m: float = 0.003
    link_collisions: bool = True
    shank_clearance_m: float = 0.05
    min_swing_time_s: float = 0.05
    landing_settle_speed_mps: float | None = None
    max_landing_time_s: float = 0.01
    stick_speed_mps: float = 0.01

    RANGES: ClassVar[dict[str, Range]] = {
        "timestep_s": Range(1e-5, 1e-3, why="s; a whole number of steps per control period"),
        "solref_timeconst_s": Range(
            1e-4, 0.05, why="s; MuJoCo raises a value below twice the time step to that"
        ),
        "solref_dampratio": Range(0.1, 10.0, why="1 is critically damped"),
        "solimp_dmin": Range(0.0, 1.0, lo_open=True, hi_open=True, why="impedance at zero penetration"),
        "solimp_dmax": Range(0.0, 1.0, lo_open=True, hi_open=True, why="impedance at full penetration"),
        "solimp_width_m": Range(0.0, 0.05, lo_open=True, why="m of penetration"),
        "foot_radius_m": Range(1e-4, 0.02, why="m; crane's feet are points, a few mm is a point"),
        "shank_clearance_m": Range(0.0, 0.25, why="m; the shank is 0.3 m long"),
        "min_swing_time_s": Range(0.0, 0.5, why="s; a step takes 0.3-0.5 s"),
        "landing_settle_speed_mps": Range(
            0.0, 1.0, lo_open=True, why="m/s; a landing foot meets the ground at 0.5-0.8 m/s"
        ),
        "max_landing_time_s": Range(0.0, 0.1, why="s; a soft landing takes a few ms"),
        "stick_speed_mps": Range(0.0, 1.0, why="m/s"),
    }

    def __post_init__(self) -> None:
        check_ranges(self)
        if self.integrator not in MUJOCO_INTEGRATORS:
            raise ValueError(
                f"unknown MuJoCo integrator {self.integrator!r}; valid: {', '.join(MUJOCO_INTEGRATORS)}"
            )
        if self.cone not in MUJOCO_CONES:
            raise ValueError(f"unknown MuJoCo cone {self.cone!r}; valid: {', '.join(MUJOCO_CONES)}")
        if self.solimp_dmin > self.solimp_dmax:
            raise ValueError(
                f"solimp_dmin ({self.solimp_dmin}) must not exceed solimp_dmax ({self.solimp_dmax})"
            )

    @property
    def solref(self) -> tuple[float, float]:
        """MuJoCo's ``solref`` (time constant [s], damping ratio [-])."""
        return (self.solref_timeconst_s, self.solref_dampratio)

    @property
    def solimp(self) -> tuple[float, float, float]:
        """MuJoCo's ``solimp`` (dmin, dmax, width [m])."""
        return (self.solimp_dmin, self.solimp_dmax, self.solimp_width_m)


def substeps(control_dt_s: float, timestep_s: float) -> int:
    """MuJoCo steps per control period.

    Raises:
        ValueError: ``control_dt_s`` [s] is not a whole number of ``timestep_s`` [s].
    """
    steps = round(control_dt_s / timestep_s)
    if steps < 1 or abs(steps * timestep_s - control_dt_s) > 1e-9 * control_dt_s:
        raise ValueError(
            f"control period {control_dt_s:g} s is not a whole number of MuJoCo steps of {timestep_s:g} s "
            "(mujoco.timestep_s)"
        )
    return steps


# -- the shared body writer ----------------------------------------------------------------------------
def _numbers(values) -> str:
    return " ".join(repr(float(x)) for x in values)


def _inertial_xml(inertia: pin.Inertia) -> str:
    """``<inertial>`` of a Pinocchio inertia: mass, COM and the full rotational inertia about the COM
    (only ``I_yy`` matters for planar motion; the rest keeps the MJCF valid)."""
    i = inertia.inertia
    lever = inertia.lever
    full = _numbers((i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]))
    return (
        f'<inertial pos="{float(lever[0])!r} 0 {float(lever[2])!r}" mass="{float(inertia.mass)!r}" '
        f'fullinertia="{full}"/>'
    )


def _bodies_xml(
    model: pin.Model,
    names: dict[int, str],
    joints_xml,
    extras_xml,
    indent: str = "    ",
) -> str:
    """The kinematic tree of ``model`` as nested ``<body>`` elements.

    Args:
        model: a Pinocchio model whose joints all turn about (or slide along) world-plane axes.
        names: body name per joint id.
        joints_xml: ``joint id -> list of <joint .../> lines``.
        extras_xml: ``joint id -> list of lines`` added after the inertial (geoms, sites).
        indent: indentation of the top-level bodies.
    """
    children: dict[int, list[int]] = {}
    for i in range(1, model.njoints):
        children.setdefault(int(model.parents[i]), []).append(i)

    def body(i: int, pad: str) -> str:
        placement = model.jointPlacements[i]
        px, pz = float(placement.translation[0]), float(placement.translation[2])
        angle = _y_rotation_angle(placement.rotation, f"joint {model.names[i]!r} placement")
        lines = [f'{pad}<body name="{names[i]}" pos="{px!r} 0 {pz!r}" euler="0 {angle!r} 0">']
        lines += [f"{pad}  {line}" for line in joints_xml(i)]
        lines.append(f"{pad}  {_inertial_xml(model.inertias[i])}")
        lines += [f"{pad}  {line}" for line in extras_xml(i)]
        lines += [body(c, pad + "  ") for c in children.get(i, [])]
        lines.append(f"{pad}</body>")
        return "\n".join(lines)

    return "\n".join(body(c, indent) for c in children.get(0, []))


# -- the pinned chain (sim-bench) ----------------------------------------------------------------------
def mjcf(model: pin.Model, control_dt_s: float = 1e-3) -> str:
    """MJCF text of ``model``'s pinned chain (RK4, ``control_dt_s`` [s] steps, contact disabled)."""
    chain = planar_chain(model)  # refuses anything but a chain of revolute-y joints
    bodies = _bodies_xml(
        model,
        {i: model.names[i] for i in range(1, model.njoints)},
        lambda i: [f'<joint name="{model.names[i]}" type="hinge" axis="0 1 0"/>'],
        lambda i: [],
    )
    gx, gz = chain.gravity_xz_mps2
    motors = "\n".join(
        f'    <motor joint="{model.names[i + 1]}" ctrllimited="false"/>' for i in range(1, len(chain.bodies))
    )
    return f"""<mujoco model="crane_pinned">
  <compiler angle="radian"/>
  <option timestep="{control_dt_s!r}" integrator="RK4" gravity="{gx!r} 0 {gz!r}">
    <flag contact="disable"/>
  </option>
  <worldbody>
{bodies}
  </worldbody>
  <actuator>
{motors}
  </actuator>
</mujoco>
"""


# -- the floating walker on a terrain ------------------------------------------------------------------
def terrain_boxes(terrain, radius_m: float) -> list[tuple[float, float, float]]:
    """The terrain's supporting segments eroded by a sphere of ``radius_m`` [m], as boxes.

    Returns:
        ``(x_lo, x_hi, z_top)`` [m] per supporting segment, in order: its top ``radius_m`` below the
        segment's height, each side ``radius_m`` inside the segment where the neighbour is lower (or a
        gap) and ``radius_m`` beyond it where the neighbour is higher or level. Unbounded ends reach
        :data:`TERRAIN_REACH_M` beyond the outermost height change.
    """
    breaks = list(terrain.breaks_m)
    heights = list(terrain.heights_m)
    first = breaks[0] if breaks else 0.0
    last = breaks[-1] if breaks else 0.0
    edges = [first - TERRAIN_REACH_M, *breaks, last + TERRAIN_REACH_M]
    boxes = []
    for i, h in enumerate(heights):
        if not math.isfinite(h):
            continue
        left = heights[i - 1] if i > 0 else h
        right = heights[i + 1] if i + 1 < len(heights) else h
        lo = edges[i] + (radius_m if left < h else -radius_m)
        hi = edges[i + 1] + (-radius_m if right < h else radius_m)
        if hi <= lo:
            raise ModelError(
                f"terrain segment [{edges[i]:.4f}, {edges[i + 1]:.4f}) m is narrower than the foot sphere "
                f"(diameter {2 * radius_m:g} m)"
            )
        boxes.append((lo, hi, h - radius_m))
    return boxes


def _terrain_xml(terrain, radius_m: float, friction: str, contact: str) -> list[str]:
    base = terrain.lowest_support_m - TERRAIN_DEPTH_M
    lines = []
    for k, (lo, hi, top) in enumerate(terrain_boxes(terrain, radius_m)):
        cx, cz = 0.5 * (lo + hi), 0.5 * (top + base)
        hx, hz = 0.5 * (hi - lo), 0.5 * (top - base)
        lines.append(
            f'<geom name="terrain_{k}" type="box" pos="{cx!r} 0 {cz!r}" size="{hx!r} 0.5 {hz!r}" '
            f"{_TERRAIN_BITS} {friction} {contact}/>"
        )
    return lines


def walker_mjcf(crane, terrain, friction_mu: float, config: MujocoConfig | None = None) -> str:
    """MJCF text of the floating CRANE (from ``crane.floating``, the model of ``urdf/crane.urdf``) on
    ``terrain``, with Coulomb friction ``friction_mu`` [-] (module docstring).

    Args:
        crane: a :class:`~crane_dynamics.model.CraneModel`.
        terrain: a :class:`~crane_dynamics.terrain.Terrain`.
        friction_mu: friction coefficient of every contact [-].
        config: MuJoCo settings (None: the defaults).

    Names: joints ``root_x``, ``root_z``, ``root_pitch`` and the URDF's (``left_hip`` ...); bodies, link
    capsules and motors by the URDF's links / joints; foot spheres and sites ``left_foot`` /
    ``right_foot``; terrain boxes ``terrain_0`` ....
    """
    from crane_dynamics.model import FOOT_FRAMES, JOINT_NAMES

    cfg = config or MujocoConfig()
    if not (math.isfinite(friction_mu) and friction_mu >= 0):
        raise ModelError(f"friction_mu must be a finite number >= 0, got {friction_mu}")
    model = crane.floating
    params = crane.params
    root = model.joints[1]
    parts = (
        [j.shortname() for j in root.extract().joints] if root.shortname() == "JointModelComposite" else []
    )
    if parts != ["JointModelPX", "JointModelPZ", "JointModelRY"]:
        raise ModelError("the MuJoCo walker model needs crane's floating root (a PX, PZ, RY composite)")
    body_of = {
        i: next(f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == i)
        for i in range(1, model.njoints)
    }
    friction = f'friction="{friction_mu!r} 0.005 0.0001" condim="3"'
    contact = f'solref="{_numbers(cfg.solref)}" solimp="{_numbers(cfg.solimp)}"'
    r = cfg.foot_radius_m
    feet = {int(model.frames[model.getFrameId(f)].parentJoint): f for f in FOOT_FRAMES}

    def joints(i: int) -> list[str]:
        if i == 1:
            return [
                '<joint name="root_x" type="slide" axis="1 0 0" limited="false"/>',
                '<joint name="root_z" type="slide" axis="0 0 1" limited="false"/>',
                '<joint name="root_pitch" type="hinge" axis="0 1 0" limited="false"/>',
            ]
        return [f'<joint name="{model.names[i]}" type="hinge" axis="0 1 0" limited="false"/>']

    def extras(i: int) -> list[str]:
        lines = []
        name = body_of[i]
        if cfg.link_collisions:
            if i == 1:
                top, rad = params.torso.length_m - TORSO_RADIUS_M, TORSO_RADIUS_M
                lines.append(
                    f'<geom name="{name}" type="capsule" fromto="0 0 {rad!r} 0 0 {top!r}" size="{rad!r}" '
                    f"{_ROBOT_BITS} {friction} {contact}/>"
                )
            elif i in feet:  # a shank: from the knee to shank_clearance_m above the foot
                bottom = -(params.shank.length_m - cfg.shank_clearance_m)
                lines.append(
                    f'<geom name="{name}" type="capsule" fromto="0 0 0 0 0 {bottom!r}" '
                    f'size="{SHANK_RADIUS_M!r}" {_ROBOT_BITS} {friction} {contact}/>'
                )
            else:  # a thigh: hip to knee
                lines.append(
                    f'<geom name="{name}" type="capsule" fromto="0 0 0 0 0 {-params.thigh.length_m!r}" '
                    f'size="{THIGH_RADIUS_M!r}" {_ROBOT_BITS} {friction} {contact}/>'
                )
        if i in feet:
            foot = model.frames[model.getFrameId(feet[i])].placement.translation
            pos = f"{float(foot[0])!r} 0 {float(foot[2])!r}"
            lines.append(
                f'<geom name="{feet[i]}" type="sphere" pos="{pos}" size="{r!r}" {_ROBOT_BITS} '
                f"{friction} {contact}/>"
            )
            lines.append(f'<site name="{feet[i]}" pos="{pos}" size="{r!r}"/>')
        return lines

    bodies = _bodies_xml(model, body_of, joints, extras)
    terrain_lines = "\n".join(f"    {line}" for line in _terrain_xml(terrain, r, friction, contact))
    idx = [model.joints[model.getJointId(n)].idx_v for n in JOINT_NAMES]
    motors = "\n".join(
        f'    <motor name="{n}" joint="{n}" gear="1" ctrllimited="true" '
        f'ctrlrange="{-float(model.effortLimit[k])!r} {float(model.effortLimit[k])!r}"/>'
        for n, k in zip(JOINT_NAMES, idx, strict=True)
    )
    g = model.gravity.linear
    return f"""<mujoco model="crane_walker">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="{cfg.timestep_s!r}" integrator="{cfg.integrator}" cone="{cfg.cone}"
          gravity="{_numbers(g)}"/>
  <worldbody>
{terrain_lines}
{bodies}
  </worldbody>
  <actuator>
{motors}
  </actuator>
</mujoco>
"""


__all__ = [
    "MUJOCO_CONES",
    "MUJOCO_INTEGRATORS",
    "MujocoConfig",
    "mjcf",
    "substeps",
    "terrain_boxes",
    "walker_mjcf",
]
