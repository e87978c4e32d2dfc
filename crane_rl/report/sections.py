"""The reproduction's report: one markdown section per experiment beside the paper's numbers, and the
files ``REPORT.md`` / ``results.json`` (:func:`write_report`). Each section renders the results dict its
experiment's run wrote (:mod:`crane_rl.experiments.reproduce`); nothing here runs an experiment.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from crane_dynamics.events import reason_text
from crane_dynamics.io import write_json
from crane_rl.report.paper import (
    PAPER_FIGURES,
    PAPER_JOINT_ERRORS,
    PAPER_RATIOS,
    PAPER_SAME,
    TABLE_CONTROLLERS,
)


@dataclass(frozen=True)
class Section:
    """A report section: its heading and ``render(results) -> markdown``."""

    title: str
    render: Callable[[dict], str]


def md_table(header: list[str], rows: list[list]) -> str:
    """A markdown table."""

    import re

    def escape(text: str) -> str:
        # A "|" inside a cell ("mean |e|", a slip's "|f_x|") would split it: escaped, once.
        return re.sub(r"(?<!\\)\|", r"\\|", text)

    def fmt(v) -> str:
        if isinstance(v, float):
            return f"{v:.4g}"
        return "—" if v is None else escape(str(v))

    lines = ["| " + " | ".join(escape(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def figure(path: str, caption: str, alt: str = "figure") -> str:
    """A figure and its caption below it (italic), as markdown."""
    return f"\n\n![{alt}]({path})\n\n*{caption}*\n"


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
        + figure(
            r["figure"],
            "Fig. 3 (left) — joint angular velocities under the direct inverse kinematics method; Fig. 4 "
            "(right) — the same target under damped least squares: the swing knee is driven straight (0°), "
            "where the Jacobian is singular.",
            "Fig. 3 and Fig. 4",
        )
    )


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
    limit = r.get("limit_deg", 100.0)
    return (
        f"Paper (Fig. 5–6): unconstrained, the target knee angle exceeds the 100° safety limit; with its "
        f"Φ(q) constraint it stays inside. Here the target needs {r['required_knee_deg']:.1f}°. Max "
        "violation: the largest excursion past a limit during the run (it can exceed the final "
        "one).\n\n"
        + md_table(["method", "final knee [deg]", "max violation [rad]", "holds the limit"], rows)
        + figure(
            r["figure"],
            f"Fig. 5 (left) — the target knee angle q4 without a working constraint: plain DLS (blue, "
            f"dashed) settles on the unconstrained solution above the {limit:.0f}° limit, and DLS with eq. "
            "10's Φ(q) as written (orange, thin) chatters over it. Fig. 6 (right) — the methods that hold "
            f"the limit, zoomed on {limit:.0f}°: they lie on top of each other, one marker each.",
            "Fig. 5 and Fig. 6",
        )
    )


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
                row.get("solver_failures", 0),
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
                    "solver failures",
                ],
                rows,
            )
        )
    return (
        "Not in the paper: the same targets for every method, and pink as the external peer.\n\n"
        + "\n\n".join(parts)
    )


def report_walk_flat(r: dict) -> str:
    periodic = r["convergence"]["last"] is not None and r["convergence"]["last"] < 1e-3
    lines = (
        f"Baseline PD gait (time-based references) from a standing start: success {r['success']}, "
        f"{r['steps']} steps, {r['distance_m']:.2f} m at {r['mean_speed_mps']:.2f} m/s; last 10 steps: step "
        f"{r['step_length_m']['last10_mean']:.3f} ± {r['step_length_m']['last10_std']:.4f} m, period "
        f"{r['period_s']['last10_mean']:.3f} s; step-to-step change of the post-impact state at the last "
        f"step {r['convergence']['last']:.1e} ({'a periodic gait' if periodic else 'not yet periodic'}). "
        f"Files: `{r['folder']}/`.\n\n### Walks of the paper's chain, and their 3-D replays\n\n"
        "One walk per terrain with the paper's chain (the paper's walking pictures, Fig. 10, 13 and 15): "
        "its stick figures, and a self-contained meshcat replay page (open in any browser, no server), "
        "with the walk's foot placements and joint tracking errors.\n"
    )
    for rep in r.get("replays", []):
        lines += replay_text(rep)
    return lines + "\n"


def replay_text(rep: dict) -> str:
    """One replay in words: terrain and its parameter, seed, controller and how the walk ended."""
    if "terrain" not in rep:  # results written before the replays said what they are
        outcome = "walked all its steps" if rep["success"] else "did not walk all its steps"
        return f"\n- [{rep['name']}]({rep['html']}): {outcome}. ![footholds]({rep['footholds']})"
    params = rep.get("parameters") or {}
    terrain = {
        "stairs": f"stairs up and down, riser {params.get('height_m')} m",
        "stones": f"uniform stepping stones, spacing {params.get('step_length_m')} m",
        "random-stones": f"non-uniform stepping stones, height amplitude {params.get('height_m')} m "
        f"(the stone layout of seed {rep['seed']})",
    }.get(rep["terrain"], rep["terrain"])
    outcome = (
        f"walked all {rep['steps']} steps"
        if rep["success"]
        else f"stopped after {rep['steps']} of {rep['steps_requested']} steps: {rep['outcome']}"
    )
    caption = (
        f"{rep['paper_figure']} — {terrain}; controller {rep['controller'].upper()}, seed {rep['seed']}: "
        f"{outcome}."
    )
    text = (
        f"\n#### {rep['paper_figure']}: {terrain.split(',')[0].split(' (')[0]}, {rep['controller'].upper()}\n"
    )
    if rep.get("snapshots"):
        text += figure(rep["snapshots"], f"{caption} The robot at evenly spaced instants, later ones darker.")
    text += (
        f"\n[3-D replay]({rep['html']}) · [foot placements]({rep['footholds']}) · "
        f"[joint tracking errors]({rep['joint_errors']})\n"
        if rep.get("joint_errors")
        else f"\n[3-D replay]({rep['html']}) · [foot placements]({rep['footholds']})\n"
    )
    return text


def report_training(r: dict) -> str:
    rows = []
    for state, row in sorted(r["aggregate"].items()):
        c, d = row["cddpg_steps_to_converge"], row["ddpg_steps_to_converge"]
        rows.append(
            [
                state,
                PAPER_RATIOS[int(state)],
                f"{row['ratio'][0]:.2f} ± {row['ratio'][1]:.2f}",
                f"{c[0]:.0f} ± {c[1]:.0f}",
                f"{d[0]:.0f} ± {d[1]:.0f} ({row['ddpg_censored']} never)",
                f"{row['cddpg_max_reward'][0]:.2f} / {row['ddpg_max_reward'][0]:.2f}",
                sum(row["cddpg_violations"]),
                sum(row["ddpg_violations"]),
            ]
        )
    return (
        f"{len(r['seeds'])} seeds per state and method, {r['env_steps_per_run']} env steps per run. "
        f"Converged: {r['convergence_definition']}. A run that never converges counts with its whole budget, "
        "so the ratio is a lower bound whenever DDPG runs are censored.\n\n"
        + md_table(
            [
                "state",
                "paper ratio",
                "ratio DDPG/CDDPG (mean ± SD)",
                "CDDPG steps",
                "DDPG steps",
                "max reward C / D",
                "violations C",
                "violations D",
            ],
            rows,
        )
        + training_figures(r)
    )


def training_figures(r: dict) -> str:
    """The §4.2 figures with their captions (older results: the figures without)."""
    figs = r.get("figures")
    if isinstance(figs, list):
        return "".join(f"\n\n![training]({f})" for f in figs) + "\n"
    budget = r["env_steps_per_run"]
    plateau = [
        row["plateau_ratio"][0] for row in r["aggregate"].values() if row.get("plateau_ratio") is not None
    ]
    plateau_text = (
        f" To each run's own plateau instead (where its curve flattens, whatever its level) the ratio is "
        f"{min(plateau):.2f}–{max(plateau):.2f}: "
        + (
            "DDPG reaches its own, lower, plateau first in some states, as the top row shows; C3 asks "
            "which one gets to 0.9 of the optimum and stays."
            if min(plateau) < 1.0
            else "the same order."
        )
        if plateau
        else ""
    )
    parts = [
        figure(
            figs["fig7_rewards"],
            "Fig. 7 — rewards for the four training states (top: episode reward, the paper's figure; bottom: "
            "the same runs' return normalised by the optimal policy's return from the same start). Mean "
            "over seeds (line) and min–max (band). **C3 reads the bottom row:** a run has converged at the "
            "first step from which its 10-episode average stays above the dashed 0.9 line to the end "
            "(a tick per run); a curve that flattens below the line has not converged, however early it "
            f"flattens.{plateau_text}",
            "Fig. 7",
        ),
        figure(
            figs["fig7_convergence"],
            "Fig. 7, the paper's ratios — left: each run's steps to converge (CDDPG blue, DDPG red, seeds in "
            f"order); a hatched bar at the budget ({budget} steps) is a run that did not converge within "
            "budget. Right: DDPG's steps / CDDPG's per state, mean ± SD over seeds, each seed a dot, a "
            "hollow triangle where one of its runs did not converge (its budget counted: the ratio is a "
            "bound, not a measurement); red stars: the paper's 1.5 / 2.5 / 2 / 2.",
            "Fig. 7 ratios",
        ),
        figure(
            figs["fig8_ddpg"],
            "Fig. 8 — training of DDPG under the conventional constraint (an episode ends at its first "
            "violation), panels (a)–(d) for states 1–4. Top: each seed's training curve (normalised return, "
            "10-episode average; dashed: C3's 0.9). Bottom: the state transitions — the (hip solid, knee "
            "dashed) joint-angle deviation [deg] that seed's trained policy passes through from the state's "
            "largest initial deviation over one 30-step episode; dotted: the deviation limits; red ×: a step "
            "that would have crossed them. The paper plots the states over its training steps; we plot the "
            "final policies' transitions (the training run keeps no state log).",
            "Fig. 8",
        ),
        figure(
            figs["fig9_cddpg"],
            "Fig. 9 — the same for CDDPG with the constraint layer (its increments are clipped inside the "
            "limits before they are applied, so no step crosses them).",
            "Fig. 9",
        ),
        figure(
            figs["c4_violations"],
            "Not a figure of the paper (claim C4) — constraint violations during training: each run's "
            "cumulative count against the environment step, per training state; a violation is a training "
            "step whose action would take the deviation past its limits. CDDPG (blue, dashed, thick) stays "
            "at zero; DDPG (red): each violation ends its episode.",
            "constraint violations",
        ),
    ]
    return "".join(parts)


def pct(value: float | None, fmt: str, suffix: str) -> str:
    """``100 * value`` formatted, or a dash when the value is missing."""
    return "—" if value is None else f"{100 * value:{fmt}}{suffix}"


def walked_text(cell: dict) -> str:
    """ "all", or how many runs walked and how the others ended, in words with the code (e.g. "**no**
    (3/5 walked; 2 × the touchdown was not physical (invalid_impact))")."""
    if cell["all_walked"]:
        return "all"
    if "walked_runs" not in cell:
        return "**no**"
    ends = "; ".join(
        f"{n} × {reason_text(kind, short=True)}" for kind, n in sorted(cell.get("terminations", {}).items())
    )
    return f"**no** ({cell['walked_runs']}/{cell['n_runs']} walked" + (f"; {ends})" if ends else ")")


def how_runs_ended(r: dict, unit: str = "parameter [m]") -> str:
    """Every run of a table that did not walk all its steps, and why, in words with the code."""
    lines = []
    for value, by_ctrl in r.get("runs", {}).items():
        for ctrl in [c for c in TABLE_CONTROLLERS if c in by_ctrl]:
            for run in by_ctrl[ctrl]:
                if run["success"]:
                    continue
                why = (
                    "ran out of steps before the end of the terrain"
                    if run["termination"] == "steps_done"
                    else run.get("termination_text") or reason_text(run["termination"])
                )
                lines.append(
                    f"- {unit.split(' [')[0]} {value} m, {ctrl.upper()}, seed {run['seed']}: stopped after "
                    f"{run['steps']} of {r.get('steps', '?')} steps — {why}."
                )
    if not lines:
        return ""
    return "\n\nRuns that did not walk all their steps:\n\n" + "\n".join(lines)


def report_walk_table(r: dict, paper: dict, unit: str) -> str:
    header = [
        f"{unit}",
        "controller",
        "walked",
        "q1 ME ± SD [deg]",
        "q2",
        "q3",
        "q4",
        "SAME [deg] (± over seeds)",
        "SAME [rad]",
        "paper SAME",
        "foothold mean abs error [cm]",
        "misplaced",
        "paper misplaced",
    ]
    rows = []
    for value, by_ctrl in r["summary"].items():
        for ctrl in [c for c in TABLE_CONTROLLERS if c in by_ctrl]:
            c = by_ctrl[ctrl]
            paper_same = paper[ctrl].get(float(value)) if ctrl in paper else None
            rows.append(
                [
                    value,
                    ctrl.upper(),
                    walked_text(c),
                    *[
                        "—"
                        if c["joint_mean_deg"][j][0] is None
                        else f"{c['joint_mean_deg'][j][0]:.2f} ± {c['joint_mean_deg'][j][1]:.2f}"
                        for j in ("q1", "q2", "q3", "q4")
                    ],
                    "—" if c["same_deg"][0] is None else f"{c['same_deg'][0]:.3f} ± {c['same_deg'][1]:.3f}",
                    c["same_rad"],
                    paper_same,
                    pct(c["foothold_mean_abs_error_m"], ".2f", ""),
                    pct(c["misplaced_fraction"], ".0f", "%"),
                    {"hf": "≈ 30%", "hfcddpg": "≈ 0%"}.get(ctrl, "—")
                    if r["terrain"] in ("stones", "random-stones")
                    else "—",
                ]
            )

    def lower_same(ctrl: str) -> str:
        # SAME is compared only where both walked every run: a cell one of them fell in (or that nobody
        # walks) has SAME over a different, shorter walk and is counted apart.
        cells = [c for c in r["summary"].values() if ctrl in c and "hf" in c]
        both = [c for c in cells if c[ctrl]["all_walked"] and c["hf"]["all_walked"]]
        better = sum(
            None not in (c[ctrl]["same_deg"][0], c["hf"]["same_deg"][0])
            and c[ctrl]["same_deg"][0] < c["hf"]["same_deg"][0]
            for c in both
        )
        walked = sum(c[ctrl]["all_walked"] for c in cells)
        nobody = sum(not c[ctrl]["all_walked"] and not c["hf"]["all_walked"] for c in cells)
        text = (
            f"{ctrl.upper()}: lower SAME than HF in {better} of the {len(both)} cells both walked in every "
            f"run; it walked every run in {walked} of {len(cells)} cells"
        )
        if len(both) < len(cells):
            text += f" (not compared: {len(cells) - len(both)}"
            text += f", of which neither walked every run: {nobody})" if nobody else ")"
        return text

    verdicts = "; ".join(lower_same(c) for c in TABLE_CONTROLLERS[1:])
    all_cells = [c for by_ctrl in r["summary"].values() for c in by_ctrl.values()]
    if all("physical_runs" in c for c in all_cells):
        physical = sum(c["physical_runs"] for c in all_cells)
        total = sum(c["n_runs"] for c in all_cells)
        forces = [c["min_normal_force_n"] for c in all_cells if c["min_normal_force_n"] is not None]
        stopped = r.get("physics_checks") == "stop"
        frictional = r.get("contact_model") == "frictional"
        runs = [
            run
            for by_ctrl in r.get("runs", {}).values()
            for cell_runs in by_ctrl.values()
            for run in cell_runs
        ]
        double = sum(run.get("double_support_time_s") or 0.0 for run in runs)
        slid = sum(sum(run.get("slip_distance_m") or [0.0]) for run in runs)
        contact = (
            f" **Contact: {physical} of {total} runs physical** (no foot force outside its cone, no joint "
            f"past its position or speed limit); smallest normal force {min(forces):.0f} N"
            + (
                ". The frictional contact model: each foot sticks, slides or lifts as the forces ask, and a"
                " run ends only by a fall (a joint over its speed limit makes a run not physical); over"
                " these runs "
                f"{double:.3f} s of double support and {1000 * slid:.1f} mm of sliding."
                if frictional
                else ". The simulator ended each run at its first pull, slip or over-speed (a fall)."
                if stopped
                else (
                    ": these walks are measured on a stance foot that pulls on the ground (the "
                    'documentation\'s simulator page, docs/simulator.md, "Contact models").'
                    if physical < total
                    else "."
                )
            )
            if forces
            else ""
        )
    else:
        contact = " Contact not measured in these (older) results."
    policy = r.get("residual_policy") or {}
    where = f"`{policy['path']}`" if policy.get("path") else "the shipped `crane_rl/data/residual_policy.pt`"
    provenance = (
        f"{where}, `crane train-residual --seed {policy.get('seed')} "
        f"--decisions {policy.get('total_decisions')}`, trained on the terrains of Tables 3 and 4 "
        "and flat ground with other start seeds"
    )
    return (
        f"{len(r['seeds'])} seeds × {r['steps']} steps per cell (seeded start-pose perturbation, std "
        f"{r['init_noise_rad']} rad). ME ± SD: mean and SD of the tracking error q_ref − q over a run, "
        "averaged over seeds; SAME = sum over joints of |ME|. The paper does not state its unit: our SAME "
        "is given in degrees and radians; its numbers are printed as they are. Misplaced: foothold error "
        "above 2 cm or off the intended support. HFCDDPG: the paper's offline deviation corrector; "
        "HFCDDPG-CL: the residual trained in the closed-loop walk (not in the paper; "
        f"{provenance}). "
        f"{verdicts}.{contact}\n\n"
        + md_table(header, rows)
        + how_runs_ended(r, unit)
        + foothold_step_table(r, unit)
        + paper_joint_table(r)
        + walk_table_figures(r)
        + "\n"
    )


def walk_table_figures(r: dict) -> str:
    """A walking table's figures with their captions (older results: the foothold figures without)."""
    if "figures" in r:
        return "".join(figure(f["file"], f["caption"], f.get("paper_figure", "figure")) for f in r["figures"])
    return "".join(f"\n\n![footholds]({f})" for f in r.get("foothold_figures", []))


def foothold_step_table(r: dict, unit: str) -> str:
    """The tracking error over the foothold steps alone (where the correctors act), SAME there and the
    sum of the mean |error| (no sign cancellation between parts of a run); empty for older results."""
    rows = []
    for value, by_ctrl in r["summary"].items():
        for ctrl in [c for c in TABLE_CONTROLLERS if c in by_ctrl]:
            cell = by_ctrl[ctrl]
            if cell.get("mae_foothold_deg") is None:
                continue
            rows.append(
                [
                    value,
                    ctrl.upper(),
                    f"{cell['same_foothold_deg']:.3f}",
                    f"{cell['mae_foothold_deg']:.3f}",
                ]
            )
    if not rows:
        return ""
    return (
        "\n\nThe same runs over their foothold steps alone (the start-up steps, the same timed gait for "
        "every controller, left out). SAME sums signed means, which can cancel between the start-up and "
        "the foothold steps; Σ mean |e| cannot.\n\n"
        + md_table(
            [unit, "controller", "SAME, foothold steps [deg]", "Σ mean |e|, foothold steps [deg]"], rows
        )
    )


def paper_joint_table(r: dict) -> str:
    """Our per-joint ME ± SD beside the paper's (Tables 3 / 4) where the paper has the cell, with the
    reading of its unit and the gap."""
    paper = PAPER_JOINT_ERRORS.get(r["terrain"])
    if paper is None:
        return ""
    rows, ratios = [], []
    for value, by_ctrl in r["summary"].items():
        for ctrl in ("hf", "hfcddpg"):
            theirs = paper[ctrl].get(float(value))
            ours = by_ctrl.get(ctrl)
            if theirs is None or ours is None:
                continue
            cells = []
            for j in ("q1", "q2", "q3", "q4"):
                me, sd = ours["joint_mean_deg"][j]
                mine = "—" if me is None else f"{me:+.3f} ± {sd:.3f}"
                cells.append(f"{mine} / {theirs[j][0]:+.4f} ± {theirs[j][1]:.4f}")
            paper_same = sum(abs(theirs[j][0]) for j in theirs)
            same = ours["same_deg"][0]
            if same is not None:
                ratios.append(paper_same / same)
            rows.append(
                [value, ctrl.upper(), *cells, f"{'—' if same is None else f'{same:.3f}'} / {paper_same:.4f}"]
            )
    sd_ratios = [
        ours["joint_mean_deg"][j][1] / theirs[j][1]
        for value, by_ctrl in r["summary"].items()
        for ctrl in ("hf", "hfcddpg")
        if (theirs := paper[ctrl].get(float(value))) is not None and (ours := by_ctrl.get(ctrl)) is not None
        for j in ("q1", "q2", "q3", "q4")
        if ours["joint_mean_deg"][j][1] is not None
    ]
    gap = (
        f" Read so, the paper's SAME is {min(ratios):.2f}–{max(ratios):.2f}× ours in these cells and our SDs "
        f"are {min(sd_ratios):.0f}–{max(sd_ratios):.0f}× the paper's."
        if ratios and sd_ratios
        else ""
    )
    return (
        "\n\nPer joint, ours [deg] / the paper's (Table 3 / 4, as printed). **Reading of the paper's unit:** "
        "degrees: in radians its mean errors would reach 27° and its SDs 20°, not the tracking of a robot "
        "that walks the terrain, while in degrees its mean errors are of the size of ours (hundredths to "
        f"tenths of a degree).{gap} Its controller gains, reference trajectories and simulator are not "
        "given, so the gap cannot be put down to one cause.\n\n"
        + md_table(
            [
                r.get("parameter", "parameter"),
                "controller",
                "q1 ours / paper",
                "q2",
                "q3",
                "q4",
                "SAME ours / paper",
            ],
            rows,
        )
        + "\n"
    )


# -- crane against MuJoCo ----------------------------------------------------------------------------------
def _cell_text(terrain: str, parameter: str | None, value) -> str:
    """``stairs, riser 0.03 m`` / ``uniform stones, spacing 0.3 m`` / ``flat ground``."""
    name = {"stairs": "stairs", "stones": "uniform stones", "random-stones": "non-uniform stones"}.get(
        terrain, "flat ground" if terrain == "flat" else terrain
    )
    if parameter is None:
        return name
    what = {"stairs": "riser", "stones": "spacing", "random-stones": "height amplitude"}.get(
        terrain, parameter.removesuffix("_m").replace("_", " ")
    )
    return f"{name}, {what} {value:g} m"


def _engine_outcome(record: dict, steps: int) -> str:
    """``walked all 20 steps`` / ``stopped after 7 of 20 steps: <reason>``."""
    if record["success"]:
        return f"walked all {record['steps']} steps"
    return f"stopped after {record['steps']} of {steps} steps: {record['reason']}"


def _n(value, fmt: str, scale: float = 1.0, unit: str = "") -> str:
    return "—" if value is None else f"{value * scale:{fmt}}{unit}"


def _stance_pair(a: dict | None, b: dict | None, key: str, fmt: str, unit: str) -> str:
    """crane's and MuJoCo's value of one stance-phase figure, ``x / y unit``."""
    return f"{_n(a and a[key], fmt)} / {_n(b and b[key], fmt)} {unit}"


def cross_engine_run_text(run: dict, r: dict) -> str:
    """One run both engines do not walk alike, in words, with the figures that explain it (all from the
    two runs' data, :func:`crane_rl.experiments.cross_engine.compare_runs`)."""
    cmp, crane, mujoco = run["comparison"], run["crane"], run["mujoco"]
    steps = max(r["steps"])
    tolerance_cm = 100 * r["divergence_m"]
    head = (
        f"- **{_cell_text(run['terrain'], run['parameter'], run['value'])}, {run['controller'].upper()}, "
        f"seed {run['seed']}** — crane {_engine_outcome(crane, steps)}; MuJoCo "
        f"{_engine_outcome(mujoco, steps)}."
    )
    lines = [head]
    div = cmp["divergence"]
    if div["touchdown"] is None:
        lines.append(
            f"  - Footholds: every one of the {div['compared']} touchdowns both runs made within "
            f"{tolerance_cm:g} cm of each other (largest gap {100 * div['largest_m']:.1f} cm)."
        )
    else:
        k = div["touchdown"]
        before = f"within {tolerance_cm:g} cm of each other up to touchdown {k - 1}; " if k > 1 else ""
        if div["difference_m"] is None:
            lands = "crane" if len(crane["touchdown_x_m"]) >= k else "MuJoCo"
            there = f"at touchdown {k} only {lands} lands"
        else:
            gap = div["difference_m"]  # crane − MuJoCo
            there = (
                f"at touchdown {k} MuJoCo's foot lands {100 * abs(gap):.1f} cm "
                f"{'behind' if gap > 0 else 'ahead of'} crane's"
            )
        lines.append(f"  - Footholds: {before}{there}.")
    mu = r["friction_mu"]
    for engine, stop in cmp["stops"].items():
        a, b = stop["crane"], stop["mujoco"]
        who = "crane" if engine == "crane" else "MuJoCo"
        lines.append(
            f"  - The stance {who} stopped in (after touchdown {stop['after_touchdown']}), crane / MuJoCo: "
            f"stance foot's smallest normal force {_stance_pair(a, b, 'min_normal_force_n', '.1f', 'N')}; "
            f"largest friction ratio {_stance_pair(a, b, 'max_friction_ratio', '.2f', '')}(μ = {mu:g}) at "
            f"a normal force of {_stance_pair(a, b, 'ratio_force_n', '.1f', 'N')}; slid "
            f"{_stance_pair(a, b, 'slid_mm', '.1f', 'mm')} along the ground; in the air "
            f"{_stance_pair(a, b, 'air_ms', '.0f', 'ms')}."
        )
    for engine, sep in cmp.get("separations", {}).items():
        who, other = ("crane", "MuJoCo") if engine == "crane" else ("MuJoCo", "crane")
        lines.append(
            f"  - {who}'s stance foot first left the ground in the stance after touchdown "
            f"{sep['after_touchdown']} ({sep['air_ms']:.0f} ms in the air; {sep['phases']} stance"
            f"{'s' if sep['phases'] != 1 else ''} with a lift in all), where {other}'s smallest normal "
            f"force was {_n(sep['other_min_normal_force_n'], '.1f', unit=' N')}."
        )
    floor = cmp["floor_n"]
    if floor.get("crane") and floor.get("mujoco"):
        lines.append(
            "  - Each stance's smallest normal force over the stances both ran (the first, from standing, "
            f"left out): crane {floor['crane'][0]:.1f}–{floor['crane'][1]:.1f} N, MuJoCo "
            f"{floor['mujoco'][0]:.1f}–{floor['mujoco'][1]:.1f} N."
        )
    lines.append(
        f"  - Over each whole run, crane / MuJoCo: physical {'yes' if crane['physical'] else 'no'} / "
        f"{'yes' if mujoco['physical'] else 'no'}; smallest normal force "
        f"{_n(crane['min_normal_force_n'], '.1f')} / {_n(mujoco['min_normal_force_n'], '.1f')} N; largest "
        f"friction ratio {_n(crane['max_friction_ratio'], '.2f')} / {_n(mujoco['max_friction_ratio'], '.2f')}"
        f"; torque reversals in {_n(crane['torque_reversal_share'], '.2f', 100, '%')} / "
        f"{_n(mujoco['torque_reversal_share'], '.2f', 100, '%')} of the control periods."
    )
    return "\n".join(lines)


def _walked_of(walked: int, runs: int) -> str:
    """``yes`` (every run walked), ``**no**`` (none) or ``**k/n**``."""
    return "yes" if walked == runs else ("**no**" if walked == 0 else f"**{walked}/{runs}**")


def report_cross_engine(r: dict) -> str:
    """The cross-engine check: outcome counts, how close the runs both engines walk are, a row per cell
    and controller, and every run the engines do not walk alike with the figures that explain it."""
    if r.get("skipped"):
        return f"Skipped: {r['skipped']}."
    mj = r["mujoco"]
    steps = ", ".join(str(n) for n in r["steps"])
    settings = (
        f"{1e3 * mj['timestep_s']:g} ms steps, `{mj['integrator']}`, {mj['cone']} friction cone, contact "
        f"time constant {1e3 * mj['solref_timeconst_s']:g} ms with damping ratio {mj['solref_dampratio']:g}"
    )
    if r["quick"]:
        cells = sorted({_cell_text(run["terrain"], run["parameter"], run["value"]) for run in r["runs"]})
        scope = (
            f"Quick mode: {', '.join(r['controllers']).upper()} on {'; '.join(cells)}, seed "
            f"{', '.join(sorted({str(run['seed']) for run in r['runs']}))}, {steps} steps (the full mode "
            "walks every run of the walking tables)."
        )
    else:
        scope = (
            "Every run of the walking tables: their cells, controllers "
            f"({', '.join(c.upper() for c in r['controllers'])}) and seeds, {steps} steps."
        )
    s, both = r["summary"], r["summary"]["both_walk"]
    o = s["outcomes"]
    text = (
        "Not in the paper: the walking runs driven by a second physics engine too, MuJoCo "
        "(`crane walk --engine mujoco`: the same walker, terrain and standing start; its robot has "
        f"sphere feet on terrain boxes eroded by their radius; {settings}; friction μ = {r['friction_mu']:g} "
        f"in both; crane's contact model `{r['contact_model']}`). {scope} Of {s['runs']} runs, both engines "
        f"walk all the steps in {o['both walk']}, only crane in {o['crane only']}, only MuJoCo in "
        f"{o['MuJoCo only']} and neither in {o['neither']}."
    )
    if both["runs"]:
        text += (
            f" Where both walk, MuJoCo's mean speed is within {100 * both['speed_difference_max']:.1f}% of "
            f"crane's (median {100 * both['speed_difference_median']:.1f}%), the mean step length within "
            f"{1e3 * both['step_difference_max_m']:.2f} mm, the mean foothold error within "
            f"{_n(both['foothold_error_difference_max_m'], '.2f', 100)} cm, and the touchdowns stay within "
            f"{100 * r['divergence_m']:g} cm of each other at every step in {both['footholds_within']} of "
            f"{both['runs']} runs."
        )
    rows = []
    for c in r["cells"]:
        n = c["runs"]
        rows.append(
            [
                _cell_text(c["terrain"], c["parameter"], c["value"]),
                c["controller"].upper(),
                n,
                _walked_of(c["crane"]["walked"], n),
                _walked_of(c["mujoco"]["walked"], n),
                _n(c["crane"]["mean_speed_mps"], ".3f"),
                _n(c["mujoco"]["mean_speed_mps"], ".3f"),
                _n(c["crane"]["step_length_m"], ".3f"),
                _n(c["mujoco"]["step_length_m"], ".3f"),
                _n(c["crane"]["foothold_mean_abs_error_m"], ".2f", 100),
                _n(c["mujoco"]["foothold_mean_abs_error_m"], ".2f", 100),
                f"{c['footholds_within']}/{n}",
            ]
        )
    table = md_table(
        [
            "cell",
            "controller",
            "runs",
            "walks in crane",
            "walks in MuJoCo",
            "speed crane [m/s]",
            "speed MuJoCo [m/s]",
            "step crane [m]",
            "step MuJoCo [m]",
            "foothold error crane [cm]",
            "foothold error MuJoCo [cm]",
            f"touchdowns within {100 * r['divergence_m']:g} cm",
        ],
        rows,
    )
    apart = [run for run in r["runs"] if run["comparison"]["outcome"] in ("crane only", "MuJoCo only")]
    neither = [run for run in r["runs"] if run["comparison"]["outcome"] == "neither"]
    parts = [
        text,
        "Per cell and controller: runs that walked all their steps in each engine; mean speed, step "
        "length and foothold error over the cell's runs (a run that stopped counted up to its stop); runs "
        "whose touchdowns stayed within "
        f"{100 * r['divergence_m']:g} cm of each other at every step.\n\n" + table,
        "### Where the engines disagree\n\n"
        "A run one engine walks and the other does not, and what the two runs' data show: the touchdown "
        "at which their footholds part, the stance the stopped run ended in as both engines saw it (the "
        "stance foot's smallest normal force, its largest friction ratio |f_x|/f_z and the normal force "
        "there, how far it slid, how long it was in the air), the first stance in which a stance foot "
        "left the ground, and each stance's smallest normal force.\n\n"
        + (
            "\n".join(cross_engine_run_text(run, r) for run in apart)
            if apart
            else "None: every run that walks all its steps in one engine walks them in the other."
        ),
    ]
    if neither:
        parts.append(
            "### Where neither engine walks all the steps\n\n"
            + "\n".join(cross_engine_run_text(run, r) for run in neither)
        )
    return "\n\n".join(parts) + "\n"


SECTIONS: dict[str, Section] = {
    "ik_singularity": Section(
        "§4.1 (1) IK near the singularity (Fig. 3–4)",
        report_ik_singularity,
    ),
    "ik_constraints": Section(
        "§4.1 (2) IK with joint-angle constraints (Fig. 5–6)",
        report_ik_constraints,
    ),
    "ik_benchmark": Section("IK solver comparison", report_ik_benchmark),
    "training": Section("§4.2 Constrained DDPG training (Fig. 7–9)", report_training),
    "walk_flat": Section(
        "Baseline walking on flat ground; the walks of Fig. 10, 13 and 15", report_walk_flat
    ),
    "stairs": Section(
        "§4.3 Up and down stairs (Table 3, Fig. 11–12)",
        lambda r: report_walk_table(r, PAPER_SAME["stairs"], "stair height [m]"),
    ),
    "stones": Section(
        "§4.4 Uniform stepping stones (Table 4, Fig. 14)",
        lambda r: report_walk_table(r, PAPER_SAME["stones"], "step length [m]"),
    ),
    "random_stones": Section(
        "§4.4 Non-uniform stepping stones (Fig. 16)",
        lambda r: (
            "Seeded spacings 0.2–0.32 m and heights within ± the amplitude; one layout per seed "
            "(the paper gives no SAME for this terrain). "
            + report_walk_table(r, {}, "stone height amplitude [m]")
        ),
    ),
    "cross_engine": Section("Crane against MuJoCo: the walking runs in a second engine", report_cross_engine),
}


def _figure_entries(name: str, r: dict) -> list[tuple[list[int], str]]:
    """``(paper figure numbers (empty: not in the paper), path)`` of every figure an experiment's results
    name."""
    import re

    def numbers(label: str | None) -> list[int]:
        if not label or not label.startswith("Fig"):
            return []
        found = [int(n) for n in re.findall(r"\d+", label.split("(")[0])]
        if "–" in label.split("(")[0] and len(found) == 2:  # "Fig. 11–12": a range
            return list(range(found[0], found[1] + 1))
        return found

    if name == "ik_singularity":
        return [([3, 4], r["figure"])]
    if name == "ik_constraints":
        return [([5, 6], r["figure"])]
    if name == "training":
        figs = r.get("figures")
        if isinstance(figs, list):
            return [([7, 8, 9], f) for f in figs]
        which = {"fig7_rewards": [7], "fig7_convergence": [7], "fig8_ddpg": [8], "fig9_cddpg": [9]}
        return [(which.get(k, []), f) for k, f in (figs or {}).items()]
    if name == "walk_flat":
        return [
            (numbers(rep.get("paper_figure")), rep["snapshots"])
            for rep in r.get("replays", [])
            if rep.get("snapshots")
        ]
    if "figures" in r:
        # A per-step error figure covers its paper figure's data, not the figure itself: listed apart.
        return [
            (
                [] if "every seed" in (f.get("paper_figure") or "") else numbers(f.get("paper_figure")),
                f["file"],
            )
            for f in r["figures"]
        ]
    return [([], f) for f in r.get("foothold_figures", [])]


def figure_index(collected: dict[str, dict]) -> str:
    """The paper's figures (Fig. 3–16) and the files of this report that redraw them, and the report's
    figures that are not in the paper."""
    by_number: dict[int, list[tuple[str, str]]] = {}
    extra: list[tuple[str, str]] = []
    for name, payload in collected.items():
        title = SECTIONS[name].title if name in SECTIONS else name
        for numbers, path in _figure_entries(name, payload["results"]):
            if numbers:
                for n in numbers:
                    by_number.setdefault(n, []).append((path, title))
            else:
                extra.append((path, title))
    rows = []
    for n, caption in PAPER_FIGURES.items():
        files = by_number.get(n, [])
        rows.append(
            [
                f"Fig. {n}",
                caption,
                ", ".join(f"[`{Path(p).name}`]({p})" for p, _ in files) or "not in this report",
                "; ".join(sorted({t for _, t in files})) or "—",
            ]
        )
    text = md_table(["paper", "the paper's caption", "redrawn here", "section"], rows)
    if extra:
        text += (
            "\n\nNot figures of the paper: "
            + ", ".join(f"[`{Path(p).name}`]({p}) ({t})" for p, t in extra)
            + "."
        )
    return text + "\n"


def write_report(out: Path, quick: bool, collected: dict[str, dict]) -> None:
    """``REPORT.md`` (the verdicts, then one section per experiment in :data:`SECTIONS` order) and
    ``results.json`` from the experiments' result payloads, both written atomically."""
    from crane_dynamics.io import atomic_write_bytes

    lines = [
        "# CRANE: reproduction of *DDPG with Constraints for Gait Optimisation of Biped Robots*",
        "",
        f"Mode: {'quick (small budgets)' if quick else 'full'}. Every number below is in `results.json`; "
        "each experiment's own file is under `results/`. Joint errors are reported in degrees and radians "
        "(the paper does not state its unit).",
        "",
    ]
    from crane_rl.report.claims import claims_markdown, judge_claims

    claims = judge_claims({name: p["results"] for name, p in collected.items()})
    lines += ["## Verdicts on the paper's claims", "", claims_markdown(claims, quick), ""]
    lines += ["## The paper's figures in this report", "", figure_index(collected), ""]
    for name, section in SECTIONS.items():
        if name not in collected:
            continue
        payload = collected[name]
        lines += [
            f"## {section.title}",
            "",
            section.render(payload["results"]),
            "",
            f"*(wall time {payload['wall_time_s']:.1f} s)*",
            "",
        ]
    atomic_write_bytes(out / "REPORT.md", "\n".join(lines).encode())
    write_json(
        out / "results.json", {"claims": claims, **{name: p["results"] for name, p in collected.items()}}
    )


__all__ = [
    "SECTIONS",
    "Section",
    "md_table",
    "report_cross_engine",
    "report_walk_table",
    "walked_text",
    "write_report",
]
