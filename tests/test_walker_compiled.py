"""The foothold walker's compiled form (the numba-compiled kernels of :mod:`crane_rl.walking.kernels`,
driven by :mod:`crane_rl.walking.walker_compiled`) against its Python and the libraries: the pieces
(compiled, uncompiled and the Python classes, DAQP, Pinocchio, IKSolver), every IK call of a recorded walk,
every tick from the same state, and whole walks."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from crane_dynamics.coordinates import TORQUE_MAP
from crane_dynamics.fast.timed import joint_ctrl_record
from crane_dynamics.simulator import HybridSimulator, SimConfig
from crane_ik.kinematics import crane_swing_foot_from_hip
from crane_ik.swing_trajectory import swing_point
from crane_rl.walking.leg_ik import CraneIKLegIK
from crane_rl.walking.walker_compiled import FootholdTicks, foothold_settings
from crane_rl.walking.walks import WalkSpec, simulate_walk


def _same(a, b) -> bool:
    """Bit for bit (NaN equal to NaN)."""
    return np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)


@pytest.fixture(scope="module")
def walked():
    """A short reference walk (the walker after it, its simulator), the walker's compiled form, and the
    compiled walker's kernels compiled and as uncompiled copies."""
    from crane_rl.walking.kernels import foothold_kernels

    run = simulate_walk(WalkSpec(terrain="stairs", controller="hf", steps=3, backend="reference"))
    sim = HybridSimulator(run.result.crane, run.terrain, SimConfig())
    compiled = run.controller.compiled(sim)
    assert compiled is not None
    k, py = foothold_kernels(sim.crane.pinned), foothold_kernels(sim.crane.pinned, compiled=False)
    return run, sim, compiled, k, py


@pytest.mark.parametrize("leg", [0, 1])
def test_leg_kinematics_match_pinocchio(walked, leg):
    compiled, k, py = walked[2], walked[3], walked[4]
    lengths = float(compiled.leg_ik[leg]["thigh_m"]), float(compiled.leg_ik[leg]["shank_m"])
    assert min(lengths) > 0.1  # the walker's own leg lengths, not an empty record
    kin = crane_swing_foot_from_hip(("left", "right")[leg])
    rng = np.random.default_rng(leg)
    reference = np.zeros(7)
    for _ in range(200):
        q, pitch = rng.uniform(-1.5, 1.5, 2), float(rng.uniform(-0.6, 0.6))
        reference[2] = pitch
        kin.set_reference_configuration(reference)
        foot, jac = kin.position_and_jacobian(q)
        p, j = np.empty(2), np.empty(4)
        k.leg_fk(*lengths, pitch, float(q[0]), float(q[1]), p, j)
        p_py, j_py = [0.0, 0.0], [0.0] * 4
        py.leg_fk(*lengths, pitch, float(q[0]), float(q[1]), p_py, j_py)
        assert _same(p, p_py) and _same(j, j_py)
        np.testing.assert_allclose(p, foot, rtol=0, atol=1e-14)
        np.testing.assert_allclose(j.reshape(2, 2), jac, rtol=0, atol=1e-14)


def test_ik_gives_iksolvers_answer_on_every_call_of_a_walk(monkeypatch):
    """Each IK call of a recorded stairs walk, from the same warm start: the compiled IK (the walker's
    ``leg_ik`` records, the kernel its tick calls) equals ``IKSolver.solve`` (DAQP) to 1e-9 rad, or hands
    the call to it (a saddle probe)."""
    from crane_rl.walking.kernels import foothold_kernels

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
    k = foothold_kernels(sim.crane.pinned)
    outcome, scratch = np.zeros(5), np.zeros(12)
    handed, worst = 0, 0.0
    for leg, target, pitch, warm, answer in calls:
        q = warm.copy()
        code = k.leg_ik_solve(compiled.leg_ik[leg : leg + 1], pitch, target, q, outcome, scratch)
        if code:
            handed += 1
            continue
        worst = max(worst, float(np.max(np.abs(q - answer))))
    assert len(calls) > 1000
    assert worst <= 1e-9, worst
    assert handed <= 0.01 * len(calls), (handed, len(calls))


