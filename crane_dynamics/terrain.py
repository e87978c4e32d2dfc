"""Sagittal-plane terrains: flat ground, stairs, and stepping stones.

Every terrain is a piecewise-constant height profile ``h(x)`` over a sorted set of segments.
A gap (between stones) has height ``-inf``: there is nothing to stand on. Terrains also say where the
robot is meant to put its feet (:meth:`Terrain.footholds`), which the planners turn into swing-foot
targets, and which landing region a touchdown at ``x`` belongs to.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from crane_dynamics.choices import TERRAIN_NAMES
from crane_dynamics.events import EventKind
from crane_dynamics.exceptions import TerrainError

GAP = -math.inf


@dataclass(frozen=True)
class Segment:
    """A horizontal piece of surface ``[x_start_m, x_end_m)`` at height ``height_m`` (``-inf``: a gap)."""

    x_start_m: float
    x_end_m: float
    height_m: float

    @property
    def is_support(self) -> bool:
        return math.isfinite(self.height_m)


@dataclass
class Terrain:
    """Piecewise-constant terrain.

    Attributes:
        name: terrain kind, e.g. ``"flat"``, ``"stairs"``, ``"stones"``.
        breaks_m: sorted x positions [m] where the height changes; segment ``i`` spans
            ``[breaks_m[i-1], breaks_m[i])`` (unbounded at both ends).
        heights_m: ``len(breaks_m) + 1`` heights [m]; ``-inf`` marks a gap.
        foothold_x_m: intended foothold x positions [m] in walking order (may be empty: free placement).
        params: the parameters the terrain was made with (for metrics and reports).
        face_hit_event: the event kind of a swing foot that hits one of its vertical faces
            (``"riser_hit"`` on stairs, ``"edge_hit"`` on stones and any other terrain).
    """

    name: str
    breaks_m: list[float]
    heights_m: list[float]
    foothold_x_m: list[float] = field(default_factory=list)
    params: dict = field(default_factory=dict)
    face_hit_event: str = EventKind.EDGE_HIT

    def __post_init__(self) -> None:
        if len(self.heights_m) != len(self.breaks_m) + 1:
            raise TerrainError(
                f"{self.name}: need len(heights) == len(breaks) + 1, got {len(self.heights_m)} and "
                f"{len(self.breaks_m)}"
            )
        if any(b1 <= b0 for b0, b1 in zip(self.breaks_m, self.breaks_m[1:], strict=False)):
            raise TerrainError(f"{self.name}: breaks must be strictly increasing, got {self.breaks_m}")
        if any(math.isnan(h) for h in self.heights_m):
            raise TerrainError(f"{self.name}: heights must not be NaN")
        finite = [h for h in self.heights_m if math.isfinite(h)]
        self.lowest_support_m = min(finite) if finite else 0.0

    def segment_index(self, x_m: float) -> int:
        """Index of the segment holding ``x_m`` (right-continuous at breaks)."""
        return bisect.bisect_right(self.breaks_m, x_m)

    def height(self, x_m: float) -> float:
        """Surface height [m] at ``x_m``; ``-inf`` over a gap."""
        return self.heights_m[bisect.bisect_right(self.breaks_m, x_m)]

    def heights(self, x_m: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`height`."""
        idx = np.searchsorted(np.asarray(self.breaks_m), np.asarray(x_m, dtype=float), side="right")
        return np.asarray(self.heights_m)[idx]

    def is_support(self, x_m: float) -> bool:
        """True where there is surface to stand on."""
        return math.isfinite(self.height(x_m))

    def segment(self, index: int) -> Segment:
        """The segment with the given index."""
        lo = self.breaks_m[index - 1] if index > 0 else -math.inf
        hi = self.breaks_m[index] if index < len(self.breaks_m) else math.inf
        return Segment(lo, hi, self.heights_m[index])

    def landing_region(self, x_m: float) -> Segment:
        """The supporting segment a touchdown at ``x_m`` lands on (a gap segment if it misses)."""
        return self.segment(self.segment_index(x_m))

    def max_height_between(self, x0_m: float, x1_m: float) -> float:
        """Highest surface [m] over ``[min(x0, x1), max(x0, x1)]`` (for swing clearance)."""
        lo, hi = sorted((x0_m, x1_m))
        i0, i1 = self.segment_index(lo), self.segment_index(hi)
        return max(self.heights_m[i0 : i1 + 1])

    def footholds(self) -> np.ndarray:
        """Intended footholds ``(x, z)`` [m], shape (K, 2), in walking order."""
        xs = np.asarray(self.foothold_x_m, dtype=float)
        return np.column_stack([xs, self.heights(xs)]) if xs.size else np.zeros((0, 2))


