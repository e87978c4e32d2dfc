"""Closed-loop residual training: determinism, files, resume, bad checkpoints, the command line.

Tiny budgets (a few short walks); what the full run measures is in the reproduction (docs/learning.md,
"What the results say").
"""

from __future__ import annotations

import csv
import json
from dataclasses import replace

import numpy as np
import pytest

from crane_rl.cli import main
from crane_rl.closed_loop.residual_training import CURVE_COLUMNS, ResidualTrainConfig, train_residual
from crane_rl.learning.checkpoint import CheckpointError
from crane_rl.walking.residual import load_residual_policy

# Walks end only by a fall or their steps (a 3-step walk is about 67 decisions): 4 walkers and 320
# decisions finish a few of them.
TINY = ResidualTrainConfig(
    total_decisions=320,
    num_walkers=4,
    frames_per_batch=40,
    episode_steps=3,
    cells=(("stones", "step_length_m", 0.3), ("flat", None, None)),
    learning_starts=48,
    batch_size=16,
    hidden=(16, 16),
)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("residual") / "run"
    return train_residual(TINY, out, progress=False)


def test_writes_policy_curve_summary(tiny_run) -> None:
    out = tiny_run.out
    for name in ("policy.pt", "checkpoint.pt", "curve.csv", "summary.json"):
        assert (out / name).is_file(), name
    rows = list(csv.DictReader((out / "curve.csv").read_text().splitlines()))
    assert tuple(rows[0]) == CURVE_COLUMNS
    assert len(rows) == tiny_run.summary["episodes"] >= 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["decisions"] >= TINY.total_decisions
    assert summary["gradient_updates"] > 0  # learning started within the budget
    policy = load_residual_policy(out / "policy.pt")
    assert policy.metadata["decisions"] == summary["decisions"]


@pytest.mark.slow
def test_same_seed_same_numbers(tiny_run, tmp_path) -> None:
    again = train_residual(TINY, tmp_path / "again", progress=False)
    assert again.curve == tiny_run.curve
    obs = np.linspace(-1.0, 1.0, 7)
    a = load_residual_policy(tiny_run.out / "policy.pt")(obs)
    b = load_residual_policy(again.out / "policy.pt")(obs)
    np.testing.assert_array_equal(a, b)
    other = train_residual(replace(TINY, seed=1), tmp_path / "other", progress=False)
    assert other.curve != tiny_run.curve


@pytest.mark.slow
def test_resume_continues_and_refuses_another_config(tiny_run, tmp_path) -> None:
    import shutil

    out = tmp_path / "resume"
    shutil.copytree(tiny_run.out, out)
    longer = train_residual(replace(TINY, total_decisions=1200), out, progress=False)
    assert longer.curve[: len(tiny_run.curve)] == tiny_run.curve
    assert longer.summary["decisions"] >= 1200 > tiny_run.summary["decisions"]
    # Some walk in progress at the checkpoint ended after it: its return and decisions (TorchRL's
    # RewardSum / StepCounter) continued from the checkpoint's running values.
    per_walker = tiny_run.summary["decisions"] // TINY.num_walkers  # env steps before the checkpoint
    assert any(
        r["decisions"] > tiny_run.summary["decisions"]
        and r["decisions"] // TINY.num_walkers - r["walk_decisions"] < per_walker
        for r in longer.curve
    )
    # Exact resume: the run that went to 1200 decisions in one go is the same, bit for bit.
    whole = train_residual(replace(TINY, total_decisions=1200), tmp_path / "whole", progress=False)
    assert whole.curve == longer.curve
    assert whole.summary["gradient_updates"] == longer.summary["gradient_updates"]
    obs = np.linspace(-1.0, 1.0, 7)
    np.testing.assert_array_equal(
        load_residual_policy(out / "policy.pt")(obs), load_residual_policy(whole.out / "policy.pt")(obs)
    )
    with pytest.raises(CheckpointError, match="different configuration.*gamma"):
        train_residual(replace(TINY, gamma=0.9), out, progress=False)


def test_corrupt_checkpoint_is_a_clear_error(tmp_path) -> None:
    out = tmp_path / "bad"
    out.mkdir()
    (out / "checkpoint.pt").write_bytes(b"garbage")
    with pytest.raises(CheckpointError, match="not a readable"):
        train_residual(TINY, out, progress=False)
    assert main(["train-residual", "--out", str(out), "--decisions", "10", "--quiet"]) == 2


def test_config_validation() -> None:
    with pytest.raises(ValueError, match="episode_steps"):
        ResidualTrainConfig(episode_steps=2)
    with pytest.raises(ValueError, match="gamma"):
        ResidualTrainConfig(gamma=1.0)
    assert ResidualTrainConfig.from_dict(TINY.to_dict()) == TINY


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--decisions", "0"], "argument --decisions: expected an integer in [1, 10000000]"),
        (["--episode-steps", "2"], "argument --episode-steps: expected an integer in [3, 1000]"),
        (["--out", "/nonexistent/dir/run"], "parent folder"),
    ],
)
def test_cli_rejects_bad_arguments(argv, message, capsys, tmp_path) -> None:
    if "--out" not in argv:
        argv = [*argv, "--out", str(tmp_path / "x")]
    try:
        code = main(["train-residual", *argv, "--quiet"])
    except SystemExit as stop:  # argparse's range errors
        code = stop.code
    assert code == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_walk_rows_take_their_returns_from_the_collectors_episodes() -> None:
    """Rows and TorchRL's episodes pair up in order (a walk that ended before a decision has none); a
    disagreement is an error, not a silently shifted curve."""
    from crane_rl.closed_loop.residual_training import with_returns

    rows = [{"walk_decisions": 5}, {"walk_decisions": 0}, {"walk_decisions": 3}]
    paired = with_returns(rows, [(4, 1, -2.5, 5), (6, 0, 1.5, 3)])
    assert [r["episode_return"] for r in paired] == [-2.5, 0.0, 1.5]
    with pytest.raises(RuntimeError, match="the collector saw 2 episodes of lengths \\[5, 4\\]"):
        with_returns(rows, [(4, 1, -2.5, 5), (6, 0, 1.5, 4)])
