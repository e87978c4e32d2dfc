"""What ``crane train`` shows: progress lines for a log, a rounded summary, and the training curve as a PNG.

* :class:`ProgressLines`: where there is no terminal for the progress bar (a log file, CI), one line every
  tenth of the step budget: step, episodes, the recent mean episode return, violations, time;
* :func:`summary_lines`: the run's outcome rounded for a reader (``summary.json`` keeps every digit);
* :func:`write_curve_png`: episode return against environment steps, with the moving average the
  convergence criterion reads and the convergence step, written atomically (matplotlib is imported here,
  when a run has finished, and draws on a bare :class:`matplotlib.figure.Figure`: the Agg canvas, no
  display).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

    from crane_rl.learning.training import TrainProgress

#: Curve columns drawn (:data:`crane_rl.learning.training.CURVE_COLUMNS`): environment step, episode return.
STEP_COLUMN, RETURN_COLUMN = 0, 1


def duration_text(seconds: float) -> str:
    """A wall-clock duration for a reader: ``"4.2 s"``, ``"3.5 min"``, ``"1.2 h"``."""
    if seconds < 60.0:
        return f"{seconds:.1f} s"
    if seconds < 3600.0:
        return f"{seconds / 60.0:.1f} min"
    return f"{seconds / 3600.0:.1f} h"


class ProgressLines:
    """An ``on_progress`` callback of :func:`crane_rl.learning.training.train` that writes one line each
    time the run passes another ``fraction`` of its step budget (and none on a resumed run's steps
    already done).

    Args:
        command: the line's prefix (``"crane train"``).
        fraction: share of the budget between two lines, in (0, 1].
        write: where a line goes (default: stderr, beside the warnings, away from the summary on stdout).
    """

    def __init__(
        self, command: str, fraction: float = 0.1, write: Callable[[str], None] | None = None
    ) -> None:
        if not 0.0 < fraction <= 1.0:
            raise ValueError(f"fraction must be in (0, 1], got {fraction}")
        self.command = command
        self.fraction = fraction
        self.write = write or (lambda line: print(line, file=sys.stderr, flush=True))
        self._passed: int | None = None  # how many `fraction`s of the budget the last batch had passed

    def __call__(self, progress: TrainProgress) -> None:
        passed = int(progress.env_step // (self.fraction * progress.total_steps))
        if self._passed is None:  # the first batch: count from where it started (a resumed run's step)
            self._passed = int((progress.env_step - 1) // (self.fraction * progress.total_steps))
        if passed > self._passed:
            self._passed = passed
            self.write(self.line(progress))

    def line(self, progress: TrainProgress) -> str:
        """The line, e.g. ``crane train: step 500/5000 (10%), 31 episodes, mean return 12.3 (last 20), 0
        violations, 4.2 s``."""
        from crane_rl.learning.training import RECENT_EPISODES

        share = min(progress.env_step / progress.total_steps, 1.0)
        if progress.recent_return is None:
            ret = "no episode finished yet"
        else:
            last = min(progress.episodes, RECENT_EPISODES)
            ret = f"mean return {progress.recent_return:.3g} (last {last})"
        return (
            f"{self.command}: step {progress.env_step}/{progress.total_steps} ({share:.0%}), "
            f"{progress.episodes} episodes, {ret}, {progress.violations} violations, "
            f"{duration_text(progress.wall_time_s)}"
        )


def summary_lines(summary: dict) -> list[str]:
    """A training run's ``summary.json`` as three lines for a reader, numbers rounded.

    Example::

        ddpg, training state 3, seed 1: 64 environment steps, 4 episodes, 2.1 s
        not converged within 64 steps (criterion: 10-episode average of the normalised return >= 0.9)
        best episode return 8.21; final normalised return 0.412 (1 = the optimal policy); 3 violations
    """
    config = summary.get("config", {})
    window, threshold = config.get("convergence_window"), config.get("convergence_threshold")
    criterion = (
        f"{window}-episode average of the normalised return >= {threshold:g}"
        if window is not None and threshold is not None
        else "see convergence_definition in summary.json"
    )
    head = (
        f"{summary['method']}, training state {summary['state']}, seed {summary['seed']}: "
        f"{summary['env_steps']} environment steps, {summary['episodes']} episodes, "
        f"{duration_text(summary['wall_time_s'])}"
    )
    if summary["steps_to_converge"] is not None:
        converged = f"converged at step {summary['steps_to_converge']} (criterion: {criterion})"
    else:
        converged = f"not converged within {summary['env_steps']} steps (criterion: {criterion})"
    best = summary.get("max_reward")
    final = summary.get("final_normalized_reward")
    numbers = (
        f"best episode return {'-' if best is None else f'{best:.3g}'}; final normalised return "
        f"{'-' if final is None or final != final else f'{final:.3g}'} (1 = the optimal policy); "
        f"{summary['violations_during_training']} constraint violations during training"
    )
    return [head, converged, numbers]


def write_curve_png(path: str | Path, curve: np.ndarray, summary: dict) -> Path:
    """Draw a run's training curve and write it to ``path`` atomically.

    Args:
        path: the PNG file (its folder must exist).
        curve: the run's curve, one row per finished episode (:data:`CURVE_COLUMNS`); may be empty.
        summary: the run's summary (title, moving-average window, convergence step).

    Returns:
        ``path``.
    """
    import numpy as np

    from crane_rl.report.plots import new_axes, save_figure

    path = Path(path)
    ax = new_axes(7.0, 3.5)
    steps, returns = curve[:, STEP_COLUMN], curve[:, RETURN_COLUMN]
    ax.plot(steps, returns, ".", color="0.6", ms=3, label="episode return")
    window = int(summary.get("config", {}).get("convergence_window") or 10)
    if len(returns) >= window:
        average = np.convolve(returns, np.ones(window) / window, mode="valid")
        ax.plot(steps[window - 1 :], average, color="C0", label=f"{window}-episode moving average")
    if summary.get("steps_to_converge") is not None:
        ax.axvline(summary["steps_to_converge"], color="C2", ls="--", label="converged")
    if not len(returns):
        ax.text(0.5, 0.5, "no episode finished", transform=ax.transAxes, ha="center", va="center")
    ax.set_xlim(0, max(int(summary.get("env_steps") or 0), 1))
    ax.set_xlabel("environment steps [-]")
    ax.set_ylabel("episode return [-]")
    ax.set_title(f"{summary['method']}, training state {summary['state']}, seed {summary['seed']}")
    if len(returns):
        ax.legend(loc="lower right", fontsize=8)
    save_figure(ax.figure, path)
    return path


__all__ = ["ProgressLines", "duration_text", "summary_lines", "write_curve_png"]
