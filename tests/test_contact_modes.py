"""The frictional contact model in the rollout (crane_dynamics.contact_modes, rollout): contact modes
change where the pinned model would stop.

Tolerances: where no mode changes the two models are bit for bit equal; forces against the floating
model's KKT to 1e-9 N (as in test_contact); forces of the contact solver inside the cone to 1e-6 N (its
tolerance, crane_dynamics.metrics.FORCE_TOLERANCE_N); static double support to 1e-6 N.
"""

from __future__ import annotations

import numpy as np
import pytest

from crane_dynamics.contact import standing_foot_forces
from crane_dynamics.contact_modes import AIR, SLIDE, STICK, Support
from crane_dynamics.gait import TimedGait, standing_start, timed_gait_start
from crane_dynamics.metrics import FORCE_TOLERANCE_N, contact_mode_metrics, trajectory_arrays, walk_metrics
from crane_dynamics.simulator import HybridSimulator, SimConfig
from crane_dynamics.terrain import flat

try:  # the floating model's contact KKT and the extra-torque gaits, written once (rootdir package import,
    # or tests/ on sys.path)
    from tests.test_contact import _HipPush, _KneePull, kkt_force
except ImportError:  # pragma: no cover - depends on how pytest was started
    from test_contact import _HipPush, _KneePull, kkt_force

#: The timed gait plus a constant torque on one stance joint from t_on_s on.
EXTRA_TORQUE = {"stance_knee": _KneePull, "stance_hip": _HipPush}


def _timed(crane, steps=None, **config):
    config.setdefault("max_time_s", 30.0)
    sim = HybridSimulator(crane, flat(), SimConfig(**config))
    return sim.run(TimedGait(), timed_gait_start(sim), n_steps=steps)


def _in_cones(result) -> None:
    """Every recorded foot force pushes inside its cone (to the solver's tolerance)."""
    forces = result.foot_force.reshape(-1, 2)
    forces = forces[np.isfinite(forces).all(axis=1)]
    assert np.all(forces[:, 1] >= -FORCE_TOLERANCE_N)
    assert np.all(np.abs(forces[:, 0]) <= result.friction_mu * forces[:, 1] + FORCE_TOLERANCE_N)


@pytest.mark.parametrize("backend", ["reference", "fast"])
def test_where_nothing_changes_mode_the_frictional_model_is_the_pinned_one_bit_for_bit(
    crane, backend
) -> None:
    pinned = _timed(crane, 6, contact_model="pinned", backend=backend)
    frictional = _timed(crane, 6, backend=backend)
    assert SimConfig().contact_model == "frictional"
    assert frictional.termination == pinned.termination == "steps_done"
    for name in ("t", "qp", "vp", "stance", "stance_foot_xz", "tau"):
        assert np.array_equal(getattr(pinned, name), getattr(frictional, name)), name
    assert np.array_equal(pinned.grf, frictional.grf, equal_nan=True)
    modes = frictional.contact_mode
    assert modes.shape == (len(frictional.t), 2) and modes.dtype == np.int8
    stance = frictional.stance.astype(int)
    assert np.all(modes[np.arange(len(stance)), stance] == STICK)
    assert np.all(modes[np.arange(len(stance)), 1 - stance] == AIR)
    metrics = contact_mode_metrics(frictional)
    assert metrics["double_support_time_s"] == 0.0 and metrics["slip_distance_m"] == [0.0, 0.0]


def test_the_timed_gait_slides_on_at_mu_0_3_where_the_pinned_model_stops(crane) -> None:
    """The pinned model ends this walk with a slip at 0.72 s; on the frictional one the foot slides and
    the walk goes on, steps further, ended (when it ends) by a fall, never by a force outside a cone. (It
    does not walk its 20 steps: measured, it falls after 5 with the hip 0.35 m above the stance foot.)"""
    pinned = _timed(crane, 20, friction_mu=0.3, contact_model="pinned")
    assert pinned.termination == "slip" and pinned.events[-1].t_s == pytest.approx(0.724, abs=2e-3)
    result = _timed(crane, 20, friction_mu=0.3)
    assert result.termination not in ("slip", "lift_off", "invalid_impact"), result.events[-1]
    assert result.steps > pinned.steps and result.t[-1] > 2.0
    m = walk_metrics(result, 20)
    assert sum(m["slip_distance_m"]) > 0.01 and m["contact_mode_changes"] > 20
    assert (result.contact_mode == SLIDE).any() and (result.support == 2).any()
    _in_cones(result)
    assert m["lift_off_samples"] == 0 and m["slip_samples"] == 0


