"""The report's figures of §4.2 (CDDPG vs the conventional-constraint DDPG), from the training grid's
runs (``{"summary": dict, "curve": (episodes, 6) array}``, :func:`crane_rl.experiments.training_experiment
.run_grid`) and the trained policies; every function draws on given axes or returns a new figure and
runs in well under a second per figure (no training, no simulation).

* :func:`fig7_rewards`: the paper's Fig. 7 (episode reward per training state) over the normalised return
  that the C3 criterion reads, its threshold and each run's convergence step drawn in;
* :func:`fig7_convergence`: steps to converge per run (a run that never converged: a hatched bar at the
  budget) and the DDPG / CDDPG ratio per state beside the paper's;
* :func:`fig8_9_states`: the paper's Fig. 8 (DDPG) / Fig. 9 (CDDPG): per state, each seed's training
  curve, and the (hip, knee) deviation that seed's trained policy drives to zero, with the limits;
* :func:`c4_violations`: constraint violations during training, cumulative, per state and run (claim C4).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence

import numpy as np

#: Each method's colour and name (the training figures of the report).
METHOD_STYLE = {
    "cddpg": {"color": "C0", "label": "CDDPG (constraint layer)"},
    "ddpg": {"color": "C3", "label": "DDPG (conventional: episode ends on a violation)"},
}
#: Curve columns (:data:`crane_rl.learning.training.CURVE_COLUMNS`).
STEP, REWARD, VIOLATIONS, LENGTH, NORMALIZED, VIOLATIONS_CUMULATIVE = range(6)


def _moving_average(x: np.ndarray, window: int) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.size < window:
        return x
    return np.convolve(x, np.ones(window) / window, mode="valid")


def _select(runs: Sequence[dict], method: str, state: int) -> list[dict]:
    return [r for r in runs if r["summary"]["method"] == method and r["summary"]["state"] == state]


def _states(runs: Sequence[dict]) -> list[int]:
    return sorted({int(r["summary"]["state"]) for r in runs})


def _band(ax, runs: Sequence[dict], column: int, window: int, style: dict, grid_steps: int = 120) -> None:
    """Mean (line) and min–max (band) over seeds of a curve column's moving average."""
    if not runs:
        return
    end = max(r["summary"]["env_steps"] for r in runs)
    grid = np.linspace(0, end, grid_steps)
    ys = []
    for r in runs:
        c = np.asarray(r["curve"], dtype=float)
        if len(c) == 0:
            continue
        ma = _moving_average(c[:, column], window)
        ys.append(np.interp(grid, c[len(c) - len(ma) :, STEP], ma, left=np.nan))
    if not ys:
        return
    ys = np.asarray(ys)
    with warnings.catch_warnings():  # grid points before a seed's first full window are NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        mean, lo, hi = np.nanmean(ys, 0), np.nanmin(ys, 0), np.nanmax(ys, 0)
    ax.fill_between(grid, lo, hi, color=style["color"], alpha=0.18, lw=0)
    ax.plot(grid, mean, color=style["color"], lw=1.6, label=f"{style['label']}, mean of {len(ys)} seeds")


