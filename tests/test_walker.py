"""The paper's control chain walking every terrain of the paper, with PD and HF.

Each terrain run is the layout ``crane walk`` uses (:func:`crane_rl.walking.walks.build_terrain`), short
and seeded:
the start-up, the ramp on the start platform and enough steps to reach past the terrain feature (stairs: up,
across the landing and down to the ground again). Runs are cached per module so the no-fall, impact-height
and foothold-metric tests share them.

Tolerances: impacts lie on the surface to 1e-9 m (the simulator locates touchdown by bisection to ~1e-15 s);
the closed-form and QP IK agree to 1e-7 rad on reachable targets inside the joint limits (the QP solve stops
at a foot error of 1e-9 m; with the leg Jacobian's smallest singular value ≳ 0.03 m/rad there, that is
≲ 3e-8 rad).
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from crane_dynamics.config_paths import leaf_fields
from crane_dynamics.controllers.hf import HFController
from crane_dynamics.controllers.pd import PDController
from crane_dynamics.terrain import flat, stairs, uniform_stones
from crane_ik.footholds import FootholdPlanner, touchdown_hip_x
from crane_ik.swing_trajectory import SwingPlan, swing_point
from crane_rl.walking.leg_ik import ClosedFormLegIK, CraneIKLegIK
from crane_rl.walking.walk_metrics import foothold_metrics, joint_error_stats
from crane_rl.walking.walker_config import (
    IKConfig,
    SwingConfig,
    WalkerConfig,
    default_walker_config,
    legacy_walker_config,
)
from crane_rl.walking.walks import WalkSpec, simulate_walk

#: (terrain, height [m], step length [m], seed, steps): the issue's terrains, each walked past its feature.
TERRAIN_CASES = [
    ("flat", None, None, 0, 8),
    ("stairs", 0.01, None, 0, 12),
    ("stairs", 0.02, None, 0, 12),
    ("stones", None, 0.2, 0, 10),
    ("stones", None, 0.23, 0, 10),
    ("stones", None, 0.3, 0, 10),
    ("stones", None, 0.4, 0, 10),
    ("random-stones", None, None, 1, 10),
    ("random-stones", None, None, 2, 10),
]
CONTROLLERS = ("pd", "hf")
#: Cells the walker cannot walk physically: after a touchdown
#: the trailing foot would move forward along the ground and slightly into it (post-impact vertical
#: velocity <= 0), a scuff, so the run ends with an invalid impact.
NO_LIFTOFF_CASES = [
    (("stairs", 0.03, None, 0, 12), "pd"),
    (("stairs", 0.03, None, 0, 12), "hf"),
    (("random-stones", None, None, 0, 10), "pd"),
]


def _case_id(case) -> str:
    name, h, length, seed, steps = case
    return (
        f"{name}"
        + (f"-h{h}" if h else "")
        + (f"-L{length}" if length else "")
        + (f"-seed{seed}" if name == "random-stones" else "")
    )


_RUNS: dict = {}


def walk(case, controller: str, contact_model: str = "frictional"):
    """The cached run of ``case`` with ``controller`` (under ``contact_model``)."""
    key = (case, controller, contact_model)
    if key not in _RUNS:
        name, h, length, seed, steps = case
        # The closed-form IK: the same walk as the default QP IK (test_walking_with_qp_ik_matches_closed_form)
        # in about half the time.
        spec = WalkSpec(
            terrain=name,
            steps=steps,
            controller=controller,
            seed=seed,
            height_m=h,
            step_length_m=length,
            walker=WalkerConfig(ik=IKConfig(method="closed-form")),
            contact_model=contact_model,
        )
        _RUNS[key] = simulate_walk(spec)
    return _RUNS[key]


@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("case", TERRAIN_CASES, ids=_case_id)
def test_walks_terrain_without_falling(case, controller: str) -> None:
    run = walk(case, controller)
    m = run.metrics
    assert m["termination"] == "steps_done", (
        f"{_case_id(case)} / {controller}: {m['termination']} {m['events']}"
    )
    assert m["success"] and not m["fell"]
    assert m["steps"] == case[4]
    expected = HFController if controller == "hf" else PDController
    assert all(isinstance(c, expected) for c in run.controller.joint_controllers)
    assert isinstance(run.controller.startup_controller, expected)
    # The foothold gait takes over after the timed start-up steps.
    assert run.controller.foothold_table()["step_index"][0] == run.controller.config.start.steps
    # Every foothold step landed; the planner's fixed footholds (treads, stones) were all on the support.
    assert m["foothold_landed"] == m["foothold_planned"] - 1  # the last one is in flight when the run stops
    assert m["off_support_steps"] == 0
    if case[0] == "stairs":
        # Up, across the landing, down: the touchdowns visit every level 0, h, 2h, 3h and come back to 0.
        h = case[1]
        zs = np.array([imp.foot_xz[1] for imp in run.result.impacts])
        top = int(np.argmax(zs))
        np.testing.assert_allclose(zs.max(), 3 * h, atol=1e-12)
        assert np.sum(np.isclose(zs, 3 * h, atol=1e-12)) >= 2, "no step across the landing"
        assert np.isclose(zs[-1], 0.0, atol=1e-12) and top < zs.size - 1, "did not come down again"
    if case[0] in ("stones", "random-stones"):
        fixed = run.controller.foothold_table()["fixed"]
        assert fixed.sum() >= 4, "fewer than 4 stones walked"


@pytest.mark.parametrize(
    ("case", "controller"), NO_LIFTOFF_CASES, ids=lambda v: _case_id(v) if isinstance(v, tuple) else v
)
def test_cells_without_lift_off_end_with_an_invalid_impact(case, controller: str) -> None:
    """The pinned model's limitation, measured: these runs stay physical (no pull, slip or over-speed) up
    to a touchdown after which the trailing foot would not lift off; the run ends there, as a fall. When a
    better walker fixes a cell, this test fails and the cell moves to ``TERRAIN_CASES``."""
    run = walk(case, controller, "pinned")
    m = run.metrics
    assert m["termination"] == "invalid_impact", m["events"]
    last = run.result.impacts[-1].result
    assert last.problems == ["no_liftoff"] and last.trailing_foot_velocity_mps[1] <= 0.0
    assert m["physical"] and m["lift_off_samples"] == 0 and m["slip_samples"] == 0
    assert m["steps"] >= 5  # it gets past the start and onto the terrain first


@pytest.mark.parametrize(
    ("case", "controller"), NO_LIFTOFF_CASES, ids=lambda v: _case_id(v) if isinstance(v, tuple) else v
)
def test_the_frictional_model_takes_the_impact_the_pinned_one_cannot(case, controller: str) -> None:
    """The same cells under the frictional model: the touchdown that ended the pinned run is an impulse
    over both feet, and the run goes on past it, ended (if at all) by neither an invalid impact nor a
    force outside a cone."""
    pinned = walk(case, controller, "pinned")
    run = walk(case, controller)
    m = run.metrics
    assert m["termination"] not in ("invalid_impact", "lift_off", "slip"), m["events"]
    failing = pinned.result.impacts[-1]
    assert m["steps"] >= pinned.metrics["steps"] and run.result.t[-1] > failing.t_s + 0.01
    same = run.result.impacts[len(pinned.result.impacts) - 1]
    assert same.t_s == pytest.approx(failing.t_s, abs=1e-9)  # up to it the two runs are the same
    touchdown = [e for e in run.result.events if e.kind == "touchdown" and e.t_s == same.t_s]
    assert touchdown and "frictional impact over both feet" in touchdown[0].detail
    assert "no_liftoff" in touchdown[0].detail
    assert same.result.kinetic_energy_loss_j >= 0.0


@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("case", TERRAIN_CASES, ids=_case_id)
def test_impacts_on_the_surface(case, controller: str) -> None:
    run = walk(case, controller)
    for imp in run.result.impacts:
        x, z = float(imp.foot_xz[0]), float(imp.foot_xz[1])
        assert abs(z - run.terrain.height(x)) < 1e-9
        assert imp.result.valid
    assert run.metrics["impact_height_error_max_m"] < 1e-9


@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("case", [c for c in TERRAIN_CASES if c[0] != "flat"], ids=_case_id)
def test_foothold_metrics_match_the_touchdowns(case, controller: str) -> None:
    run = walk(case, controller)
    m = run.metrics
    table = run.controller.foothold_table()
    landed = np.isfinite(table["achieved_xz"][:, 0])
    expected = table["achieved_xz"][landed, 0] - table["target_xz"][landed, 0]
    np.testing.assert_allclose(m["foothold_errors_m"], expected, rtol=0, atol=0)
    # The achieved points are the impact points of the foothold steps.
    impacts = np.array([imp.foot_xz for imp in run.result.impacts])
    startup = run.controller.config.start.steps
    np.testing.assert_allclose(
        table["achieved_xz"][landed], impacts[startup : startup + landed.sum()], atol=0
    )
    tol = m["foothold_tolerance_m"]
    assert m["misplaced_steps"] == int(np.sum(np.abs(expected) > tol))
    assert m["misplaced_fraction"] == pytest.approx(m["misplaced_steps"] / len(expected))
    # SAME is the sum of |mean| over the joints, in both units.
    means = [m["joint_error"][j]["mean_rad"] for j in ("q1", "q2", "q3", "q4")]
    assert m["same_rad"] == pytest.approx(sum(abs(v) for v in means))
    assert m["same_deg"] == pytest.approx(math.degrees(m["same_rad"]))
    assert len(m["peak_torque_nm"]) == 4 and max(m["peak_torque_nm"]) <= 50.0 + 1e-9
    # Per-step speed: the hip's travel between the step's lift-off and touchdown over its duration.
    speeds = np.array([np.nan if v is None else v for v in m["foothold_step_speed_mps"]])
    assert np.array_equal(np.isfinite(speeds), landed)
    q_floating, _ = run.result.floating()
    td = [(imp.t_s, q_floating[imp.sample_index, 0]) for imp in run.result.impacts]
    expected_speeds = [
        (td[startup + i][1] - td[startup + i - 1][1]) / (td[startup + i][0] - td[startup + i - 1][0])
        for i in range(int(landed.sum()))
    ]
    np.testing.assert_allclose(speeds[landed], expected_speeds, rtol=1e-9)
    assert m["foothold_step_lean_rad"] == pytest.approx(list(table["lean_rad"]))


def test_foothold_metrics_definition() -> None:
    terrain = uniform_stones(0.3, count=3, width_m=0.1, first_x_m=1.0)
    # Stones span [0.95, 1.05], [1.25, 1.35]; the last one runs on into the run-out platform from 1.55.
    target = np.array([[1.0, 0.0], [1.3, 0.0], [1.6, 0.0], [1.9, 0.0]])
    achieved = np.array([[1.01, 0.0], [1.36, 0.0], [1.63, 0.0], [np.nan, np.nan]])
    m = foothold_metrics(terrain, target, achieved, tolerance_m=0.02)
    np.testing.assert_allclose(m["foothold_errors_m"], [0.01, 0.06, 0.03], atol=1e-12)
    assert m["misplaced_steps"] == 2 and m["off_support_steps"] == 1  # 1.36 is past the stone's edge 1.35
    assert m["misplaced_fraction"] == pytest.approx(2 / 3)
    assert m["foothold_landed"] == 3 and m["foothold_planned"] == 4


def test_joint_error_stats_units() -> None:
    q = np.zeros((4, 4))
    q_ref = np.array([[0.1, -0.2, 0.0, 0.05]] * 4) + np.array([[0.01], [-0.01], [0.01], [-0.01]])
    stats = joint_error_stats(q_ref, q)
    assert stats["joint_error"]["q1"]["mean_rad"] == pytest.approx(0.1)
    assert stats["joint_error"]["q2"]["mean_deg"] == pytest.approx(math.degrees(-0.2))
    assert stats["joint_error"]["q3"]["std_rad"] == pytest.approx(0.01)
    assert stats["same_rad"] == pytest.approx(0.35)
    assert stats["same_deg"] == pytest.approx(math.degrees(0.35))


def test_planner_ramps_to_the_first_stone_and_takes_stones_in_order() -> None:
    cfg = WalkerConfig()
    terrain = uniform_stones(0.4, count=4, width_m=0.1, first_x_m=1.2)
    planner = FootholdPlanner(terrain, cfg.footholds.flat_step_length_m, cfg.footholds.max_step_ratio)
    x, steps = 0.3, []
    fixed_flags = []
    while x < 2.3:
        target, fixed = planner.next_foothold(x)
        steps.append(target[0] - x)
        fixed_flags.append(fixed)
        x = float(target[0])
    assert max(steps) <= cfg.footholds.max_step_ratio * 0.4 + 1e-12
    lands = np.cumsum(steps) + 0.3
    assert np.any(np.isclose(lands, 1.2, atol=1e-12))
    np.testing.assert_allclose(lands[np.array(fixed_flags)], [1.2, 1.6, 2.0, 2.4], atol=1e-12)
    # Free platform steps are even.
    free = np.array(steps)[~np.array(fixed_flags)]
    np.testing.assert_allclose(free, free[0], atol=1e-12)
    # Flat ground: free steps of the configured length.
    assert FootholdPlanner(
        flat(), cfg.footholds.flat_step_length_m, cfg.footholds.max_step_ratio
    ).next_foothold(1.0)[0][0] == pytest.approx(1.0 + cfg.footholds.flat_step_length_m)
    # A foot that landed a bit short of a stone still counts as on it.
    target, fixed = planner.next_foothold(1.6 - 0.03)
    assert fixed and target[0] == pytest.approx(2.0)
    # Stairs footholds are mid-tread.
    sterrain = stairs(0.02, 0.3, 2, 1, 2, start_x_m=1.0)
    target, fixed = FootholdPlanner(
        sterrain, cfg.footholds.flat_step_length_m, cfg.footholds.max_step_ratio
    ).next_foothold(1.15)
    assert fixed and target[0] == pytest.approx(1.45) and target[1] == pytest.approx(0.04)


def test_swing_trajectory_shape() -> None:
    cfg = WalkerConfig()
    plan = SwingPlan(np.array([0.0, 0.0]), np.array([0.6, 0.02]), 0.08, -0.2, 0.3)
    x0, z0, _, _ = swing_point(plan, cfg.swing.shape(), 0.0, 0.0)
    assert (x0, z0) == (0.0, 0.0)
    x, z, dx, _ = swing_point(plan, cfg.swing.shape(), cfg.swing.xfrac, cfg.swing.xfrac)
    assert x == pytest.approx(0.6) and dx == 0.0  # x reaches the foothold at xfrac and stays
    _, z, _, dz = swing_point(plan, cfg.swing.shape(), cfg.swing.apex_phase, cfg.swing.apex_phase)
    assert z == pytest.approx(0.08) and abs(dz) < 1e-12  # the apex
    _, z, _, _ = swing_point(plan, cfg.swing.shape(), 1.0, 1.0)
    assert z == pytest.approx(0.02)  # the foothold height at s = 1
    _, z2, _, dz2 = swing_point(plan, cfg.swing.shape(), 1.2, 1.2)
    assert z2 < 0.02 and dz2 < 0  # and on below it, so touchdown always happens
    # Continuous in z across the apex and s = 1.
    for s in (cfg.swing.apex_phase, 1.0):
        a = swing_point(plan, cfg.swing.shape(), s - 1e-9, s - 1e-9)[1]
        b = swing_point(plan, cfg.swing.shape(), s + 1e-9, s + 1e-9)[1]
        assert abs(a - b) < 1e-7


@pytest.mark.parametrize("smooth", [False, True])
def test_swing_path_derivatives_match_finite_differences(smooth: bool) -> None:
    """dx/ds and dz/ds against central differences (step 1e-6, tolerance 1e-5 m per unit phase) at phases
    inside every segment."""
    cfg = WalkerConfig(swing=SwingConfig(smooth=smooth))
    plan = SwingPlan(np.array([-0.1, 0.0]), np.array([0.3, 0.03]), 0.09, 0.0, 0.3)
    h = 1e-6
    for s in (0.05, 0.2, 0.45, 0.55, 0.65, 0.8, 0.95, 1.1):
        _, _, dx, dz = swing_point(plan, cfg.swing.shape(), s, s)
        xp, zp, _, _ = swing_point(plan, cfg.swing.shape(), s + h, s + h)
        xm, zm, _, _ = swing_point(plan, cfg.swing.shape(), s - h, s - h)
        assert dx == pytest.approx((xp - xm) / (2 * h), abs=1e-5), s
        assert dz == pytest.approx((zp - zm) / (2 * h), abs=1e-5), s


def test_smooth_swing_starts_from_rest_and_has_no_velocity_step() -> None:
    """The smooth path leaves the ground with zero velocity and its vertical velocity is continuous into
    the descent past s = 1; the legacy path has a step there (the touchdown kick of docs/walker.md,
    "Presets")."""
    plan = SwingPlan(np.array([-0.1, 0.0]), np.array([0.3, 0.03]), 0.09, 0.0, 0.3)
    smooth, sharp = (
        WalkerConfig(swing=SwingConfig(smooth=True)),
        WalkerConfig(swing=SwingConfig(smooth=False)),
    )
    _, _, dx0, dz0 = swing_point(plan, smooth.swing.shape(), 0.0, 0.0)
    assert dx0 == 0.0 and abs(dz0) < 1e-12
    assert swing_point(plan, sharp.swing.shape(), 0.0, 0.0)[3] > 0.1  # full speed at lift-off
    before, after = (
        swing_point(plan, smooth.swing.shape(), 1.0 - 1e-9, 1.0 - 1e-9)[3],
        swing_point(plan, smooth.swing.shape(), 1.0 + 1e-9, 1.0 + 1e-9)[3],
    )
    assert after == pytest.approx(-smooth.swing.descent_m_per_phase) and before == pytest.approx(
        after, abs=1e-6
    )
    before, after = (
        swing_point(plan, sharp.swing.shape(), 1.0 - 1e-9, 1.0 - 1e-9)[3],
        swing_point(plan, sharp.swing.shape(), 1.0 + 1e-9, 1.0 + 1e-9)[3],
    )
    assert abs(before - after) > 0.2
    # It still lands on the foothold at s = 1 and reaches the apex.
    assert swing_point(plan, smooth.swing.shape(), 1.0, 1.0)[1] == pytest.approx(0.03)
    assert swing_point(plan, smooth.swing.shape(), smooth.swing.apex_phase, smooth.swing.apex_phase)[
        1
    ] == pytest.approx(0.09)


def test_touchdown_hip_geometry() -> None:
    # Level step, equal legs: the hip is midway.
    assert touchdown_hip_x(0.3, 0.0, 0.7, 0.7) == pytest.approx(0.15)
    # Stepping down moves the meeting point forward; the point is at the right distances.
    x = touchdown_hip_x(0.3, -0.03, 0.699, 0.687)
    assert x > touchdown_hip_x(0.3, 0.0, 0.699, 0.687)
    z = math.sqrt(0.699**2 - x**2)
    assert math.hypot(0.3 - x, -0.03 - z) == pytest.approx(0.687)
    assert math.isnan(touchdown_hip_x(2.0, 0.0, 0.7, 0.7))


def test_closed_form_and_qp_ik_agree() -> None:
    """The exact box QP through crane_ik and the closed form give the same swing-leg joints for reachable
    targets inside the limits (URDF: hip [-100°, 30°], knee [0°, 100°])."""
    lt, ls = 0.401, 0.300
    closed = ClosedFormLegIK(lt, ls)
    qp = CraneIKLegIK("qp-daqp")
    rng = np.random.default_rng(0)
    for _ in range(200):
        pitch = rng.uniform(-0.1, 0.4)
        hip = rng.uniform(-1.2, 0.4)
        knee = rng.uniform(0.1, 1.5)
        thigh = hip + pitch
        foot = (
            -lt * math.sin(thigh) - ls * math.sin(thigh + knee),
            -lt * math.cos(thigh) - ls * math.cos(thigh + knee),
        )
        h_cf, k_cf = closed.solve(0, foot, pitch)
        qp.reset(0, np.array([hip + rng.normal(0, 0.05), knee + rng.normal(0, 0.05)]))
        h_qp, k_qp = qp.solve(0, foot, pitch)
        assert qp.last_result.converged
        assert abs(h_cf - hip) < 1e-9 and abs(k_cf - knee) < 1e-9
        assert abs(h_qp - h_cf) < 1e-7 and abs(k_qp - k_cf) < 1e-7


def test_walking_with_qp_ik_matches_closed_form() -> None:
    """The same short run with the QP IK in the loop: the references agree with the closed form's."""
    from dataclasses import replace

    spec = WalkSpec(terrain="stones", steps=5, controller="hf", step_length_m=0.3)
    a = simulate_walk(replace(spec, walker=WalkerConfig(ik=IKConfig(method="closed-form"))))
    b = simulate_walk(replace(spec, walker=WalkerConfig(ik=IKConfig(method="qp-daqp"))))
    assert b.metrics["success"] and a.metrics["success"]
    la, lb = a.controller.reference_log(), b.controller.reference_log()
    n = min(la["q_ref"].shape[0], lb["q_ref"].shape[0])
    assert abs(la["q_ref"].shape[0] - lb["q_ref"].shape[0]) <= 2
    np.testing.assert_allclose(lb["q_ref"][:n], la["q_ref"][:n], atol=1e-5)


