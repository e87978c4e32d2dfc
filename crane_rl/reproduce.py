"""``crane reproduce``: every experiment of the paper, side by side with the paper's numbers.

Each experiment writes ``DIR/results/<name>.json`` atomically when it finishes; a rerun skips the
experiments whose result file exists for the same mode (quick or full), so an interrupted run resumes
without redoing finished work. ``DIR/REPORT.md`` and ``DIR/results.json`` are rebuilt from those files at
the end of every run.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from crane_dynamics.io import write_json  # noqa: E402
from crane_rl.executors import Executor  # noqa: E402

RESULT_VERSION = 1


@dataclass
class Context:
    """What an experiment gets: output folder, mode, executor, seeds."""

    out: Path
    quick: bool
    executor: Executor
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2, 3, 4])

    @property
    def figures(self) -> Path:
        path = self.out / "figures"
        path.mkdir(exist_ok=True)
        return path

    def save_figure(self, fig, name: str) -> str:
        """Save a figure as PNG under ``figures/``; returns the path relative to the report."""
        fig.savefig(self.figures / f"{name}.png", dpi=110, bbox_inches="tight")
        plt.close(fig)
        return f"figures/{name}.png"


@dataclass
class Experiment:
    """A named experiment: ``run(ctx) -> results dict``; ``report(results) -> markdown``."""

    name: str
    title: str
    run: Callable[[Context], dict]
    report: Callable[[dict], str]


def md_table(header: list[str], rows: list[list]) -> str:
    """A markdown table."""

    def fmt(v) -> str:
        if isinstance(v, float):
            return f"{v:.4g}"
        return "—" if v is None else str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


# -- §4.1 IK -----------------------------------------------------------------------------------------
def run_ik_singularity(ctx: Context) -> dict:
    from crane_ik.experiments import plot_joint_velocities, singularity_experiment

    exp = singularity_experiment()
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.5), sharey=True)
    plot_joint_velocities(exp.direct, axes[0])
    axes[0].set_title("Fig. 3: direct (undamped) inverse")
    plot_joint_velocities(exp.dls, axes[1])
    axes[1].set_title(f"Fig. 4: DLS, λ = {exp.damping}")
    return {
        "damping": exp.damping,
        "direct_max_speed_radps": exp.direct.max_speed_radps.tolist(),
        "dls_max_speed_radps": exp.dls.max_speed_radps.tolist(),
        "direct_final_error_m": float(exp.direct.error_m[-1]),
        "dls_final_error_m": float(exp.dls.error_m[-1]),
        "figure": ctx.save_figure(fig, "fig3_4_singularity"),
    }


def report_ik_singularity(r: dict) -> str:
    rows = [
        ["direct inverse", *[round(v, 2) for v in r["direct_max_speed_radps"]], r["direct_final_error_m"]],
        [
            f"DLS (λ = {r['damping']})",
            *[round(v, 2) for v in r["dls_max_speed_radps"]],
            r["dls_final_error_m"],
        ],
    ]
    return (
        "Paper (Fig. 3–4): driving the swing knee to 0° (straight) makes the direct inverse's joint "
        "velocities jump and shake; DLS keeps them bounded and smooth.\n\n"
        + md_table(
            ["method", "max abs hip rate [rad/s]", "max abs knee rate [rad/s]", "final foot error [m]"], rows
        )
        + f"\n\n![singularity]({r['figure']})\n"
    )


def run_ik_constraints(ctx: Context) -> dict:
    from crane_ik.experiments import constraint_experiment, plot_knee_references

    exp = constraint_experiment()
    fig, ax = plt.subplots(figsize=(8, 4))
    plot_knee_references(exp, ax)
    ax.set_title("Fig. 5–6: knee reference for a target needing q4 beyond 100°")
    return {
        "required_knee_deg": float(np.rad2deg(exp.required_knee_rad)),
        "limit_deg": float(np.rad2deg(exp.limits.upper_rad[1])),
        "max_violation_rad": {name: exp.max_violation_rad(name) for name in exp.runs},
        "final_knee_deg": {name: float(np.rad2deg(run.q_rad[-1, 1])) for name, run in exp.runs.items()},
        "figure": ctx.save_figure(fig, "fig5_6_constraints"),
    }


def report_ik_constraints(r: dict) -> str:
    rows = [
        [
            name,
            r["final_knee_deg"][name],
            r["max_violation_rad"][name],
            "yes" if r["max_violation_rad"][name] <= 1e-9 else "**no**",
        ]
        for name in r["max_violation_rad"]
    ]
    return (
        f"Paper (Fig. 5–6): unconstrained, the target knee angle exceeds the 100° safety limit; with its "
        f"Φ(q) constraint it stays inside. Here the target needs {r['required_knee_deg']:.1f}°.\n\n"
        + md_table(["method", "final knee [deg]", "max violation [rad]", "holds the limit"], rows)
        + f"\n\n![constraints]({r['figure']})\n"
    )


def run_ik_benchmark(ctx: Context) -> dict:
    from crane_ik.benchmark import run_benchmark

    report = run_benchmark(n_targets=50 if ctx.quick else 500, seed=0)
    return {"robots": report}


def report_ik_benchmark(r: dict) -> str:
    parts = []
    for robot in r["robots"]:
        rows = [
            [
                row["method"],
                row["median_step_us"],
                row["median_solve_us"],
                row["max_limit_violation_rad"],
                row["max_error_m"],
                row["converged_fraction"],
            ]
            for row in robot["rows"]
        ]
        parts.append(
            f"**{robot['robot']}** (Pinocchio FK + Jacobian floor: "
            f"{robot['floor_fk_jacobian_us']:.2f} µs)\n\n"
            + md_table(
                [
                    "method",
                    "median step [µs]",
                    "median solve [µs]",
                    "max violation [rad]",
                    "max error vs oracle [m]",
                    "converged",
                ],
                rows,
            )
        )
    return (
        "Not in the paper: the same targets for every method, and pink as the external peer.\n\n"
        + "\n\n".join(parts)
    )


# -- baseline walking --------------------------------------------------------------------------------
def run_walk_flat(ctx: Context) -> dict:
    from crane_rl.walking import WalkSpec, run_walk, write_walk

    spec = WalkSpec(terrain="flat", steps=20, controller="pd", seed=0)
    result, metrics = run_walk(spec)
    write_walk(ctx.out / "walk_flat_pd", result, metrics)
    keys = ("success", "steps", "distance_m", "mean_speed_mps", "step_length_m", "period_s", "convergence")
    return {k: metrics[k] for k in keys} | {"folder": "walk_flat_pd"}


def report_walk_flat(r: dict) -> str:
    return (
        f"Baseline PD gait from a standing start: success {r['success']}, {r['steps']} steps, "
        f"{r['distance_m']:.2f} m at {r['mean_speed_mps']:.2f} m/s; last 10 steps: step "
        f"{r['step_length_m']['last10_mean']:.3f} ± {r['step_length_m']['last10_std']:.4f} m, period "
        f"{r['period_s']['last10_mean']:.3f} s; step-to-step change of the post-impact state at the last "
        f"step {r['convergence']['last']:.1e} (a periodic gait). Files: `{r['folder']}/`.\n"
    )


EXPERIMENTS: list[Experiment] = [
    Experiment("walk_flat", "Baseline walking on flat ground", run_walk_flat, report_walk_flat),
    Experiment(
        "ik_singularity",
        "§4.1 (1) IK near the singularity (Fig. 3–4)",
        run_ik_singularity,
        report_ik_singularity,
    ),
    Experiment(
        "ik_constraints",
        "§4.1 (2) IK with joint-angle constraints (Fig. 5–6)",
        run_ik_constraints,
        report_ik_constraints,
    ),
    Experiment("ik_benchmark", "IK solver comparison", run_ik_benchmark, report_ik_benchmark),
]


def _load(path: Path, quick: bool) -> dict | None:
    try:
        payload = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if payload.get("version") != RESULT_VERSION or payload.get("quick") != quick:
        return None
    return payload


def reproduce(
    out: Path, quick: bool, executor: Executor, only: list[str] | None = None, progress: bool = True
) -> dict:
    """Run (or resume) every experiment and write REPORT.md and results.json."""
    from tqdm.auto import tqdm

    out.mkdir(exist_ok=True)
    results_dir = out / "results"
    results_dir.mkdir(exist_ok=True)
    ctx = Context(out=out, quick=quick, executor=executor)
    chosen = [e for e in EXPERIMENTS if only is None or e.name in only]
    collected: dict[str, dict] = {}
    bar = tqdm(chosen, desc="experiments", unit="exp", disable=None if progress else True)
    for exp in bar:
        bar.set_postfix_str(exp.name)
        path = results_dir / f"{exp.name}.json"
        payload = _load(path, quick)
        if payload is None:
            t0 = time.perf_counter()
            results = exp.run(ctx)
            payload = {
                "version": RESULT_VERSION,
                "quick": quick,
                "name": exp.name,
                "wall_time_s": time.perf_counter() - t0,
                "results": results,
            }
            write_json(path, payload)
        collected[exp.name] = payload
    write_report(out, quick, collected)
    return collected


def write_report(out: Path, quick: bool, collected: dict[str, dict]) -> None:
    from crane_dynamics.io import atomic_write_bytes

    lines = [
        "# CRANE: reproduction of *DDPG with Constraints for Gait Optimisation of Biped Robots*",
        "",
        f"Mode: {'quick (small budgets)' if quick else 'full'}. Every number below is in `results.json`; "
        "each experiment's own file is under `results/`. Joint errors are reported in degrees and radians "
        "(the paper does not state its unit).",
        "",
    ]
    for exp in EXPERIMENTS:
        if exp.name not in collected:
            continue
        payload = collected[exp.name]
        lines += [
            f"## {exp.title}",
            "",
            exp.report(payload["results"]),
            "",
            f"*(wall time {payload['wall_time_s']:.1f} s)*",
            "",
        ]
    atomic_write_bytes(out / "REPORT.md", "\n".join(lines).encode())
    write_json(out / "results.json", {name: p["results"] for name, p in collected.items()})
