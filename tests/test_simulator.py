"""Hybrid simulator: energy, power balance, event location, failure reports, time-step convergence and
bad input (energy, time-step convergence, events).

Energies are recomputed from the floating-base trajectory (``SimResult.floating()``) with Pinocchio's
``computeMechanicalEnergy`` on the URDF model, not taken from the simulator. The mechanical energy of
CRANE here is ~50 J (8.3 kg at ~0.6 m) plus a few J of kinetic energy.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from crane_dynamics.exceptions import StateError
from crane_dynamics.gait import TimedGait, standing_start, timed_gait_start
from crane_dynamics.metrics import step_table
from crane_dynamics.model import FOOT_FRAMES
from crane_dynamics.simulator import HybridSimulator, HybridState, SimConfig, SimResult
from crane_dynamics.terrain import Terrain, flat, stairs, stepping_stones
from crane_rl.walking.walks import WalkSpec, run_walk

#: Zero-torque / power tests: a start state in motion (rad, rad/s), simulated for T_END seconds.
QP0 = np.array([0.1, -0.3, 0.2, -0.5, 0.8])
VP0 = np.array([0.5, -1.0, 1.5, 2.0, -3.0])
T_END = 0.3
#: Ground far below: no touchdown can happen within T_END (the robot is ~0.7 m tall).
FAR_BELOW = Terrain("far-below", [], [-10.0])


class ZeroTorque:
    """Controller returning zero joint torques."""

    def reset(self, state: HybridState, sim: HybridSimulator) -> None:
        pass

    def on_touchdown(self, state: HybridState, sim: HybridSimulator) -> None:
        pass

    def torque(self, state: HybridState, sim: HybridSimulator) -> np.ndarray:
        return np.zeros(4)


class SineTorque(ZeroTorque):
    """Smooth, time-dependent joint torques [N m] (held over each control period by the simulator)."""

    amplitude = np.array([3.0, 1.0, -2.0, 0.5])
    omega = np.array([7.0, 11.0, 5.0, 13.0])
    phase = np.array([0.1, 0.7, 1.3, 2.0])

    def torque(self, state: HybridState, sim: HybridSimulator) -> np.ndarray:
        return self.amplitude * np.sin(self.omega * state.t_s + self.phase)


def _free_flight_config(dt: float, integrator: str = "rk4") -> SimConfig:
    """No failure checks (the robot collapses freely, the pinned foot glued to the ground): only the
    dynamics of the pinned chain are under test."""
    return SimConfig(
        control_dt_s=dt,
        integrator=integrator,
        max_time_s=T_END,
        max_pitch_rad=math.inf,
        min_hip_height_m=-math.inf,
        physics_checks="record",
        contact_model="pinned",
    )


def _energy(result: SimResult) -> np.ndarray:
    model = result.crane.floating
    data = model.createData()
    q, v = result.floating()
    return np.array([pin.computeMechanicalEnergy(model, data, qi, vi) for qi, vi in zip(q, v, strict=True)])


def _run_free(crane, controller, dt: float, integrator: str = "rk4") -> SimResult:
    sim = HybridSimulator(crane, FAR_BELOW, _free_flight_config(dt, integrator))
    result = sim.run(controller, HybridState(QP0.copy(), VP0.copy(), 0, np.zeros(2)))
    assert result.termination == "time_limit" and not result.impacts, result.events
    assert result.t[-1] == pytest.approx(T_END, abs=1e-9)
    return result


# --- (1) zero torque, no impact: energy conserved, converging at the integrator's order -----------------
def test_rk4_energy_error_converges_at_fourth_order(crane) -> None:
    """Max |E(t) - E(0)| over 0.3 s for dt = 4, 2, 1 ms. Measured 7.4e-7, 4.6e-8, 3.0e-9 J (observed
    orders 4.00, 3.94). Bounds: each halving of dt reduces the error by 2^p with p in [3.6, 4.4] (RK4 is
    4th order; the band allows the pre-asymptotic spread), and at 1 ms the error is < 1e-8 J (3x margin)."""
    errs = []
    for dt in (4e-3, 2e-3, 1e-3):
        energy = _energy(_run_free(crane, ZeroTorque(), dt))
        errs.append(np.abs(energy - energy[0]).max())
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 3.6) & (orders < 4.4)), f"RK4 energy error orders {orders}, errors {errs}"
    assert errs[-1] < 1e-8, f"RK4 energy drift at 1 ms: {errs[-1]:.3e} J"


def test_semi_implicit_euler_energy_error_is_first_order(crane) -> None:
    """Same for semi-implicit Euler: measured 0.082, 0.040, 0.0198 J (orders 1.03, 1.01). Bounds: order in
    [0.8, 1.2] and < 0.05 J at 1 ms (2.5x margin). Its error is a bounded oscillation plus a slow drift,
    both O(dt); the final error is about half the maximum."""
    errs = []
    for dt in (4e-3, 2e-3, 1e-3):
        energy = _energy(_run_free(crane, ZeroTorque(), dt, "semi-implicit-euler"))
        errs.append(np.abs(energy - energy[0]).max())
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 0.8) & (orders < 1.2)), f"semi-implicit Euler orders {orders}, errors {errs}"
    assert errs[-1] < 0.05


# --- (2) with torque: E(T) - E(0) = int tau . qdot dt ------------------------------------------------------
def _work_terms(result: SimResult) -> tuple[float, float, float]:
    """(E(T) - E(0), exact ZOH work, trapezoid work).

    ``tau[k]`` is the torque held over the interval ``(t[k-1], t[k]]`` (sample 0 and post-impact samples
    carry zeros). With a zero-order hold the work of interval k is exactly ``tau[k] . (q[k] - q[k-1])``
    (joint angles q1..q4); the trapezoid rule on the sampled power ``tau[k] . (qdot[k-1] + qdot[k]) / 2``
    approximates it to O(dt^2) overall.
    """
    q, v = result.floating()
    energy = _energy(result)
    tau = result.tau[1:]
    exact = float(np.sum(tau * np.diff(q[:, 3:], axis=0)))
    trap = float(np.sum(np.sum(tau * 0.5 * (v[:-1, 3:] + v[1:, 3:]), axis=1) * np.diff(result.t)))
    return float(energy[-1] - energy[0]), exact, trap


def test_power_balance_with_torque(crane) -> None:
    """E(T) - E(0) = int tau . qdot dt with sinusoidal ZOH torques (dE ~ -2.03 J over 0.3 s).

    Exact ZOH work: measured error 1.6e-6, 1.1e-7, 7.3e-9 J at dt = 4, 2, 1 ms, i.e. the RK4 error (order
    in [3.5, 4.5], < 3e-8 J at 1 ms). Trapezoid on the samples: 2.1e-4, 5.5e-5, 1.4e-5 J, order in
    [1.7, 2.3] (second-order quadrature), < 5e-5 J at 1 ms."""
    exact_err, trap_err = [], []
    for dt in (4e-3, 2e-3, 1e-3):
        d_e, exact, trap = _work_terms(_run_free(crane, SineTorque(), dt))
        assert abs(d_e) > 1.0  # the torques really do work
        exact_err.append(abs(d_e - exact))
        trap_err.append(abs(d_e - trap))
    p_exact = np.log2(np.array(exact_err[:-1]) / np.array(exact_err[1:]))
    p_trap = np.log2(np.array(trap_err[:-1]) / np.array(trap_err[1:]))
    assert np.all((p_exact > 3.5) & (p_exact < 4.5)), f"ZOH work error orders {p_exact}: {exact_err}"
    assert exact_err[-1] < 3e-8
    assert np.all((p_trap > 1.7) & (p_trap < 2.3)), f"trapezoid orders {p_trap}: {trap_err}"
    assert trap_err[-1] < 5e-5


def test_power_balance_through_impacts_converges(crane) -> None:
    """Walking 3 steps (gait torques + 3 impacts): E(T) - E(0) = ZOH work - sum of impact losses
    (1/2 dv^T M dv). Same control (1 ms), integration 1, 2, 4 substeps: measured residual 1.5e-6, 8.7e-8,
    5.3e-9 J (orders 4.1, 4.0), concentrated just after each impact where the post-impact transient is
    fastest. Bounds: order in [3.5, 4.5] and < 5e-6 J with one substep (3x margin)."""
    residuals = []
    for substeps in (1, 2, 4):
        result = _gait_run(crane, flat(), 3, substeps=substeps)
        assert result.termination == "steps_done"
        d_e, exact, _ = _work_terms(result)
        losses = sum(imp.result.kinetic_energy_loss_j for imp in result.impacts)
        assert all(imp.result.kinetic_energy_loss_j > 0 for imp in result.impacts)
        residuals.append(abs(d_e - (exact - losses)))
    orders = np.log2(np.array(residuals[:-1]) / np.array(residuals[1:]))
    assert np.all((orders > 3.5) & (orders < 4.5)), f"orders {orders}, residuals {residuals}"
    assert residuals[0] < 5e-6


# --- (3) event location -------------------------------------------------------------------------------------
def _gait_run(crane, terrain: Terrain, n_steps: int, **config) -> SimResult:
    sim = HybridSimulator(crane, terrain, SimConfig(**config))
    return sim.run(TimedGait(), timed_gait_start(sim), n_steps=n_steps)


def _foot_from_q(crane, q: np.ndarray, leg: int) -> np.ndarray:
    model, data = crane.floating, crane.floating.createData()
    pin.framesForwardKinematics(model, data, q)
    return np.array(data.oMf[model.getFrameId(FOOT_FRAMES[leg])].translation[[0, 2]])


def test_touchdown_time_matches_fine_reference(crane) -> None:
    """The located first touchdown agrees with a run integrated 16x finer (same 1 ms control period and
    ZOH, so the same controller; only the integration error changes) to < 1e-6 s (measured 3e-11 s; a
    first-sample-past-the-event rule would be off by up to 1 ms). It lies strictly inside a control
    interval, after a sample with the foot still above ground."""
    coarse = _gait_run(crane, flat(), 1)
    fine = _gait_run(crane, flat(), 1, substeps=16)
    assert coarse.impacts and fine.impacts, f"no touchdown: {coarse.events} / {fine.events}"
    t_c, t_f = coarse.impacts[0].t_s, fine.impacts[0].t_s
    assert abs(t_c - t_f) < 1e-6, f"touchdown {t_c!r} vs fine reference {t_f!r}"
    k = coarse.impacts[0].sample_index
    before = coarse.t[k - 2]  # last regular sample before the partial interval
    assert 0.0 < t_c - before < 1e-3
    q, _ = coarse.floating()
    assert _foot_from_q(crane, q[k - 2], coarse.impacts[0].new_stance)[1] > 0.0


def test_swing_foot_on_terrain_at_every_recorded_impact(crane) -> None:
    """At the recorded pre-impact sample, the landing foot (FK of the floating q) is on the terrain:
    |z - h(x)| < 1e-9 m (bisection to ~1e-19 s; measured ~1e-17 m). Flat ground and a 1 cm step down
    (impacts at z = -0.01, not at z = 0)."""
    for terrain, height in ((flat(), 0.0), (Terrain("step-down", [0.2], [0.0, -0.01]), -0.01)):
        result = _gait_run(crane, terrain, 3)
        assert result.termination == "steps_done", (terrain.name, result.events)
        q, _ = result.floating()
        for imp in result.impacts:
            foot = _foot_from_q(crane, q[imp.sample_index - 1], imp.new_stance)
            assert abs(foot[1] - terrain.height(foot[0])) < 1e-9, (terrain.name, foot)
            assert imp.terrain_height_m == terrain.height(foot[0])
            if imp.foot_xz[0] > 0.2:
                assert abs(imp.foot_xz[1] - height) < 1e-9


def test_touchdown_not_armed_at_start(crane) -> None:
    """In the standing start the rear foot is on the ground (|z| < 1e-12 m), yet the first touchdown comes
    only after that foot has swung: later than 0.1 s, in front of the stance foot, and after the foot has
    risen above the arming height."""
    sim = HybridSimulator(crane, flat())
    start = timed_gait_start(sim)
    assert abs(sim.swing_foot_xz(start)[1]) < 1e-12
    result = sim.run(TimedGait(), start, n_steps=1)
    assert result.impacts, f"no touchdown: {result.events}"
    first = result.impacts[0]
    assert first.t_s > 0.1
    assert first.foot_xz[0] > result.stance_foot_xz[0][0]
    swing_z = np.array(
        [
            sim.swing_foot_xz(HybridState(qp, vp, 0, f))[1]
            for qp, vp, f in zip(
                result.qp[: first.sample_index],
                result.vp[: first.sample_index],
                result.stance_foot_xz[: first.sample_index],
                strict=True,
            )
        ]
    )
    assert swing_z.max() > sim.config.arm_height_m
    assert [e.kind for e in result.events if e.kind != "contact_mode"] == ["touchdown"]


def test_impacts_of_the_20_step_walk_on_flat_ground(walk_1ms) -> None:
    """All 20 touchdowns valid, at z = 0 (1e-9 m), one per step, alternating legs, moving forward."""
    result, _ = walk_1ms
    assert result.steps == 20
    for i, imp in enumerate(result.impacts):
        assert imp.result.valid, imp.result.problems
        assert abs(imp.foot_xz[1]) < 1e-9
        assert imp.new_stance == (i + 1) % 2  # the walk starts on the left leg
    assert np.all(np.diff([imp.foot_xz[0] for imp in result.impacts]) > 0.1)


# --- (4) failures are reported, never raised ---------------------------------------------------------
def test_zero_torque_single_support_falls(crane) -> None:
    """Standing on the left leg with the swing leg tucked up, no torque: the robot collapses ("fall"; the
    contact checks are off here, the collapse would first lift the foot off)."""
    sim = HybridSimulator(crane, flat(), SimConfig(physics_checks="record", contact_model="pinned"))
    q = np.array([0.0, 0.7, 0.2, -0.2, 0.6, -1.3, 2.2])
    tmp = sim.state_from_floating(q, np.zeros(7), 0)
    start = HybridState(tmp.qp, tmp.vp, 0, np.zeros(2))  # stance foot on the ground at the origin
    result = sim.run(ZeroTorque(), start, n_steps=3)
    assert result.termination == "fall" and result.fell
    assert result.events[-1].kind == "fall"
    assert result.t[-1] < 1.0


def test_zero_torque_from_standing_start_is_reported(crane) -> None:
    """From the two-footed standing start with no torque the rear (swing) foot is pushed into the ground:
    the simulator ends the run with a reported failure event (it cannot model double support)."""
    sim = HybridSimulator(crane, flat())
    result = sim.run(ZeroTorque(), standing_start(sim), n_steps=3)
    assert result.fell
    assert result.termination in ("fall", "toe_scuff")
    assert result.events[-1].kind == result.termination


def test_missed_stone_is_reported(crane) -> None:
    """Stones far beyond the first step: the swing foot goes down into the gap -> "missed_stone"."""
    terrain = stepping_stones([0.6, 0.9], widths_m=0.08, heights_m=0.0, start_platform_end_m=0.05)
    result = _gait_run(crane, terrain, 3)
    assert result.termination == "missed_stone", result.events
    event = result.events[-1]
    assert event.kind == "missed_stone" and not terrain.is_support(event.x_m)
    assert result.steps == 0


def test_riser_hit_is_reported(crane) -> None:
    """A 10 cm riser 0.2 m ahead: the low swing foot hits its face -> "riser_hit" at the riser x (1e-9 m)."""
    terrain = stairs(height_m=0.1, start_x_m=0.2)
    result = _gait_run(crane, terrain, 3)
    assert result.termination == "riser_hit", result.events
    event = result.events[-1]
    assert abs(event.x_m - 0.2) < 1e-9
    q, _ = result.floating()
    foot = _foot_from_q(crane, q[-1], 1 - int(result.stance[-1]))
    assert 0.0 < foot[1] < 0.1  # below the top of the riser, above the lower tread


def test_invalid_impact_is_reported(crane) -> None:
    """No torque, swing leg behind: the foot lands with the impulse outside the friction cone and the old
    stance foot not lifting off -> "invalid_impact", the touchdown event naming the problems (joint
    speeds unchecked: the limp leg swings faster than the URDF's limit)."""
    sim = HybridSimulator(crane, flat(), SimConfig(physics_checks="record", contact_model="pinned"))
    start = HybridState(np.array([0.05, 0.0, -0.3, 0.6, 1.2]), np.zeros(5), 0, np.zeros(2))
    result = sim.run(ZeroTorque(), start, n_steps=3)
    assert result.termination == "invalid_impact"
    assert result.impacts[-1].result.problems == ["slip", "no_liftoff"]
    assert [e.kind for e in result.events] == ["touchdown", "invalid_impact"]


# --- (5) time-step convergence of the 20-step walk ----------------------------------------------------
@pytest.fixture(scope="module")
def walk_1ms() -> tuple[SimResult, dict]:
    return run_walk(
        WalkSpec(terrain="flat", steps=20, controller="pd", seed=0, control_dt_s=1e-3, gait="timed")
    )


@pytest.fixture(scope="module")
def walk_05ms() -> tuple[SimResult, dict]:
    return run_walk(
        WalkSpec(terrain="flat", steps=20, controller="pd", seed=0, control_dt_s=5e-4, gait="timed")
    )


def _last10(result: SimResult) -> np.ndarray:
    table = step_table(result)
    length, period = table["step_length_m"][-10:], table["period_s"][-10:]
    return np.array([length.mean(), period.mean(), length.sum() / period.sum()])


def test_gait_stable_under_time_step_change(walk_1ms, walk_05ms) -> None:
    """Control dt 1 ms vs 0.5 ms, last 10 steps. Measured |differences|: step length 5.1e-5 m (of 0.341 m),
    period 5.6e-4 s (of 0.511 s), speed 6.3e-4 m/s (of 0.668 m/s), post-impact state (qp, vp) of the last
    step 8.4e-3 (max abs, rad and rad/s). The zero-order hold makes the closed loop first order in the
    control period, so differences of O(dt) relative are expected. Bounds (about 3.5x the measured
    values): 2e-4 m, 2e-3 s, 2e-3 m/s, 0.03. Note: at 2 ms the same gait does not complete 20 steps, so
    no third point is used for an order estimate."""
    (r1, m1), (r2, m2) = walk_1ms, walk_05ms
    assert m1["success"] and m2["success"], (m1["termination"], m2["termination"])
    a, b = _last10(r1), _last10(r2)
    diff = np.abs(a - b)
    assert diff[0] < 2e-4, f"step length {a[0]:.6f} vs {b[0]:.6f} m"
    assert diff[1] < 2e-3, f"period {a[1]:.6f} vs {b[1]:.6f} s"
    assert diff[2] < 2e-3, f"speed {a[2]:.6f} vs {b[2]:.6f} m/s"
    i1, i2 = r1.impact_index[-1], r2.impact_index[-1]
    post1 = np.concatenate([r1.qp[i1], r1.vp[i1]])
    post2 = np.concatenate([r2.qp[i2], r2.vp[i2]])
    assert np.abs(post1 - post2).max() < 0.03


# --- (6) bad input -----------------------------------------------------------------------------------------
def test_nan_initial_state_raises(crane) -> None:
    sim = HybridSimulator(crane, flat())
    bad = HybridState(np.array([0.0, np.nan, 0.0, 0.0, 0.0]), np.zeros(5), 0, np.zeros(2))
    with pytest.raises(StateError, match="NaN"):
        sim.run(ZeroTorque(), bad, n_steps=1)
    with pytest.raises(StateError):
        sim.state_from_floating(np.full(7, np.nan), np.zeros(7), 0)


def test_unknown_integrator_raises() -> None:
    with pytest.raises(ValueError, match="rk4"):
        SimConfig(integrator="leapfrog")
    with pytest.raises(ValueError):
        SimConfig(control_dt_s=0.0)
    with pytest.raises(ValueError):
        SimConfig(substeps=0)


@pytest.mark.parametrize(("q_shape", "v_shape"), [((6,), (7,)), ((7,), (5,)), ((7, 1), (7,))])
def test_wrong_shape_floating_state_raises(crane, q_shape: tuple, v_shape: tuple) -> None:
    sim = HybridSimulator(crane, flat())
    with pytest.raises(StateError, match="shape"):
        sim.state_from_floating(np.zeros(q_shape), np.zeros(v_shape), 0)
