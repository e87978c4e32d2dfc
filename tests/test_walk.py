"""``crane walk`` end to end: exit codes, ``metrics.json``, ``trajectory.npz`` in the URDF's floating
coordinates, periodicity, bad arguments, determinism .

Everything recomputed here from the files uses only the files and ``load_floating_model`` (the URDF with
a PX-PZ-RY root), as a user of the files would.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from crane_dynamics.coordinates import RELABEL
from crane_dynamics.model import FOOT_FRAMES, load_floating_model
from crane_rl.cli import main

REQUIRED_METRICS = (
    "success",
    "fell",
    "steps",
    "distance_m",
    "mean_speed_mps",
    "impacts",
    "max_joint_limit_violation_rad",
    "sim_time_s",
    "wall_time_s",
)
# The simulator issue's baseline walker (TimedGait); the paper's foothold chain is tested in test_walker.py.
WALK_ARGS = [
    "walk",
    "--terrain",
    "flat",
    "--steps",
    "20",
    "--controller",
    "pd",
    "--seed",
    "0",
    "--gait",
    "timed",
]


@pytest.fixture(scope="module")
def walk_dir(tmp_path_factory) -> tuple[int, Path]:
    out = tmp_path_factory.mktemp("walk") / "flat"
    return main([*WALK_ARGS, "--out", str(out)]), out


@pytest.fixture(scope="module")
def metrics(walk_dir) -> dict:
    return json.loads((walk_dir[1] / "metrics.json").read_text())


@pytest.fixture(scope="module")
def traj(walk_dir) -> dict[str, np.ndarray]:
    with np.load(walk_dir[1] / "trajectory.npz") as data:
        return {k: data[k] for k in data.files}


@pytest.fixture(scope="module")
def model() -> pin.Model:
    return load_floating_model()


def _feet(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """(N, 2, 2): (x, z) of the left and right foot for every sample, by Pinocchio FK."""
    data = model.createData()
    ids = [model.getFrameId(f) for f in FOOT_FRAMES]
    out = np.empty((len(q), 2, 2))
    for i, qi in enumerate(q):
        pin.framesForwardKinematics(model, data, qi)
        out[i] = [data.oMf[j].translation[[0, 2]] for j in ids]
    return out


def test_walk_exits_0_and_writes_files(walk_dir) -> None:
    rc, out = walk_dir
    assert rc == 0
    assert (out / "metrics.json").is_file() and (out / "trajectory.npz").is_file()


def test_metrics_have_required_fields(metrics, traj) -> None:
    missing = [k for k in REQUIRED_METRICS if k not in metrics]
    assert not missing, f"metrics.json lacks {missing}"
    assert metrics["success"] is True and metrics["fell"] is False
    assert metrics["steps"] == 20 and metrics["impacts"] == 20
    assert metrics["sim_time_s"] == pytest.approx(traj["t"][-1] - traj["t"][0], abs=1e-12)
    assert metrics["wall_time_s"] > 0.0
    assert metrics["distance_m"] == pytest.approx(traj["q"][-1, 0] - traj["q"][0, 0], abs=1e-12)
    assert metrics["distance_m"] > 20 * 0.2  # 20 real steps, not shuffling
    assert metrics["mean_speed_mps"] == pytest.approx(
        metrics["distance_m"] / metrics["sim_time_s"], rel=1e-12
    )
    assert metrics["max_joint_limit_violation_rad"] >= 0.0


def test_joint_limit_violation_recomputed_from_urdf(metrics, traj, model) -> None:
    joints = traj["q"][:, 3:]
    lo, hi = model.lowerPositionLimit[3:], model.upperPositionLimit[3:]
    worst = max(0.0, float(np.max(lo - joints)), float(np.max(joints - hi)))
    assert metrics["max_joint_limit_violation_rad"] == pytest.approx(worst, abs=1e-12)


def test_trajectory_shapes_and_bookkeeping(traj) -> None:
    t, q, v, tau, stance, idx = (traj[k] for k in ("t", "q", "v", "tau", "stance", "impact_index"))
    n = t.shape[0]
    assert t.shape == (n,) and q.shape == (n, 7) and v.shape == (n, 7) and tau.shape == (n, 4)
    assert stance.shape == (n,) and idx.shape == (20,)
    assert set(np.unique(stance)) == {0, 1} and stance[0] == 0
    assert np.all(np.diff(t) >= 0.0)
    # The pre- and post-impact samples share the time; the stance label flips exactly there.
    assert np.all(t[idx] == t[idx - 1])
    flips = np.flatnonzero(np.diff(stance.astype(int)) != 0) + 1
    np.testing.assert_array_equal(flips, idx)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(v)) and np.all(np.isfinite(tau))


def test_q_v_are_urdf_floating_coordinates(traj, model) -> None:
    """Pinocchio FK of the file's q on the URDF model: the stance foot stays fixed between impacts
    (1e-12 m: the file's q is built from that foot, so only rounding separates them) and on the ground
    (z = 0, 1e-9 m), and its frame velocity J v is zero (1e-11 m/s, rounding on |v| ~ 1-10)."""
    q, v, stance, idx = traj["q"], traj["v"], traj["stance"], traj["impact_index"]
    feet = _feet(model, q)
    stance_feet = feet[np.arange(len(q)), stance.astype(int)]
    bounds = np.concatenate([[0], idx, [len(q)]])
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        drift = np.abs(stance_feet[lo:hi] - stance_feet[lo]).max()
        assert drift < 1e-12, f"stance foot moved by {drift:.3e} m in samples {lo}..{hi - 1}"
    assert np.abs(stance_feet[:, 1]).max() < 1e-9
    data = model.createData()
    for k in range(0, len(q), 97):  # a spread of samples, both stances
        pin.computeJointJacobians(model, data, q[k])
        fid = model.getFrameId(FOOT_FRAMES[int(stance[k])])
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(J[:3] @ v[k], 0.0, rtol=0, atol=1e-11)


def test_energy_recomputed_from_the_file_balances(traj, model) -> None:
    """E(T) - E(0) = work of the held torques - impact losses, with E from the file's (q, v) on the URDF.

    ``tau[k]`` acts over ``(t[k-1], t[k]]``, so its work is exactly ``tau[k] . (q[k] - q[k-1])`` (joints).
    At each impact E drops by 1/2 dv^T M dv >= 0 (1e-12 J). Measured residual of the balance over 11 s and
    20 impacts: 2.9e-5 J (of ~8.5 J of work), RK4 error at 1 ms concentrated in the control period right
    after each impact (it shrinks 16x per halving of the step, see test_simulator); bound 1e-4 J. This
    also checks that v is the time derivative of q: the work uses q, the kinetic energy uses v."""
    q, v, tau, idx = traj["q"], traj["v"], traj["tau"], traj["impact_index"]
    data = model.createData()
    energy = np.array([pin.computeMechanicalEnergy(model, data, qi, vi) for qi, vi in zip(q, v, strict=True)])
    losses = []
    for k in idx:
        M = pin.crba(model, data, q[k])
        M = np.triu(M) + np.triu(M, 1).T
        dv = v[k] - v[k - 1]
        loss = 0.5 * dv @ M @ dv
        assert energy[k - 1] - energy[k] == pytest.approx(loss, abs=1e-12)
        assert loss > 0.0
        losses.append(loss)
    work = float(np.sum(tau[1:] * np.diff(q[:, 3:], axis=0)))
    residual = energy[-1] - energy[0] - (work - sum(losses))
    assert abs(work) > 1.0
    assert abs(residual) < 1e-4, f"energy balance residual {residual:.3e} J"


def test_gait_is_periodic(metrics, traj) -> None:
    """Step-to-step convergence of the last step < 1e-3 (measured 4.3e-5), recomputed from the file:
    the post-impact pinned state, from floating (q, v) by the relabelling matrix, changes by less than
    1e-3 between the last two steps, and matches metrics.json (1e-10)."""
    q, v, stance, idx = traj["q"], traj["v"], traj["stance"], traj["impact_index"]
    post = np.array(
        [
            np.concatenate([RELABEL[int(stance[k])] @ q[k, 2:], RELABEL[int(stance[k])] @ v[k, 2:]])
            for k in idx
        ]
    )
    conv = np.linalg.norm(np.diff(post, axis=0), axis=1)
    np.testing.assert_allclose(conv, metrics["convergence"]["per_step"], rtol=0, atol=1e-10)
    assert metrics["convergence"]["last"] < 1e-3
    assert conv[-1] < 1e-3
    # And it really converges: the last 5 steps shrink monotonically.
    assert np.all(np.diff(conv[-5:]) < 0.0)


@pytest.mark.parametrize(
    "args",
    [
        ["walk", "--terrain", "moon", "--steps", "1"],
        ["walk", "--steps", "-1"],
        ["walk", "--steps", "1", "--out", "/nonexistent-crane-parent/sub/out"],
    ],
    ids=["unknown-terrain", "negative-steps", "missing-out-parent"],
)
def test_bad_arguments_exit_2_with_one_line(args: list[str], capsys) -> None:
    """Exit code 2 and exactly one line on stderr naming the problem, no traceback (cli.py's contract:
    "User mistakes ... print one line on stderr and exit with code 2")."""
    try:
        rc = main(args)
    except SystemExit as exc:  # argparse exits instead of returning
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines and lines[-1].startswith("crane walk: error:"), err
    assert len(lines) == 1, f"expected a one-line error on stderr, got {len(lines)} lines:\n{err}"


def test_same_seed_gives_identical_trajectory(tmp_path: Path) -> None:
    """Two runs with the same arguments write bit-identical trajectory arrays (short 3-step runs)."""
    arrays = []
    for name in ("a", "b"):
        out = tmp_path / name
        rc = main(
            [
                "walk",
                "--terrain",
                "flat",
                "--steps",
                "3",
                "--controller",
                "pd",
                "--seed",
                "0",
                "--out",
                str(out),
            ]
        )
        assert rc == 0
        with np.load(out / "trajectory.npz") as data:
            arrays.append({k: data[k] for k in data.files})
    assert arrays[0].keys() == arrays[1].keys()
    for key in arrays[0]:
        np.testing.assert_array_equal(arrays[0][key], arrays[1][key], err_msg=key)


def test_foothold_step_errors_leave_out_the_start_up_and_do_not_cancel() -> None:
    """The foothold-step tracking figures recomputed here from the walker's log: SAME over the ticks with
    a swing phase, and the sum of the mean |e|, which bounds it."""
    from crane_rl.walking.walk_metrics import foothold_step_errors
    from crane_rl.walking.walks import WalkSpec, simulate_walk

    run = simulate_walk(WalkSpec(terrain="stones", step_length_m=0.3, steps=6, controller="hf", seed=1))
    log = run.controller.reference_log()
    phase = log["phase"]
    e = np.degrees(log["q_ref"] - log["q"])
    foot = ~np.isnan(phase)
    assert 0 < foot.sum() < foot.size  # start-up ticks exist and are left out
    expected_same = sum(abs(e[foot, j].mean()) for j in range(4))
    expected_mae = sum(np.abs(e[foot, j]).mean() for j in range(4))
    assert run.metrics["same_foothold_deg"] == pytest.approx(expected_same, rel=1e-12)
    assert run.metrics["mae_foothold_deg"] == pytest.approx(expected_mae, rel=1e-12)
    assert run.metrics["same_foothold_deg"] <= run.metrics["mae_foothold_deg"]
    # The whole-run SAME mixes the start-up's signed errors in: it is not the foothold steps' figure.
    assert run.metrics["same_deg"] != pytest.approx(run.metrics["same_foothold_deg"], rel=1e-3)
    assert foothold_step_errors({**log, "phase": np.full_like(phase, np.nan)}) == {
        "same_foothold_deg": None,
        "mae_foothold_deg": None,
    }
