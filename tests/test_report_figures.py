"""The reproduction report's figures and their words: every paper figure named by its number, censored
training runs drawn apart, foothold errors in cm on one x range, no clipped joint-error peak, replays
and claims captioned so a reader of the paper can follow them."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import crane_rl.experiments.reproduce as rep  # noqa: E402
from crane_rl.experiments.executors import SerialExecutor  # noqa: E402
from crane_rl.report import plots, sections, training_plots  # noqa: E402
from crane_rl.report.claims import judge_c2, judge_c3  # noqa: E402
from crane_rl.report.paper import PAPER_FIGURES, PAPER_RATIOS  # noqa: E402


def _run(method: str, state: int, seed: int, converged: bool, budget: int = 1000) -> dict:
    steps = np.arange(50, budget + 1, 50, dtype=float)
    normalized = np.linspace(-0.5, 0.95 if converged else 0.85, steps.size)
    violations = np.zeros(steps.size) if method == "cddpg" else (np.arange(steps.size) < 5).astype(float)
    curve = np.column_stack(
        [steps, 30 * normalized, violations, np.full(steps.size, 30), normalized, np.cumsum(violations)]
    )
    return {
        "summary": {
            "method": method,
            "state": state,
            "seed": seed,
            "env_steps": budget,
            "converged": converged,
            "steps_to_converge": 800 if converged else None,
            "steps_to_plateau": 600,
            "violations_during_training": int(violations.sum()),
            "max_reward": float(curve[:, 1].max()),
            "final_normalized_reward": float(normalized[-1]),
        },
        "curve": curve,
    }


@pytest.fixture()
def runs() -> list[dict]:
    # DDPG seed 1 never converges in both states: two censored runs.
    return [
        _run(m, s, seed, converged=not (m == "ddpg" and seed == 1))
        for s in (1, 2)
        for m in ("cddpg", "ddpg")
        for seed in (0, 1)
    ]


def test_a_run_that_never_converged_is_a_hatched_bar_at_the_budget(runs) -> None:
    from crane_rl.experiments.training_experiment import aggregate

    agg = aggregate([r["summary"] for r in runs])
    fig = training_plots.fig7_convergence(runs, agg, PAPER_RATIOS)
    left = fig.axes[0]
    bars = [p for p in left.patches if type(p).__name__ == "Rectangle" and p.get_height() > 0]
    hatched = [p for p in bars if p.get_hatch()]
    assert len(bars) == len(runs) and len(hatched) == 2
    assert all(p.get_height() == 1000 for p in hatched)  # at the budget
    assert all(p.get_height() == 800 for p in bars if not p.get_hatch())
    labels = [t.get_text() for t in left.get_legend().get_texts()]
    assert "did not converge within budget" in labels
    plt.close(fig)


def test_fig7_draws_the_threshold_c3_reads(runs) -> None:
    fig = training_plots.fig7_rewards(runs, window=2)
    assert len(fig.axes) == 4 and "Fig. 7" in fig._suptitle.get_text()
    bottom = fig.axes[2]
    assert any(np.allclose(line.get_ydata(), 0.9) for line in bottom.get_lines())
    plt.close(fig)


def test_c4_violations_count_every_run(runs) -> None:
    fig = training_plots.c4_violations(runs)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "DDPG, seed 0: 5" in labels and "CDDPG, seed 0: 0" in labels
    plt.close(fig)


def test_the_state_transitions_of_a_cddpg_policy_stay_inside_the_limits(tmp_path) -> None:
    from crane_rl.learning.training import TrainConfig, train
    from crane_rl.learning.transitions import grid_transitions, state_transitions

    tiny = {"hidden": [16, 16], "warmup_steps": 48, "learning_starts": 48, "batch_size": 16}
    train(TrainConfig(method="cddpg", state=3, total_steps=150, **tiny), tmp_path / "cddpg_s3_seed0")
    tr = state_transitions(tmp_path / "cddpg_s3_seed0" / "policy.pt", "cddpg")
    assert not tr["violations"].any()
    assert np.all(tr["states"] >= tr["low"] - 1e-9) and np.all(tr["states"] <= tr["high"] + 1e-9)
    assert np.all(tr["states"][0] < 0)  # state 3 starts in the (−, −) corner
    run = _run("cddpg", 3, 0, True)
    fig = training_plots.fig8_9_states([run], "cddpg", grid_transitions([run], "cddpg", tmp_path))
    assert "Fig. 9" in fig._suptitle.get_text() and len(fig.axes[1].get_lines()) >= 2
    plt.close(fig)


def _walk_run(seed: int, success: bool, achieved: list, termination: str = "steps_done") -> dict:
    target = [[1.0 + 0.3 * k, 0.0] for k in range(len(achieved))]
    return {
        "seed": seed,
        "success": success,
        "steps": len(achieved),
        "termination": termination,
        "termination_text": None if success else "the robot fell: torso pitch 1.2 rad (fall)",
        "misplaced_fraction": 0.0,
        "footholds": {"target_xz": target, "achieved_xz": achieved},
    }


def test_stairs_foothold_figures_follow_the_paper_fig_11_and_12(tmp_path) -> None:
    ctx = rep.Context(out=tmp_path, quick=True, executor=SerialExecutor())
    walked = _walk_run(0, True, [[1.01, 0.0], [1.3, 0.0], [None, None]])
    fell = _walk_run(0, False, [[1.01, 0.0], [None, None]], "fall")
    cells = {
        "0.01": {"hf": [walked], "hfcddpg": [walked]},
        "0.03": {"hf": [fell], "hfcddpg": [walked]},
    }
    figs = rep.foothold_figures(ctx, "stairs", "height_m", cells, 0, captions=True)
    assert [f["file"] for f in figs] == [
        "figures/footholds_stairs_hf.png",
        "figures/footholds_stairs_hfcddpg.png",
    ]
    assert [f["paper_figure"] for f in figs] == ["Fig. 11", "Fig. 12"]
    assert (
        "riser 0.03 m: stopped after 2 steps: the robot fell: torso pitch 1.2 rad (fall)"
        in figs[0]["caption"]
    )
    errors = rep.foothold_step_error_figure(ctx, "stairs", "height_m", cells)
    assert errors["file"] == "figures/foothold_errors_stairs.png" and "every seed" in errors["paper_figure"]
    for f in [*figs, errors]:
        assert (tmp_path / f["file"]).read_bytes()[:4] == b"\x89PNG"


def test_foothold_panels_show_cm_errors_on_a_shared_x_range() -> None:
    from crane_rl.walking.walks import WalkSpec, build_terrain

    terrain = build_terrain(WalkSpec(terrain="stones", step_length_m=0.3))
    target = np.array([[1.5, 0.0], [1.8, 0.0], [2.1, 0.0]])
    achieved = np.array([[1.51, 0.0], [1.75, 0.0], [np.nan, np.nan]])
    fig, (top, bottom) = plt.subplots(2, 1)
    plots.plot_footholds(top, terrain, target, achieved, 0.02, xlim=(-0.2, 5.0), error_ax=bottom)
    assert top.get_xlim() == bottom.get_xlim() == (-0.2, 5.0)
    # Stones are filled boxes (one patch per support segment in range), not a line.
    assert len([p for p in top.patches if type(p).__name__ == "Rectangle"]) > 5
    # The errors in cm at their targets' x: +1 and −5; the third target never landed (a marker, no point).
    (series,) = [line for line in bottom.get_lines() if line.get_marker() == "x"]
    assert np.allclose(series.get_xdata(), [1.5, 1.8]) and np.allclose(series.get_ydata(), [1.0, -5.0])
    lo, hi = bottom.get_ylim()
    assert lo < -5.0 and hi > 5.0  # the largest error inside the axis
    plt.close(fig)


def test_joint_errors_keep_every_peak_and_the_legend_off_the_data() -> None:
    t = np.linspace(0.0, 2.0, 201)
    q = np.zeros((201, 4))
    q_ref = np.zeros((201, 4))
    q_ref[5, 1] = math.radians(-15.0)  # a start-up spike
    q_ref[150, 3] = math.radians(3.0)
    ax = plots.new_axes()
    fig = plots.plot_joint_errors(ax, t, q_ref, q, startup_end_s=0.5)
    lo, hi = ax.get_ylim()
    assert lo <= -15.0 and hi >= 3.0
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig).draw()
    legend = ax.get_legend().get_window_extent()
    axes_box = ax.get_window_extent()
    assert legend.y1 <= axes_box.y0  # below the axes


def test_every_paper_figure_is_named_by_its_number() -> None:
    replays = [
        {"paper_figure": f"Fig. {n}", "snapshots": f"figures/walk_{n}.png", "name": str(n)}
        for n in (10, 13, 15)
    ]
    figures = {
        "fig7_rewards": "figures/fig7_rewards.png",
        "fig7_convergence": "figures/fig7_convergence.png",
        "fig8_ddpg": "figures/fig8.png",
        "fig9_cddpg": "figures/fig9.png",
        "c4_violations": "figures/c4.png",
    }
    table = {
        "stairs": [
            {"file": "figures/hf.png", "paper_figure": "Fig. 11"},
            {"file": "figures/hfcddpg.png", "paper_figure": "Fig. 12"},
            {"file": "figures/errors_stairs.png", "paper_figure": "Fig. 11–12 (every seed)"},
        ],
        "stones": [{"file": "figures/s.png", "paper_figure": "Fig. 14"}],
        "random_stones": [{"file": "figures/r.png", "paper_figure": "Fig. 16"}],
    }
    collected = {
        "ik_singularity": {"results": {"figure": "figures/fig3_4.png"}},
        "ik_constraints": {"results": {"figure": "figures/fig5_6.png"}},
        "training": {"results": {"figures": figures}},
        "walk_flat": {"results": {"replays": replays}},
        **{name: {"results": {"figures": figs}} for name, figs in table.items()},
    }
    text = sections.figure_index(collected)
    for n in range(3, 17):
        row = next(line for line in text.splitlines() if line.startswith(f"| Fig. {n} |"))
        assert "not in this report" not in row, row
        assert PAPER_FIGURES[n] in row
    assert "fig8.png" in next(line for line in text.splitlines() if line.startswith("| Fig. 8 |"))
    assert "walk_13.png" in next(line for line in text.splitlines() if line.startswith("| Fig. 13 |"))
    # Figures that are not the paper's are listed apart, not under a number.
    extra = text.split("Not figures of the paper:")[1]
    assert "c4.png" in extra and "errors_stairs.png" in extra
    del collected["walk_flat"]
    text = sections.figure_index(collected)
    assert "not in this report" in next(line for line in text.splitlines() if line.startswith("| Fig. 10 |"))


def test_a_replay_is_captioned_in_words() -> None:
    rep_ = {
        "name": "replay_stairs_hf",
        "paper_figure": "Fig. 10",
        "terrain": "stairs",
        "parameters": {"height_m": 0.03},
        "controller": "hf",
        "seed": 0,
        "steps_requested": 12,
        "steps": 7,
        "success": False,
        "termination": "fall",
        "outcome": "the robot fell: torso pitch 0.9 rad (fall)",
        "html": "replay_stairs_hf/replay.html",
        "footholds": "replay_stairs_hf/footholds.png",
        "joint_errors": "replay_stairs_hf/joint_errors.png",
        "snapshots": "figures/replay_stairs_hf_snapshots.png",
    }
    text = sections.replay_text(rep_)
    assert (
        "Fig. 10 — stairs up and down, riser 0.03 m; controller HF, seed 0: stopped after 7 of 12 steps: "
        "the robot fell: torso pitch 0.9 rad (fall)." in text
    )
    assert "walked all steps: False" not in text


def test_c2_names_the_peak_and_the_final_angle_apart() -> None:
    results = {
        "ik_constraints": {
            "limit_deg": 100.0,
            "max_violation_rad": {"dls-phi": math.radians(18.5), "qp-daqp": 0.0},
            "final_knee_deg": {"dls-phi": 116.7},
        }
    }
    summary = judge_c2(results)["summary"]
    assert "largest excursion 18.5° past it (knee at 118.5°)" in summary
    assert "final knee angle 116.7° (16.7° past it)" in summary


def test_c3_says_what_converged_means_beside_the_plateau() -> None:
    row = {
        "ratio": [1.2, 0.1],
        "paper_ratio": 2.0,
        "ddpg_censored": 1,
        "n_seeds": 3,
        "plateau_ratio": [0.7, 0.1],
    }
    claim = judge_c3({"training": {"aggregate": {"1": row}}})
    assert "0.9 of the optimal" in claim["reading"] and "DDPG is the faster one in 1 of 1" in claim["reading"]


def test_a_pipe_in_a_cell_does_not_split_its_row() -> None:
    import re

    from crane_rl.report.claims import claims_markdown, judge_claims

    claims = judge_claims({})
    claims[4] = {**claims[4], "summary": "over the foothold steps alone its mean |e| is lower in 6/7 cells"}
    rows = [line for line in claims_markdown(claims, quick=False).splitlines() if line.startswith("| **C")]
    table = sections.md_table(["Σ mean |e| [deg]", "why"], [[1.0, "|f_x| = 3 N > mu f_z"]])
    for row in [*rows, *table.splitlines()]:
        cells = re.split(r"(?<!\\)\|", row)[1:-1]
        assert len(cells) in (2, 4), row
