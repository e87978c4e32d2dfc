"""``crane walk`` on the paper's terrains writes every file, with the foothold metrics (SAME, foothold errors,
misplaced share); bad input exits 2."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from crane_rl.cli import main


def test_walk_stones_hf_writes_all_files(tmp_path, capsys) -> None:
    out = tmp_path / "run"
    rc = main(
        [
            "walk",
            "--terrain",
            "stones",
            "--step-length",
            "0.3",
            "--steps",
            "6",
            "--controller",
            "hf",
            "--seed",
            "3",
            "--out",
            str(out),
        ]
    )
    assert rc == 0, capsys.readouterr()
    for name in ("metrics.json", "trajectory.npz", "footholds.png", "joint_errors.png", "replay.html"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    m = json.loads((out / "metrics.json").read_text())
    assert m["success"] and m["steps"] == 6
    for key in (
        "joint_error",
        "same_deg",
        "same_rad",
        "foothold_errors_m",
        "misplaced_fraction",
        "peak_torque_nm",
        "joint_limit_violations",
        "max_joint_limit_violation_rad",
        "distance_m",
    ):
        assert key in m, key
    for j in ("q1", "q2", "q3", "q4"):
        e = m["joint_error"][j]
        assert set(e) == {"mean_deg", "std_deg", "mean_rad", "std_rad"}
        assert e["mean_deg"] == pytest.approx(math.degrees(e["mean_rad"]))
    assert m["spec"]["controller"] == "hf" and m["terrain"]["name"] == "stones"
    traj = np.load(out / "trajectory.npz")
    for key in (
        "t",
        "q",
        "v",
        "tau",
        "stance",
        "impact_index",
        "q_ref",
        "foothold_target_xz",
        "foothold_achieved_xz",
    ):
        assert key in traj.files, key
    assert traj["q_ref"].shape == (traj["t"].size, 4)
    assert len(m["foothold_errors_m"]) == np.isfinite(traj["foothold_achieved_xz"][:, 0]).sum()
    assert (out / "footholds.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "argv",
    [
        ["walk", "--terrain", "moon"],
        ["walk", "--controller", "lqr"],
        ["walk", "--height", "-0.02"],
        ["walk", "--step-length", "0"],
        ["walk", "--steps", "0"],
        ["walk", "--steps", "two"],
        ["walk", "--gait", "hop"],
        ["walk", "--init-noise", "nan"],
    ],
)
def test_bad_arguments_exit_2(argv, capsys) -> None:
    with pytest.raises(SystemExit) as err:
        main(argv)
    assert err.value.code == 2
    assert capsys.readouterr().err.strip()


def test_missing_output_parent_exits_2(tmp_path, capsys) -> None:
    rc = main(["walk", "--steps", "2", "--out", str(tmp_path / "no" / "such" / "dir")])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "does not exist" in err
