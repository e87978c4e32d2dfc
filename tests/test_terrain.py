"""Terrain geometry: flat ground, stairs, uniform and random stepping stones .

Heights are set from the parameters by additions of at most a few O(1) numbers, so positions and heights
are compared at 1e-12 m (double rounding of sums like ``0.45 + 4 * 0.3`` is ~1e-16 m). Gaps are exact
``-inf``.
"""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

from crane_dynamics.exceptions import TerrainError
from crane_dynamics.terrain import (
    GAP,
    TERRAINS,
    Terrain,
    flat,
    make_terrain,
    random_stones,
    stairs,
    stepping_stones,
    uniform_stones,
)

#: Rounding tolerance for break positions and heights [m] (see module docstring).
ATOL = 1e-12
#: Small offset [m] to probe just inside a segment next to a break (>> ATOL, << any tread or stone).
EPS = 1e-6


def test_flat_is_zero_everywhere() -> None:
    t = flat()
    xs = np.linspace(-100.0, 100.0, 101)
    assert np.all(t.heights(xs) == 0.0)
    assert t.height(3.7) == 0.0 and t.is_support(-5.0)
    assert t.max_height_between(-10.0, 10.0) == 0.0
    assert t.footholds().shape == (0, 2)
    assert t.lowest_support_m == 0.0


def test_stairs_geometry_up_landing_down() -> None:
    """Risers at start + k * tread; heights rise by ``height`` per step, hold, then come back to 0."""
    h, tread, x0 = 0.05, 0.25, 0.4
    t = stairs(height_m=h, tread_m=tread, steps_up=3, landing_treads=2, steps_down=3, start_x_m=x0)
    # Up at x0, x0+T, x0+2T; the landing spans 2 treads (no riser at x0+3T); down at x0+4T .. x0+6T.
    expected_breaks = [x0 + k * tread for k in (0, 1, 2, 4, 5, 6)]
    np.testing.assert_allclose(t.breaks_m, expected_breaks, rtol=0, atol=ATOL)
    np.testing.assert_allclose(t.heights_m, [0, h, 2 * h, 3 * h, 2 * h, h, 0], rtol=0, atol=ATOL)
    assert t.height(x0 - EPS) == 0.0 and t.height(1e3) == pytest.approx(0.0, abs=ATOL)
    # Every riser is a jump of exactly +-h.
    jumps = np.diff(t.heights(np.concatenate([[x0 - EPS], np.asarray(expected_breaks) + EPS])))
    np.testing.assert_allclose(np.abs(jumps), h, rtol=0, atol=ATOL)
    assert list(np.sign(jumps)) == [1, 1, 1, -1, -1, -1]


def test_stairs_footholds_are_mid_tread() -> None:
    """Each foothold is the middle of a tread: the whole tread [x - T/2, x + T/2) is one level surface,
    and the footholds are one tread apart, starting on the first tread."""
    h, tread, x0 = 0.03, 0.3, 0.45
    t = stairs(height_m=h, tread_m=tread, start_x_m=x0)
    holds = np.asarray(t.foothold_x_m)
    np.testing.assert_allclose(np.diff(holds), tread, rtol=0, atol=ATOL)
    assert holds[0] == pytest.approx(x0 + tread / 2, abs=ATOL)
    for x in holds:
        probe = np.linspace(x - tread / 2 + EPS, x + tread / 2 - EPS, 21)
        assert np.ptp(t.heights(probe)) == 0.0, f"foothold {x} is not on one level tread"
    np.testing.assert_allclose(t.footholds()[:, 1], t.heights(holds), rtol=0, atol=0)
    # The footholds visit every level: 1h, 2h, 3h (twice on the landing), 2h, 1h, 0.
    np.testing.assert_allclose(t.footholds()[:, 1], np.array([1, 2, 3, 3, 2, 1, 0, 0]) * h, atol=ATOL)


def test_uniform_stones_geometry() -> None:
    """Stones at spacing = step length, given width, at z = 0; gaps (-inf) between them; landing regions."""
    step, width, count = 0.3, 0.08, 6
    t = uniform_stones(step_length_m=step, count=count, width_m=width)
    centres = np.asarray(t.foothold_x_m)
    np.testing.assert_allclose(centres, step * (1 + np.arange(count)), rtol=0, atol=ATOL)
    np.testing.assert_allclose(np.diff(centres), step, rtol=0, atol=ATOL)
    assert t.height(0.0) == 0.0  # start platform under the robot
    for i, c in enumerate(centres):
        assert t.height(c) == 0.0 and t.is_support(c)
        region = t.landing_region(c)
        assert region.is_support and region.height_m == 0.0
        assert region.x_start_m == pytest.approx(c - width / 2, abs=ATOL)
        if i < count - 1:  # the last stone merges into the run-out platform
            assert region.x_end_m == pytest.approx(c + width / 2, abs=ATOL)
            mid = 0.5 * (centres[i] + centres[i + 1])
            assert t.height(mid) == GAP == -math.inf
            assert not t.is_support(mid) and not t.landing_region(mid).is_support
            # Just outside the stone is a gap, just inside is the stone.
            assert t.height(c + width / 2 + EPS) == GAP and t.height(c + width / 2 - EPS) == 0.0
        assert t.height(c - width / 2 - EPS) == GAP and t.height(c - width / 2 + EPS) == 0.0
    assert t.height(centres[-1] + 10.0) == 0.0  # run-out platform
    assert t.lowest_support_m == 0.0