def fig7_rewards(runs: Sequence[dict], window: int = 10, threshold: float = 0.9):
    """The paper's Fig. 7 (top row: episode reward, ``window``-episode moving average, mean and min–max
    over seeds, per training state) over the normalised return the C3 criterion reads (bottom row: its
    threshold dashed, and a tick on the axis where each run converged: ``threshold`` reached and held to
    the end; a run that never converged has no tick).

    Returns:
        The figure.
    """
    import matplotlib.pyplot as plt

    states = _states(runs)
    fig, axes = plt.subplots(2, len(states), figsize=(4.0 * len(states), 6.2), sharex=True, squeeze=False)
    for col, state in enumerate(states):
        top, bottom = axes[0, col], axes[1, col]
        for method in ("ddpg", "cddpg"):  # CDDPG drawn last: on top where the bands overlap
            sel, style = _select(runs, method, state), METHOD_STYLE[method]
            _band(top, sel, REWARD, window, style)
            _band(bottom, sel, NORMALIZED, window, style)
            for r in sel:
                step = r["summary"].get("steps_to_converge")
                if r["summary"].get("converged") and step is not None:
                    bottom.plot(step, threshold, marker="|", ms=14, mew=2, color=style["color"], zorder=5)
        bottom.axhline(threshold, color="k", ls="--", lw=0.9)
        top.set_title(f"training state {state}")
        bottom.set_ylim(-1.15, 1.05)  # a violating episode scores about -1
        bottom.set_xlabel("environment step [-]")
        top.grid(alpha=0.3)
        bottom.grid(alpha=0.3)
        if col == 0:
            top.set_ylabel(f"episode reward\n({window}-episode moving average) [-]")
            bottom.set_ylabel(f"normalised return\n({window}-episode moving average) [-]")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    from matplotlib.lines import Line2D

    handles += [
        Line2D([], [], color="k", ls="--", lw=0.9),
        Line2D([], [], color="0.3", marker="|", ms=12, mew=2, ls="none"),
    ]
    labels += [
        f"C3's threshold: {threshold:g} × the optimal policy's return",
        "a run converged here (held the threshold to the end)",
    ]
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=2, frameon=False)
    fig.suptitle(
        "Fig. 7: rewards for the four training states (top, the paper's figure); bottom: the same runs' "
        "return normalised by the optimal return, which C3 reads",
        y=1.0,
    )
    fig.tight_layout()
    return fig


