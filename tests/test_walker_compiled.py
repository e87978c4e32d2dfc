"""The foothold walker's compiled form (``crane_dynamics/fast/foothold.c``) against its Python: the
pieces, every IK call of a recorded walk, every tick from the same state, and whole walks."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

from crane_dynamics.coordinates import TORQUE_MAP
from crane_dynamics.fast.kernel import CompiledTicks, FootholdState, JointCtrl, joint_ctrl
from crane_dynamics.simulator import HybridSimulator, SimConfig
from crane_ik.kinematics import crane_swing_foot_from_hip
from crane_ik.swing_trajectory import swing_point
from crane_rl.walking.leg_ik import CraneIKLegIK
from crane_rl.walking.walks import WalkSpec, simulate_walk

_P = ctypes.POINTER(ctypes.c_double)


def _ptr(x: np.ndarray):
    return x.ctypes.data_as(_P)


@pytest.fixture(scope="module")
def walked():
    """A short reference walk (the walker after it, its simulator) and the walker's compiled form."""
    run = simulate_walk(WalkSpec(terrain="stairs", controller="hf", steps=3, backend="reference"))
    sim = HybridSimulator(run.result.crane, run.terrain, SimConfig())
    compiled = run.controller.compiled(sim)
    assert compiled is not None
    return run, sim, compiled, sim.fast_dynamics.lib


def test_box_qp_is_daqps_answer(walked):
    import daqp

    lib = walked[3]
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(3000):
        jac = rng.normal(size=(2, 2)) * rng.choice([1e-3, 1.0, 10.0])
        hessian = np.ascontiguousarray(jac.T @ jac + rng.uniform(1e-8, 1e-2) * np.eye(2))
        linear = rng.normal(size=2) * rng.choice([1e-3, 1.0])
        lower = -rng.uniform(0.0, 1.0, 2) * rng.choice([1e-3, 1.0])
        upper = rng.uniform(0.0, 1.0, 2) * rng.choice([1e-3, 1.0])
        x = np.empty(2)
        lib.crane_box_qp2(_ptr(hessian), _ptr(linear), _ptr(lower), _ptr(upper), _ptr(x))
        ref, _, flag, _ = daqp.solve(
            hessian, linear, np.zeros((0, 2)), upper, lower, np.zeros(2, dtype=np.int32)
        )
        assert flag > 0
        assert np.all(x >= lower) and np.all(x <= upper)
        worst = max(worst, float(np.max(np.abs(x - ref))) / max(1.0, float(np.max(np.abs(ref)))))
    assert worst <= 1e-9, worst


@pytest.mark.parametrize("leg", [0, 1])
def test_leg_kinematics_match_pinocchio(walked, leg):
    compiled, lib = walked[2], walked[3]
    kin = crane_swing_foot_from_hip(("left", "right")[leg])
    rng = np.random.default_rng(leg)
    reference = np.zeros(7)
    for _ in range(200):
        q, pitch = rng.uniform(-1.5, 1.5, 2), float(rng.uniform(-0.6, 0.6))
        reference[2] = pitch
        kin.set_reference_configuration(reference)
        foot, jac = kin.position_and_jacobian(q)
        p, j = np.empty(2), np.empty(4)
        lib.crane_leg_fk(
            ctypes.byref(compiled.params.ik[leg]), ctypes.c_double(pitch), _ptr(q), _ptr(p), _ptr(j)
        )
        np.testing.assert_allclose(p, foot, rtol=0, atol=1e-14)
        np.testing.assert_allclose(j.reshape(2, 2), jac, rtol=0, atol=1e-14)