def _positive(name: str, **values: float) -> None:
    for key, value in values.items():
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise TerrainError(f"{name}: {key} must be a positive finite number, got {value!r}")


def flat() -> Terrain:
    """Flat ground at z = 0."""
    return Terrain("flat", [], [0.0])


def stairs(
    height_m: float = 0.02,
    tread_m: float = 0.3,
    steps_up: int = 3,
    landing_treads: int = 2,
    steps_down: int = 3,
    start_x_m: float = 0.45,
) -> Terrain:
    """Stairs up, a landing, then stairs down back to z = 0.

    Args:
        height_m: riser height [m].
        tread_m: tread length [m] (one footstep per tread when it equals the step length).
        steps_up: number of rising steps.
        landing_treads: treads at the top.
        steps_down: number of descending steps.
        start_x_m: x of the first riser [m].
    """
    _positive("stairs", height_m=height_m, tread_m=tread_m)
    if steps_up < 1 or steps_down < 0 or landing_treads < 1:
        raise TerrainError("stairs: need steps_up >= 1, landing_treads >= 1, steps_down >= 0")
    breaks, heights = [], [0.0]
    level = 0
    profile = [1] * steps_up + [0] * (landing_treads - 1) + [-1] * steps_down
    x = start_x_m
    for change in profile:
        level += change
        if change != 0:
            breaks.append(x)
            heights.append(level * height_m)
        x += tread_m
    # Footholds mid-tread, starting with the first tread.
    n_treads = steps_up + landing_treads - 1 + steps_down
    holds = [start_x_m + (i + 0.5) * tread_m for i in range(n_treads + 1)]
    params = dict(
        height_m=height_m,
        tread_m=tread_m,
        steps_up=steps_up,
        landing_treads=landing_treads,
        steps_down=steps_down,
        start_x_m=start_x_m,
    )
    return Terrain("stairs", breaks, heights, holds, params, face_hit_event=EventKind.RISER_HIT)


def stepping_stones(
    centres_x_m: list[float] | np.ndarray,
    widths_m: float | list[float] | np.ndarray = 0.08,
    heights_m: float | list[float] | np.ndarray = 0.0,
    name: str = "stones",
    start_platform_end_m: float | None = None,
    params: dict | None = None,
) -> Terrain:
    """Stones of given centres, widths and heights, separated by gaps; ground before the first.

    The robot starts on a platform at z = 0 that ends at ``start_platform_end_m`` (default: just before
    the first stone); past the last stone there is a platform at the last stone's height.
    """
    centres = np.asarray(centres_x_m, dtype=float)
    n = centres.size
    widths = np.broadcast_to(np.asarray(widths_m, dtype=float), (n,))
    heights = np.broadcast_to(np.asarray(heights_m, dtype=float), (n,))
    if n == 0 or np.any(np.diff(centres) <= 0):
        raise TerrainError(f"{name}: stone centres must be a non-empty increasing sequence")
    if np.any(widths <= 0) or not np.all(np.isfinite(heights)):
        raise TerrainError(f"{name}: stone widths must be > 0 and heights finite")
    edges_lo, edges_hi = centres - widths / 2, centres + widths / 2
    if np.any(edges_lo[1:] <= edges_hi[:-1]):
        raise TerrainError(f"{name}: stones overlap; make the spacing larger than the width")
    platform_end = edges_lo[0] - 0.05 if start_platform_end_m is None else start_platform_end_m
    if platform_end >= edges_lo[0]:
        raise TerrainError(f"{name}: the start platform must end before the first stone")
    breaks, hs = [float(platform_end)], [0.0, GAP]
    for lo, hi, h in zip(edges_lo, edges_hi, heights, strict=True):
        breaks += [float(lo), float(hi)]
        hs += [float(h), GAP]
    hs[-1] = float(heights[-1])  # run-out platform after the last stone
    breaks.pop()
    hs.pop(-2)
    return Terrain(name, breaks, hs, [float(c) for c in centres], params or {})


