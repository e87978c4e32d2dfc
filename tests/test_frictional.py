"""Frictional point contacts (crane_dynamics.frictional) against closed forms, Pinocchio and MuJoCo.

Tolerances: static forces to 1e-6 N (measured ~1e-9 N: ADMM at 1e-12); impulses against
``pin.impulseDynamics`` to 1e-9 (measured ~1e-11); the sliding block's velocity to 1e-9 m/s (the stepper
is exact for a constant acceleration); energy balances to the stepper's first order (the error halves with
the step, checked); MuJoCo's soft contact to 2 % of the sliding acceleration.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from crane_dynamics.contact import standing_foot_forces
from crane_dynamics.coordinates import floating_from_pinned
from crane_dynamics.frictional import ContactSolverSettings, PointFeet, double_support_rk4
from crane_dynamics.gait import TimedGait, standing_start, timed_gait_start
from crane_dynamics.impact import rigid_impact
from crane_dynamics.model import FOOT_FRAMES
from crane_dynamics.simulator import HybridSimulator, SimConfig
from crane_dynamics.terrain import flat

G = 9.81


@pytest.fixture(scope="module")
def standing(crane):
    """A pose with both feet down that stands, its static torques and forces (left, right)."""
    sim = HybridSimulator(crane, flat())
    q, v = sim.floating_state(standing_start(sim, hip_ahead_m=-0.08, torso_lean_rad=0.0))
    tau, f_left, f_right = standing_foot_forces(crane.floating, q)
    return q, v, np.concatenate([np.zeros(3), tau]), np.array([f_left, f_right])


def block(mass_kg: float = 2.0) -> pin.Model:
    """A point mass moving in x and z with a foot frame at its centre (gravity -z)."""
    model = pin.Model()
    jx = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "x")
    jz = model.addJoint(jx, pin.JointModelPZ(), pin.SE3.Identity(), "z")
    model.appendBodyToJoint(jz, pin.Inertia(mass_kg, np.zeros(3), np.eye(3) * 1e-3), pin.SE3.Identity())
    model.addFrame(pin.Frame("foot", jz, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    model.gravity.linear = np.array([0.0, 0.0, -G])
    return model


def test_double_support_at_rest_holds_the_static_forces(crane, standing) -> None:
    q0, v0, tau, static = standing
    feet = PointFeet(crane.floating, FOOT_FRAMES, 0.8)
    anchors = feet.foot_positions(q0)
    q, v = q0.copy(), v0.copy()
    for _ in range(300):
        step = feet.step(q, v, tau, 1e-3, np.zeros(2))
        q, v = step.q, step.v
        np.testing.assert_allclose(step.impulses_ns / 1e-3, static, rtol=0, atol=1e-6)
        assert step.converged
    assert np.abs(feet.foot_positions(q) - anchors).max() < 1e-12 and np.abs(v).max() < 1e-12
    q, v = q0.copy(), v0.copy()
    for _ in range(300):
        q, v, forces = double_support_rk4(feet, q, v, tau, 1e-3, anchors)
        np.testing.assert_allclose(forces, static, rtol=0, atol=1e-6)
    assert np.abs(feet.foot_positions(q) - anchors).max() < 1e-12


def test_the_two_foot_impulse_is_the_rigid_impact_when_the_trailing_foot_separates(crane) -> None:
    sim = HybridSimulator(crane, flat(), SimConfig(max_time_s=10.0))
    result = sim.run(TimedGait(), timed_gait_start(sim), n_steps=4)
    feet = PointFeet(crane.floating, FOOT_FRAMES, 0.8)
    assert len(result.impacts) == 4
    for imp in result.impacts:
        i = imp.sample_index - 1  # the pre-impact sample
        q, v = floating_from_pinned(
            result.qp[i], result.vp[i], int(result.stance[i]), result.stance_foot_xz[i], crane.params
        )
        rigid = rigid_impact(crane.floating, crane.floating.createData(), q, v, imp.new_stance, 0.8)
        both = feet.impulse(q, v, (0, 1))
        trailing = 1 - imp.new_stance
        assert both.converged
        np.testing.assert_allclose(both.v, rigid.v_plus, rtol=0, atol=1e-9)
        np.testing.assert_allclose(both.impulses_ns[imp.new_stance], rigid.impulse_ns, rtol=0, atol=1e-9)
        assert np.abs(both.impulses_ns[trailing]).max() < 1e-9
        assert both.foot_velocities_mps[trailing][1] > 0.05  # it leaves the ground
        assert np.abs(both.foot_velocities_mps[imp.new_stance]).max() < 1e-9


@pytest.mark.parametrize("push_ratio", [0.5, 0.79, 0.81, 1.5])
def test_a_pushed_block_sticks_below_mu_and_slides_at_the_coulomb_acceleration(push_ratio: float) -> None:
    """A block of mass m resting on the ground, pushed by F = ratio mu m g: it sticks for ratio < 1 and
    otherwise slides at (F - mu m g) / m with the friction force on the cone's boundary."""
    mass, mu, dt = 2.0, 0.6, 1e-3
    model = block(mass)
    feet = PointFeet(model, ["foot"], mu)
    push = push_ratio * mu * mass * G
    q, v = np.zeros(2), np.zeros(2)
    for k in range(1, 201):
        step = feet.step(q, v, np.array([push, 0.0]), dt, np.zeros(1))
        q, v = step.q, step.v
        force = step.impulses_ns[0] / dt
        assert force[1] == pytest.approx(mass * G, abs=1e-9)
        if push_ratio < 1:
            assert abs(v[0]) < 1e-12 and force[0] == pytest.approx(-push, abs=1e-9)
        else:
            assert v[0] == pytest.approx(k * dt * (push - mu * mass * G) / mass, abs=1e-9)
            assert force[0] == pytest.approx(-mu * mass * G, abs=1e-9)
        assert abs(q[1]) < 1e-12  # never sinks nor hops