def test_ik_gives_iksolvers_answer_on_every_call_of_a_walk(monkeypatch):
    """Each IK call of a recorded stairs walk, from the same warm start: the compiled IK equals
    ``IKSolver.solve`` (DAQP) to 1e-9 rad, or hands the call to it (a saddle probe)."""
    calls = []
    solve = CraneIKLegIK.solve

    def recording(self, leg, foot_rel_xz, pitch_rad):
        warm = self._solvers[leg].q_rad.copy()
        out = solve(self, leg, foot_rel_xz, pitch_rad)
        calls.append((leg, np.array(foot_rel_xz, dtype=float), float(pitch_rad), warm, np.array(out)))
        return out

    monkeypatch.setattr(CraneIKLegIK, "solve", recording)
    run = simulate_walk(WalkSpec(terrain="stairs", controller="hf", steps=6, backend="reference"))
    monkeypatch.undo()
    sim = HybridSimulator(run.result.crane, run.terrain, SimConfig())
    compiled = run.controller.compiled(sim)
    lib = sim.fast_dynamics.lib
    lib.crane_leg_ik.restype = ctypes.c_int
    handed, worst = 0, 0.0
    for leg, target, pitch, warm, answer in calls:
        q = warm.copy()
        code = lib.crane_leg_ik(
            ctypes.byref(compiled.params.ik[leg]), ctypes.c_double(pitch), _ptr(target), _ptr(q), None
        )
        if code:
            handed += 1
            continue
        worst = max(worst, float(np.max(np.abs(q - answer))))
    assert len(calls) > 1000
    assert worst <= 1e-9, worst
    assert handed <= 0.01 * len(calls), (handed, len(calls))


def test_swing_point_and_joint_controllers_match_python(walked):
    run, _, compiled, lib = walked
    gait = run.controller
    plan = gait._plan
    w = FootholdState()
    w.start_x, w.start_z = plan.start_xz
    w.target_x, w.target_z = plan.target_xz
    w.apex_z = plan.apex_z_m
    out = np.empty(4)
    for s in np.linspace(-0.2, 1.4, 161):
        for s_z in (s, max(s, 0.3), max(s, 0.6)):
            lib.crane_swing_point(
                ctypes.byref(compiled.params),
                ctypes.byref(w),
                ctypes.c_double(s),
                ctypes.c_double(s_z),
                _ptr(out),
            )
            np.testing.assert_allclose(
                out, swing_point(plan, gait.swing_shape, float(s), float(s_z)), rtol=0, atol=1e-14
            )
    rng = np.random.default_rng(1)
    for controller in (*gait.joint_controllers, gait.startup_controller):
        c: JointCtrl = joint_ctrl(controller)
        for _ in range(500):
            q, v, qr, vr = (
                np.ascontiguousarray(rng.normal(size=4) * scale) for scale in (0.5, 5.0, 0.5, 5.0)
            )
            tau = np.empty(4)
            lib.crane_joint_torque(ctypes.byref(c), _ptr(q), _ptr(v), _ptr(qr), _ptr(vr), _ptr(tau))
            np.testing.assert_allclose(tau, controller.torque(q, v, qr, vr), rtol=0, atol=1e-12)


def _walker_state(gait):
    solvers = getattr(gait._ik, "_solvers", None) or []
    offset = None if gait._offset is None else (gait._offset[0].copy(), gait._offset[1].copy())
    calls = gait.contact_filter.calls if gait.contact_filter is not None else 0
    return (gait._hip_velocity_lp, offset, [s.q_rad.copy() for s in solvers], len(gait.log_t), calls)


def _restore(gait, saved) -> None:
    gait._hip_velocity_lp, gait._offset, q_rads, n_log, calls = saved
    for solver, q in zip(getattr(gait._ik, "_solvers", None) or [], q_rads, strict=False):
        solver.q_rad = q.copy()
    for log in (gait.log_t, gait.log_q_ref, gait.log_q, gait.log_phase, gait.log_stance):
        del log[n_log:]
    if gait.contact_filter is not None:
        gait.contact_filter.calls = calls


