"""crane_ik.footholds: the planner's arguments, stair treads, the touchdown geometry (more in test_walker)."""

from __future__ import annotations

import math

import pytest

from crane_dynamics.terrain import flat, stairs
from crane_ik.exceptions import InvalidOptionError
from crane_ik.footholds import FootholdPlanner, touchdown_hip_x


def test_planner_arguments_are_checked() -> None:
    with pytest.raises(InvalidOptionError, match="flat_step_length_m"):
        FootholdPlanner(flat(), 0.0, 1.1)
    with pytest.raises(InvalidOptionError, match="max_step_ratio"):
        FootholdPlanner(flat(), 0.3, float("nan"))


def test_stairs_footholds_are_the_treads_in_order() -> None:
    terrain = stairs(height_m=0.02)
    planner = FootholdPlanner(terrain, 0.34, 1.1)
    treads = terrain.footholds()[:, 0]
    x, fixed, seen = -0.5, False, []
    for _ in range(40):
        (x, z), fixed = planner.next_foothold(x)
        assert z == pytest.approx(terrain.height(x))
        if fixed:
            seen.append(x)
    assert seen == pytest.approx(list(treads))


def test_touchdown_hip_is_where_both_legs_meet() -> None:
    """The hip at ``touchdown_hip_x`` is ``stance`` from the stance foot and ``swing`` from the foothold."""
    step, dz, stance, swing = 0.3, -0.02, 0.69, 0.66
    x = touchdown_hip_x(step, dz, stance, swing)
    z = math.sqrt(stance**2 - x**2)
    assert math.hypot(x - step, z - dz) == pytest.approx(swing, abs=1e-12)
    assert math.isnan(touchdown_hip_x(2.0, 0.0, 0.7, 0.7))  # too far apart: the legs cannot meet
