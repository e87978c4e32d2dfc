"""Cubic swing-foot trajectory from lift-off to the foothold (the paper's §3.1 and §3.2 (1)).

With the phase ``s = t / T ∈ [0, 1]`` and the cubic blend ``b(u) = 3u² − 2u³`` (``b(0) = 0``,
``b(1) = 1``, ``b'(0) = b'(1) = 0``):

    x(s) = x_0 + (x_f − x_0) b(s)
    z(s) = z_0 + (z_a − z_0) b(s / s_a)                      for s ≤ s_a
    z(s) = z_a + (z_f − z_a) b((s − s_a) / (1 − s_a))        for s > s_a

so the foot leaves and lands with zero velocity and passes the apex ``z_a`` at phase ``s_a`` with zero
vertical velocity (position and velocity continuous). The apex is
``z_a = max(z_0, z_f, h_obstacle) + clearance``: ``h_obstacle`` is the highest terrain point under the
swing (a stair edge, a stone top), so the foot passes at least ``clearance`` above it wherever the height
is reached before the foot starts its descent; :meth:`SwingTrajectory.height_above` measures it at any x.

The paper's foothold on flat ground is ``p_d = T_s / 2 · v`` (:func:`flat_ground_foothold_offset_m`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crane_ik.exceptions import InvalidOptionError


def flat_ground_foothold_offset_m(step_duration_s: float, speed_mps: float) -> float:
    """The paper's foothold ``p_d = T_s / 2 · v`` [m] ahead of the hip, for step time ``T_s`` [s] and
    walking speed ``v`` [m/s] (§3.2 (1))."""
    if not (np.isfinite(step_duration_s) and step_duration_s > 0.0 and np.isfinite(speed_mps)):
        raise InvalidOptionError(
            f"need a step time > 0 s and a finite speed, got {step_duration_s}, {speed_mps}"
        )
    return 0.5 * step_duration_s * speed_mps


def _blend(u: np.ndarray) -> np.ndarray:
    return u * u * (3.0 - 2.0 * u)


def _blend_rate(u: np.ndarray) -> np.ndarray:
    return 6.0 * u * (1.0 - u)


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

    def position_at_phase(self, phase: float | np.ndarray) -> np.ndarray:
        """Foot (x, z) [m] at phase ``s`` (clipped to [0, 1]); shape (2,) or (N, 2)."""
        s = np.clip(np.asarray(phase, dtype=float), 0.0, 1.0)
        (x0, z0), (xf, zf), za, sa = self.start_xz, self.foothold_xz, self.apex_height_m, self.apex_phase
        x = x0 + (xf - x0) * _blend(s)
        rising = s <= sa
        u_up = np.clip(s / sa, 0.0, 1.0)
        u_down = np.clip((s - sa) / (1.0 - sa), 0.0, 1.0)
        z = np.where(rising, z0 + (za - z0) * _blend(u_up), za + (zf - za) * _blend(u_down))
        return np.stack((x, z), axis=-1)

    def velocity_at_phase(self, phase: float | np.ndarray) -> np.ndarray:
        """``d(x, z)/ds`` [m per unit phase] at phase ``s``; zero at s = 0 and s = 1."""
        s = np.clip(np.asarray(phase, dtype=float), 0.0, 1.0)
        (x0, z0), (xf, zf), za, sa = self.start_xz, self.foothold_xz, self.apex_height_m, self.apex_phase
        vx = (xf - x0) * _blend_rate(s)
        rising = s <= sa
        u_up = np.clip(s / sa, 0.0, 1.0)
        u_down = np.clip((s - sa) / (1.0 - sa), 0.0, 1.0)
        vz = np.where(
            rising, (za - z0) * _blend_rate(u_up) / sa, (zf - za) * _blend_rate(u_down) / (1.0 - sa)
        )
        return np.stack((vx, vz), axis=-1)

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