def test_swing_point_and_joint_controllers_match_python(walked):
    """The swing point from the walker's own reference state (what the compiled tick reads) and each joint
    controller from its record: compiled equal to uncompiled bit for bit, and to the Python classes."""
    run, sim, _, k, py = walked
    gait = run.controller
    plan = gait._plan
    r = gait.reference_state(sim)
    head = (r["x0"], r["z0"], r["xt"], r["zt"], r["top"], r["xfrac"], r["apex_phase"], r["descent"])
    head += (r["smooth"], r["cubic"])
    out = np.empty(4)
    for s in np.linspace(-0.2, 1.4, 161):
        for s_z in (s, max(s, 0.3), max(s, 0.6)):
            k.swing_point_kernel(*head, float(s), float(s_z), out)
            plain = [0.0] * 4
            py.swing_point_kernel(*head, float(s), float(s_z), plain)
            assert _same(out, plain)
            np.testing.assert_allclose(
                out, swing_point(plan, gait.swing_shape, float(s), float(s_z)), rtol=0, atol=1e-14
            )
    rng = np.random.default_rng(1)
    for controller in (*gait.joint_controllers, gait.startup_controller):
        record = joint_ctrl_record(controller)
        assert record is not None
        for _ in range(500):
            q, v, qr, vr = (
                np.ascontiguousarray(rng.normal(size=4) * scale) for scale in (0.5, 5.0, 0.5, 5.0)
            )
            tau, tau_py = np.empty(4), np.empty(4)
            assert k.joint_torque(record[0], q, v, qr, vr, tau) == 0
            assert py.joint_torque(record[0], q, v, qr, vr, tau_py) == 0
            assert _same(tau, tau_py)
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
    original = FootholdTicks.run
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

    monkeypatch.setattr(FootholdTicks, "run", one_tick)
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
    # The IK's outcomes are counted in the compiled tick too (the walker's metrics say how its solves ended).
    assert runs[1].metrics.get("ik_outcomes") == runs[0].metrics.get("ik_outcomes")
    if ik == "qp-daqp":
        assert sum(runs[0].metrics["ik_outcomes"].values()) > 1000


#: An off-default value for each setting the compiled walker reads (by name, from the walker, every chunk),
#: each its own (the defaults share values — apex and lift phase are both 0.5 — so two swapped fields would
#: pass at the defaults).
OFF_DEFAULT = {
    "start.steps": 3,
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
    "contact.min_normal_force_n": 6.5,
    "contact.friction_mu": 0.66,
    "contact.speed_fraction": 0.86,
    "control.stance_kp": (310.0, 140.0),
    "control.stance_kd": (11.0, 11.5),
    "control.swing_kp": (390.0, 85.0),
    "control.swing_kd": (8.5, 0.9),
    "start.kp": (160.0, 55.0, 155.0, 65.0),
    "start.kd": (8.5, 2.2, 7.5, 1.8),
}
#: Switches: walked both ways (the parametrization), not at one off-default value.
SWITCHES = ("swing.smooth", "control.gravity_compensation")
#: The start-up's timed gait (``TIMED_GAIT_SETTINGS``: fields of the walker's ``startup_config``), moved too.
STARTUP_OFF_DEFAULT = {
    "step_time_s": 0.36,
    "torso_lean_rad": 0.24,
    "stance_knee_rad": 0.16,
    "step_angle_rad": 0.31,
    "swing_knee_peak_rad": 0.58,
    "swing_knee_end_rad": 0.11,
    "target_speed_mps": 0.78,
    "speed_gain_rad_per_mps": 0.16,
}
# Read but not varied here: ``ik.method`` (``ik_closed_form``, a choice of solver: both are walked by
# test_whole_foothold_walks_agree), ``control.controller`` (the joint controller's kind: PD and HF walks
# there too), the leg lengths (the model's, not settings).


def _with_startup(monkeypatch, startup):
    """Walks whose foothold walker starts up on the timed gait ``startup`` (its ``startup_config``)."""
    from crane_rl.walking import walks

    build = walks.build_controller
    monkeypatch.setattr(
        walks,
        "build_controller",
        lambda *args, **kw: dataclasses.replace(build(*args, **kw), startup_config=startup),
    )


