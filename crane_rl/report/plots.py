"""Walking-run plots (matplotlib; every function draws on a given ``ax`` and returns its figure).

* :func:`plot_footholds`: planned footholds vs achieved touchdowns over the terrain (support segments as
  filled boxes), optionally with a second panel of the per-step foothold error in cm (the paper's
  Fig. 11–16 style);
* :func:`plot_foothold_comparison`: several controllers' touchdowns on one terrain (the paper's Fig. 14:
  target blue, HF green, HFCDDPG red) over their per-step errors;
* :func:`plot_foothold_step_errors`: per-step foothold error [cm] of every seed of one cell and controller;
* :func:`plot_joint_errors`: joint tracking errors ``q_ref − q`` over time, in degrees.

No ``plt.show()`` here; use :func:`new_axes` (Agg-safe) or your own axes.
"""

from __future__ import annotations

import numpy as np

from crane_dynamics.terrain import Terrain

JOINT_LABELS = ("q1 left hip", "q2 left knee", "q3 right hip", "q4 right knee")

#: Each controller's colour, marker and name in every foothold figure (the paper's Fig. 14: targets
#: blue, HF green, HFCDDPG red; HFCDDPG-CL is ours).
CONTROLLER_STYLE = {
    "hf": {"color": "tab:green", "marker": "x", "label": "HF"},
    "hfcddpg": {"color": "tab:red", "marker": "+", "label": "HFCDDPG"},
    "hfcddpg-cl": {"color": "tab:purple", "marker": "1", "label": "HFCDDPG-CL"},
}
TARGET_COLOUR = "tab:blue"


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


def draw_terrain(ax, terrain: Terrain, x0_m: float, x1_m: float, floor_m: float) -> None:
    """The terrain over ``[x0, x1]`` as filled boxes: each support segment (a stone, a stair tread, the
    ground) from its surface down to ``floor_m``; gaps stay empty, so stones stand apart from the ground.
    """
    from matplotlib.patches import Rectangle

    edges = [x0_m] + [b for b in terrain.breaks_m if x0_m < b < x1_m] + [x1_m]
    for k, (a, b) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        h = terrain.height(0.5 * (a + b))
        if not np.isfinite(h):
            continue
        ax.add_patch(
            Rectangle(
                (a, floor_m),
                b - a,
                h - floor_m,
                facecolor="0.85",
                edgecolor="0.35",
                lw=0.8,
                zorder=1,
                label="terrain (support)" if k == 0 else None,
            )
        )


def foothold_x_range(*targets_and_touchdowns: np.ndarray, margin_m: float = 0.15) -> tuple[float, float]:
    """A common x range [m] for foothold panels: every planned and achieved foothold given, and x = 0
    (the start), with a margin — so panels of one figure (or of a family of figures) line up."""
    xs = [0.0]
    for arr in targets_and_touchdowns:
        a = np.asarray(arr, dtype=float).reshape(-1, 2)[:, 0]
        xs += a[np.isfinite(a)].tolist()
    return min(xs) - margin_m, max(xs) + margin_m


def foothold_errors_cm(target_xz: np.ndarray, achieved_xz: np.ndarray) -> np.ndarray:
    """Per planned foothold, achieved x − target x [cm] (NaN: never landed)."""
    target = np.asarray(target_xz, dtype=float).reshape(-1, 2)
    achieved = np.asarray(achieved_xz, dtype=float).reshape(-1, 2)
    n = min(len(target), len(achieved))
    return 100.0 * (achieved[:n, 0] - target[:n, 0])


def _error_limit_cm(errors: list[np.ndarray], tolerance_cm: float | None) -> float:
    """Symmetric y limit [cm] of an error panel: the largest error (at least 2.5 × the tolerance, at most
    25 cm: a point beyond is drawn at the edge as a triangle)."""
    finite = np.concatenate([e[np.isfinite(e)] for e in errors] + [np.zeros(1)])
    peak = float(np.max(np.abs(finite)))
    return float(np.clip(1.2 * peak, 2.5 * (tolerance_cm or 1.0), 25.0))