def uniform_stones(
    step_length_m: float = 0.3, count: int = 14, width_m: float = 0.08, first_x_m: float | None = None
) -> Terrain:
    """Equally spaced stones at z = 0, one footstep per stone (spacing = step length).

    Args:
        step_length_m: centre-to-centre spacing [m].
        count: number of stones.
        width_m: stone width [m].
        first_x_m: centre of the first stone [m] (None: one spacing from x = 0); a larger value lengthens
            the start platform.
    """
    _positive("uniform stones", step_length_m=step_length_m, width_m=width_m)
    if count < 1:
        raise TerrainError("uniform stones: count must be >= 1")
    first = step_length_m if first_x_m is None else first_x_m
    centres = first + step_length_m * np.arange(count)
    params = dict(step_length_m=step_length_m, count=count, width_m=width_m)
    if first_x_m is not None:
        params["first_x_m"] = float(first_x_m)
    return stepping_stones(centres, width_m, 0.0, name="stones", params=params)


def random_stones(
    seed: int = 0,
    count: int = 14,
    step_length_range_m: tuple[float, float] = (0.2, 0.32),
    height_range_m: tuple[float, float] = (-0.02, 0.02),
    width_m: float = 0.08,
    first_x_m: float | None = None,
) -> Terrain:
    """Non-uniform stones: seeded random spacing and heights (the paper's Fig. 15 terrain).

    Args:
        seed: seeds the spacings and heights.
        count: number of stones.
        step_length_range_m: range of the centre-to-centre spacings [m] (the first stone sits one drawn
            spacing from x = 0 unless ``first_x_m`` is given).
        height_range_m: range of the stone heights [m].
        width_m: stone width [m].
        first_x_m: centre of the first stone [m]: the same seeded stones are shifted so that the first one
            is there (a longer start platform). None: at its drawn spacing from x = 0.
    """
    lo, hi = step_length_range_m
    if not (0 < lo <= hi):
        raise TerrainError(f"random stones: need 0 < min step <= max step, got {step_length_range_m}")
    if first_x_m is not None and not (isinstance(first_x_m, int | float) and math.isfinite(first_x_m)):
        raise TerrainError(f"random stones: first_x_m must be a finite number, got {first_x_m!r}")
    rng = np.random.default_rng(seed)
    spacing = rng.uniform(lo, hi, size=count)
    centres = np.cumsum(spacing)
    if first_x_m is not None:
        centres = centres - centres[0] + float(first_x_m)
    heights = rng.uniform(*height_range_m, size=count)
    params = dict(
        seed=seed,
        count=count,
        step_length_range_m=list(step_length_range_m),
        height_range_m=list(height_range_m),
        width_m=width_m,
    )
    if first_x_m is not None:
        params["first_x_m"] = float(first_x_m)
    return stepping_stones(centres, width_m, heights, name="random-stones", params=params)


#: Terrain builders by name; the names, in this order, are :data:`crane_dynamics.choices.TERRAIN_NAMES`
#: (kept there so the command line lists them without importing numpy).
TERRAINS: dict[str, Callable[..., Terrain]] = dict(
    zip(TERRAIN_NAMES, (flat, stairs, uniform_stones, random_stones), strict=True)
)


def make_terrain(name: str, **params) -> Terrain:
    """Build a terrain by name (``flat``, ``stairs``, ``stones``, ``random-stones``).

    Raises:
        TerrainError: unknown name or invalid parameters.
    """
    try:
        factory = TERRAINS[name]
    except KeyError:
        raise TerrainError(f"unknown terrain {name!r}; valid terrains: {', '.join(TERRAINS)}") from None
    import inspect

    valid = list(inspect.signature(factory).parameters)
    unknown = [key for key in params if key not in valid]
    if unknown:
        raise TerrainError(
            f"terrain {name!r} has no parameter {', '.join(unknown)}; valid parameters: "
            f"{', '.join(valid) or 'none'}"
        )
    return factory(**params)