@pytest.mark.parametrize("terrain, controller", [("stairs", "hf"), ("random-stones", "pd")])
def test_foothold_ticks_match_the_reference_tick_by_tick(monkeypatch, terrain, controller):
    """Every compiled tick of a walk against the walker's Python law and the reference integrator from
    the same state and the same walker state: torque, next state and logged reference to 1e-9."""
    original = CompiledTicks.run
    compared = []

    def one_tick(self, state, armed, max_ticks):
        gait, sim = self.compiled.gait, self.sim
        before, start = _walker_state(gait), state.copy()
        n = original(self, state, armed, 1)
        if n == 1:
            after = _walker_state(gait)
            _restore(gait, before)
            tau = np.clip(gait.torque(start, sim), -sim.torque_limits_nm, sim.torque_limits_nm)
            qp, vp = sim.integrate(
                start.qp, start.vp, TORQUE_MAP[start.stance] @ tau, sim.config.control_dt_s
            )
            np.testing.assert_allclose(self.tau[0], tau, rtol=0, atol=1e-9 * 50)
            np.testing.assert_allclose(self.qp[0], qp, rtol=0, atol=1e-9)
            np.testing.assert_allclose(self.vp[0], vp, rtol=0, atol=1e-9)
            np.testing.assert_allclose(self.q_ref[0], gait.log_q_ref[-1], rtol=0, atol=1e-9)
            _restore(gait, after)
            compared.append(start.step_index)
        return n

    monkeypatch.setattr(CompiledTicks, "run", one_tick)
    run = simulate_walk(WalkSpec(terrain=terrain, controller=controller, steps=5, seed=3))
    assert len(compared) > 0.95 * len(run.result.t), (len(compared), len(run.result.t))
    assert max(compared) >= 3  # foothold steps were compared, not only the start-up


WALKS = [
    ("stairs", "hf", "qp-daqp"),
    ("stones", "hfcddpg", "qp-daqp"),
    ("stairs", "hfcddpg-cl", "qp-daqp"),
    ("random-stones", "pd", "qp-daqp"),
    ("stones", "hf", "closed-form"),
]


@pytest.mark.parametrize("terrain, controller, ik", WALKS)
def test_whole_foothold_walks_agree(terrain, controller, ik):
    from crane_rl.walking.walker_config import default_walker_config

    runs = []
    for backend in ("reference", "fast"):
        joint = "hf" if controller.startswith("hfcddpg") else controller
        walker = default_walker_config({"ik.method": ik, "control.controller": joint})
        spec = WalkSpec(terrain=terrain, controller=controller, steps=8, backend=backend, walker=walker)
        runs.append(simulate_walk(spec))
    ref, fast = runs[0].result, runs[1].result
    assert (fast.termination, fast.steps, len(fast.t)) == (ref.termination, ref.steps, len(ref.t))
    np.testing.assert_allclose(fast.qp, ref.qp, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.tau, ref.tau, rtol=0, atol=1e-7)
    np.testing.assert_allclose(
        [i.t_s for i in fast.impacts], [i.t_s for i in ref.impacts], rtol=0, atol=1e-12
    )
    logs = runs[0].controller.reference_log(), runs[1].controller.reference_log()
    for key in logs[0]:
        np.testing.assert_allclose(logs[1][key], logs[0][key], rtol=0, atol=1e-9, err_msg=key)
    for key in ("success", "steps", "termination"):
        assert runs[1].metrics[key] == runs[0].metrics[key]
    assert runs[1].metrics["contact_filter"]["calls"] == runs[0].metrics["contact_filter"]["calls"]
    # The IK's outcomes are counted in C too (the walker's metrics say how its solves ended).
    assert runs[1].metrics.get("ik_outcomes") == runs[0].metrics.get("ik_outcomes")
    if ik == "qp-daqp":
        assert sum(runs[0].metrics["ik_outcomes"].values()) > 1000