def _draw_errors(
    ax, x, err_cm: np.ndarray, limit_cm: float, style: dict, label: str | None, lane: int = 0
) -> None:
    """One series of per-step errors: line + markers, clipped values as triangles at the edge, never-
    landed steps as hollow triangles at the bottom."""
    x = np.asarray(x, dtype=float)
    ok = np.isfinite(err_cm)
    shown = np.clip(err_cm, -limit_cm, limit_cm)
    ax.plot(x[ok], shown[ok], color=style["color"], marker=style["marker"], ms=6, lw=0.8, label=label)
    for sign, marker in ((1.0, "^"), (-1.0, "v")):
        clipped = ok & (sign * err_cm > limit_cm)  # beyond the axis: a filled triangle at its edge
        if clipped.any():
            ax.scatter(
                x[clipped],
                np.full(int(clipped.sum()), sign * limit_cm),
                marker=marker,
                color=style["color"],
                s=40,
                zorder=5,
                clip_on=False,
            )
    if (~ok).any():
        ax.scatter(
            x[~ok],
            np.full(int((~ok).sum()), (-0.9 + 0.1 * lane) * limit_cm),  # one lane per series
            marker="v",
            facecolors="none",
            edgecolors=style["color"],
            s=45,
            zorder=5,
        )


def _error_axes(ax, limit_cm: float, tolerance_cm: float | None, xlabel: str, legend: bool = True) -> None:
    """Zero line, the tolerance band, limits and labels of an error panel; ``legend``: a legend of the
    band and the never-landed marker (with the series' labels, if any), off to the right."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    ax.axhline(0.0, color="0.5", lw=0.6)
    if tolerance_cm is not None:
        ax.axhspan(-tolerance_cm, tolerance_cm, color="tab:blue", alpha=0.12, lw=0, zorder=0)
    if legend:
        handles, _ = ax.get_legend_handles_labels()
        extra = [
            Line2D([], [], marker="v", mfc="none", mec="0.3", ls="none", label="never landed"),
            Line2D([], [], marker="^", color="0.3", ls="none", label=f"beyond ±{limit_cm:.0f} cm"),
        ]
        if tolerance_cm is not None:
            extra.insert(0, Patch(color="tab:blue", alpha=0.12, label=f"within ±{tolerance_cm:.0f} cm"))
        ax.legend(handles=handles + extra, loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=7)
    ax.set_ylim(-limit_cm, limit_cm)
    ax.set_ylabel("foothold error\n[cm]")
    ax.set_xlabel(xlabel)
    ax.grid(alpha=0.3)


def plot_footholds(
    ax,
    terrain: Terrain,
    target_xz: np.ndarray,
    achieved_xz: np.ndarray,
    tolerance_m: float | None = None,
    title: str | None = None,
    xlim: tuple[float, float] | None = None,
    error_ax=None,
    error_legend: bool = True,
):
    """Planned footholds (blue) and achieved touchdowns (green; red when misplaced) over the terrain.

    Args:
        ax: matplotlib axes.
        terrain: the ground (support segments drawn as filled boxes).
        target_xz: planned footholds (K, 2) [m].
        achieved_xz: touchdowns (K, 2) [m] (NaN rows: never landed).
        tolerance_m: misplacement tolerance [m] (colours the achieved points); None: all green.
        title: axes title.
        xlim: x range [m] (share it between panels); None: the footholds' own (:func:`foothold_x_range`).
        error_ax: a second axes (below ``ax``, sharing its x) for the per-step foothold error [cm] at each
            target's x, the tolerance as a band; None: none.
        error_legend: a legend of the error panel's markers beside it (one panel of a row needs it).

    Returns:
        The figure of ``ax``.
    """
    target = np.asarray(target_xz, dtype=float).reshape(-1, 2)
    achieved = np.asarray(achieved_xz, dtype=float).reshape(-1, 2)
    x0, x1 = xlim if xlim is not None else foothold_x_range(target, achieved)
    _, pz = terrain_profile(terrain, x0, x1)
    zmin = float(np.nanmin(np.concatenate([pz, target[:, 1]]))) if target.size else float(np.nanmin(pz))
    zmax = float(np.nanmax(np.concatenate([pz, target[:, 1]]))) if target.size else float(np.nanmax(pz))
    floor = zmin - 0.04
    draw_terrain(ax, terrain, x0, x1, floor)
    ax.scatter(
        target[:, 0],
        target[:, 1],
        marker="o",
        s=50,
        facecolors="none",
        edgecolors=TARGET_COLOUR,
        label="target foothold",
        zorder=3,
    )
    ok = np.isfinite(achieved[:, 0])
    err = np.abs(achieved[:, 0] - target[: len(achieved), 0]) if len(target) >= len(achieved) else np.zeros(0)
    bad = ok & (err > tolerance_m) if tolerance_m is not None and err.size else np.zeros_like(ok)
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
            color=TARGET_COLOUR,
        )
    ax.set_ylabel("z [m]")
    ax.set_xlim(x0, x1)
    ax.set_ylim(floor, zmax + max(0.03, 0.35 * (zmax - floor)))  # room for the legend
    ax.legend(loc="upper left", fontsize=7, ncol=4, framealpha=0.9)
    ax.set_title(title or "foot placement: target vs achieved", fontsize="medium")
    if error_ax is None:
        ax.set_xlabel("x [m]")
        return ax.figure
    errors = foothold_errors_cm(target, achieved)
    tol_cm = None if tolerance_m is None else 100.0 * tolerance_m
    limit = _error_limit_cm([errors], tol_cm)
    _draw_errors(
        error_ax, target[: len(errors), 0], errors, limit, {"color": "tab:green", "marker": "x"}, None
    )
    _error_axes(error_ax, limit, tol_cm, "x [m] (error drawn at its target)", legend=error_legend)
    error_ax.set_xlim(x0, x1)
    return ax.figure


def foothold_figure(
    terrain: Terrain,
    target_xz: np.ndarray,
    achieved_xz: np.ndarray,
    tolerance_m: float | None = None,
    title: str | None = None,
    width_in: float = 9.0,
):
    """A walk's foot placement figure: :func:`plot_footholds` over its per-step error panel [cm] (same x).

    Returns:
        The figure (no pyplot state: any backend).
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, 4.6), constrained_layout=True)
    top, bottom = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [2.2, 1.0]})
    plot_footholds(top, terrain, target_xz, achieved_xz, tolerance_m, title=title, error_ax=bottom)
    return fig