@pytest.mark.parametrize(
    ("bad", "named"),
    [
        ({"speed.desired_mps": 0.0}, "speed.desired_mps"),
        ({"swing.xfrac": 1.5}, "swing.xfrac"),
        ({"swing.apex_phase": 1.0}, "swing.apex_phase"),
        ({"control.stance_kp": (1.0, 2.0, 3.0)}, "control.stance_kp"),
        ({"control.swing_kd": (-1.0, 1.0)}, "control.swing_kd"),
        ({"ik.method": "nope"}, "ik.method"),
        ({"control.controller": "lqr"}, "control.controller"),
        ({"start.steps": -1}, "start.steps"),
        ({"lean.min_rad": 0.5, "lean.max_rad": 0.1}, "lean.min_rad"),
        ({"contact.friction_mu": 0.0}, "contact.friction_mu"),
        ({"stance.step_down_knee_release": 1.5}, "stance.step_down_knee_release"),
        ({"touchdown.leg_fraction": 0.0}, "touchdown.leg_fraction"),
        ({"swing.clearnce_m": 0.1}, "swing.clearance_m"),  # misspelt: the message names the right one
        ({"clearance_m": 0.1}, "swing.clearance_m"),  # a flat name: the message names its group
        ({"swing": 0.1}, "swing.clearance_m"),  # a group is not a value
        ({"contact.filter": "false"}, "contact.filter must be true or false"),  # a string is no bool
        ({"contact.friction_mu": "x"}, "contact.friction_mu"),
        ({"control.transition_time_s": -0.1}, "control.transition_time_s"),
        ({"stance.step_down_knee_max_rad": -0.1}, "stance.step_down_knee_max_rad"),
        ({"touchdown.offset_max_m": -0.01}, "touchdown.offset_max_m"),
        ({"start.kp": (1.0, float("nan"), 1.0, 1.0)}, "start.kp"),
        ({"speed.desired_mps": True}, "speed.desired_mps"),
    ],
)
def test_walker_config_rejects_bad_values_naming_the_setting(bad: dict, named: str) -> None:
    with pytest.raises(ValueError, match=re.escape(named)):
        WalkerConfig().with_overrides(bad)


