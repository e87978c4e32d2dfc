"""Per-foot contact modes of the frictional contact model: air, stick, slide, and the supports they make.

Each foot is in one of three modes (:data:`MODE_NAMES`); the pair of them decides how a control period is
integrated (:class:`Support`):

* ``SINGLE``: the stance foot sticks, the swing foot is in the air — the pinned chain's exact ODE (the
  paper's single support, unchanged);
* ``DOUBLE``: both feet stick — RK4 on the floating model's constrained dynamics
  (:func:`crane_dynamics.frictional.double_support_rk4`), each foot's force checked against its cone at
  both ends of the period;
* ``FREE``: anything else (a foot sliding, both in the air, a foot re-landing, a force leaving its cone)
  — the frictional time-stepper (:meth:`crane_dynamics.frictional.PointFeet.step`).

After a ``FREE`` period the modes are read from the solve (:func:`modes_from_solution`): a foot in contact
whose tangential velocity is below :data:`STICK_SPEED_MPS` sticks, a faster one slides, a foot with no
impulse is in the air; a foot that sticks with its force inside the cone by :data:`CONE_MARGIN` of its
normal force lets the rollout return to ``SINGLE`` or ``DOUBLE`` (the margin is the hysteresis that keeps
a foot at the cone's boundary from switching every period).
"""

from __future__ import annotations

import enum

import numpy as np

from crane_dynamics.frictional import ContactSolution

AIR, STICK, SLIDE = 0, 1, 2
#: The modes' names, indexed by their codes (the ``contact_mode`` arrays of results).
MODE_NAMES = ("air", "stick", "slide")
#: A foot in contact slower than this sticks [m/s].
STICK_SPEED_MPS = 1e-6
#: A sticking foot's force must be this share of its normal force inside the cone to leave the
#: time-stepper: |f_x| <= (mu - CONE_MARGIN) f_z [-].
CONE_MARGIN = 0.02
#: An impulse below this is none [N s].
IMPULSE_EPS_NS = 1e-9


class Support(str, enum.Enum):
    """How a control period is integrated (the value is its name in results)."""

    SINGLE = "single"
    DOUBLE = "double"
    FREE = "free"


def single_support_modes(stance: int) -> tuple[int, int]:
    """Modes (left, right) of single support on ``stance``."""
    return (STICK, AIR) if stance == 0 else (AIR, STICK)


def modes_from_solution(solution: ContactSolution) -> tuple[int, ...]:
    """Each foot's mode after an impact or a time step (see the module's docstring)."""
    modes = []
    for k, active in enumerate(solution.active):
        if not active or solution.impulses_ns[k][1] <= IMPULSE_EPS_NS:
            modes.append(AIR)
        # Tangential speed only: in contact the normal velocity is the solve's own (it closes the gap
        # left by the step's linear position update, ~1e-5 m/s), not a slide.
        elif abs(solution.foot_velocities_mps[k][0]) < STICK_SPEED_MPS:
            modes.append(STICK)
        else:
            modes.append(SLIDE)
    return tuple(modes)


def inside_cone(force_xz_n: np.ndarray, friction_mu: float, margin: float = 0.0) -> bool:
    """``f_z > 0`` and ``|f_x| <= (mu - margin) f_z``."""
    fx, fz = float(force_xz_n[0]), float(force_xz_n[1])
    return fz > 0.0 and abs(fx) <= (friction_mu - margin) * fz


def support_of(modes: tuple[int, ...], stance: int, forces_xz_n: np.ndarray, friction_mu: float) -> Support:
    """The support a period with these modes and forces (per foot, from the last solve) runs in next."""
    swing = 1 - stance
    if (
        modes[stance] == STICK
        and modes[swing] == AIR
        and inside_cone(forces_xz_n[stance], friction_mu, CONE_MARGIN)
    ):
        return Support.SINGLE
    if modes == (STICK, STICK) and all(inside_cone(f, friction_mu, CONE_MARGIN) for f in forces_xz_n):
        return Support.DOUBLE
    return Support.FREE


def describe_change(before: tuple[int, ...], after: tuple[int, ...]) -> str:
    """``"left foot stick -> slide, right foot air -> stick"`` for the feet whose mode changed."""
    names = ("left", "right")
    return ", ".join(
        f"{names[k]} foot {MODE_NAMES[b]} -> {MODE_NAMES[a]}"
        for k, (b, a) in enumerate(zip(before, after, strict=True))
        if a != b
    )


__all__ = [
    "AIR",
    "CONE_MARGIN",
    "MODE_NAMES",
    "SLIDE",
    "STICK",
    "STICK_SPEED_MPS",
    "Support",
    "describe_change",
    "inside_cone",
    "modes_from_solution",
    "single_support_modes",
    "support_of",
]