def plot_foothold_comparison(
    ax,
    error_ax,
    terrain: Terrain,
    runs: dict[str, tuple[np.ndarray, np.ndarray]],
    tolerance_m: float | None = None,
    title: str | None = None,
    xlim: tuple[float, float] | None = None,
):
    """Several controllers on one terrain (the paper's Fig. 14): targets (blue circles, numbered), each
    controller's touchdowns (:data:`CONTROLLER_STYLE`) over the terrain in ``ax``, and in ``error_ax``
    (below, same x) each one's per-step error [cm] at its target's x, the tolerance as a blue band;
    a hollow triangle at the bottom marks a target that controller never landed on.

    Args:
        runs: controller -> (target_xz (K, 2), achieved_xz (K, 2)) [m].
        xlim: x range [m] (None: all runs' footholds).

    Returns:
        The figure of ``ax``.
    """
    arrays = {
        c: (np.asarray(t, dtype=float).reshape(-1, 2), np.asarray(a, dtype=float).reshape(-1, 2))
        for c, (t, a) in runs.items()
    }
    x0, x1 = xlim if xlim is not None else foothold_x_range(*[v for pair in arrays.values() for v in pair])
    _, pz = terrain_profile(terrain, x0, x1)
    targets = np.concatenate([t for t, _ in arrays.values()] + [np.zeros((0, 2))])
    zmin = float(np.nanmin(np.concatenate([pz, targets[:, 1]])))
    zmax = float(np.nanmax(np.concatenate([pz, targets[:, 1]])))
    floor = zmin - 0.04
    draw_terrain(ax, terrain, x0, x1, floor)
    # Targets: the controllers' plans are drawn once where they agree (to the millimetre).
    unique = np.unique(np.round(targets, 3), axis=0) if targets.size else targets
    ax.scatter(
        unique[:, 0],
        unique[:, 1],
        marker="o",
        s=55,
        facecolors="none",
        edgecolors=TARGET_COLOUR,
        label="target foothold",
        zorder=3,
    )
    first = next(iter(arrays.values()))[0] if arrays else np.zeros((0, 2))
    for i, (tx, tz) in enumerate(first):
        ax.annotate(
            str(i + 1),
            (tx, tz),
            textcoords="offset points",
            xytext=(0, 8),
            ha="center",
            fontsize=7,
            color=TARGET_COLOUR,
        )
    errors = {c: foothold_errors_cm(t, a) for c, (t, a) in arrays.items()}
    tol_cm = None if tolerance_m is None else 100.0 * tolerance_m
    limit = _error_limit_cm(list(errors.values()), tol_cm)
    for lane, (ctrl, (target, achieved)) in enumerate(arrays.items()):
        style = CONTROLLER_STYLE.get(ctrl, {"color": "k", "marker": "o", "label": ctrl})
        ok = np.isfinite(achieved[:, 0])
        ax.scatter(
            achieved[ok, 0],
            achieved[ok, 1],
            marker=style["marker"],
            s=55,
            color=style["color"],
            label=style["label"],
            zorder=4,
            linewidths=1.4,
        )
        _draw_errors(
            error_ax, target[: len(errors[ctrl]), 0], errors[ctrl], limit, style, style["label"], lane
        )
    ax.set_ylabel("z [m]")
    ax.set_xlim(x0, x1)
    ax.set_ylim(floor, zmax + max(0.03, 0.35 * (zmax - floor)))  # room for the legend
    ax.legend(loc="upper left", fontsize=7, ncol=5, framealpha=0.9)
    ax.set_title(title or "foot placement: target vs achieved", fontsize="medium")
    _error_axes(error_ax, limit, tol_cm, "x [m] (each error drawn at its target)")
    error_ax.set_xlim(x0, x1)
    return ax.figure


