"""Inputs that cannot drive the toolkit wrong: every out-of-range CLI option is a one-line error naming the
option (exit 2) before any work starts; bad models, states, configs and files are refused by the API with
an error that says what would be valid."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from crane_dynamics.exceptions import ModelError, StateError
from crane_dynamics.model import default_crane, default_urdf_path, load_crane
from crane_dynamics.simulator import HybridSimulator, SimConfig
from crane_dynamics.terrain import flat
from crane_rl.cli import main
from crane_rl.learning.checkpoint import CheckpointError
from crane_rl.learning.deviation_env import DeviationEnvConfig
from crane_rl.walking.residual import DEFAULT_RESIDUAL_POLICY, load_residual_policy
from crane_rl.walking.walks import WalkSpec

# (argv, the option the message must name). Each must fail in argument checking, well under a second of
# work (the slowest valid command here would run for minutes or forever).
BAD_CLI = [
    (["walk", "--steps", "99999999999999999999"], "--steps"),
    (["walk", "--steps", "0"], "--steps"),
    (["walk", "--dt", "1e-9"], "--dt"),
    (["walk", "--dt", "1.0"], "--dt"),
    (["walk", "--init-noise", "1e6"], "--init-noise"),
    (["walk", "--init-noise", "nan"], "--init-noise"),
    (["walk", "--terrain", "stairs", "--height", "5", "--steps", "2"], "--height"),
    (["walk", "--terrain", "stones", "--step-length", "100", "--steps", "2"], "--step-length"),
    (["walk", "--terrain", "random-stones", "--seed", "-1"], "--seed"),
    (["walk", "--terrain", "moon"], "--terrain"),
    (["train", "--e-max", "nan", "0.4", "--out", "OUT"], "--e-max"),
    (["train", "--e-max", "inf", "0.4", "--out", "OUT"], "--e-max"),
    (["train", "--e-max", "100", "100", "--out", "OUT"], "--e-max"),
    (["train", "--steps", "0", "--out", "OUT"], "--steps"),
    (["train", "--seed", "-1", "--out", "OUT"], "--seed"),
    (["train-residual", "--decisions", "0", "--out", "OUT"], "--decisions"),
    (["train-residual", "--episode-steps", "2", "--out", "OUT"], "--episode-steps"),
    (["reproduce", "--out", "OUT", "--address", "auto"], "--address"),
    (["reproduce", "--out", "OUT", "--workers", "0"], "--workers"),
    (["sim-bench", "--json", "/no/such/folder/x.json"], "--json"),
    (["sim-bench", "--sim-time", "0"], "--sim-time"),
    (["ik-bench", "--targets", "0"], "--targets"),
    (["ik-bench", "--json", "/no/such/folder/x.json"], "--json"),
    (["walk-table", "--controllers", "pd,lqr"], "--controllers"),
    (["walk-table", "--seeds", "-1"], "--seeds"),
    (["walk-table", "--steps", "0"], "--steps"),
    (["walk-table", "--init-noise", "0.5"], "--init-noise"),
    (["train-grid", "--seeds", "0"], "--seeds"),
    (["train-grid", "--workers", "99"], "--workers"),
    (["walk", "--set", "stance_kpp=3"], "--set stance_kpp"),
    (["walk", "--set", "control.stance_kp=3"], "--set control.stance_kp=3"),
    (["walk", "--set", "contact.filter=maybe"], "--set contact.filter"),
    (["walk", "--set", "smooth_swing=false"], "smooth_swing: renamed swing.smooth"),
    (["walk", "--set", "swing.clearnce_m=0.1"], "did you mean swing.clearance_m"),
    (["walk", "--set", "swing=1"], "swing.clearance_m"),
    (["walk", "--set", "no-equals-sign"], "--set"),
    (["walk", "--set", "sim.frictoin_mu=0.5"], "--set sim.frictoin_mu"),
    (["walk", "--set", "sim.friction_mu=-1"], "friction_mu"),
    (["walk", "--set", "sim.backend=reference"], "spec's own backend"),
    (["train", "--set", "gamma=2", "--out", "OUT"], "gamma"),
    (
        ["train", "--set", "env.quadrant=3", "--out", "OUT"],
        "env.quadrant: TrainConfig keeps 1, not the 3 asked",
    ),
]


def _exit_code(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as stop:  # argparse errors
        return int(stop.code)


@pytest.mark.parametrize("argv, option", BAD_CLI, ids=[" ".join(a) for a, _ in BAD_CLI])
def test_bad_cli_value_is_a_one_line_error_naming_the_option(argv, option, tmp_path, capsys) -> None:
    argv = [str(tmp_path / "out") if a == "OUT" else a for a in argv]
    start = time.perf_counter()
    assert _exit_code(argv) == 2
    elapsed = time.perf_counter() - start
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert option in err, err
    assert "Traceback" not in err
    assert elapsed < 30.0, f"{argv} worked for {elapsed:.0f} s before refusing"  # a hang guard, not a timing
    assert not (tmp_path / "out").exists(), "nothing is written for a refused command"


def test_a_walk_that_never_reaches_its_terrain_is_not_a_success(capsys) -> None:
    assert main(["walk", "--terrain", "stairs", "--steps", "2"]) == 1
    out = capsys.readouterr().out
    assert "ended before the terrain" in out and "--steps" in out


@pytest.mark.parametrize(
    "field, value",
    [
        ("steps", 10**6),
        ("steps", 2.5),
        ("seed", -1),
        ("control_dt_s", 1.0),
        ("control_dt_s", math.nan),
        ("init_noise_rad", 1e6),
        ("height_m", 5.0),
        ("height_m", 0.0),
        ("step_length_m", 100.0),
        ("step_length_m", math.inf),
    ],
)
def test_walk_spec_refuses_out_of_range_values(field, value) -> None:
    with pytest.raises(ValueError, match=field):
        WalkSpec(**{field: value}).validate()


def test_walk_spec_limits_hold_the_values_the_project_uses() -> None:
    for spec in (
        WalkSpec(),
        WalkSpec(terrain="stairs", height_m=0.03, steps=20, seed=4, init_noise_rad=0.01),
        WalkSpec(terrain="stones", step_length_m=0.2, control_dt_s=5e-4),
        WalkSpec(terrain="random-stones", height_m=0.02, seed=6),
    ):
        spec.validate()


def _broken_urdf(tmp_path: Path, old: str, new: str) -> Path:
    text = default_urdf_path().read_text()
    assert old in text, old
    path = tmp_path / "crane.urdf"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(
    "old, new, message",
    [
        ('<mass value="5.580"/>', '<mass value="nan"/>', "not a finite number"),
        ('<mass value="5.580"/>', '<mass value="heavy"/>', "not a finite number"),
        ('<mass value="5.580"/>', '<mass value="0"/>', "torso mass must be a finite number > 0"),
        ('<mass value="5.580"/>', '<mass value="-2"/>', "torso mass must be a finite number > 0"),
        ('iyy="', 'iyy="nan" x="', "not a finite number"),
        (
            'lower="-1.7453292519943295" upper="0.5235987755982988"',
            'lower="0.5" upper="-0.5"',
            "lower < upper",
        ),
    ],
)
def test_load_crane_refuses_unphysical_parameters(tmp_path, old, new, message) -> None:
    with pytest.raises(ModelError, match=message):
        load_crane(_broken_urdf(tmp_path, old, new))


def _standing_state():
    from crane_dynamics.gait import standing_start

    return standing_start(HybridSimulator(default_crane(), flat(), SimConfig()))


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(stance=7), "stance must be 0"),
        (dict(stance_foot_xz=np.array([math.nan, 0.0])), "stance_foot_xz"),
        (dict(qp=np.full(5, math.nan)), "NaN"),
    ],
)
def test_simulator_refuses_a_bad_initial_state(change, message) -> None:
    from dataclasses import replace

    from crane_dynamics.gait import TimedGait

    sim = HybridSimulator(default_crane(), flat(), SimConfig())
    state = replace(_standing_state(), **change)
    with pytest.raises(StateError, match=message):
        sim.run(TimedGait(), state, n_steps=1)


@pytest.mark.parametrize(
    "field, value", [("max_time_s", math.nan), ("friction_mu", -1.0), ("control_dt_s", 0.0)]
)
def test_sim_config_refuses_bad_values(field, value) -> None:
    with pytest.raises(ValueError, match=field):
        SimConfig(**{field: value})


@pytest.mark.parametrize("e_max", [(math.nan, 0.4), (math.inf, 0.4), (100.0, 100.0), (0.0, 0.4)])
def test_deviation_task_refuses_bad_e_max(e_max) -> None:
    with pytest.raises(ValueError, match="e_max_rad"):
        DeviationEnvConfig(e_max_rad=e_max)


def _poisoned_policy(tmp_path: Path, value: float) -> Path:
    payload = torch.load(DEFAULT_RESIDUAL_POLICY, map_location="cpu", weights_only=True)
    key = next(k for k, v in payload["actor_state_dict"].items() if v.is_floating_point() and v.ndim == 2)
    payload["actor_state_dict"][key][0, 0] = value
    path = tmp_path / "policy.pt"
    torch.save(payload, path)
    return path


@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_a_policy_with_non_finite_weights_is_refused_on_load(tmp_path, value) -> None:
    with pytest.raises(CheckpointError, match="NaN or infinite"):
        load_residual_policy(_poisoned_policy(tmp_path, value))


def test_reproduce_refuses_a_non_finite_policy_before_any_run(tmp_path, capsys) -> None:
    policy = _poisoned_policy(tmp_path, math.nan)
    start = time.perf_counter()
    assert main(["reproduce", "--out", str(tmp_path / "r"), "--policy", str(policy)]) == 2
    assert time.perf_counter() - start < 30.0  # a hang guard: the grid takes an hour
    err = capsys.readouterr().err
    assert "NaN or infinite" in err and not (tmp_path / "r").exists()


def test_a_refused_pickle_does_not_suggest_an_unsafe_load(tmp_path) -> None:
    path = tmp_path / "policy.pt"
    torch.save({"format": "crane-rl-policy", "version": 1, "obj": Path("x")}, path)
    with pytest.raises(CheckpointError) as err:
        load_residual_policy(path)
    assert "weights_only=False" not in str(err.value) and "weights_only" not in str(err.value)


def test_a_checkpoint_without_its_config_is_an_error_naming_the_key(tmp_path, capsys) -> None:
    from crane_rl.learning.checkpoint import CHECKPOINT_FORMAT, CHECKPOINT_VERSION, save_atomic

    out = tmp_path / "run"
    out.mkdir()
    save_atomic(
        {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "env_step": 3}, out / "checkpoint.pt"
    )
    assert main(["train", "--steps", "50", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "missing config" in err, err


def test_train_grid_runs_and_prints_the_ratio_table(capsys) -> None:
    assert main(["train-grid", "--steps", "64", "--seeds", "1", "--states", "1", "--workers", "0"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    # The header and one row for state 1, with the paper's ratio 1.5 beside ours and both methods' runs.
    assert lines[0].split()[:3] == ["state", "ratio", "D/C"] and len(lines) == 2
    row = lines[1].split()
    assert row[0] == "1" and row[3] == "1.5"


def test_set_overrides_the_named_settings_and_keeps_the_rest() -> None:
    from crane_rl.commands.arguments import apply_overrides
    from crane_rl.walking.walker_config import WalkerConfig

    base = WalkerConfig()
    changed = apply_overrides(
        base,
        [
            ("control.stance_kp", "320,150"),
            ("contact.min_normal_force_n", "8"),
            ("swing.smooth", "false"),
            ("speed.desired_mps", "none"),
        ],
    )
    assert changed.control.stance_kp == (320.0, 150.0) and changed.contact.min_normal_force_n == 8.0
    assert changed.swing.smooth is False and changed.speed.desired_mps is None
    assert changed.control.swing_kd == base.control.swing_kd and changed.lean == base.lean
    assert apply_overrides(base, None) is base


def test_sim_overrides_reach_the_simulator() -> None:
    """``--set sim.KEY=VALUE`` sets the walk's SimConfig field; the other keys set the walker's."""
    from crane_rl.commands.arguments import walk_overrides
    from crane_rl.walking.walker_config import WalkerConfig
    from crane_rl.walking.walks import WalkSpec, simulate_walk

    walker, sim = walk_overrides(WalkerConfig(), [("sim.friction_mu", "0.3"), ("swing.clearance_m", "0.07")])
    assert sim == {"friction_mu": 0.3} and walker.swing.clearance_m == 0.07
    assert walk_overrides(WalkerConfig(), None) == (None, {})
    spec = WalkSpec(terrain="flat", steps=4, controller="pd", sim=sim)
    run = simulate_walk(spec)
    assert run.result.friction_mu == 0.3 and run.metrics["spec"]["sim"] == {"friction_mu": 0.3}
    # μ = 0.3 is below the ratio the walker's stance foot needs (it holds 0.7): the foot slides, and the
    # paper's pinned model ends the walk there.
    assert sum(run.metrics["slip_distance_m"]) > 0 and run.metrics["termination"] != "slip"
    pinned = simulate_walk(
        WalkSpec(terrain="flat", steps=4, controller="pd", sim=sim, contact_model="pinned")
    )
    assert pinned.metrics["termination"] == "slip"


def test_a_command_warning_is_one_line_and_a_spec_setting_names_its_option(tmp_path) -> None:
    """An unusable compile cache: one ``crane walk: warning:`` line (not Python's two lines with the source
    line), the walk still runs; a spec's own setting passed through ``--set sim.`` names its option."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "CRANE_CACHE_DIR": str(tmp_path / "file")}
    (tmp_path / "file").write_text("not a folder")
    done = subprocess.run(
        [sys.executable, "-m", "crane_rl", "walk", "--steps", "1"], capture_output=True, text=True, env=env
    )
    assert done.returncode == 0, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("crane walk: warning: the fast backend"), done.stderr
    done = subprocess.run(
        [sys.executable, "-m", "crane_rl", "walk", "--set", "sim.contact_model=pinned"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2 and "--contact-model" in done.stderr and len(done.stderr.splitlines()) == 1
