"""The shared DDPG run skeleton: the learner's update credit and state, the run folder's resume checks."""

from __future__ import annotations

import json

import pytest
import torch

from crane_rl.learning.agents import make_agent
from crane_rl.learning.checkpoint import (
    CHECKPOINT_FORMAT,
    CHECKPOINT_VERSION,
    RESUMABLE_VERSION,
    CheckpointError,
)
from crane_rl.learning.ddpg_run import LEARNER_CHECKPOINT_KEYS, DDPGLearner, RunFolder
from crane_rl.learning.deviation_env import DeviationEnv, DeviationEnvConfig


def _learner() -> tuple[DDPGLearner, DeviationEnv]:
    torch.manual_seed(0)
    cfg = DeviationEnvConfig()
    agent = make_agent("cddpg", cfg, hidden=(8, 8))
    hyper = dict(gamma=0.9, tau=0.1, actor_lr=1e-3, critic_lr=1e-3, buffer_size=100, batch_size=8)
    learner = DDPGLearner(agent.actor, agent.critic, **hyper)
    env = DeviationEnv(cfg, batch_size=4, seed=0)
    return learner, env


def test_updates_are_paid_from_a_fractional_credit() -> None:
    learner, env = _learner()
    td = env.reset()
    td["action"] = env.action_spec.rand()
    learner.add(env.step(td).unsqueeze(-1).expand(4, 4).clone())
    assert len(learner.buffer) == 16
    learner.pay(0.6)
    assert learner.updates == 0 and learner.update_credit == pytest.approx(0.6)
    learner.pay(0.6)
    assert learner.updates == 1 and learner.update_credit == pytest.approx(0.2)
    learner.pay(2.0, update_actor=False)
    assert learner.updates == 3
    state = learner.state_dict()
    fresh, _ = _learner()
    fresh.load_state_dict(state, "ck")
    assert fresh.updates == 3 and fresh.update_credit == pytest.approx(0.2) and len(fresh.buffer) == 16
    with pytest.raises(CheckpointError, match="does not fit"):
        fresh.load_state_dict({k: v for k, v in state.items() if k != "replay"}, "ck")


def _checkpoint(config: dict, kind=None) -> dict:
    learner, _ = _learner()
    ck = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "config": config, "wall_time_s": 0.0}
    ck.update(learner.state_dict())
    if kind is not None:
        ck["kind"] = kind
    return ck


def test_run_folder_resumes_only_the_same_run(tmp_path) -> None:
    with pytest.raises(FileNotFoundError, match="parent folder"):
        RunFolder(tmp_path / "missing" / "run")
    assert RunFolder(None).resume({}, LEARNER_CHECKPOINT_KEYS, ()) is None  # nothing on disk
    run = RunFolder(tmp_path / "run")
    assert run.resume({"a": 1}, LEARNER_CHECKPOINT_KEYS, ("budget",)) is None
    run.write(
        checkpoint=_checkpoint({"a": 1, "budget": 10}),
        curve=(("x", "y"), [{"x": 1, "y": 2}]),
        summary={"ok": True},
    )
    assert json.loads((run.out / "summary.json").read_text()) == {"ok": True}
    assert (run.out / "curve.csv").read_text() == "x,y\n1,2\n"
    assert run.resume({"a": 1, "budget": 20}, LEARNER_CHECKPOINT_KEYS, ("budget",))["config"]["a"] == 1
    with pytest.raises(CheckpointError, match=r"different configuration \(a: checkpoint has 1.*only budget"):
        run.resume({"a": 2, "budget": 10}, LEARNER_CHECKPOINT_KEYS, ("budget",))
    with pytest.raises(CheckpointError, match="another trainer"):
        run.resume({"a": 1, "budget": 10}, LEARNER_CHECKPOINT_KEYS, ("budget",), kind="residual")
    with pytest.raises(CheckpointError):
        run.resume({"a": 1, "budget": 10}, (*LEARNER_CHECKPOINT_KEYS, "missing_key"), ("budget",))
    assert sorted(p.name for p in run.out.iterdir()) == ["checkpoint.pt", "curve.csv", "summary.json"]
    # a checkpoint of an older format (its episodes' statistics kept otherwise) is refused, saying why
    run.write(checkpoint={**_checkpoint({"a": 1, "budget": 10}), "version": RESUMABLE_VERSION - 1})
    with pytest.raises(CheckpointError, match="older crane .*cannot continue from it; use another --out"):
        run.resume({"a": 1, "budget": 10}, LEARNER_CHECKPOINT_KEYS, ("budget",))