@pytest.mark.parametrize(
    "terrain, switches, startup_gravity",
    [
        ("stairs", True, True),
        ("stairs", False, True),
        ("flat", True, False),  # the start-up without gravity compensation hits the stairs' first riser
    ],
)
def test_every_off_default_setting_reaches_the_compiled_walker(
    monkeypatch, terrain, switches, startup_gravity
):
    """The compiled walker reads each setting from the field that holds it: the reference and fast walks
    agree with every setting of OFF_DEFAULT and STARTUP_OFF_DEFAULT off its default at once (the switches
    both ways), and differ from the default walk."""
    from crane_dynamics.fast.compiled_form import TIMED_GAIT_SETTINGS
    from crane_dynamics.gait import GaitConfig
    from crane_rl.walking.walker_config import default_walker_config

    defaults = default_walker_config()
    for path, value in OFF_DEFAULT.items():
        group, name = path.split(".")
        default = getattr(getattr(defaults, group), name)
        assert tuple(np.atleast_1d(default)) != tuple(np.atleast_1d(value)), path
    floats = [v for v in OFF_DEFAULT.values() if isinstance(v, float)]
    assert len(set(floats)) == len(floats)  # no two settings share a value
    assert set(TIMED_GAIT_SETTINGS.values()) == {*STARTUP_OFF_DEFAULT, "gravity_compensation"}
    startup_defaults = GaitConfig()
    for name, value in STARTUP_OFF_DEFAULT.items():
        assert getattr(startup_defaults, name) != value, name
    overrides = {**OFF_DEFAULT, **dict.fromkeys(SWITCHES, switches), "control.controller": "hf"}
    walker = default_walker_config(overrides)
    _with_startup(monkeypatch, GaitConfig(**STARTUP_OFF_DEFAULT, gravity_compensation=startup_gravity))
    runs = [
        simulate_walk(WalkSpec(terrain=terrain, controller="hf", steps=7, backend=b, walker=walker))
        for b in ("reference", "fast")
    ]
    sim = HybridSimulator(runs[1].result.crane, runs[1].terrain, SimConfig())
    gait = runs[1].controller
    compiled = gait.compiled(sim)
    assert compiled is not None and compiled.gait_record[0]["step_time_s"] == 0.36
    settings = foothold_settings(gait, sim, compiled._correction, compiled.ik_closed_form)
    assert settings["startup_steps"] == 3 and settings["transition_time_s"] == 0.1
    assert settings["filter_min_normal_force_n"] == 6.5 and settings["filter_mu"] == 0.66
    assert settings["gravity_compensation"] == switches
    ref, fast = runs[0].result, runs[1].result
    assert ref.steps >= 5  # past the start-up (and on the stairs a step down included by step 7)
    assert (fast.termination, fast.steps, len(fast.t)) == (ref.termination, ref.steps, len(ref.t))
    np.testing.assert_allclose(fast.qp, ref.qp, rtol=0, atol=1e-9)
    logs = runs[0].controller.reference_log(), runs[1].controller.reference_log()
    np.testing.assert_allclose(logs[1]["q_ref"], logs[0]["q_ref"], rtol=0, atol=1e-9)
    assert runs[1].metrics["contact_filter"] == runs[0].metrics["contact_filter"]
    monkeypatch.undo()
    default = simulate_walk(WalkSpec(terrain=terrain, controller="hf", steps=7, backend="fast"))
    assert not np.array_equal(default.result.qp[: len(fast.qp)], fast.qp[: len(default.result.qp)])


def _foothold_rollout(crane, backend: str, pause_s: float, change):
    """A foothold walk on flat ground run by ``sim.start``/``advance``, with ``change(gait)`` between two
    ``advance`` calls (at ``pause_s``; ``change`` None: none)."""
    from crane_dynamics.gait import standing_start
    from crane_dynamics.terrain import flat
    from crane_rl.walking.walker import FootholdGait
    from crane_rl.walking.walker_config import default_walker_config

    terrain = flat()
    sim = HybridSimulator(crane, terrain, SimConfig(backend=backend, max_time_s=6.0))
    gait = FootholdGait(terrain, default_walker_config({"control.controller": "hf"}))
    rollout = sim.start(gait, standing_start(sim), 8)
    rollout.advance(until_t_s=pause_s)
    assert rollout.state.step_index >= gait.config.start.steps + 1  # the foothold gait walks already
    if change is not None:
        change(gait)
    rollout.advance()
    return rollout.finish(), gait, sim, rollout


