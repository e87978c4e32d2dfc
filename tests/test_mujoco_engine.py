"""The walker in a second engine (``crane walk --engine mujoco``): the MuJoCo model is crane's model, its
terrain is crane's terrain, standing and walking agree with crane's simulator within stated bounds, and
bad input is one line.

Stated bounds (measured on this machine in brackets):

* model: mass matrix, bias forces and foot positions equal Pinocchio's to 1e-12 at random states
  [2e-15, 4e-14, 4e-16];
* standing double support: each foot's normal force within 0.1 N of
  :func:`crane_dynamics.contact.standing_foot_forces` [0.0007 N];
* a 12-step HF walk on flat ground: mean speed within 5 % of crane's [0.3 %], mean |foothold error|
  within 1 cm of crane's [0.05 cm];
* contact convergence: halving MuJoCo's step (0.5 ms -> 0.25 ms, the same 1 ms contact) moves that
  walk's mean speed by less than 2 % [0.6 %].
"""

from __future__ import annotations

import sys

import numpy as np
import pinocchio as pin
import pytest

mujoco = pytest.importorskip("mujoco")

from crane_dynamics.contact import standing_foot_forces  # noqa: E402
from crane_dynamics.fast.mujoco_model import MujocoConfig, terrain_boxes, walker_mjcf  # noqa: E402
from crane_dynamics.gait import standing_start  # noqa: E402
from crane_dynamics.model import FOOT_FRAMES, default_crane  # noqa: E402
from crane_dynamics.simulator import HybridSimulator, SimConfig  # noqa: E402
from crane_dynamics.terrain import flat, random_stones, stairs, uniform_stones  # noqa: E402
from crane_rl.walking.mujoco_engine import MujocoEngine, MujocoHost, MujocoUnavailableError  # noqa: E402
from crane_rl.walking.walks import WalkSpec, simulate_walk, write_walk  # noqa: E402

STEPS = 12


@pytest.fixture(scope="module")
def crane():
    return default_crane()


@pytest.fixture(scope="module")
def flat_walks():
    """The same 12-step HF walk on flat ground in crane and in MuJoCo (0.5 ms and 0.25 ms steps)."""
    return {
        name: simulate_walk(WalkSpec(controller="hf", steps=STEPS, engine=engine, mujoco=settings))
        for name, engine, settings in (
            ("crane", "crane", {}),
            ("mujoco", "mujoco", {}),
            ("mujoco_quarter_ms", "mujoco", {"timestep_s": 2.5e-4}),
        )
    }


def _mass_matrix(model, data) -> np.ndarray:
    mass = np.zeros((model.nv, model.nv))
    for j in range(model.nv):
        column = np.zeros(model.nv)
        mujoco.mj_mulM(model, data, column, np.eye(model.nv)[j])
        mass[:, j] = column
    return mass


def test_the_mujoco_model_is_cranes_floating_model(crane) -> None:
    """qpos = crane's q = (x, z, pitch, q1..q4); M, the bias forces and both feet as Pinocchio's."""
    model = mujoco.MjModel.from_xml_string(walker_mjcf(crane, stairs(), 0.8))
    data = mujoco.MjData(model)
    names = [model.joint(j).name for j in range(model.njnt)]
    assert names == ["root_x", "root_z", "root_pitch", "left_hip", "left_knee", "right_hip", "right_knee"]
    assert model.nq == model.nv == crane.floating.nv == 7
    pdata = crane.floating.createData()
    rng = np.random.default_rng(7)
    for _ in range(50):
        q, v = rng.uniform(-1.5, 1.5, 7), rng.uniform(-5.0, 5.0, 7)
        data.qpos[:], data.qvel[:] = q, v
        mujoco.mj_forward(model, data)
        ref = pin.crba(crane.floating, pdata, q)
        np.testing.assert_allclose(_mass_matrix(model, data), np.triu(ref) + np.triu(ref, 1).T, atol=1e-12)
        bias = pin.nonLinearEffects(crane.floating, pdata, q, v)
        np.testing.assert_allclose(data.qfrc_bias, bias, atol=1e-12)
        pin.framesForwardKinematics(crane.floating, pdata, q)
        for foot in FOOT_FRAMES:
            expected = pdata.oMf[crane.floating.getFrameId(foot)].translation
            np.testing.assert_allclose(data.site(foot).xpos, expected, atol=1e-12)
    limits = np.asarray(crane.params.effort_limits_nm)
    np.testing.assert_array_equal(model.actuator_ctrlrange[:, 1], limits)
    assert model.actuator_ctrllimited.all()