#: Every setting the compiled walker packs into foothold.c, each moved off its default to its own value (the
#: defaults share values — apex and lift phase are both 0.5 — so a swapped name would pass at the defaults).
PACKED_SETTINGS = {
    "swing.xfrac": 0.82,
    "swing.apex_phase": 0.46,
    "swing.descent_m_per_phase": 0.33,
    "swing.lift_phase": 0.55,
    "swing.lift_time_s": 0.11,
    "swing.max_reach_fraction": 0.99,
    "ik.jacobian_damping": 2e-3,
    "ik.feedforward_filter_s": 0.025,
    "stance.knee_rad": 0.32,
    "stance.step_down_knee_end_phase": 0.65,
    "stance.step_down_knee_release": 0.25,
    "control.transition_time_s": 0.1,
    "start.steps": 3,
}


@pytest.mark.parametrize("smooth", [True, False])
def test_every_packed_setting_reaches_the_compiled_walker(smooth):
    """The compiled walker reads each setting from the field that holds it: the reference and fast walks
    agree with every packed setting off its default (and the swing shape's switch both ways)."""
    from crane_rl.walking.walker_config import default_walker_config

    walker = default_walker_config({**PACKED_SETTINGS, "swing.smooth": smooth, "control.controller": "hf"})
    runs = [
        simulate_walk(WalkSpec(terrain="stairs", controller="hf", steps=7, backend=b, walker=walker))
        for b in ("reference", "fast")
    ]
    ref, fast = runs[0].result, runs[1].result
    assert ref.steps >= 5  # past the start-up and onto the stairs (a step down included by step 7)
    assert (fast.termination, fast.steps, len(fast.t)) == (ref.termination, ref.steps, len(ref.t))
    np.testing.assert_allclose(fast.qp, ref.qp, rtol=0, atol=1e-9)
    logs = runs[0].controller.reference_log(), runs[1].controller.reference_log()
    np.testing.assert_allclose(logs[1]["q_ref"], logs[0]["q_ref"], rtol=0, atol=1e-9)
    default = simulate_walk(WalkSpec(terrain="stairs", controller="hf", steps=7, backend="fast"))
    assert not np.array_equal(default.result.qp[: len(fast.qp)], fast.qp[: len(default.result.qp)])


def test_a_correction_without_compiled_form_runs_the_reference_loop():
    """The residual with a training callback (the trainer's rewards, every tick) has no compiled form: the
    walk runs the Python loop on the fast backend too (its IK compiled, equal to 1e-9), with every tick's
    callback."""
    from crane_rl.walking.residual import ResidualCorrection, load_residual_policy
    from crane_rl.walking.walks import build_controller, build_terrain

    spec = WalkSpec(terrain="flat", controller="hfcddpg-cl", steps=2)
    runs = []
    for backend in ("reference", "fast"):
        ticks = []
        crane = walked_crane()
        policy = load_residual_policy()
        correction = ResidualCorrection(
            policy,
            crane.params.lower_limits_rad,
            crane.params.upper_limits_rad,
            policy.config,
            on_tick=lambda deviation, stance, context, ticks=ticks: ticks.append(stance),
        )
        terrain = build_terrain(spec)
        gait = build_controller(spec, crane, terrain, correction)
        sim = HybridSimulator(crane, terrain, SimConfig(backend=backend, max_time_s=5.0))
        assert gait.compiled(sim) is None
        from crane_dynamics.gait import standing_start

        runs.append((sim.run(gait, standing_start(sim), n_steps=4), len(ticks)))
    np.testing.assert_allclose(runs[1][0].qp, runs[0][0].qp, rtol=0, atol=1e-9)
    assert runs[0][1] == runs[1][1] > 1000


def walked_crane():
    from crane_dynamics.model import default_crane

    return default_crane()