@pytest.mark.parametrize(
    "path, value",
    [
        ("swing.clearance_m", 0.09),  # the next steps' plans (made in Python at touchdown)
        ("stance.knee_rad", 0.33),  # the reference state the compiled ticks read
        ("ik.feedforward_filter_s", 0.03),  # the compiled walker's settings (FOOTHOLD_SETTINGS)
    ],
)
def test_a_setting_changed_between_two_advance_calls_is_honoured(path, value):
    """A walker setting changed halfway through a rollout (``gait.config`` replaced between two
    ``advance`` calls): the fast backend's compiled ticks run the new value, as the reference does — the
    walks agree to 1e-9 and differ from the walk without the change."""
    group, name = path.split(".")

    def change(gait) -> None:
        section = getattr(gait.config, group)
        assert getattr(section, name) != value
        gait.config = dataclasses.replace(
            gait.config, **{group: dataclasses.replace(section, **{name: value})}
        )

    crane = walked_crane()
    pause = 2.0
    fast, gait, sim, rollout = _foothold_rollout(crane, "fast", pause, change)
    assert gait.compiled(sim) is not None and rollout._compiled is not None  # the ticks ran compiled
    ref, _, _, _ = _foothold_rollout(crane, "reference", pause, change)
    unchanged, _, _, _ = _foothold_rollout(crane, "fast", pause, None)
    assert ref.steps >= 6, ref.steps
    assert (fast.termination, fast.steps, len(fast.t)) == (ref.termination, ref.steps, len(ref.t))
    np.testing.assert_allclose(fast.qp, ref.qp, rtol=0, atol=1e-9)
    n = min(len(unchanged.t), len(fast.t))
    assert np.max(np.abs(unchanged.qp[:n] - fast.qp[:n])) > 1e-3  # the change moved the walk


def _with_hfcddpg(gait) -> None:
    """HFCDDPG's corrector put on the walker (its reference correction replaced)."""
    from crane_rl.walking.hfcddpg import SwingLegCorrection, load_quadrant_corrector

    params = walked_crane().params
    gait.reference_correction = SwingLegCorrection(
        load_quadrant_corrector(), params.lower_limits_rad, params.upper_limits_rad
    )


def _ik_method_changed(gait) -> None:
    """``ik.method`` replaced in the config: both walkers keep the IK they built at reset."""
    gait.config = dataclasses.replace(
        gait.config, ik=dataclasses.replace(gait.config.ik, method="closed-form")
    )


@pytest.mark.parametrize("change", [_with_hfcddpg, _ik_method_changed], ids=["correction", "ik-method"])
def test_a_walker_part_replaced_between_two_advance_calls_runs_the_same_on_both_backends(change):
    """The reference correction replaced halfway through a rollout runs from the next chunk on (it was
    packed once and ignored); an ``ik.method`` changed in the config keeps the IK the walker built at its
    reset on both backends (the compiled walker switched solver, onto an IK record never filled)."""
    crane = walked_crane()
    fast, gait, sim, rollout = _foothold_rollout(crane, "fast", 2.0, change)
    assert rollout._compiled is not None  # the rollout ran compiled
    ref, _, _, _ = _foothold_rollout(crane, "reference", 2.0, change)
    assert (fast.termination, fast.steps, len(fast.t)) == (ref.termination, ref.steps, len(ref.t))
    np.testing.assert_allclose(fast.qp, ref.qp, rtol=0, atol=1e-9)
    if change is _with_hfcddpg:
        unchanged, _, _, _ = _foothold_rollout(crane, "fast", 2.0, None)
        n = min(len(unchanged.t), len(fast.t))
        assert np.max(np.abs(unchanged.qp[:n] - fast.qp[:n])) > 1e-4  # the corrector acted


#: HFCDDPG-CL's residual settings off their defaults, each its own value.
RESIDUAL_OFF_DEFAULT = {
    "decision_period_ticks": 7,
    "dq_max_rad": (0.045, 0.055),
    "obs_scale": (0.05, 0.11, 2.8, 3.2, 0.9, 0.33, 0.18),
    # The phase clip binds at no decision tick of these walks (the phase passes 1 by < 0.01, in the last
    # ticks before a late touchdown, and max_phase may not be below 1): the walks cannot show it, so the
    # test reads it (with the others) from the settings the compiled walker reads too.
    "max_phase": 1.2,
}
#: The compiled walker's setting (``FOOTHOLD_SETTINGS`` field) -> the ``ResidualConfig`` field it holds.
RESIDUAL_SETTINGS = {
    "residual_period_ticks": "decision_period_ticks",
    "residual_dq_max": "dq_max_rad",
    "residual_obs_scale": "obs_scale",
    "residual_max_phase": "max_phase",
}


