"""Walking-run plots (matplotlib; every function draws on a given ``ax`` and returns its figure).

* :func:`plot_footholds`: planned footholds vs achieved touchdowns over the terrain profile (the paper's
  Fig. 11–16 style);
* :func:`plot_joint_errors`: joint tracking errors ``q_ref − q`` over time, in degrees.

No ``plt.show()`` here; use :func:`new_axes` (Agg-safe) or your own axes.
"""

from __future__ import annotations

import numpy as np

from crane_dynamics.terrain import Terrain

JOINT_LABELS = ("q1 left hip", "q2 left knee", "q3 right hip", "q4 right knee")


def new_axes(width_in: float = 8.0, height_in: float = 3.5):
    """A fresh figure and axes without pyplot's global state (works with any backend, no display)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), constrained_layout=True)
    return fig.add_subplot(1, 1, 1)


def terrain_profile(terrain: Terrain, x0_m: float, x1_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Polyline ``(x, z)`` [m] of the terrain surface over ``[x0, x1]``; gaps are NaN (breaks in the line)."""
    xs = [x0_m] + [b for b in terrain.breaks_m if x0_m < b < x1_m] + [x1_m]
    px, pz = [], []
    for a, b in zip(xs[:-1], xs[1:], strict=True):
        h = terrain.height(0.5 * (a + b))
        h = h if np.isfinite(h) else np.nan
        px += [a, b, np.nan]
        pz += [h, h, np.nan]
    return np.array(px), np.array(pz)


def plot_footholds(
    ax,
    terrain: Terrain,
    target_xz: np.ndarray,
    achieved_xz: np.ndarray,
    tolerance_m: float | None = None,
    title: str | None = None,
):
    """Planned footholds (blue) and achieved touchdowns (green; red when misplaced) over the terrain.

    Args:
        ax: matplotlib axes.
        terrain: the ground.
        target_xz: planned footholds (K, 2) [m].
        achieved_xz: touchdowns (K, 2) [m] (NaN rows: never landed).
        tolerance_m: misplacement tolerance [m] (colours the achieved points); None: all green.
        title: axes title.

    Returns:
        The figure of ``ax``.
    """
    target = np.asarray(target_xz, dtype=float).reshape(-1, 2)
    achieved = np.asarray(achieved_xz, dtype=float).reshape(-1, 2)
    xs = np.concatenate([target[:, 0], achieved[np.isfinite(achieved[:, 0]), 0], [0.0]])
    x0, x1 = float(np.nanmin(xs)) - 0.3, float(np.nanmax(xs)) + 0.3
    px, pz = terrain_profile(terrain, x0, x1)
    ax.plot(px, pz, color="0.3", lw=2, label="terrain")
    ax.scatter(
        target[:, 0],
        target[:, 1],
        marker="o",
        s=50,
        facecolors="none",
        edgecolors="tab:blue",
        label="target foothold",
        zorder=3,
    )
    ok = np.isfinite(achieved[:, 0])
    err = np.abs(achieved[:, 0] - target[:, 0])
    bad = ok & (err > tolerance_m) if tolerance_m is not None else np.zeros_like(ok)
    good = ok & ~bad
    ax.scatter(
        achieved[good, 0], achieved[good, 1], marker="x", s=40, color="tab:green", label="achieved", zorder=4
    )
    if np.any(bad):
        ax.scatter(
            achieved[bad, 0],
            achieved[bad, 1],
            marker="x",
            s=50,
            color="tab:red",
            label=f"misplaced (> {tolerance_m * 100:.0f} cm)",
            zorder=4,
        )
    for i in range(target.shape[0]):
        ax.annotate(
            str(i + 1),
            (target[i, 0], target[i, 1]),
            textcoords="offset points",
            xytext=(0, 8),
            ha="center",
            fontsize=7,
            color="tab:blue",
        )
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_xlim(x0, x1)
    zmin = np.nanmin(np.concatenate([pz, target[:, 1]])) if target.size else np.nanmin(pz)
    zmax = np.nanmax(np.concatenate([pz, target[:, 1]])) if target.size else np.nanmax(pz)
    ax.set_ylim(zmin - 0.05, zmax + 0.08)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title or "foot placement: target vs achieved")
    return ax.figure


def plot_joint_errors(
    ax,
    t_s: np.ndarray,
    q_ref_rad: np.ndarray,
    q_rad: np.ndarray,
    title: str | None = None,
    startup_end_s: float | None = None,
):
    """Joint tracking errors ``q_ref − q`` [deg] of q1..q4 over time [s].

    Args:
        startup_end_s: end of the start-up steps [s]: shaded, and the y range is scaled to the errors
            after it (a start-up transient would otherwise flatten the walking part of the plot).

    Returns:
        The figure of ``ax``.
    """
    t = np.asarray(t_s, dtype=float)
    err = np.degrees(
        np.asarray(q_ref_rad, dtype=float).reshape(-1, 4) - np.asarray(q_rad, dtype=float).reshape(-1, 4)
    )
    for i, label in enumerate(JOINT_LABELS):
        ax.plot(t, err[:, i], lw=0.8, label=f"{label} (mean {err[:, i].mean():+.2f}°)" if t.size else label)
    ax.axhline(0.0, color="0.5", lw=0.5)
    if startup_end_s is not None and t.size:
        ax.axvspan(float(t[0]), startup_end_s, color="0.85", zorder=0, label="start-up steps")
        walking = err[t > startup_end_s]
        if walking.size:
            peak = float(np.nanmax(np.abs(walking)))
            ax.set_ylim(-1.15 * peak, 1.15 * peak)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("q_ref − q [deg]")
    ax.legend(loc="upper right", fontsize=7, ncol=2)
    ax.set_title(title or "joint tracking errors")
    return ax.figure


def save_figure(fig, path) -> None:
    """Render ``fig`` to PNG bytes and write them atomically to ``path``."""
    import io

    from crane_dynamics.io import atomic_write_bytes

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    atomic_write_bytes(path, buffer.getvalue())


__all__ = ["new_axes", "plot_footholds", "plot_joint_errors", "save_figure", "terrain_profile"]
