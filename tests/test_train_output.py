"""What ``crane train`` shows: a progress line every tenth of the budget in a log, a rounded summary for a
reader, and the training curve as a PNG written atomically."""

from __future__ import annotations

import numpy as np
import pytest

from crane_rl.commands.train_output import ProgressLines, duration_text, summary_lines, write_curve_png
from crane_rl.learning.training import TrainProgress

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _progress(step: int, total: int = 5000, episodes: int = 3, ret: float | None = 12.3456) -> TrainProgress:
    return TrainProgress(
        env_step=step, total_steps=total, episodes=episodes, recent_return=ret, violations=0, wall_time_s=4.21
    )


def test_progress_lines_come_once_per_tenth_of_the_budget() -> None:
    lines: list[str] = []
    log = ProgressLines("crane train", write=lines.append)
    for step in range(100, 5001, 100):  # batches of 100 steps
        log(_progress(step))
    assert len(lines) == 10
    assert lines[0] == (
        "crane train: step 500/5000 (10%), 3 episodes, mean return 12.3 (last 3), 0 violations, 4.2 s"
    )
    assert lines[-1].startswith("crane train: step 5000/5000 (100%)")


def test_a_resumed_run_counts_from_where_it_starts_and_a_big_batch_gives_one_line() -> None:
    lines: list[str] = []
    log = ProgressLines("crane train", write=lines.append)
    log(_progress(2600))  # resumed at 2500: no line for the tenths done before
    log(_progress(2900))
    assert lines == []
    log(_progress(4100))  # one batch past three tenths: one line, not three
    assert len(lines) == 1 and "step 4100/5000 (82%)" in lines[0]


def test_a_line_before_the_first_episode_says_so() -> None:
    log = ProgressLines("crane train", write=lambda line: None)
    assert "no episode finished yet" in log.line(_progress(500, episodes=0, ret=None))
    with pytest.raises(ValueError, match="fraction"):
        ProgressLines("crane train", fraction=0.0)


@pytest.mark.parametrize(
    "seconds, text", [(4.214, "4.2 s"), (59.94, "59.9 s"), (210.0, "3.5 min"), (4320.0, "1.2 h")]
)
def test_durations_read_in_the_unit_that_fits(seconds: float, text: str) -> None:
    assert duration_text(seconds) == text


def _summary(**changes) -> dict:
    summary = {
        "method": "cddpg",
        "state": 2,
        "seed": 7,
        "env_steps": 5000,
        "episodes": 312,
        "steps_to_converge": 1800,
        "max_reward": 27.123456789012345,
        "final_normalized_reward": 0.93456789012345,
        "violations_during_training": 0,
        "wall_time_s": 41.23456789,
        "config": {"convergence_window": 10, "convergence_threshold": 0.9},
    }
    return {**summary, **changes}


def test_the_summary_is_rounded_for_a_reader() -> None:
    head, converged, numbers = summary_lines(_summary())
    assert head == "cddpg, training state 2, seed 7: 5000 environment steps, 312 episodes, 41.2 s"
    assert converged.startswith("converged at step 1800 (criterion: 10-episode average")
    assert "best episode return 27.1" in numbers and "final normalised return 0.935" in numbers
    assert "0 constraint violations" in numbers
    assert not any(len(word) > 8 and word.replace(".", "").isdigit() for word in numbers.split())


def test_a_run_that_never_converged_says_so_and_an_empty_curve_still_reads() -> None:
    lines = summary_lines(
        _summary(steps_to_converge=None, max_reward=None, final_normalized_reward=float("nan"))
    )
    assert lines[1].startswith("not converged within 5000 steps")
    assert "best episode return -" in lines[2] and "final normalised return -" in lines[2]


def test_the_curve_png_is_written_atomically(tmp_path) -> None:
    curve = np.zeros((30, 6))
    curve[:, 0] = np.arange(1, 31) * 100
    curve[:, 1] = np.linspace(0.0, 20.0, 30)
    path = write_curve_png(tmp_path / "curve.png", curve, _summary(env_steps=3000))
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    empty = write_curve_png(tmp_path / "empty.png", np.zeros((0, 6)), _summary(steps_to_converge=None))
    assert empty.read_bytes()[:8] == PNG_SIGNATURE
    assert sorted(p.name for p in tmp_path.iterdir()) == ["curve.png", "empty.png"]  # no temporary file left