def test_hfcddpg_correction_matches_python(walked):
    """The four corrector networks, the quadrant choice and the constraint layer against
    ``SwingLegCorrection`` on random references and deviations (every quadrant, limits binding)."""
    from crane_rl.walking.hfcddpg import SwingLegCorrection, load_quadrant_corrector
    from crane_rl.walking.walker_compiled import _correction

    run = walked[0]
    params = run.result.crane.params
    python = SwingLegCorrection(load_quadrant_corrector(), params.lower_limits_rad, params.upper_limits_rad)
    correction, keep = _correction(python)
    assert correction is not None and correction.on
    lib = walked[3]
    rng = np.random.default_rng(4)
    for _ in range(400):
        stance = int(rng.integers(2))
        q_ref = rng.uniform(params.lower_limits_rad, params.upper_limits_rad)
        joints = np.concatenate([[0.1], q_ref + rng.normal(size=4) * 0.05])
        command, increment = np.empty(4), np.empty(2)
        hip_w, knee_w = (2, 3) if stance == 0 else (0, 1)
        lib.crane_correct_swing_leg(
            ctypes.byref(correction), _ptr(joints), hip_w, knee_w, _ptr(q_ref), _ptr(command), _ptr(increment)
        )
        expected = python(q_ref, joints[1:], stance)
        np.testing.assert_allclose(command, expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(increment, python.last_increment_rad, rtol=0, atol=1e-12)


def test_a_compiled_walk_is_physical_by_an_independent_check():
    """What a sceptic computes from a fast-backend foothold walk's samples, with Pinocchio's own contact
    dynamics on the floating model (``pin.forwardDynamics``), not the simulator's code: the recorded
    stance force is that contact force, it pushes and stays in the cone, joints stay inside their speed
    and torque limits, and over every single-support period the energy changes by exactly the work of the
    torque held over it (``tau[i]`` over ``(t[i-1], t[i]]``: ``E_i - E_{i-1} = tau_i . (q_i - q_{i-1})``)."""
    import pinocchio as pin

    run = simulate_walk(WalkSpec(terrain="stairs", controller="hfcddpg", steps=8))
    result = run.result
    assert result.termination == "steps_done"
    model = result.crane.floating
    data = model.createData()
    q, v = result.floating()
    feet = [model.getFrameId("left_foot"), model.getFrameId("right_foot")]
    pre_impact, post_impact = set((result.impact_index - 1).tolist()), set(result.impact_index.tolist())
    worst_force, min_fz, max_ratio = 0.0, np.inf, 0.0
    for i in range(0, len(result.t) - 1, 3):
        if i in pre_impact:
            continue
        frame = feet[int(result.stance[i])]
        pin.computeJointJacobians(model, data, q[i])
        pin.forwardKinematics(model, data, q[i], v[i], np.zeros(model.nv))
        pin.updateFramePlacements(model, data)
        jac = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)[[0, 2]]
        drift = pin.getFrameClassicalAcceleration(model, data, frame, pin.LOCAL_WORLD_ALIGNED).linear[[0, 2]]
        tau = np.concatenate([np.zeros(3), result.tau[i + 1]])  # the torque held from t[i] on
        pin.forwardDynamics(model, data, q[i], v[i], tau, jac, drift)
        force = data.lambda_c
        worst_force = max(worst_force, float(np.max(np.abs(force - result.grf[i]))))
        min_fz = min(min_fz, float(force[1]))
        max_ratio = max(max_ratio, abs(float(force[0])) / float(force[1]))
    assert worst_force < 1e-9, worst_force
    assert min_fz >= 0.0 and max_ratio <= result.friction_mu, (min_fz, max_ratio)
    assert np.abs(v[:, 3:]).max() <= 15.0 and np.abs(result.tau).max() <= 50.0 + 1e-12
    energy = np.array([pin.computeMechanicalEnergy(model, data, q[i], v[i]) for i in range(len(q))])
    periods = [i for i in range(1, len(q)) if i not in post_impact]
    residual = [energy[i] - energy[i - 1] - result.tau[i] @ (q[i, 3:] - q[i - 1, 3:]) for i in periods]
    assert np.max(np.abs(residual)) < 1e-6, np.max(np.abs(residual))  # RK4 at 1 ms: ~2e-7 J
    assert run.metrics["torque_reversal_share"] < 0.005
