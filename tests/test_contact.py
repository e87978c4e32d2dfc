"""Ground force on the stance foot and the unilateral-contact checks (crane_dynamics.contact, simulator).

Tolerances: forces agree with the floating model's contact KKT to 1e-9 N (they are 1e2 N in size; the two
computations differ at rounding level, ~1e-11 N measured); event times are compared exactly (the same
deterministic rollout with and without stopping).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from crane_dynamics.contact import (
    contact_violation,
    friction_ratio,
    stance_affine,
    stance_force,
    standing_foot_forces,
)
from crane_dynamics.controllers.contact_filter import ContactFilterConfig, ContactTorqueFilter
from crane_dynamics.coordinates import RELABEL_INV, TORQUE_MAP, floating_from_pinned
from crane_dynamics.exceptions import StateError
from crane_dynamics.gait import TimedGait, gravity_compensation, standing_start, timed_gait_start
from crane_dynamics.metrics import physics_metrics, torque_reversal_share
from crane_dynamics.model import FOOT_FRAMES
from crane_dynamics.simulator import HybridSimulator, SimConfig
from crane_dynamics.terrain import flat

FORCE_ATOL_N = 1e-9


def kkt_force(crane, q: np.ndarray, v: np.ndarray, tau: np.ndarray, stance: int) -> np.ndarray:
    """Independent: the floating model's ``M a + h = S^T tau + J^T f``, ``J a = -Jdot v`` for the stance
    foot's x, z rows, solved as one linear system (numpy), returning ``f`` (x, z) [N]."""
    model = crane.floating
    data = model.createData()
    frame = model.getFrameId(FOOT_FRAMES[stance])
    mass = pin.crba(model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    bias = pin.rnea(model, data, q, v, np.zeros(model.nv))
    pin.computeJointJacobians(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    jac = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)[[0, 2], :]
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    drift = pin.getFrameClassicalAcceleration(model, data, frame, pin.LOCAL_WORLD_ALIGNED).linear[[0, 2]]
    generalized = np.concatenate([np.zeros(3), tau])
    kkt = np.block([[mass, -jac.T], [jac, np.zeros((2, 2))]])
    return np.linalg.solve(kkt, np.concatenate([generalized - bias, -drift]))[model.nv :]


def _applied_torque(result, i: int) -> np.ndarray:
    """The torque ``grf[i]`` is computed under (SimResult docstring)."""
    pre_impact = set((result.impact_index - 1).tolist())
    return result.tau[i] if i == len(result.t) - 1 or i in pre_impact else result.tau[i + 1]


def _timed_walk(crane, steps: int, **config):
    sim = HybridSimulator(crane, flat(), SimConfig(max_time_s=2.0 * steps + 5.0, **config))
    return sim, sim.run(TimedGait(), timed_gait_start(sim), n_steps=steps)


@pytest.fixture(scope="module")
def timed_walk(crane):
    return _timed_walk(crane, 8)


def test_force_matches_floating_kkt_on_a_recorded_walk(crane, timed_walk) -> None:
    _, result = timed_walk
    q, v = result.floating()
    idx = np.arange(0, len(result.t), 7)
    worst = 0.0
    for i in idx:
        expected = kkt_force(crane, q[i], v[i], _applied_torque(result, i), int(result.stance[i]))
        worst = max(worst, float(np.max(np.abs(result.grf[i] - expected))))
    assert worst < FORCE_ATOL_N, worst


def test_force_and_its_affine_form_match_kkt_at_random_states(crane) -> None:
    rng = np.random.default_rng(3)
    data = crane.pinned.createData()
    mass = crane.params.total_mass_kg
    for k in range(40):
        qp, vp, tau, stance = rng.uniform(-0.6, 0.6, 5), rng.normal(0, 3, 5), rng.normal(0, 30, 4), k % 2
        q, v = floating_from_pinned(qp, vp, stance, np.array([0.2, 0.05]), crane.params)
        expected = kkt_force(crane, q, v, tau, stance)
        got = stance_force(crane.pinned, data, qp, vp, TORQUE_MAP[stance] @ tau, mass)
        f0, b, _, _ = stance_affine(crane.pinned, data, qp, vp, TORQUE_MAP[stance], mass)
        np.testing.assert_allclose(got, expected, rtol=0, atol=FORCE_ATOL_N)
        np.testing.assert_allclose(f0 + b @ tau, expected, rtol=0, atol=FORCE_ATOL_N)


def test_the_timed_gait_walks_physically(crane, timed_walk) -> None:
    """Every sample, under either torque alignment, pushes inside the cone; no joint over its limit."""
    _, result = timed_walk
    assert result.termination == "steps_done", result.events[-1]
    q, v = result.floating()
    post = set(result.impact_index.tolist())
    mu = result.friction_mu
    for i in range(0, len(result.t), 5):
        forces = [result.grf[i]]
        if i > 0 and i not in post:  # the torque held over the period ending at t[i]
            forces.append(kkt_force(crane, q[i], v[i], result.tau[i], int(result.stance[i])))
        for fx, fz in forces:
            assert fz >= 0.0 and abs(fx) <= mu * fz, (i, fx, fz)
    m = physics_metrics(result)
    assert m["physical"] and m["lift_off_samples"] == 0 and m["slip_samples"] == 0, m
    assert m["min_normal_force_n"] > 20.0, m
    assert m["max_joint_speed_rad_s"] < 15.0 and m["torque_reversal_share"] == 0.0, m


class _KneePull:
    """The timed gait plus a constant stance-knee flexion torque from ``t_on_s`` on: it pulls the hip
    down, faster than gravity once large enough."""

    role = "stance_knee"

    def __init__(self, torque_nm: float, t_on_s: float) -> None:
        self.torque_nm, self.t_on_s = torque_nm, t_on_s
        self.gait = TimedGait()

    def reset(self, state, sim) -> None:
        self.gait.reset(state, sim)

    def on_touchdown(self, state, sim) -> None:
        self.gait.on_touchdown(state, sim)

    def torque(self, state, sim) -> np.ndarray:
        tau = np.array(self.gait.torque(state, sim), dtype=float)
        if state.t_s >= self.t_on_s - 1e-12:
            stance_joints, swing_joints = ((0, 1), (2, 3)) if state.stance == 0 else ((2, 3), (0, 1))
            joint = {
                "stance_hip": stance_joints[0],
                "stance_knee": stance_joints[1],
                "swing_knee": swing_joints[1],
            }[self.role]
            tau[joint] += self.torque_nm
        return tau


def test_large_stance_knee_torque_lifts_the_foot_off_at_the_right_time(crane) -> None:
    config = dict(max_time_s=0.2, enforce_torque_limits=False, contact_model="pinned")
    sim = HybridSimulator(crane, flat(), SimConfig(physics_checks="record", **config))
    start = timed_gait_start(sim)
    recorded = sim.run(_KneePull(120.0, 0.02), start)
    pulling = np.flatnonzero(recorded.grf[:, 1] < 0)
    assert pulling.size, "the knee torque should pull the foot down"
    first = int(pulling[0])
    assert recorded.t[first] == pytest.approx(0.02, abs=1e-12)  # the step the torque is switched on
    stopped = HybridSimulator(crane, flat(), SimConfig(**config)).run(_KneePull(120.0, 0.02), start)
    assert stopped.termination == "lift_off"
    event = stopped.events[-1]
    assert event.kind == "lift_off" and event.t_s == recorded.t[first]
    assert event.force_xz_n[1] < 0
    q, v = stopped.floating()
    i = len(stopped.t) - 1
    applied = np.array(recorded.tau[first + 1])  # the torque the stopped run was about to hold
    independent = kkt_force(crane, q[i], v[i], applied, int(stopped.stance[i]))
    np.testing.assert_allclose(event.force_xz_n, independent, atol=FORCE_ATOL_N)
    # Without the torque the same start does not lift off in that time.
    calm = HybridSimulator(crane, flat(), SimConfig(**config)).run(_KneePull(0.0, 0.02), start)
    assert calm.termination != "lift_off"


def _state(result, i: int):
    from crane_dynamics.simulator import HybridState

    return HybridState(
        result.qp[i], result.vp[i], int(result.stance[i]), result.stance_foot_xz[i], result.t[i]
    )


class _HipPush(_KneePull):
    """A stance-hip torque: it rotates the stance leg about the foot and pushes the foot sideways."""

    role = "stance_hip"


def test_sideways_push_beyond_friction_slips(crane) -> None:
    config = dict(max_time_s=0.15, friction_mu=0.5, contact_model="pinned")
    sim = HybridSimulator(crane, flat(), SimConfig(**config))
    result = sim.run(_HipPush(40.0, 0.03), timed_gait_start(sim))
    assert result.termination == "slip", result.events
    event = result.events[-1]
    assert event.t_s >= 0.03 - 1e-12
    fx, fz = event.force_xz_n
    assert fz > 0 and abs(fx) > 0.5 * fz
    assert friction_ratio(np.array([fx, fz])) > 0.5
    # Without the push the same friction holds over the same time.
    calm = HybridSimulator(crane, flat(), SimConfig(**config)).run(_HipPush(0.0, 0.03), timed_gait_start(sim))
    assert calm.termination == "time_limit", calm.events


class _KneeWhip(_KneePull):
    """A large swing-knee torque: the light shank spins past its velocity limit."""

    role = "swing_knee"


def test_joint_over_its_velocity_limit_is_an_event(crane) -> None:
    """On the pinned model it ends the run; on the frictional one (a run ends only by a fall) the metrics
    count it and the walk is not physical."""
    sim = HybridSimulator(crane, flat(), SimConfig(max_time_s=0.3))
    counted = sim.run(_KneeWhip(30.0, 0.05), timed_gait_start(sim))
    assert counted.termination != "joint_speed"
    m = physics_metrics(counted)
    assert m["joint_speed_samples"] > 0 and m["max_joint_speed_rad_s"] > 15.0 and not m["physical"]
    sim = HybridSimulator(crane, flat(), SimConfig(max_time_s=0.3, contact_model="pinned"))
    result = sim.run(_KneeWhip(30.0, 0.05), timed_gait_start(sim))
    assert result.termination == "joint_speed", result.events
    rates = np.abs((RELABEL_INV[int(result.stance[-1])] @ result.vp[-1])[1:])
    assert rates.max() > crane.params.velocity_limits_radps.max()
    assert np.all(np.abs((RELABEL_INV[int(result.stance[-2])] @ result.vp[-2])[1:]) <= 15.0)


def test_contact_violation_names_the_problem() -> None:
    assert contact_violation(np.array([0.0, -1.0]), 0.8) == "lift_off"
    assert contact_violation(np.array([0.0, np.nan]), 0.8) == "lift_off"
    assert contact_violation(np.array([9.0, 10.0]), 0.8) == "slip"
    assert contact_violation(np.array([-7.9, 10.0]), 0.8) is None
    assert contact_violation(np.array([0.0, 4.0]), 0.8, min_normal_force_n=5.0) == "lift_off"
    assert friction_ratio(np.array([1.0, 0.0])) == float("inf")


def test_start_poses_and_double_support(crane) -> None:
    """A pose with its centre of mass between the feet stands: both feet push inside their cones and the
    static balance holds; the walking start poses lean past the front foot and cannot stand at rest."""
    sim = HybridSimulator(crane, flat())
    pose = standing_start(sim, hip_ahead_m=-0.08, torso_lean_rad=0.0)
    q, _ = sim.floating_state(pose)
    tau, f_left, f_right = standing_foot_forces(crane.floating, q)
    for fx, fz in (f_left, f_right):
        assert fz > 0 and abs(fx) <= 0.8 * fz
    assert f_left[1] + f_right[1] == pytest.approx(crane.params.total_mass_kg * 9.81, rel=1e-12)
    data = crane.floating.createData()
    pin.computeJointJacobians(crane.floating, data, q)
    pin.updateFramePlacements(crane.floating, data)
    balance = np.concatenate([np.zeros(3), tau])
    for name, f in zip(FOOT_FRAMES, (f_left, f_right), strict=True):
        jac = pin.getFrameJacobian(
            crane.floating, data, crane.floating.getFrameId(name), pin.LOCAL_WORLD_ALIGNED
        )
        balance = balance + jac[[0, 2], :].T @ f
    np.testing.assert_allclose(balance, pin.computeGeneralizedGravity(crane.floating, data, q), atol=1e-9)
    for start in (standing_start(sim), timed_gait_start(sim)):
        with pytest.raises(StateError, match="centre of mass"):
            standing_foot_forces(crane.floating, sim.floating_state(start)[0])


def test_timed_start_pushes_inside_the_cone_and_the_rear_foot_lifts(crane, timed_walk) -> None:
    sim, result = timed_walk
    fx, fz = result.grf[0]
    assert fz > 0 and abs(fx) <= 0.8 * fz
    # The rear (swing) foot accelerates upward from rest under the first torque: it leaves the ground.
    state = _state(result, 0)
    tau_p = TORQUE_MAP[state.stance] @ result.tau[1]
    data = crane.pinned.createData()
    a = pin.aba(crane.pinned, data, state.qp, state.vp, tau_p)
    pin.forwardKinematics(crane.pinned, data, state.qp, state.vp, a)
    frame = crane.pinned.getFrameId("swing_foot")
    acc = pin.getFrameClassicalAcceleration(crane.pinned, data, frame, pin.LOCAL_WORLD_ALIGNED).linear
    assert acc[2] > 0


def test_torque_reversal_share_counts_500hz_chatter(timed_walk) -> None:
    import dataclasses

    _, result = timed_walk
    chatter = result.tau.copy()
    span = slice(200, 300)
    chatter[span, 0] += 15.0 * (-1.0) ** np.arange(100)  # +-15 N m every tick: changes of 30 N m
    noisy = dataclasses.replace(result, tau=chatter)
    assert torque_reversal_share(result) == 0.0
    share = torque_reversal_share(noisy)
    periods = int(np.sum(np.diff(result.t) > 0)) - 2
    assert share * periods == pytest.approx(99, abs=3)


def test_contact_filter_keeps_feasible_commands_and_fixes_pulls(crane) -> None:
    sim = HybridSimulator(crane, flat())
    filt = ContactTorqueFilter(ContactFilterConfig(min_normal_force_n=8.0, friction_mu=0.6))
    rng = np.random.default_rng(5)
    start = timed_gait_start(sim)
    changed = clipped = 0
    for _ in range(60):
        state = start.copy()
        state.qp = state.qp + rng.normal(0, 0.05, 5)
        state.vp = rng.normal(0, 0.5, 5)
        command = gravity_compensation(state, sim) + rng.normal(0, 25, 4)
        before = filt.active
        tau = filt(state, sim, command)
        clipped += int(filt.active == before and np.any(np.abs(command) > 50))
        f = sim.stance_force(state.qp, state.vp, tau, state.stance)
        f_command = sim.stance_force(state.qp, state.vp, np.clip(command, -50, 50), state.stance)
        ok_command = f_command[1] >= 8.0 and abs(f_command[0]) <= 0.6 * f_command[1]
        accel = pin.aba(crane.pinned, sim.pinned_data, state.qp, state.vp, TORQUE_MAP[state.stance] @ command)
        next_rates = (RELABEL_INV[state.stance] @ (state.vp + 1e-3 * accel))[1:]
        ok_speed = np.all(np.abs(next_rates) <= 0.9 * 15.0)
        if ok_command and ok_speed and np.all(np.abs(command) <= 50):
            np.testing.assert_array_equal(tau, command)
        else:
            changed += 1
            if filt.infeasible == 0:
                accel = pin.aba(
                    crane.pinned, sim.pinned_data, state.qp, state.vp, TORQUE_MAP[state.stance] @ tau
                )
                next_rates = (RELABEL_INV[state.stance] @ (state.vp + 1e-3 * accel))[1:]
                assert np.all(np.abs(next_rates) <= 0.9 * 15.0 + 1e-6)
        assert np.all(np.abs(tau) <= 50 + 1e-9)
        assert f[1] >= 8.0 - 1e-6 and abs(f[0]) <= 0.6 * f[1] + 1e-6, (f, filt.stats())
    # Every changed command was either only clipped to the box or moved by the QP.
    assert changed > 5 and filt.stats()["active"] + clipped >= changed


@pytest.mark.parametrize(
    ("terrain", "controller", "extra"),
    [("flat", "hf", {}), ("stones", "pd", {"step_length_m": 0.4})],
)
def test_default_walker_walks_physically(terrain: str, controller: str, extra: dict) -> None:
    """The default walker walks with the simulator stopping at the first pull, slip or over-speed."""
    from crane_rl.walking.walks import WalkSpec, simulate_walk

    spec = WalkSpec(terrain=terrain, steps=6, controller=controller, **extra)
    assert spec.physics_checks == "stop"
    run = simulate_walk(spec)
    m = run.metrics
    assert m["success"] and m["termination"] == "steps_done", m["events"]
    assert m["physical"] and m["lift_off_samples"] == 0 and m["slip_samples"] == 0, m
    assert (
        m["min_normal_force_n"] >= 0 and m["max_friction_ratio"] <= 0.8 and m["max_joint_speed_rad_s"] <= 15
    )
    assert m["torque_reversal_share"] < 0.01
    assert run.controller.contact_filter.stats()["calls"] > 0
    if terrain == "flat":  # the legacy walker pulls on the same run (recorded, not stopped)
        legacy = simulate_walk(
            WalkSpec(
                terrain=terrain,
                steps=6,
                controller=controller,
                preset="legacy",
                physics_checks="record",
                contact_model="pinned",
                **extra,
            )
        ).metrics
        assert not legacy["physical"] and legacy["lift_off_samples"] > 0


def test_contact_filter_activity_is_in_the_metrics() -> None:
    from crane_rl.walking.walks import WalkSpec, simulate_walk

    m = simulate_walk(WalkSpec(terrain="flat", steps=3, controller="pd")).metrics
    stats = m["contact_filter"]
    assert stats["calls"] > 1000 and 0 <= stats["active"] <= stats["calls"]
    assert stats["active_share"] == pytest.approx(stats["active"] / stats["calls"])
    legacy = WalkSpec(
        terrain="flat",
        steps=2,
        controller="pd",
        preset="legacy",
        physics_checks="record",
        contact_model="pinned",
    )
    assert "contact_filter" not in simulate_walk(legacy).metrics


def test_record_mode_keeps_the_end_of_period_force_against_kkt(crane) -> None:
    """With ``physics_checks="record"`` every period's end force (under the torque held over it) is kept in
    ``grf_end`` and equals the floating model's KKT force; samples that end no period carry NaN."""
    _, result = _timed_walk(crane, 3, physics_checks="record", contact_model="pinned")
    assert result.grf_end is not None and result.grf_end.shape == result.grf.shape
    q, v = result.floating()
    ends = np.flatnonzero(np.diff(result.t) > 0) + 1
    assert np.isnan(result.grf_end[0]).all() and np.isnan(result.grf_end[result.impact_index]).all()
    assert np.isfinite(result.grf_end[ends]).all()
    for i in ends[::9]:
        expected = kkt_force(crane, q[i], v[i], result.tau[i], int(result.stance[i]))
        np.testing.assert_allclose(result.grf_end[i], expected, rtol=0, atol=FORCE_ATOL_N)
    stopping = _timed_walk(crane, 1, contact_model="pinned")[1]
    assert stopping.grf_end is None  # stop mode checks both ends while it runs instead


def test_metrics_count_a_force_leaving_the_cone_at_either_end_of_a_period(crane) -> None:
    """A sample whose start force is inside the cone but whose end force slips (or pulls) is not
    physical."""
    import dataclasses

    _, result = _timed_walk(crane, 3, physics_checks="record", contact_model="pinned")
    assert physics_metrics(result)["physical"]
    i = int(np.flatnonzero(np.diff(result.t) > 0)[40] + 1)
    for force, key in (((30.0, 20.0), "slip_samples"), ((0.0, -1.0), "lift_off_samples")):
        grf_end = result.grf_end.copy()
        grf_end[i] = force
        m = physics_metrics(dataclasses.replace(result, grf_end=grf_end))
        assert not m["physical"] and m[key] == 1, m
        assert m["max_friction_ratio"] == pytest.approx(1.5) or m["min_normal_force_n"] == -1.0


def test_a_joint_past_its_position_limit_is_not_physical(crane) -> None:
    import dataclasses

    _, result = _timed_walk(crane, 2, physics_checks="record", contact_model="pinned")
    m = physics_metrics(result)
    assert m["physical"] and m["joint_limit_samples"] == 0
    qp = result.qp.copy()
    i = 30
    joints = RELABEL_INV[int(result.stance[i])] @ qp[i]
    joints[2] = crane.params.lower_limits_rad[1] - 0.01  # the left knee hyper-extended by 0.01 rad
    qp[i] = np.linalg.solve(RELABEL_INV[int(result.stance[i])], joints)
    m = physics_metrics(dataclasses.replace(result, qp=qp))
    assert not m["physical"] and m["joint_limit_samples"] == 1, m


def test_a_recorded_walk_that_slips_within_a_held_period_is_not_physical() -> None:
    """Random stones, layout 3, HF: the start-of-period forces stay inside the cone, the end-of-period
    force of one period does not (ratio 0.96 > 0.8); the recorded walk says so."""
    from crane_rl.walking.walks import WalkSpec, simulate_walk

    spec = WalkSpec(
        terrain="random-stones",
        seed=3,
        steps=7,
        controller="hf",
        init_noise_rad=0.01,
        physics_checks="record",
        contact_model="pinned",
    )
    m = simulate_walk(spec).metrics
    assert m["max_friction_ratio"] > 0.8 and m["slip_samples"] >= 1 and not m["physical"], m