def test_random_stones_seeded_and_within_ranges() -> None:
    """Same seed: identical terrain; different seed: different; spacing and heights within the ranges."""
    lo, hi = 0.2, 0.32
    hmin, hmax = -0.02, 0.02
    a, b = (
        random_stones(seed=3, step_length_range_m=(lo, hi), height_range_m=(hmin, hmax)),
        random_stones(seed=3, step_length_range_m=(lo, hi), height_range_m=(hmin, hmax)),
    )
    c = random_stones(seed=4, step_length_range_m=(lo, hi), height_range_m=(hmin, hmax))
    assert a.breaks_m == b.breaks_m and a.heights_m == b.heights_m and a.foothold_x_m == b.foothold_x_m
    assert a.breaks_m != c.breaks_m and a.heights_m != c.heights_m
    centres = np.asarray(a.foothold_x_m)
    spacing = np.diff(np.concatenate([[0.0], centres]))
    assert np.all((spacing >= lo) & (spacing <= hi)), spacing
    stone_heights = a.heights(centres)
    assert np.all((stone_heights >= hmin) & (stone_heights <= hmax)), stone_heights
    assert len(set(np.round(stone_heights, 12))) == len(centres)  # heights really vary
    gaps = a.heights(0.5 * (centres[1:] + centres[:-1]))
    assert np.all(gaps == GAP)
    assert a.lowest_support_m == pytest.approx(min(0.0, stone_heights.min()), abs=ATOL)
    assert a.params["seed"] == 3


def test_max_height_between() -> None:
    """Highest surface over an interval, either order of the ends, gaps ignored unless all is gap."""
    h = 0.04
    t = stairs(height_m=h, tread_m=0.3, start_x_m=0.45)
    assert t.max_height_between(0.0, 0.4) == 0.0
    assert t.max_height_between(0.0, 0.5) == pytest.approx(h, abs=ATOL)
    assert t.max_height_between(0.5, 0.0) == pytest.approx(h, abs=ATOL)
    assert t.max_height_between(0.0, 10.0) == pytest.approx(3 * h, abs=ATOL)
    assert t.max_height_between(2.0, 2.1) == pytest.approx(h, abs=ATOL)  # second step down
    r = random_stones(seed=1)
    centres = np.asarray(r.foothold_x_m)
    hs = r.heights(centres)
    for i in range(len(centres) - 3):
        assert r.max_height_between(centres[i], centres[i + 3]) == pytest.approx(hs[i : i + 4].max(), abs=0)
    gap_mid = 0.5 * (centres[2] + centres[3])
    assert r.max_height_between(gap_mid - EPS, gap_mid + EPS) == GAP


def test_custom_stepping_stones_heights_and_platform() -> None:
    t = stepping_stones([0.5, 0.8, 1.2], widths_m=[0.1, 0.06, 0.08], heights_m=[0.01, -0.02, 0.03])
    np.testing.assert_allclose(t.heights([0.5, 0.8, 1.2]), [0.01, -0.02, 0.03], atol=0)
    assert t.height(0.5 - 0.05 - 0.05 + EPS) == GAP  # platform ends 5 cm before the first stone
    assert t.height(0.5 - 0.05 - 0.05 - EPS) == 0.0
    assert t.height(0.8 + 0.03 + EPS) == GAP and t.height(0.8 + 0.03 - EPS) == -0.02
    assert t.lowest_support_m == -0.02


def test_make_terrain_builds_every_kind() -> None:
    for name in TERRAINS:
        assert isinstance(make_terrain(name), Terrain)
    assert make_terrain("stairs", height_m=0.1).heights_m[1] == 0.1


def test_make_terrain_unknown_name_names_valid_terrains() -> None:
    with pytest.raises(TerrainError) as err:
        make_terrain("moon")
    message = str(err.value)
    assert "moon" in message
    for name in TERRAINS:
        assert name in message


@pytest.mark.parametrize(
    ("name", "params"),
    [
        ("stairs", {"height_m": -0.01}),
        ("stairs", {"tread_m": float("nan")}),
        ("stairs", {"steps_up": 0}),
        ("stones", {"width_m": 0.5}),  # wider than the spacing: stones overlap
        ("stones", {"count": 0}),
        ("stones", {"step_length_m": 0.0}),
        ("random-stones", {"step_length_range_m": (0.3, 0.2)}),
        ("random-stones", {"count": 0}),
    ],
)
def test_make_terrain_bad_values_raise_terrain_error(name: str, params: dict) -> None:
    with pytest.raises(TerrainError):
        make_terrain(name, **params)


@pytest.mark.parametrize("name", ["flat", "stairs", "stones", "random-stones"])
def test_make_terrain_unknown_parameter_names_valid_parameters(name: str) -> None:
    """An unknown keyword gives a TerrainError naming the bad keyword and the terrain's valid parameters."""
    with pytest.raises(TerrainError) as err:
        make_terrain(name, bogus_param=1.0)
    message = str(err.value)
    assert "bogus_param" in message
    valid = list(inspect.signature(TERRAINS[name]).parameters)
    missing = [p for p in valid if p not in message]
    assert not missing, (
        f"TerrainError for an unknown parameter does not name the valid ones {missing}: {message!r}"
    )


@pytest.mark.parametrize(
    ("breaks", "heights"),
    [([0.0, 1.0], [0.0, 0.1]), ([1.0, 0.5], [0.0, 0.1, 0.2]), ([0.0], [0.0, float("nan")])],
)
def test_terrain_rejects_inconsistent_profiles(breaks: list, heights: list) -> None:
    with pytest.raises(TerrainError):
        Terrain("bad", breaks, heights)