def _foot_distance(crane, model, data, point_xz) -> float:
    """Signed distance [m] from the left foot sphere to the nearest terrain box with the foot frame at
    ``point_xz`` (a straight leg below the hip)."""
    data.qpos[:] = [point_xz[0], point_xz[1] + crane.params.leg_length_m, 0, 0, 0, 0, 0]
    mujoco.mj_forward(model, data)
    foot = model.geom("left_foot").id
    boxes = [g for g in range(model.ngeom) if model.geom(g).name.startswith("terrain_")]
    return min(mujoco.mj_geomDistance(model, data, foot, box, 1.0, None) for box in boxes)


@pytest.mark.parametrize(
    "terrain",
    [flat(), stairs(0.03, 0.3, 2, 2, 2, 0.5), uniform_stones(0.3, 4, 0.1, 0.6), random_stones(3, count=4)],
    ids=["flat", "stairs", "stones", "random-stones"],
)
def test_the_foot_sphere_touches_the_boxes_where_the_point_foot_touches_the_terrain(crane, terrain) -> None:
    """On every tread, stone top and riser the sphere's distance to the eroded boxes is 0 with the foot
    frame on crane's surface, 1 mm with it 1 mm off; over a gap there is nothing below."""
    model = mujoco.MjModel.from_xml_string(walker_mjcf(crane, terrain, 0.8))
    data = mujoco.MjData(model)
    edges = [-0.5, *terrain.breaks_m, terrain.breaks_m[-1] + 0.5 if terrain.breaks_m else 0.5]
    for i, height in enumerate(terrain.heights_m):
        mid = 0.5 * (edges[i] + edges[i + 1])
        if np.isfinite(height):
            assert _foot_distance(crane, model, data, (mid, height)) == pytest.approx(0.0, abs=1e-9)
            assert _foot_distance(crane, model, data, (mid, height + 1e-3)) == pytest.approx(1e-3, abs=1e-9)
        else:
            assert _foot_distance(crane, model, data, (mid, terrain.lowest_support_m - 0.02)) > 0.01
    for b, lo, hi in zip(terrain.breaks_m, terrain.heights_m, terrain.heights_m[1:], strict=False):
        if np.isfinite(lo) and np.isfinite(hi) and abs(hi - lo) > 0.01:
            # Halfway up a riser, against its face from the low side.
            x = b - 1e-3 if hi > lo else b + 1e-3
            z = 0.5 * (lo + hi)
            assert _foot_distance(crane, model, data, (x, z)) == pytest.approx(1e-3, abs=1e-9)
    assert len(terrain_boxes(terrain, 0.003)) == sum(np.isfinite(terrain.heights_m))


def test_standing_double_support_carries_the_static_foot_forces(crane) -> None:
    """Both feet on flat ground, the static torques of :func:`standing_foot_forces` plus a stiff joint PD
    about the pose (constant torques hold only the exact pose, which the soft contact leaves by 15-20
    µm): each foot's normal force, averaged over the second second, within 0.1 N of the static one.
    The horizontal forces of two feet on one floor are statically indeterminate (an internal squeeze);
    MuJoCo's regularised friction lets the feet creep, so only their sum (zero) is compared."""
    sim = HybridSimulator(crane, flat(), SimConfig(backend="reference"))
    start = standing_start(sim, hip_ahead_m=-0.08, torso_lean_rad=0.0)
    q, _ = sim.floating_state(start)
    tau, f_left, f_right = standing_foot_forces(crane.floating, q)
    engine = MujocoEngine(crane, flat(), 0.8)
    engine.set_floating(q, np.zeros(7))
    forces = []
    for k in range(2000):
        qm, vm = engine.floating()
        contacts = engine.period(tau + 2000.0 * (q[3:] - qm[3:]) - 20.0 * vm[3:])
        assert contacts.touched.all() and not contacts.links
        if k >= 1000:
            forces.append(contacts.foot_force)
    mean = np.mean(forces, axis=0)
    assert abs(mean[0, 1] - f_left[1]) < 0.1 and abs(mean[1, 1] - f_right[1]) < 0.1, (mean, f_left, f_right)
    assert abs(mean[0, 0] + mean[1, 0]) < 0.1
    assert np.abs(engine.floating()[0] - q).max() < 1e-3  # it stands


def test_a_flat_hf_walk_agrees_with_crane(flat_walks) -> None:
    ours, theirs = flat_walks["crane"].metrics, flat_walks["mujoco"].metrics
    assert ours["success"] and theirs["success"], theirs["termination"]
    assert theirs["mean_speed_mps"] == pytest.approx(ours["mean_speed_mps"], rel=0.05)
    error_ours, error_theirs = ours["foothold_mean_abs_error_m"], theirs["foothold_mean_abs_error_m"]
    assert abs(error_theirs - error_ours) < 0.01
    assert theirs["foothold_landed"] == ours["foothold_landed"]
    assert theirs["spec"]["engine"] == "mujoco" and ours["spec"]["engine"] == "crane"
    assert theirs["mujoco"]["timestep_s"] == 5e-4


