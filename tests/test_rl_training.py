"""Tiny-budget training: improvement, determinism, checkpoint round trip, resume, bad files, CLI."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from crane_dynamics.exceptions import CraneError
from crane_rl.learning.checkpoint import (
    CHECKPOINT_FORMAT,
    POLICY_FORMAT,
    CheckpointError,
    load_checked,
    save_atomic,
)
from crane_rl.learning.corrector import load_corrector
from crane_rl.learning.training import CURVE_COLUMNS, TrainConfig, steps_to_converge, train

torch.set_num_threads(1)

#: Small nets and budgets: one run takes a few seconds on a loaded 2-core machine.
TINY = dict(
    hidden=(32, 32),
    warmup_steps=96,
    learning_starts=96,
    batch_size=32,
    updates_per_step=1.0,
    actor_lr=3e-3,
    critic_lr=3e-3,
    checkpoint_every_steps=100,
)


def tiny(method: str = "cddpg", steps: int = 1200, seed: int = 0, **kw) -> TrainConfig:
    return TrainConfig(method=method, state=1, seed=seed, total_steps=steps, **{**TINY, **kw})


@pytest.fixture(scope="module")
def cddpg_run(tmp_path_factory) -> tuple[Path, dict, np.ndarray]:
    out = tmp_path_factory.mktemp("rl") / "cddpg"
    res = train(tiny(), out, progress=False)
    return out, res.summary, res.curve


def test_training_improves_reward_and_writes_files(cddpg_run) -> None:
    out, summary, curve = cddpg_run
    for name in ("policy.pt", "checkpoint.pt", "curve.csv", "summary.json"):
        assert (out / name).is_file()
    on_disk = json.loads((out / "summary.json").read_text())
    for key in (
        "steps_to_converge",
        "max_reward",
        "violations_during_training",
        "wall_time_s",
        "convergence_definition",
    ):
        assert key in on_disk
    assert on_disk["violations_during_training"] == 0  # CDDPG
    header = (out / "curve.csv").read_text().splitlines()[0].split(",")
    assert tuple(header) == CURVE_COLUMNS
    norm = curve[:, 4]
    assert norm[-5:].mean() > norm[:5].mean() + 0.2  # learned something
    assert summary["env_steps"] >= 1200


@pytest.mark.slow
def test_same_seed_same_numbers(cddpg_run) -> None:
    _, _, curve = cddpg_run
    a = train(tiny(steps=300), None, progress=False)
    b = train(tiny(steps=300), None, progress=False)
    assert a.summary["gradient_updates"] > 100
    assert np.array_equal(a.curve, b.curve) and a.summary["max_reward"] == b.summary["max_reward"]
    assert np.array_equal(a.curve, curve[: len(a.curve)])  # a prefix of the longer run
    other = train(tiny(seed=1, steps=300), None, progress=False)
    assert not np.array_equal(other.curve[:5], curve[:5])


def test_policy_file_is_the_trained_actor(cddpg_run) -> None:
    out, _, _ = cddpg_run
    corrector = load_corrector(out / "policy.pt")
    s = np.array([0.25, 0.35])
    for _ in range(20):
        inc = corrector(s)
        assert np.all(np.abs(inc) <= 0.05 + 1e-12)
        s = s + inc
        assert np.all(np.abs(s) <= np.array([0.3, 0.4]) + 1e-12)
    assert np.abs(s).max() < 0.1  # moved towards the target
    # per-call bounds override (the walking loop's box)
    inc = corrector(np.array([0.0, 0.0]), low=np.array([-0.01, 0.0]), high=np.array([0.01, 0.0]))
    assert np.all(np.abs(inc) <= [0.01, 0.0])


@pytest.mark.slow
def test_resume_from_checkpoint(tmp_path) -> None:
    out = tmp_path / "run"
    first = train(tiny(steps=200), out, progress=False)
    ck = load_checked(out / "checkpoint.pt", CHECKPOINT_FORMAT)
    assert ck["env_step"] == first.summary["env_steps"] and len(ck["curve"]) == len(first.curve)
    backup = tmp_path / "backup.pt"
    shutil.copy(out / "checkpoint.pt", backup)
    # same command, bigger budget: continues from the checkpoint, keeps the curve so far
    cont = train(tiny(steps=400), out, progress=False)
    assert cont.resumed_from_step == first.summary["env_steps"]
    assert cont.summary["env_steps"] >= 400
    assert np.array_equal(cont.curve[: len(first.curve)], first.curve)
    assert cont.summary["gradient_updates"] > first.summary["gradient_updates"]
    # resuming from the same checkpoint twice gives the same numbers
    shutil.copy(backup, out / "checkpoint.pt")
    again = train(tiny(steps=400), out, progress=False)
    assert np.array_equal(again.curve, cont.curve)
    # rerunning a finished run does not retrain
    done = train(tiny(steps=400), out, progress=False)
    assert done.summary["gradient_updates"] == again.summary["gradient_updates"]
    # another configuration in the same folder is refused
    with pytest.raises(CheckpointError, match="different configuration"):
        train(tiny(steps=400, seed=5), out, progress=False)


@pytest.mark.slow
def test_interrupt_leaves_a_resumable_checkpoint(tmp_path, monkeypatch) -> None:
    import crane_rl.learning.training as tr

    out = tmp_path / "run"
    calls = {"n": 0}
    real = tr.oracle_return

    def interrupting(*a, **k):
        calls["n"] += 1
        if calls["n"] == 8:  # after the first periodic checkpoints (every 100 steps)
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(tr, "oracle_return", interrupting)
    with pytest.raises(KeyboardInterrupt):
        train(tiny(steps=400), out, progress=False)
    monkeypatch.setattr(tr, "oracle_return", real)
    ck = load_checked(out / "checkpoint.pt", CHECKPOINT_FORMAT)
    assert 0 < ck["env_step"] < 400
    res = train(tiny(steps=400), out, progress=False)
    assert res.resumed_from_step == ck["env_step"] and res.summary["env_steps"] >= 400
    assert not list(out.glob(".*tmp*"))  # no temp files left behind
    # Exact resume: bit for bit the run that was never interrupted (policy weights, curve, update count).
    whole = train(tiny(steps=400), tmp_path / "whole", progress=False)
    assert np.array_equal(res.curve, whole.curve)
    assert res.summary["gradient_updates"] == whole.summary["gradient_updates"]
    resumed = load_checked(out / "policy.pt", POLICY_FORMAT)["actor_state_dict"]
    uninterrupted = load_checked(tmp_path / "whole" / "policy.pt", POLICY_FORMAT)["actor_state_dict"]
    assert resumed.keys() == uninterrupted.keys()
    for key in resumed:
        assert torch.equal(resumed[key], uninterrupted[key]), key


@pytest.mark.parametrize("content", [b"", b"garbage, not a zip", b"PK\x03\x04broken"])
def test_corrupt_file_gives_clear_error(tmp_path, content: bytes) -> None:
    bad = tmp_path / "policy.pt"
    bad.write_bytes(content)
    with pytest.raises(CheckpointError, match="policy.pt") as err:
        load_corrector(bad)
    assert isinstance(err.value, CraneError)


def test_truncated_and_foreign_files(tmp_path, cddpg_run) -> None:
    out, _, _ = cddpg_run
    data = (out / "checkpoint.pt").read_bytes()
    trunc = tmp_path / "checkpoint.pt"
    trunc.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="checkpoint.pt"):
        load_checked(trunc, CHECKPOINT_FORMAT)
    foreign = tmp_path / "foreign.pt"
    torch.save({"state_dict": {"w": torch.zeros(2)}}, foreign)
    with pytest.raises(CheckpointError, match="no 'format' key"):
        load_corrector(foreign)
    with pytest.raises(CheckpointError, match="expected 'crane-rl-policy'"):
        load_corrector(out / "checkpoint.pt")
    pickled = tmp_path / "pickled.pt"
    torch.save({"format": "crane-rl-policy", "version": 1, "obj": Path("/")}, pickled)
    with pytest.raises(CheckpointError, match="weights-only"):
        load_corrector(pickled)
    newer = tmp_path / "newer.pt"
    save_atomic({"format": "crane-rl-policy", "version": 99}, newer)
    with pytest.raises(CheckpointError, match="version"):
        load_corrector(newer)
    with pytest.raises(CheckpointError, match="no such file"):
        load_corrector(tmp_path / "missing.pt")
    # a corrupt checkpoint in an output folder stops training with the same clear error
    run = tmp_path / "run"
    run.mkdir()
    (run / "checkpoint.pt").write_bytes(b"junk")
    with pytest.raises(CheckpointError, match="checkpoint.pt"):
        train(tiny(steps=100), run, progress=False)


def test_ddpg_baseline_counts_violations_and_terminates() -> None:
    res = train(tiny("ddpg", steps=300), None, progress=False)
    c = res.curve
    assert res.summary["violations_during_training"] > 0
    violating = c[:, 2] > 0
    assert np.all(c[violating, 3] <= 30) and np.mean(c[violating, 3]) < 30  # terminated at the violation
    assert np.all(c[violating, 1] < 0)  # penalty = max_steps: below any non-violating episode (>= 0)
    assert np.all(c[~violating, 1] >= 0)


def test_steps_to_converge_definition() -> None:
    steps = np.arange(1, 21) * 10
    x = np.r_[np.zeros(10), np.ones(10)]
    assert steps_to_converge(steps, x, window=5, threshold=0.9) == 150  # first full window of ones
    y = x.copy()
    y[-1] = -1.0  # a late violation un-converges
    assert steps_to_converge(steps, y, window=5, threshold=0.9) is None
    assert steps_to_converge(steps[:3], x[:3], window=5, threshold=0.9) is None


def test_config_validation() -> None:
    with pytest.raises(ValueError):
        TrainConfig(total_steps=0)
    with pytest.raises(ValueError):
        TrainConfig(method="ppo")
    with pytest.raises(ValueError):
        TrainConfig(state=7)
    with pytest.raises(ValueError, match=re.escape("actor_lr must be a number in [0, 1], got nan")):
        TrainConfig(actor_lr=float("nan"))
    assert TrainConfig.from_dict(TrainConfig(method="ddpg").to_dict()) == TrainConfig(method="ddpg")
    assert TrainConfig(method="ddpg").env.terminate_on_violation
    assert not TrainConfig(method="cddpg", state=3).env.terminate_on_violation