@pytest.mark.parametrize(
    ("role", "torque", "mu", "pinned_end"),
    [("stance_knee", 120.0, 0.8, "lift_off"), ("stance_hip", 40.0, 0.5, "slip")],
)
def test_a_force_leaving_the_cone_changes_the_mode_where_the_pinned_model_stops(
    crane, role, torque, mu, pinned_end
) -> None:
    """The stance foot leaves its stick: it lifts off, or slides (here the hip push lifts it too: with the
    stance leg's coupling between its tangential and normal motion, sliding would need the ground to pull,
    and Coulomb's law has it separate)."""
    config = dict(max_time_s=0.2, enforce_torque_limits=False, friction_mu=mu, backend="reference")
    start_sim = HybridSimulator(crane, flat(), SimConfig(**config))
    start = timed_gait_start(start_sim)
    pinned = HybridSimulator(crane, flat(), SimConfig(contact_model="pinned", **config)).run(
        EXTRA_TORQUE[role](torque, 0.02), start
    )
    assert pinned.termination == pinned_end
    gait = EXTRA_TORQUE[role](torque, 0.02)
    frictional = HybridSimulator(crane, flat(), SimConfig(**config)).run(gait, start)
    assert frictional.termination != pinned_end
    changes = [e for e in frictional.events if e.kind == "contact_mode" and e.t_s > 1e-9]
    first = changes[0]
    # The period that would have stopped the pinned run is the first one on the time-stepper: the mode
    # changes at its end.
    stop = pinned.events[-1]
    period_end = stop.t_s + (1e-3 if "start of a control period" in stop.detail else 0.0)
    assert first.t_s == pytest.approx(period_end, abs=1e-9)
    assert first.detail.startswith("left foot stick -> "), first.detail
    # Up to that period the two runs are the same.
    n = len(pinned.t) - 1
    assert np.array_equal(frictional.qp[:n], pinned.qp[:n])
    _in_cones(frictional)


class _Hold:
    """Constant joint torques (the static two-foot torques of a standing pose)."""

    def __init__(self, tau) -> None:
        self.tau = np.asarray(tau, dtype=float)

    def reset(self, state, sim) -> None: ...

    def on_touchdown(self, state, sim) -> None: ...

    def torque(self, state, sim) -> np.ndarray:
        return self.tau


def test_standing_double_support_holds_the_static_two_foot_forces(crane) -> None:
    sim = HybridSimulator(crane, flat(), SimConfig(max_time_s=0.5, backend="reference"))
    start = standing_start(sim, hip_ahead_m=-0.08, torso_lean_rad=0.0)
    q, _ = sim.floating_state(start)
    tau, f_left, f_right = standing_foot_forces(crane.floating, q)
    result = sim.run(_Hold(tau), start)
    assert result.termination == "time_limit", result.events
    later = result.t > 0.01
    assert np.all(result.contact_mode[later] == STICK)
    np.testing.assert_allclose(
        result.foot_force[later][:-1], np.tile([f_left, f_right], (later.sum() - 1, 1, 1)), atol=1e-6
    )
    q_all, v_all = result.floating()
    assert np.abs(q_all - q_all[0]).max() < 1e-9 and np.abs(v_all).max() < 1e-9
    m = contact_mode_metrics(result)
    assert m["double_support_time_s"] == pytest.approx(0.5, abs=2e-3)
    # The pinned model cannot stand: its swing foot goes into the ground.
    pinned = HybridSimulator(crane, flat(), SimConfig(max_time_s=0.5, contact_model="pinned")).run(
        _Hold(tau), start
    )
    assert pinned.termination == "toe_scuff"


def test_single_support_samples_of_a_frictional_walk_match_the_floating_kkt(crane) -> None:
    result = _timed(crane, 3, friction_mu=0.3, backend="reference")
    q, v = result.floating()
    stance = result.stance.astype(int)
    single = np.flatnonzero(
        (result.contact_mode[np.arange(len(stance)), stance] == STICK)
        & (result.contact_mode[np.arange(len(stance)), 1 - stance] == AIR)
    )
    post = set(result.impact_index.tolist())
    checked = 0
    for i in single[::13]:
        if i + 1 >= len(result.t) or i in post or (i + 1) in post:
            continue
        if result.support[i] != 0:
            continue  # the period ran on the time-stepper: its force is a mean
        expected = kkt_force(crane, q[i], v[i], result.tau[i + 1], int(stance[i]))
        np.testing.assert_allclose(result.grf[i], expected, atol=1e-9)
        checked += 1
    assert checked > 50


def test_contact_arrays_are_in_the_trajectory_and_events_name_the_change(crane) -> None:
    result = _timed(crane, 3, friction_mu=0.3)
    arrays = trajectory_arrays(result)
    n = len(result.t)
    assert arrays["contact_mode"].shape == (n, 2) and arrays["foot_force"].shape == (n, 2, 2)
    events = [e for e in result.events if e.kind == "contact_mode"]
    assert events and all("foot" in e.detail and "->" in e.detail for e in events)
    # A sliding stance foot moves: the floating velocity carries it.
    sliding = np.flatnonzero(result.contact_mode[np.arange(n), result.stance.astype(int)] == SLIDE)
    assert sliding.size and np.abs(result.stance_foot_v[sliding]).max() > 1e-3