def test_walker_config_groups_are_checked_and_round_trip() -> None:
    """A group must be its own class; ``as_dict`` (what ``metrics.json`` stores) reads back equal."""
    with pytest.raises(ValueError, match="swing must be a SwingConfig"):
        WalkerConfig(swing={"clearance_m": 0.1})  # type: ignore[arg-type]
    legacy = legacy_walker_config({"swing.clearance_m": 0.08})
    assert legacy.swing.clearance_m == 0.08 and legacy.contact.filter is False
    assert WalkerConfig.from_dict(json.loads(json.dumps(legacy.as_dict()))) == legacy
    with pytest.raises(ValueError, match="unknown field.*clearnce_m"):
        WalkerConfig.from_dict({"swing": {"clearnce_m": 0.1}})
    assert WalkerConfig().with_overrides({"control.stance_kp": [320, 150]}).control.stance_kp == (
        320.0,
        150.0,
    )


def test_results_written_before_the_groups_read_back() -> None:
    """``metrics.json`` of results version <= 6 holds the flat walker dict: it reads back, and an old name
    in an override is answered with its path."""
    legacy = legacy_walker_config()
    paths = WalkerConfig.RENAMED_SETTINGS
    assert sorted(paths.values()) == sorted(leaf_fields(legacy))  # every setting has exactly one old name
    flat = {}
    for old, path in paths.items():
        group, leaf = path.split(".")
        value = getattr(getattr(legacy, group), leaf)
        flat[old] = list(value) if isinstance(value, tuple) else value  # as JSON stored it
    assert WalkerConfig.from_dict(flat) == legacy
    with pytest.raises(ValueError, match="unknown flat setting.*bogus"):
        WalkerConfig.from_dict({"xfrac": 0.8, "bogus": 1})
    with pytest.raises(ValueError, match="stance_knee_rad: renamed stance.knee_rad"):
        WalkerConfig().with_overrides({"stance_knee_rad": 0.2})
    with pytest.raises(TypeError, match=r"default_walker_config\(\{'swing.xfrac': 0.8\}\)"):
        default_walker_config(xfrac=0.8)