def _slide_to_rest(dt: float) -> tuple[float, float, float, float]:
    """A block launched at 1 m/s slides to rest. Returns the kinetic energy lost, the friction work
    with the step's mean velocity and with its end velocity (sum |p_t| |v_t|), and mu m g times the
    distance [J]."""
    mass, mu = 2.0, 0.5
    feet = PointFeet(block(mass), ["foot"], mu)
    q, v = np.zeros(2), np.array([1.0, 0.0])
    mean_work = end_work = 0.0
    for _ in range(int(0.5 / dt)):
        step = feet.step(q, v, np.zeros(2), dt, np.zeros(1))
        mean_work += abs(step.impulses_ns[0][0]) * 0.5 * abs(v[0] + step.v[0])
        end_work += abs(step.impulses_ns[0][0]) * abs(step.v[0])
        q, v = step.q, step.v
    assert abs(v[0]) < 1e-12  # at rest, not reversed
    return 0.5 * mass - 0.5 * mass * v[0] ** 2, mean_work, end_work, mu * mass * G * q[0]


def test_sliding_dissipates_the_coulomb_work_to_first_order() -> None:
    """The stepper removes exactly the friction impulse times the step's mean velocity; against mu f_z
    |v_t| dt at the step's end and against mu m g times the distance it is right to first order."""
    end_errors, distance_errors = [], []
    for dt in (2e-3, 1e-3, 5e-4):
        lost, mean_work, end_work, distance_work = _slide_to_rest(dt)
        assert lost == pytest.approx(mean_work, rel=1e-12)
        end_errors.append(abs(lost - end_work))
        distance_errors.append(abs(lost - distance_work))
    for errors in (end_errors, distance_errors):
        assert errors[0] > 1.8 * errors[1] > 1.8**2 * errors[2], errors  # halving dt halves the error
        assert errors[-1] / lost < 6 * 5e-4, errors  # measured: relative error 4.9 dt [s]