def test_the_fast_backend_agrees_through_mode_changes(crane) -> None:
    reference = _timed(crane, None, max_time_s=0.9, friction_mu=0.3, backend="reference")
    fast = _timed(crane, None, max_time_s=0.9, friction_mu=0.3, backend="fast")
    assert [e.kind for e in reference.events] == [e.kind for e in fast.events]
    assert (reference.contact_mode != STICK).any()
    assert len(reference.t) == len(fast.t)
    np.testing.assert_allclose(fast.qp, reference.qp, rtol=0, atol=1e-9)


def test_unknown_contact_model_and_step_are_refused() -> None:
    with pytest.raises(ValueError, match="contact_model"):
        SimConfig(contact_model="soft")
    with pytest.raises(ValueError, match="free_step_s"):
        SimConfig(free_step_s=2e-3)
    assert Support("double") is Support.DOUBLE


def test_the_time_stepper_step_converges_at_first_order_through_a_slide(crane) -> None:
    """A stance-hip push the friction cannot hold (mu 0.5): the state 40 ms after the push starts, against
    a step of 1/32 ms. The default 0.25 ms keeps the reference's mode sequence and is within 1e-3 rad."""

    def run(step_s: float):
        config = SimConfig(
            max_time_s=0.06,
            friction_mu=0.5,
            free_step_s=step_s,
            enforce_torque_limits=False,
            backend="reference",
        )
        sim = HybridSimulator(crane, flat(), config)
        result = sim.run(_HipPush(40.0, 0.02), timed_gait_start(sim))
        changes = [e.detail for e in result.events if e.kind == "contact_mode"]
        return result.floating()[0][-1], changes

    reference, reference_changes = run(3.125e-5)
    errors = []
    for step_s in (5e-4, 2.5e-4, 1.25e-4):
        q, changes = run(step_s)
        assert changes == reference_changes
        errors.append(np.abs(q - reference).max())
    assert errors[0] > 1.6 * errors[1] > 1.6**2 * errors[2], errors
    assert errors[1] < 1e-3 and SimConfig().free_step_s == 2.5e-4


def test_standing_double_support_matches_mujoco(crane) -> None:
    """The same standing pose and static torques in MuJoCo: the pinned chain (its stance foot sticks, a
    hinge at the ground) with the rear foot a 3 mm sphere on a floor (elliptic cone, mu 0.8, solref 0.004 /
    1, solimp 0.95 / 0.99 / 0.001, 0.5 ms implicitfast) and a joint PD about the pose (constant torques
    hold it only at the exact equilibrium, which MuJoCo's sinking sphere leaves). Stated tolerance for the
    soft contact: the rear foot's normal force, averaged over the third second, within 5 % of the static
    force the frictional model holds to 1e-6 N (measured 2 %; MuJoCo never comes to rest here: its
    regularised friction lets the foot creep, so its tangential force relaxes to about a third of the
    static one and is not compared)."""
    import re

    mujoco = pytest.importorskip("mujoco")
    from crane_dynamics.coordinates import TORQUE_MAP
    from crane_dynamics.fast.mujoco_model import mjcf

    sim = HybridSimulator(crane, flat(), SimConfig(max_time_s=0.2, backend="reference"))
    start = standing_start(sim, hip_ahead_m=-0.08, torso_lean_rad=0.0)
    q, _ = sim.floating_state(start)
    tau, _, f_rear = standing_foot_forces(crane.floating, q)
    ours = sim.run(_Hold(tau), start)
    np.testing.assert_allclose(ours.foot_force[-2, 1 - start.stance], f_rear, atol=1e-6)

    radius = 0.003
    xml = mjcf(crane.pinned, 5e-4).replace('<flag contact="disable"/>', "")
    xml = xml.replace('integrator="RK4"', 'integrator="implicitfast" cone="elliptic"')
    xml = xml.replace(
        "<worldbody>",
        f'<worldbody>\n    <geom type="plane" size="5 5 0.1" pos="0 0 {-radius}" friction="0.8 0 0" '
        'condim="3"/>',
    )
    shank = crane.params.shank.length_m
    xml, count = re.subn(
        r'(<joint name="swing_knee"[^\n]*\n[^\n]*<inertial[^\n]*\n)',
        rf'\1          <geom type="sphere" size="{radius}" pos="0 0 {-shank!r}" friction="0.8 0 0" '
        'condim="3" solref="0.004 1" solimp="0.95 0.99 0.001"/>\n',
        xml,
    )
    assert count == 1
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    data.qpos[:] = start.qp
    static = (TORQUE_MAP[start.stance] @ tau)[1:]
    normal = []
    for k in range(6000):
        data.ctrl[:] = static + 2000.0 * (start.qp[1:] - data.qpos[1:]) - 20.0 * data.qvel[1:]
        mujoco.mj_step(model, data)
        if k >= 4000:
            assert data.ncon == 1  # the rear foot stays down
            force = np.zeros(6)
            mujoco.mj_contactForce(model, data, 0, force)
            normal.append(force[0])
    assert np.mean(normal) == pytest.approx(f_rear[1], rel=0.05)
    assert np.abs(data.qpos - start.qp).max() < 5e-3  # it stands
