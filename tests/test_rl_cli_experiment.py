"""``crane train`` arguments and exit codes, the Fig. 7–9 grid (executors agree), the numpy corrector."""

from __future__ import annotations

import json

import matplotlib
import numpy as np
import pytest
import torch

from crane_rl.cli import main
from crane_rl.experiments.training_experiment import (
    LocalProcessExecutor,
    SerialExecutor,
    aggregate,
    format_table,
    plot_ratios,
    plot_reward_curves,
    plot_state_transitions,
    run_grid,
)
from crane_rl.learning.corrector import load_corrector
from crane_rl.learning.training import TrainConfig, train

matplotlib.use("Agg")
torch.set_num_threads(1)

TINY = {"hidden": [16, 16], "warmup_steps": 48, "learning_starts": 48, "batch_size": 16}


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--steps", "0"], "argument --steps: expected an integer in [1, 10000000], got 0"),
        (["--steps", "-5"], "argument --steps: expected an integer in [1, 10000000], got -5"),
        (["--out", "/nonexistent-crane-dir/run"], "does not exist"),
    ],
)
def test_train_bad_arguments_exit_2(tmp_path, capsys, argv, message) -> None:
    args = ["train", "--out", str(tmp_path / "run"), "--steps", "10", *argv]
    try:
        code = main(args)
    except SystemExit as stop:  # argparse's range errors
        code = stop.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and err[0].startswith("crane train: error:")


@pytest.mark.parametrize("argv", [["--method", "ppo"], ["--state", "5"], ["--steps", "many"], []])
def test_train_argparse_errors_exit_2(tmp_path, argv) -> None:
    base = [] if not argv else ["--out", str(tmp_path / "r")]
    with pytest.raises(SystemExit) as err:
        main(["train", *base, *argv])
    assert err.value.code == 2


def test_train_command_writes_outputs_and_refuses_a_corrupt_checkpoint(tmp_path, capsys) -> None:
    out = tmp_path / "run"
    assert (
        main(
            [
                "train",
                "--method",
                "ddpg",
                "--state",
                "3",
                "--seed",
                "1",
                "--steps",
                "60",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out.splitlines()
    assert printed[-4].startswith("ddpg, training state 3, seed 1: ") and "environment steps" in printed[-4]
    assert printed[-1].startswith(f"wrote {out}/policy.pt") and "curve.png" in printed[-1]
    assert not any(line.lstrip().startswith("{") for line in printed), "a summary for a reader, not JSON"
    assert (out / "curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["method"] == "ddpg" and summary["state"] == 3 and summary["env_steps"] >= 60
    assert summary["config"]["env"]["quadrant"] == 3 and summary["config"]["env"]["terminate_on_violation"]
    (out / "checkpoint.pt").write_bytes(b"not a checkpoint")
    assert main(["train", "--steps", "60", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "checkpoint.pt" in err[0]


def _strip(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k != "wall_time_s"}


@pytest.mark.slow
def test_grid_is_identical_across_executors(tmp_path) -> None:
    kw = dict(states=(2,), seeds=(0, 1), total_steps=120, overrides=TINY)
    serial = run_grid(executor=SerialExecutor(), **kw)
    pooled = run_grid(executor=LocalProcessExecutor(2), out_dir=tmp_path / "grid", **kw)
    assert [_strip(r["summary"]) for r in serial.runs] == [_strip(r["summary"]) for r in pooled.runs]
    for a, b in zip(serial.runs, pooled.runs, strict=True):
        assert np.array_equal(a["curve"], b["curve"])
    assert (tmp_path / "grid" / "aggregate.json").is_file()
    assert (tmp_path / "grid" / "cddpg_s2_seed1" / "policy.pt").is_file()
    assert serial.aggregate[2]["cddpg_violations"] == [0, 0]
    text = serial.table()
    assert "ratio" in text and len(text.splitlines()) == 2


def _summary(method: str, state: int, seed: int, conv: int | None, steps: int = 1000) -> dict:
    return {
        "method": method,
        "state": state,
        "seed": seed,
        "steps_to_converge": conv,
        "converged": conv is not None,
        "env_steps": steps,
        "steps_to_plateau": conv,
        "max_reward": 28.0,
        "violations_during_training": 0,
        "final_normalized_reward": 0.9,
    }


def test_aggregate_ratio_and_censoring() -> None:
    runs = [_summary("cddpg", 1, s, 200) for s in range(3)] + [
        _summary("ddpg", 1, 0, 400),
        _summary("ddpg", 1, 1, 600),
        _summary("ddpg", 1, 2, None),
    ]
    agg = aggregate(runs)[1]
    assert agg["ratio_per_seed"] == [2.0, 3.0, 5.0]  # the never-converged run counts with the budget
    assert agg["ratio"][0] == pytest.approx(10 / 3) and agg["ratio"][1] == pytest.approx(
        np.std([2, 3, 5], ddof=1)
    )
    assert agg["ddpg_censored"] == 1 and agg["cddpg_censored"] == 0 and agg["paper_ratio"] == 1.5
    assert "±" in format_table({1: agg})


def test_plots_return_figures_and_corrector_matches_torch(tmp_path) -> None:
    import matplotlib.pyplot as plt

    res = train(TrainConfig(total_steps=150, **TINY), tmp_path / "r", progress=False)
    runs = [{"summary": res.summary, "curve": res.curve}]
    fig, ax = plt.subplots()
    assert plot_reward_curves(ax, runs, 1, window=2) is fig
    fig2, ax2 = plt.subplots()
    agg = {1: {"ratio": (2.0, 0.5), "ratio_per_seed": [1.5, 2.5], "paper_ratio": 1.5}}
    assert plot_ratios(ax2, agg) is fig2
    corrector = load_corrector(tmp_path / "r" / "policy.pt")
    fig3, ax3 = plt.subplots()
    assert plot_state_transitions(ax3, corrector, [0.2, 0.3]) is fig3
    plt.close("all")

    # the numpy corrector equals the torch actor + constraint layer
    from crane_rl.learning.agents import make_agent
    from crane_rl.learning.checkpoint import POLICY_FORMAT, load_checked

    payload = load_checked(tmp_path / "r" / "policy.pt", POLICY_FORMAT)
    agent = make_agent("cddpg", res_config := TrainConfig(total_steps=150, **TINY).env, hidden=(16, 16))
    agent.actor_net.load_state_dict(payload["actor_state_dict"])
    s = np.random.default_rng(0).uniform(-0.3, 0.3, (64, 2))
    from tensordict import TensorDict

    td = TensorDict(observation=torch.tensor(s, dtype=torch.float32), batch_size=[64])
    with torch.no_grad():
        torch_inc = agent.actor(td)["action"].double().numpy()
    np_inc = corrector(s)
    assert np.allclose(torch_inc, np_inc, atol=1e-6)
    assert np.allclose(np.stack([corrector(x) for x in s[:4]]), np_inc[:4])
    assert res_config.quadrant == 1