def plot_foothold_step_errors(
    ax,
    runs: list[dict],
    controller: str,
    tolerance_m: float | None = None,
    title: str | None = None,
    limit_cm: float | None = None,
):
    """Per-step foothold error [cm] of every run of one cell and controller (the error behind C6 and the
    paper's Fig. 14–16), one line per seed; hollow triangles at the bottom: targets never landed on.

    Args:
        runs: ``{"seed", "target_xz", "achieved_xz"}`` dicts (one per seed).
        controller: the controller (its colour: :data:`CONTROLLER_STYLE`; seeds in shades of it).
        limit_cm: symmetric y limit [cm] (share it across panels); None: from these runs.

    Returns:
        The figure of ``ax``.
    """
    from matplotlib.colors import to_rgb

    base = np.array(to_rgb(CONTROLLER_STYLE.get(controller, {"color": "k"})["color"]))
    errors = [foothold_errors_cm(r["target_xz"], r["achieved_xz"]) for r in runs]
    tol_cm = None if tolerance_m is None else 100.0 * tolerance_m
    limit = limit_cm if limit_cm is not None else _error_limit_cm(errors, tol_cm)
    markers = "xo+sDP*Xhd"  # no triangles: they mark clipped and never-landed steps
    for k, (run, err) in enumerate(zip(runs, errors, strict=True)):
        shade = base * (1.0 - 0.55 * k / max(len(runs) - 1, 1))  # darker for later seeds
        style = {"color": tuple(shade), "marker": markers[k % len(markers)]}
        # Seeds side by side around each step (runs that differ by a start perturbation overlap).
        offset = 0.3 * (k - (len(runs) - 1) / 2) / max(len(runs) - 1, 1)
        _draw_errors(ax, np.arange(1, len(err) + 1) + offset, err, limit, style, f"seed {run['seed']}", k)
    _error_axes(ax, limit, tol_cm, "foothold step", legend=False)
    steps = max((len(e) for e in errors), default=0)
    if steps:
        ax.set_xticks(range(1, steps + 1))
        ax.set_xlim(0.5, steps + 0.5)
    ax.legend(loc="upper left", fontsize=6, ncol=4, framealpha=0.9)
    ax.set_title(title or CONTROLLER_STYLE.get(controller, {"label": controller})["label"], fontsize="medium")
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

    The y range holds every sample (no peak is cut off) and the legend sits below the axes, off the data.

    Args:
        startup_end_s: end of the start-up steps [s]: shaded, and each joint's mean after it given in the
            legend beside the whole run's.

    Returns:
        The figure of ``ax``.
    """
    t = np.asarray(t_s, dtype=float)
    err = np.degrees(
        np.asarray(q_ref_rad, dtype=float).reshape(-1, 4) - np.asarray(q_rad, dtype=float).reshape(-1, 4)
    )
    walking = t > startup_end_s if startup_end_s is not None and t.size else np.zeros(t.size, dtype=bool)
    for i, label in enumerate(JOINT_LABELS):
        text = label
        if t.size:
            text += f" (mean {np.nanmean(err[:, i]):+.2f}°"
            text += f", after the start-up {np.nanmean(err[walking, i]):+.2f}°)" if walking.any() else ")"
        ax.plot(t, err[:, i], lw=0.8, label=text)
    ax.axhline(0.0, color="0.5", lw=0.5)
    if startup_end_s is not None and t.size:
        ax.axvspan(float(t[0]), startup_end_s, color="0.88", zorder=0, label="start-up steps")
    finite = err[np.isfinite(err)]
    if finite.size:
        peak = float(np.max(np.abs(finite)))
        ax.set_ylim(-1.08 * peak - 0.05, 1.08 * peak + 0.05)
    if t.size:
        ax.set_xlim(float(t[0]), float(t[-1]))
    ax.grid(alpha=0.3)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("q_ref − q [deg]")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), fontsize=7, ncol=3, frameon=False)
    ax.set_title(title or "joint tracking errors")
    return ax.figure


def plot_walk_snapshots(
    ax,
    t_s: np.ndarray,
    q: np.ndarray,
    params,
    terrain: Terrain,
    footholds_xz: np.ndarray | None = None,
    times_s: np.ndarray | None = None,
    title: str | None = None,
):
    """The robot as stick figures at a few instants over the terrain (the paper's Fig. 10 / 13 / 15
    "walking" pictures): torso, thighs and shanks (left leg dark, right leg light), later instants
    darker; planned footholds as blue circles.

    Args:
        t_s: sample times [s] (N,).
        q: floating-base configurations (N, 7), ``(x, z, pitch, q1..q4)``.
        params: :class:`~crane_dynamics.model.CraneParameters` (link lengths).
        terrain: the ground.
        footholds_xz: planned footholds (K, 2) [m]; None: none.
        times_s: the instants drawn [s]; None: 14 evenly spaced over the run.
        title: axes title.

    Returns:
        The figure of ``ax``.
    """
    from crane_rl.report.replay import link_poses

    t = np.asarray(t_s, dtype=float)
    q = np.asarray(q, dtype=float).reshape(-1, 7)
    times = np.linspace(t[0], t[-1], 14) if times_s is None else np.asarray(times_s, dtype=float)
    idx = np.clip(np.searchsorted(t, times), 0, t.size - 1)
    lt, ls = params.thigh.length_m, params.shank.length_m
    lo = float(np.min(q[:, 0])) - 0.5
    hi = float(np.max(q[:, 0])) + 0.5
    feet = np.asarray(footholds_xz, dtype=float).reshape(-1, 2) if footholds_xz is not None else None
    if feet is not None and feet.size:
        hi = max(hi, float(np.nanmax(feet[:, 0])) + 0.2)
    _, pz = terrain_profile(terrain, lo, hi)
    floor = float(np.nanmin(pz)) - 0.05
    draw_terrain(ax, terrain, lo, hi, floor)
    for k, i in enumerate(idx):
        tone = 0.6 - 0.5 * k / max(len(idx) - 1, 1)  # grey level: later instants darker
        poses = link_poses(q[i], params)
        x, z, pitch = poses["torso"]
        top = (x + params.torso.length_m * np.sin(pitch), z + params.torso.length_m * np.cos(pitch))
        ax.plot([x, top[0]], [z, top[1]], color=(tone, tone, tone + 0.2), lw=2.2, zorder=3)
        for side, shade in (("left", 0.0), ("right", 0.25)):
            hx, hz, thigh = poses[f"{side}_thigh"]
            kx, kz = hx - lt * np.sin(thigh), hz - lt * np.cos(thigh)
            _, _, shank = poses[f"{side}_shank"]
            fx, fz = kx - ls * np.sin(shank), kz - ls * np.cos(shank)
            colour = (min(tone + shade, 0.95), min(tone + 0.15 + shade, 0.95), min(tone + shade, 0.95))
            ax.plot([hx, kx, fx], [hz, kz, fz], color=colour, lw=1.4, zorder=3)
    if feet is not None and feet.size:
        ax.scatter(
            feet[:, 0],
            feet[:, 1],
            marker="o",
            s=30,
            facecolors="none",
            edgecolors=TARGET_COLOUR,
            zorder=4,
            label="target foothold",
        )
        ax.legend(loc="upper right", fontsize=7)
    ax.set_aspect("equal")
    ax.set_xlim(lo, hi)
    ax.set_ylim(floor, float(np.max(q[:, 1])) + params.torso.length_m + 0.05)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_title(title or "walking", fontsize="medium")
    return ax.figure


def save_figure(fig, path) -> None:
    """Render ``fig`` to PNG bytes and write them atomically to ``path``."""
    import io

    from crane_dynamics.io import atomic_write_bytes

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    atomic_write_bytes(path, buffer.getvalue())


__all__ = [
    "CONTROLLER_STYLE",
    "draw_terrain",
    "foothold_errors_cm",
    "foothold_figure",
    "foothold_x_range",
    "new_axes",
    "plot_foothold_comparison",
    "plot_foothold_step_errors",
    "plot_footholds",
    "plot_joint_errors",
    "plot_walk_snapshots",
    "save_figure",
    "terrain_profile",
]
