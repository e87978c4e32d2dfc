"""The swing-foot trajectory from lift-off to the foothold (the paper's §3.1 and §3.2 (1)), one
implementation: :func:`swing_point` on a :class:`SwingPlan` (start, foothold, apex) and a
:class:`SwingShape`, in phase.

The paper's trajectory is the case ``xfrac = 1``, ``rise = "cubic"``. With the phase ``s = t / T ∈ [0, 1]``
and the cubic blend ``b(u) = 3u² − 2u³`` (``b(0) = 0``, ``b(1) = 1``, ``b'(0) = b'(1) = 0``):

    x(s) = x_0 + (x_f − x_0) b(s)
    z(s) = z_0 + (z_a − z_0) b(s / s_a)                      for s ≤ s_a
    z(s) = z_a + (z_f − z_a) b((s − s_a) / (1 − s_a))        for s > s_a

so the foot leaves and lands with zero velocity and passes the apex ``z_a`` at phase ``s_a`` with zero
vertical velocity (position and velocity continuous); :class:`SwingTrajectory` is that trajectory in time.
The apex is ``z_a = max(z_0, z_f, h_obstacle) + clearance``: ``h_obstacle`` is the highest terrain point
under the swing (a stair edge, a stone top), so the foot passes at least ``clearance`` above it wherever
the height is reached before the foot starts its descent; :meth:`SwingTrajectory.height_above` measures
it at any x.

The walker (:mod:`crane_rl.walking.walker`) runs the same function on the hip-travel phase, with its own
shape: the foot reaches the foothold's x at ``xfrac`` < 1, rises along a quarter sine (it leaves the
ground with a vertical velocity, clear of the toe), keeps descending past ``s = 1`` until touchdown, and
optionally a minimum-jerk x and cosine rise (``smooth``); both run
:func:`crane_ik.kernels.swing.swing_point_kernel`.

The paper's foothold on flat ground is ``p_d = T_s / 2 · v`` (:func:`flat_ground_foothold_offset_m`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crane_ik.exceptions import InvalidOptionError
from crane_ik.kernels.swing import swing_point_kernel


def flat_ground_foothold_offset_m(step_duration_s: float, speed_mps: float) -> float:
    """The paper's foothold ``p_d = T_s / 2 · v`` [m] ahead of the hip, for step time ``T_s`` [s] and
    walking speed ``v`` [m/s] (§3.2 (1))."""
    if not (np.isfinite(step_duration_s) and step_duration_s > 0.0 and np.isfinite(speed_mps)):
        raise InvalidOptionError(
            f"need a step time > 0 s and a finite speed, got {step_duration_s}, {speed_mps}"
        )
    return 0.5 * step_duration_s * speed_mps


@dataclass
class SwingPlan:
    """One swing: lift-off point, foothold, apex and the hip travel that normalises the phase.

    Attributes:
        start_xz: swing foot at lift-off (x, z) [m].
        target_xz: foothold (x, z) [m].
        apex_z_m: apex height [m].
        hip_x0_m: hip x at lift-off [m].
        hip_travel_m: D, hip travel from lift-off to the planned touchdown [m].
    """

    start_xz: np.ndarray
    target_xz: np.ndarray
    apex_z_m: float
    hip_x0_m: float
    hip_travel_m: float


@dataclass(frozen=True)
class SwingShape:
    """The shape of a swing, in phase.

    Attributes:
        xfrac: phase at which the foot reaches the foothold's x [-] (1: at the end).
        apex_phase: phase of the apex ``s_a`` ∈ (0, 1) [-].
        descent_m_per_phase: past ``s = 1`` the foot keeps descending at this rate [m per unit phase].
        smooth: minimum-jerk x and a cosine rise (zero velocity and acceleration at the ends) instead of
            the cubic blend in x.
        rise: the rise to the apex when not ``smooth``: ``"sine"`` (the walker's: it leaves the ground
            with a vertical velocity) or ``"cubic"`` (the paper's §3.1: zero velocity at lift-off).
    """

    xfrac: float = 1.0
    apex_phase: float = 0.5
    descent_m_per_phase: float = 0.0
    smooth: bool = False
    rise: str = "sine"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.xfrac) and self.xfrac > 0.0):
            raise InvalidOptionError(f"xfrac must be > 0, got {self.xfrac!r}")
        if not 0.0 < self.apex_phase < 1.0:
            raise InvalidOptionError(f"apex_phase must lie in (0, 1), got {self.apex_phase!r}")
        if not math.isfinite(self.descent_m_per_phase):
            raise InvalidOptionError(f"descent_m_per_phase must be finite, got {self.descent_m_per_phase!r}")
        if self.rise not in ("sine", "cubic"):
            raise InvalidOptionError(f"rise must be 'sine' or 'cubic', got {self.rise!r}")


def swing_point(
    plan: SwingPlan, shape: SwingShape, s: float, s_z: float
) -> tuple[float, float, float, float]:
    """Foot reference ``(x, z)`` [m] and its phase derivatives ``(dx/ds, dz/ds_z)`` [m per unit phase].

    Args:
        plan: the swing.
        shape: its shape in phase.
        s: horizontal phase (the walker: hip travel fraction) [-].
        s_z: vertical phase (the walker: ``max(s, timed lift)``) [-].

    The maths is :func:`crane_ik.kernels.swing.swing_point_kernel` (one source with the compiled form).
    """
    out = [0.0, 0.0, 0.0, 0.0]
    swing_point_kernel(
        float(plan.start_xz[0]),
        float(plan.start_xz[1]),
        float(plan.target_xz[0]),
        float(plan.target_xz[1]),
        plan.apex_z_m,
        shape.xfrac,
        shape.apex_phase,
        shape.descent_m_per_phase,
        shape.smooth,
        shape.rise == "cubic",
        s,
        s_z,
        out,
    )
    return out[0], out[1], out[2], out[3]


@dataclass(frozen=True)
class SwingTrajectory:
    """Cubic swing-foot path from ``start_xz`` to ``foothold_xz`` in ``duration_s``.

    Attributes:
        start_xz: lift-off point (x, z) [m].
        foothold_xz: touchdown point (x, z) [m].
        duration_s: swing time T [s].
        clearance_m: height above the highest of start, foothold and obstacle at the apex [m].
        obstacle_height_m: highest terrain point under the swing (stair edge, stone) [m]; −inf for none.
        apex_phase: phase s_a ∈ (0, 1) of the apex.
    """

    start_xz: tuple[float, float]
    foothold_xz: tuple[float, float]
    duration_s: float
    clearance_m: float = 0.05
    obstacle_height_m: float = float("-inf")
    apex_phase: float = 0.5

    def __post_init__(self) -> None:
        start = np.asarray(self.start_xz, dtype=float)
        foothold = np.asarray(self.foothold_xz, dtype=float)
        if start.shape != (2,) or foothold.shape != (2,) or not np.all(np.isfinite(np.r_[start, foothold])):
            raise InvalidOptionError(
                f"start and foothold must be finite (x, z) [m], got {self.start_xz}, {self.foothold_xz}"
            )
        if not (np.isfinite(self.duration_s) and self.duration_s > 0.0):
            raise InvalidOptionError(f"duration_s must be > 0 s, got {self.duration_s}")
        if not (np.isfinite(self.clearance_m) and self.clearance_m >= 0.0):
            raise InvalidOptionError(f"clearance_m must be >= 0 m, got {self.clearance_m}")
        if np.isnan(self.obstacle_height_m) or self.obstacle_height_m == np.inf:
            raise InvalidOptionError(
                f"obstacle_height_m must be a height [m] or -inf, got {self.obstacle_height_m}"
            )
        if not 0.0 < self.apex_phase < 1.0:
            raise InvalidOptionError(f"apex_phase must lie in (0, 1), got {self.apex_phase}")
        object.__setattr__(self, "start_xz", (float(start[0]), float(start[1])))
        object.__setattr__(self, "foothold_xz", (float(foothold[0]), float(foothold[1])))

    @property
    def apex_height_m(self) -> float:
        """``z_a = max(z_0, z_f, h_obstacle) + clearance`` [m]."""
        return max(self.start_xz[1], self.foothold_xz[1], self.obstacle_height_m) + self.clearance_m

    def _points(self, phase: float | np.ndarray) -> np.ndarray:
        """:func:`swing_point` (x, z, dx/ds, dz/ds) at phase ``s`` clipped to [0, 1]; shape (4,) or (N, 4)."""
        s = np.clip(np.asarray(phase, dtype=float), 0.0, 1.0)
        plan = SwingPlan(np.array(self.start_xz), np.array(self.foothold_xz), self.apex_height_m, 0.0, 1.0)
        shape = SwingShape(xfrac=1.0, apex_phase=self.apex_phase, rise="cubic")
        points = [swing_point(plan, shape, si, si) for si in s.reshape(-1).tolist()]
        return np.array(points, dtype=float).reshape(*s.shape, 4)

    def position_at_phase(self, phase: float | np.ndarray) -> np.ndarray:
        """Foot (x, z) [m] at phase ``s`` (clipped to [0, 1]); shape (2,) or (N, 2)."""
        return self._points(phase)[..., :2]

    def velocity_at_phase(self, phase: float | np.ndarray) -> np.ndarray:
        """``d(x, z)/ds`` [m per unit phase] at phase ``s``; zero at s = 0 and s = 1."""
        return self._points(phase)[..., 2:]

    def position(self, time_s: float | np.ndarray) -> np.ndarray:
        """Foot (x, z) [m] at time ``t`` [s] since lift-off (held at the ends outside [0, T])."""
        return self.position_at_phase(np.asarray(time_s, dtype=float) / self.duration_s)

    def velocity(self, time_s: float | np.ndarray) -> np.ndarray:
        """Foot velocity (ẋ, ż) [m/s] at time ``t`` [s]; zero outside (0, T)."""
        t = np.asarray(time_s, dtype=float)
        inside = (t > 0.0) & (t < self.duration_s)
        v = self.velocity_at_phase(t / self.duration_s) / self.duration_s
        return np.where(inside[..., None] if v.ndim > 1 else inside, v, 0.0)

    def height_above(self, x_m: float, terrain_height_m: float) -> float:
        """Height [m] of the foot above a terrain point ``(x, h)`` when the foot passes ``x`` (the lowest
        pass if it passes more than once); +inf if the swing never passes ``x``."""
        x0, xf = self.start_xz[0], self.foothold_xz[0]
        if not min(x0, xf) <= x_m <= max(x0, xf):
            return float("inf")
        if xf == x0:
            return float(min(self.start_xz[1], self.foothold_xz[1]) - terrain_height_m)
        # x(s) is monotonic: invert the cubic blend b(s) = (x − x0)/(xf − x0) on [0, 1].
        target = (x_m - x0) / (xf - x0)
        roots = np.roots([-2.0, 3.0, 0.0, -target])
        s = float(min(r.real for r in roots if abs(r.imag) < 1e-9 and -1e-9 <= r.real <= 1.0 + 1e-9))
        return float(self.position_at_phase(s)[1] - terrain_height_m)


__all__ = ["SwingPlan", "SwingShape", "SwingTrajectory", "flat_ground_foothold_offset_m", "swing_point"]