def test_no_mode_gains_energy_a_dropped_biped(crane, standing) -> None:
    """Zero torque, dropped 5 mm onto both feet: landing, sticking, sliding and lifting on the way, the
    mechanical energy never rises (beyond the stepper's rounding)."""
    q, v, _, _ = standing
    q = q.copy()
    q[1] += 5e-3
    feet = PointFeet(crane.floating, FOOT_FRAMES, 0.8)
    data = crane.floating.createData()

    def energy(q, v):
        return pin.computeKineticEnergy(crane.floating, data, q, v) + pin.computePotentialEnergy(
            crane.floating, data, q
        )

    previous = energy(q, v)
    contacts = 0
    for _ in range(300):
        step = feet.step(q, v, np.zeros(7), 1e-3, np.zeros(2))
        q, v = step.q, step.v
        contacts += any(step.active)
        e = energy(q, v)
        assert e <= previous + 1e-9, (e, previous)
        previous = e
    assert contacts > 100


def test_the_stepper_converges_at_first_order_to_the_double_support_dynamics(crane, standing) -> None:
    """Both feet sticking under a torque that does not balance the pose: the stepper's state after 50 ms
    converges to RK4 on the constrained dynamics at first order."""
    q0, v0, tau, _ = standing
    tau = tau + np.array([0, 0, 0, 1.5, -1.0, 0.5, 0.0])
    feet = PointFeet(crane.floating, FOOT_FRAMES, 0.8)
    anchors = feet.foot_positions(q0)
    q, v = q0.copy(), v0.copy()
    for _ in range(200):
        q, v, forces = double_support_rk4(feet, q, v, tau, 2.5e-4, anchors)
    assert np.all(forces[:, 1] > 0) and np.all(np.abs(forces[:, 0]) < 0.8 * forces[:, 1])  # stays stuck
    errors = []
    for dt in (2e-3, 1e-3, 5e-4):
        qs, vs = q0.copy(), v0.copy()
        for _ in range(round(0.05 / dt)):
            step = feet.step(qs, vs, tau, dt, np.zeros(2))
            qs, vs = step.q, step.v
        errors.append(np.abs(vs - v).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 0.8) & (orders < 1.3)), (errors, orders)


def test_settings_are_checked() -> None:
    with pytest.raises(ValueError, match="tolerance"):
        ContactSolverSettings(tolerance=float("nan"))
    with pytest.raises(ValueError, match="friction_mu"):
        PointFeet(block(), ["foot"], -0.1)


def test_a_sliding_block_matches_mujoco() -> None:
    """The same block pushed at 1.5 mu m g in MuJoCo (soft contact, elliptic cone): its acceleration
    within 2 % of the Coulomb value this stepper gives exactly."""
    mujoco = pytest.importorskip("mujoco")
    mass, mu, ratio = 2.0, 0.6, 1.5
    xml = f"""
    <mujoco><option timestep="0.0005" cone="elliptic" integrator="implicitfast" gravity="0 0 -{G}"/>
      <worldbody><geom type="plane" size="5 5 0.1" friction="{mu} 0 0" condim="3"/>
        <body pos="0 0 0.01"><joint name="x" type="slide" axis="1 0 0"/><joint type="slide" axis="0 0 1"/>
          <geom type="sphere" size="0.01" mass="{mass}" friction="{mu} 0 0" condim="3"
                solref="0.002 1" solimp="0.99 0.999 0.0001"/></body></worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    for _ in range(400):  # settle
        mujoco.mj_step(model, data)
    data.qvel[:] = 0.0
    push = ratio * mu * mass * G
    v_start = data.qvel[0]
    steps = 1000
    for _ in range(steps):
        data.qfrc_applied[0] = push
        mujoco.mj_step(model, data)
    acceleration = (data.qvel[0] - v_start) / (steps * model.opt.timestep)
    expected = (push - mu * mass * G) / mass
    assert acceleration == pytest.approx(expected, rel=0.02)