def fig7_convergence(runs: Sequence[dict], aggregate: dict, paper_ratios: dict):
    """Steps to converge per run (left: bars grouped by state, CDDPG then DDPG, one bar per seed; a run
    that never converged within its budget is a hatched bar at the budget) and the ratio DDPG / CDDPG per
    state (right: mean ± SD, seeds as dots, a hollow triangle where the pair holds a run that never
    converged, so the ratio is a lower bound; the paper's ratio as a red star).

    Args:
        runs: the grid's runs (their summaries are read).
        aggregate: per state (int or str keys), :func:`crane_rl.experiments.training_experiment.aggregate`.
        paper_ratios: state -> the paper's ratio.

    Returns:
        The figure.
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    states = _states(runs)
    fig, (left, right) = plt.subplots(
        1, 2, figsize=(13, 4.2), gridspec_kw={"width_ratios": [1.6, 1.0]}, constrained_layout=True
    )
    budget = max(r["summary"]["env_steps"] for r in runs)
    width = 0.8 / max(2 * max(len(_select(runs, "cddpg", s)) for s in states), 1)
    for k, state in enumerate(states):
        bars = [(m, r) for m in ("cddpg", "ddpg") for r in sorted(_select(runs, m, state), key=_seed)]
        for j, (method, r) in enumerate(bars):
            x = k + (j - (len(bars) - 1) / 2) * width
            s = r["summary"]
            converged = bool(s.get("converged")) and s.get("steps_to_converge") is not None
            color = METHOD_STYLE[method]["color"]
            left.bar(
                x,
                s["steps_to_converge"] if converged else s["env_steps"],
                width=width * 0.92,
                color=color if converged else "white",
                edgecolor=color,
                hatch=None if converged else "///",
                lw=1.0,
            )
    left.axhline(budget, color="k", ls=":", lw=0.9)
    left.text(len(states) - 0.5, budget, " budget", va="bottom", ha="right", fontsize=8)
    left.set_xticks(range(len(states)), [f"state {s}" for s in states])
    left.set_ylim(0, budget * 1.12)
    left.set_ylabel("env steps to converge [-]")
    left.set_title("Steps to converge, one bar per run (seeds in order)", fontsize="medium")
    left.legend(
        handles=[
            Patch(color=METHOD_STYLE["cddpg"]["color"], label="CDDPG"),
            Patch(color=METHOD_STYLE["ddpg"]["color"], label="DDPG"),
            Patch(facecolor="white", edgecolor="0.3", hatch="///", label="did not converge within budget"),
        ],
        loc="upper center",
        bbox_to_anchor=(0.5, -0.1),
        ncol=3,
        fontsize=8,
        frameon=False,
    )
    for k, state in enumerate(states):
        row = aggregate.get(state, aggregate.get(str(state), {}))
        if "ratio" not in row:
            continue
        right.bar(k, row["ratio"][0], yerr=row["ratio"][1], color="C0", alpha=0.45, capsize=4, width=0.6)
        by_seed = {m: {_seed(r): r["summary"] for r in _select(runs, m, state)} for m in ("cddpg", "ddpg")}
        for seed, c in by_seed["cddpg"].items():
            d = by_seed["ddpg"].get(seed)
            if d is None:
                continue

            def steps(s: dict) -> float:
                return float(s["steps_to_converge"] if s.get("converged") else s["env_steps"])

            censored = not (c.get("converged") and d.get("converged"))
            right.plot(
                k,
                steps(d) / steps(c),
                marker="^" if censored else "o",
                ms=6 if censored else 4,
                mfc="none" if censored else "k",
                mec="k",
                ls="none",
            )
        if paper_ratios.get(state) is not None:
            right.plot(k, paper_ratios[state], "r*", ms=13)
    right.axhline(1.0, color="gray", lw=0.8)
    right.set_xticks(range(len(states)), [f"state {s}" for s in states])
    right.set_ylabel("steps to converge, DDPG / CDDPG [-]")
    right.set_title("How many times faster CDDPG converges", fontsize="medium")
    from matplotlib.lines import Line2D

    right.legend(
        handles=[
            Patch(color="C0", alpha=0.45, label="measured: mean ± SD over seeds"),
            Line2D([], [], marker="o", color="k", ls="none", ms=4, label="one seed (both converged)"),
            Line2D(
                [],
                [],
                marker="^",
                mfc="none",
                mec="k",
                ls="none",
                ms=6,
                label="one seed, a run did not converge:\nits budget counted (a bound)",
            ),
            Line2D([], [], marker="*", color="r", ls="none", ms=11, label="paper"),
        ],
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        fontsize=8,
    )
    fig.suptitle("Fig. 7: convergence speed (C3)")
    return fig


def _seed(run: dict) -> int:
    return int(run["summary"]["seed"])


def fig8_9_states(
    runs: Sequence[dict], method: str, transitions: Mapping[tuple[int, int], dict], window: int = 10
):
    """The paper's Fig. 8 (``method="ddpg"``) or Fig. 9 (``"cddpg"``): per training state, each seed's
    training curve (top: normalised return, ``window``-episode moving average) and the state transitions
    of that seed's trained policy from the state's corner (bottom: hip solid, knee dashed [deg], the
    deviation box dotted; a red cross: a step that would have left the box).

    Args:
        runs: the grid's runs.
        method: ``"ddpg"`` or ``"cddpg"``.
        transitions: per ``(state, seed)`` of ``method``, the trained policy's state transitions
            (:func:`crane_rl.learning.transitions.state_transitions`); a run without an entry gets no
            state panel line.

    Returns:
        The figure.
    """
    import matplotlib.pyplot as plt

    states = _states(runs)
    fig, axes = plt.subplots(2, len(states), figsize=(4.0 * len(states), 6.0), squeeze=False)
    color = METHOD_STYLE[method]["color"]
    for col, state in enumerate(states):
        top, bottom = axes[0, col], axes[1, col]
        sel = sorted(_select(runs, method, state), key=_seed)
        shades = np.linspace(1.0, 0.45, max(len(sel), 1))
        from matplotlib.colors import to_rgb

        box = None
        for shade, r in zip(shades, sel, strict=False):
            tone = tuple(np.array(to_rgb(color)) * shade)
            c = np.asarray(r["curve"], dtype=float)
            if len(c):
                ma = _moving_average(c[:, NORMALIZED], window)
                top.plot(c[len(c) - len(ma) :, STEP], ma, color=tone, lw=1.0, label=f"seed {_seed(r)}")
            tr = transitions.get((state, _seed(r)))
            if tr is None:
                continue
            deg = np.rad2deg(tr["states"])
            box = (np.rad2deg(tr["low"]), np.rad2deg(tr["high"]))
            k = np.arange(len(deg))
            bottom.plot(k, deg[:, 0], color=tone, lw=1.1)
            bottom.plot(k, deg[:, 1], color=tone, lw=1.1, ls="--")
            bad = np.flatnonzero(tr["violations"]) + 1
            if bad.size:
                bottom.plot(bad, deg[bad, 0], "x", color="red", ms=6)
                bottom.plot(bad, deg[bad, 1], "x", color="red", ms=6)
        if box is not None:
            for j, ls in ((0, ":"), (1, ":")):
                bottom.axhline(box[0][j], color="0.4", ls=ls, lw=0.8)
                bottom.axhline(box[1][j], color="0.4", ls=ls, lw=0.8)
        bottom.axhline(0.0, color="k", lw=0.6)
        top.axhline(0.9, color="k", ls="--", lw=0.8)
        top.set_ylim(-1.1, 1.05)
        top.set_title(f"({'abcd'[col] if col < 4 else col}) training state {state}")
        top.set_xlabel("environment step [-]")
        bottom.set_xlabel("decision step of one episode [-]")
        top.grid(alpha=0.3)
        bottom.grid(alpha=0.3)
        top.legend(loc="lower right", fontsize=7)
        if col == 0:
            top.set_ylabel(f"normalised return\n({window}-episode moving average) [-]")
            bottom.set_ylabel("deviation [deg]\n(hip solid, knee dashed)")
    fig.suptitle(
        "Fig. 8: training of DDPG with the conventional constraint (an episode ends on a violation)"
        if method == "ddpg"
        else "Fig. 9: training of CDDPG (the constraint layer)",
        y=1.0,
    )
    fig.tight_layout()
    return fig


def c4_violations(runs: Sequence[dict]):
    """Constraint violations during training (claim C4): per training state, each run's cumulative count
    against the environment step, CDDPG and DDPG; a method with none lies on zero.

    Returns:
        The figure.
    """
    import matplotlib.pyplot as plt

    states = _states(runs)
    fig, axes = plt.subplots(1, len(states), figsize=(4.0 * len(states), 3.4), sharey=True, squeeze=False)
    for col, state in enumerate(states):
        ax = axes[0, col]
        for method in ("ddpg", "cddpg"):
            style = METHOD_STYLE[method]
            sel = sorted(_select(runs, method, state), key=_seed)
            for j, r in enumerate(sel):
                c = np.asarray(r["curve"], dtype=float)
                if not len(c):
                    continue
                total = int(r["summary"]["violations_during_training"])
                ax.step(
                    np.concatenate([[0.0], c[:, STEP]]),
                    np.concatenate([[0.0], c[:, VIOLATIONS_CUMULATIVE]]),
                    where="post",
                    color=style["color"],
                    lw=2.2 if method == "cddpg" else 1.0,
                    ls="-" if method == "ddpg" else (0, (4, 2)),
                    label=f"{style['label'].split(' (')[0]}, seed {_seed(r)}: {total}",
                    alpha=1.0 if method == "cddpg" else 0.55 + 0.45 * j / max(len(sel) - 1, 1),
                )
        ax.set_title(f"training state {state}")
        ax.set_xlabel("environment step [-]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=7)
        if col == 0:
            ax.set_ylabel("constraint violations so far [-]")
    fig.suptitle(
        "Constraint violations during training (claim C4; the paper states zero for CDDPG, no figure): "
        "cumulative count per run, total in the legend",
        fontsize="medium",
    )
    fig.tight_layout()
    return fig


__all__ = [
    "METHOD_STYLE",
    "c4_violations",
    "fig7_convergence",
    "fig7_rewards",
    "fig8_9_states",
]