def test_ramp_never_splits_a_slightly_long_step_into_tiny_ones() -> None:
    """Landing 1 mm short of the cap used to turn one 0.225 m step into two 0.11 m steps (a fall)."""
    from crane_ik.footholds import ramp_first_step

    assert ramp_first_step(0.224, 0.2, 0.204, 1.1, 0.34) == pytest.approx(0.224)
    assert ramp_first_step(0.225, 0.2, 0.204, 1.1, 0.34) == pytest.approx(0.225)
    assert ramp_first_step(0.225, 0.2, 0.204, 1.1) < 0.12  # without the allowance: the old split
    # Long ways still ramp in several steps, each within the cap.
    first = ramp_first_step(1.2, 0.3, 0.27, 1.1, 0.34)
    assert 0.27 <= first <= 1.1 * 0.3


def test_post_impact_transition_starts_at_the_measured_joints() -> None:
    """With ``control.transition_time_s`` the first reference of a foothold step equals the measured
    joints (zero error, so no torque step at the impact) and the plan is back in force after the
    transition."""
    from crane_rl.walking.walks import WalkSpec, simulate_walk

    walker = WalkerConfig().with_overrides({"control.transition_time_s": 0.1})
    run = simulate_walk(WalkSpec(terrain="flat", steps=3, controller="pd", walker=walker))
    log = run.controller.reference_log()
    foothold = np.flatnonzero(np.isfinite(log["phase"]))
    first = foothold[0]
    np.testing.assert_allclose(log["q_ref"][first], log["q"][first], atol=1e-12)
    assert np.max(np.abs(log["q_ref"][first + 30] - log["q"][first + 30])) > 1e-4  # the plan takes over