def test_halving_mujocos_step_moves_the_walk_little(flat_walks) -> None:
    """0.5 ms against 0.25 ms steps (the same 1 ms contact): the mean speed within 2 %."""
    half, quarter = flat_walks["mujoco"].metrics, flat_walks["mujoco_quarter_ms"].metrics
    assert quarter["success"]
    assert quarter["mean_speed_mps"] == pytest.approx(half["mean_speed_mps"], rel=0.02)


def test_a_mujoco_walk_writes_the_same_files(flat_walks, tmp_path) -> None:
    run = flat_walks["mujoco"]
    paths = write_walk(tmp_path / "walk", run.result, run.metrics, run)
    assert {p.name for p in paths.values()} >= {
        "metrics.json",
        "trajectory.npz",
        "footholds.png",
        "replay.html",
    }
    arrays = np.load(tmp_path / "walk" / "trajectory.npz")
    n = arrays["t"].size
    assert arrays["foot_force"].shape == (n, 2, 2) and arrays["q"].shape == (n, 7)
    assert "support" not in arrays.files  # it names crane's integrators
    # The stance foot carries the weight on average; a foot in the air carries nothing.
    stance = arrays["stance"].astype(int)
    fz = arrays["foot_force"][np.arange(n), stance, 1]
    assert 60.0 < fz.mean() < 110.0
    # What a sceptic computes from the file alone: every recorded contact force pushes and lies in the
    # friction cone (1e-9 N of rounding), torques and joint speeds stay within the URDF's limits.
    force, mode = arrays["foot_force"], arrays["contact_mode"]
    touching = mode != 0
    mu = run.result.friction_mu
    assert np.all(force[touching][:, 1] >= 0.0)
    assert np.all(np.abs(force[touching][:, 0]) <= mu * force[touching][:, 1] + 1e-9)
    params = run.result.crane.params
    assert np.all(np.abs(arrays["tau"]) <= np.asarray(params.effort_limits_nm) + 1e-12)
    _, v = run.result.floating()  # (x, z, pitch, q1..q4) rates
    assert np.all(np.abs(v[:, 3:]) <= np.asarray(params.velocity_limits_radps))


class _Limp:
    """A controller that holds no torque: the robot collapses."""

    def reset(self, state, sim) -> None:
        pass

    def on_touchdown(self, state, sim) -> None:
        pass

    def torque(self, state, sim) -> np.ndarray:
        return np.zeros(4)


def test_a_collapse_is_a_fall(crane) -> None:
    sim = HybridSimulator(crane, flat(), SimConfig(max_time_s=3.0))
    start = standing_start(sim)
    host = MujocoHost(MujocoEngine(crane, flat(), 0.8), sim, _Limp(), start, n_steps=5)
    host.advance()
    result = host.finish()
    assert result.termination == "fall" and result.t[-1] < 2.0
    assert result.events[-1].kind == "fall"


def test_an_unknown_engine_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown engine 'bullet'; valid engines: crane, mujoco"):
        WalkSpec(engine="bullet").validate()
    with pytest.raises(ValueError, match="engine mujoco only"):
        WalkSpec(mujoco={"timestep_s": 2.5e-4}).validate()
    with pytest.raises(ValueError, match="not a whole number of MuJoCo steps"):
        WalkSpec(engine="mujoco", mujoco={"timestep_s": 3e-4}).validate()
    with pytest.raises(ValueError, match="no such MuJoCo setting"):
        WalkSpec(engine="mujoco", mujoco={"stiffness": 1.0}).validate()
    with pytest.raises(ValueError, match="foot_radius_m"):
        MujocoConfig(foot_radius_m=0.5)


@pytest.mark.parametrize("command", ["walk", "walk-table"])
def test_the_command_line_without_mujoco_says_what_to_install(monkeypatch, capsys, command) -> None:
    from crane_rl.cli import main

    monkeypatch.setitem(sys.modules, "mujoco", None)  # `import mujoco` raises ImportError
    with pytest.raises(MujocoUnavailableError):
        simulate_walk(WalkSpec(engine="mujoco", steps=1))
    rc = main([command, "--engine", "mujoco" if command == "walk" else "both", "--steps", "1"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert 'pip install -e ".[test]"' in err and "bench" in err


def test_the_command_line_refuses_bad_engine_input(capsys) -> None:
    from crane_rl.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["walk", "--engine", "bullet"])
    assert exit_info.value.code == 2
    assert main(["walk", "--set", "mujoco.timestep_s=0.00025", "--steps", "1"]) == 2
    assert "--engine mujoco only" in capsys.readouterr().err
    assert main(["walk", "--engine", "mujoco", "--set", "mujoco.timestep_s=0.0003", "--steps", "1"]) == 2
    assert "not a whole number" in capsys.readouterr().err
    assert main(["walk", "--engine", "mujoco", "--set", "mujoco.solref_timeconst_s=1", "--steps", "1"]) == 2
    assert "solref_timeconst_s" in capsys.readouterr().err