def test_every_residual_setting_reaches_the_compiled_walker():
    """The residual's interface (decision period, Δq_max, scales, phase clip) and its joint limits (here
    tighter than the joints', so that they bind) read from the fields that hold them."""
    from crane_rl.walking.kernels.foothold import FOOTHOLD_SETTINGS
    from crane_rl.walking.residual import ResidualConfig, ResidualCorrection, load_residual_policy

    assert set(RESIDUAL_SETTINGS.values()) == set(RESIDUAL_OFF_DEFAULT)
    assert {n for n in FOOTHOLD_SETTINGS.names if n.startswith("residual_") and n != "residual_on"} == {
        *RESIDUAL_SETTINGS,
        "residual_external",
    }
    defaults = ResidualConfig()
    for name, value in RESIDUAL_OFF_DEFAULT.items():
        assert getattr(defaults, name) != value, name
    crane = walked_crane()
    params = crane.params
    lower, upper = params.lower_limits_rad + 0.02, params.upper_limits_rad - 0.02
    runs = []
    for backend in ("reference", "fast"):
        policy = load_residual_policy()
        config = dataclasses.replace(policy.config, **RESIDUAL_OFF_DEFAULT)
        correction = ResidualCorrection(policy, lower, upper, config)
        spec = WalkSpec(terrain="stairs", controller="hfcddpg-cl", steps=6, backend=backend)
        runs.append(simulate_walk(spec, crane, correction=correction))
    sim = HybridSimulator(crane, runs[1].terrain, SimConfig())
    compiled = runs[1].controller.compiled(sim)
    assert compiled is not None and compiled.residual_on
    settings = foothold_settings(runs[1].controller, sim, compiled._correction, compiled.ik_closed_form)
    assert settings["residual_on"] and not settings["residual_external"]
    for field, setting in RESIDUAL_SETTINGS.items():
        np.testing.assert_array_equal(np.ravel(settings[field]), RESIDUAL_OFF_DEFAULT[setting], err_msg=field)
    np.testing.assert_array_equal(settings["lower_rad"], lower)
    np.testing.assert_array_equal(settings["upper_rad"], upper)
    ref, fast = runs[0].result, runs[1].result
    assert ref.steps >= 4, ref.steps
    assert (fast.termination, fast.steps, len(fast.t)) == (ref.termination, ref.steps, len(ref.t))
    np.testing.assert_allclose(fast.qp, ref.qp, rtol=0, atol=1e-9)
    logs = runs[0].controller.reference_log(), runs[1].controller.reference_log()
    np.testing.assert_allclose(logs[1]["q_ref"], logs[0]["q_ref"], rtol=0, atol=1e-9)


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
    """The four corrector networks (packed as the compiled walker packs them), the quadrant choice and the
    constraint layer against ``SwingLegCorrection`` (numpy) on random references and deviations (every
    quadrant, limits binding): compiled equal to uncompiled bit for bit, and to the numpy to 1e-12."""
    from crane_rl.learning.kernels.mlp import MAX_WIDTH
    from crane_rl.walking.hfcddpg import SwingLegCorrection, load_quadrant_corrector
    from crane_rl.walking.walker_compiled import _correction_networks, _correction_values

    run, k, py = walked[0], walked[3], walked[4]
    params = run.result.crane.params
    python = SwingLegCorrection(load_quadrant_corrector(), params.lower_limits_rad, params.upper_limits_rad)
    values, networks = _correction_values(python), _correction_networks(python)
    assert values is not None and networks is not None
    assert values["correction_on"] and not values["residual_on"]
    lower, upper = values["lower_rad"], values["upper_rad"]
    rng = np.random.default_rng(4)
    quadrants = set()
    for _ in range(400):
        stance = int(rng.integers(2))
        q_ref = rng.uniform(params.lower_limits_rad, params.upper_limits_rad)
        joints = np.concatenate([[0.1], q_ref + rng.normal(size=4) * 0.05])
        hip_w = 2 if stance == 0 else 0
        outs = []
        for ns in (k, py):
            command, increment, scratch = np.empty(4), np.empty(2), np.zeros(4 + 2 * MAX_WIDTH)
            ns.correct_swing_leg(*networks, lower, upper, joints, hip_w, q_ref, command, increment, scratch)
            outs.append((command, increment))
        assert _same(outs[0][0], outs[1][0]) and _same(outs[0][1], outs[1][1])
        command, increment = outs[0]
        expected = python(q_ref, joints[1:], stance)
        np.testing.assert_allclose(command, expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(increment, python.last_increment_rad, rtol=0, atol=1e-12)
        d = joints[1 + hip_w : 3 + hip_w] - q_ref[hip_w : hip_w + 2]
        quadrants.add(k.quadrant_state(float(d[0]), float(d[1])))
    assert quadrants == {1, 2, 3, 4}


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
