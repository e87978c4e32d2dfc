"""Footholds of a walk: the terrain's own (stair treads, stone centres) and the free steps between them.

:class:`FootholdPlanner` gives the next foothold ``(x, z)`` [m] from the stance foot: on the start platform
a ramp of free steps that lands exactly on the terrain's first foothold (:func:`ramp_first_step`), then the
terrain's footholds one by one, then free steps of the last spacing. :func:`touchdown_hip_x` is where the
hip is when both legs reach the ground (the planner's touchdown geometry).
"""

from __future__ import annotations

import math

import numpy as np

from crane_dynamics.terrain import Terrain
from crane_ik.exceptions import InvalidOptionError


class FootholdPlanner:
    """Footholds of a run: the terrain's own ones plus free ones on the start platform and the run-out.

    Args:
        terrain: the ground.
        flat_step_length_m: the free step on flat ground and the run-out without terrain footholds [m].
        max_step_ratio: longest platform step relative to the terrain's foothold spacing (or the last
            step, if longer) [-]; a platform step as long as ``flat_step_length_m`` is always allowed.
    """

    def __init__(self, terrain: Terrain, flat_step_length_m: float, max_step_ratio: float) -> None:
        if not (math.isfinite(flat_step_length_m) and flat_step_length_m > 0.0):
            raise InvalidOptionError(f"flat_step_length_m must be > 0 m, got {flat_step_length_m!r}")
        if not (math.isfinite(max_step_ratio) and max_step_ratio > 0.0):
            raise InvalidOptionError(f"max_step_ratio must be > 0, got {max_step_ratio!r}")
        self.terrain = terrain
        self.flat_step_length_m = float(flat_step_length_m)
        self.max_step_ratio = float(max_step_ratio)
        holds = terrain.footholds()
        self.fixed_x_m = holds[:, 0].copy() if holds.shape[0] else np.zeros(0)

    def spacing_at(self, index: int) -> float:
        """Terrain foothold spacing [m] around fixed foothold ``index`` (the flat step without any)."""
        xs = self.fixed_x_m
        if xs.size < 2:
            return self.flat_step_length_m
        index = min(max(index, 1), xs.size - 1)
        return float(xs[index] - xs[index - 1])

    def next_foothold(
        self, stance_x_m: float, previous_step_m: float | None = None
    ) -> tuple[np.ndarray, bool]:
        """Next foothold ``(x, z)`` [m] from a stance foot at ``stance_x_m``, and whether it is a terrain
        (fixed) foothold rather than a free one.

        A fixed foothold less than a quarter of a spacing ahead of the stance foot is taken as already used
        (the stance foot is on it). Before the first fixed foothold, the free platform steps ramp linearly
        from ``previous_step_m`` (the step just taken) to the terrain's spacing ℓ and land exactly on the
        first fixed foothold: ``n = max(1, round(2 d / (ℓ_prev + ℓ)))`` steps for the remaining distance
        ``d``, lengths ``ℓ_prev + (ℓ − ℓ_prev) i / n`` scaled to sum to ``d`` (each step at most
        ``max(max_step_ratio · max(ℓ, ℓ_prev), flat_step_length_m)``: more steps if needed). Without
        ``previous_step_m`` the steps are even. After the last fixed foothold, free steps of the last
        spacing follow (``flat_step_length_m`` on flat ground).
        """
        xs = self.fixed_x_m
        if xs.size == 0:
            x = stance_x_m + self.flat_step_length_m
            return np.array([x, self.terrain.height(x)]), False
        first_spacing = self.spacing_at(0)
        if stance_x_m < xs[0] - 0.25 * first_spacing:
            # On the start platform: divide the way to the first fixed foothold into even steps.
            distance = float(xs[0] - stance_x_m)
            step = ramp_first_step(
                distance, first_spacing, previous_step_m, self.max_step_ratio, self.flat_step_length_m
            )
            if step >= distance - 1e-12:
                return np.array([xs[0], self.terrain.height(float(xs[0]))]), True
            x = stance_x_m + step
            return np.array([x, self.terrain.height(x)]), False
        ahead = np.flatnonzero(xs > stance_x_m + 0.25 * np.diff(xs, prepend=xs[0] - first_spacing))
        if ahead.size == 0:
            x = stance_x_m + self.spacing_at(xs.size - 1)
            return np.array([x, self.terrain.height(x)]), False
        k = int(ahead[0])
        return np.array([xs[k], self.terrain.height(float(xs[k]))]), True


def ramp_first_step(
    distance_m: float,
    spacing_m: float,
    previous_step_m: float | None,
    max_ratio: float,
    always_allowed_m: float = 0.0,
) -> float:
    """First step [m] of a ramp that covers ``distance_m`` with lengths going linearly from
    ``previous_step_m`` to ``spacing_m`` (even steps when ``previous_step_m`` is None), none longer than
    ``max(max_ratio · max(spacing, previous), always_allowed_m)``; the step count makes the scale to
    ``distance_m`` closest to 1.

    ``always_allowed_m`` (the walker passes its free flat-ground step) keeps a short spacing's tight cap
    from splitting one slightly long step into tiny ones: on 0.2 m stones the cap was 0.2244 m, and a
    walker landing 1 mm short of it got two 0.11 m steps instead of one 0.225 m step, and fell.
    """
    start = spacing_m if previous_step_m is None or not previous_step_m > 0 else float(previous_step_m)
    longest = max(max_ratio * max(spacing_m, start), always_allowed_m)
    estimate = 2.0 * distance_m / (start + spacing_m)
    best = None
    for n in range(max(1, math.floor(estimate)), max(1, math.ceil(estimate)) + 50):
        lengths = start + (spacing_m - start) * np.arange(1, n + 1) / n
        scale = distance_m / lengths.sum()
        lengths = lengths * scale
        if lengths.max() > longest + 1e-12:
            continue
        if best is None or abs(scale - 1.0) < best[0]:
            best = (abs(scale - 1.0), float(lengths[0]))
        if n > estimate + 1:
            break
    return best[1] if best is not None else min(distance_m, longest)


def touchdown_hip_x(step_m: float, dz_m: float, stance_leg_m: float, swing_leg_m: float) -> float:
    """Hip x [m] relative to the stance foot where the stance leg (length ``stance_leg_m`` from the stance
    foot) and the swing leg (``swing_leg_m`` from a foothold ``step_m`` ahead and ``dz_m`` higher) meet,
    the upper intersection of the two circles; NaN when they do not meet."""
    d = math.hypot(step_m, dz_m)
    if d <= 0.0:
        return math.nan
    a = (d * d + stance_leg_m * stance_leg_m - swing_leg_m * swing_leg_m) / (2.0 * d)
    h2 = stance_leg_m * stance_leg_m - a * a
    if h2 < 0.0:
        return math.nan
    return (a * step_m - math.sqrt(h2) * dz_m) / d


__all__ = ["FootholdPlanner", "ramp_first_step", "touchdown_hip_x"]
