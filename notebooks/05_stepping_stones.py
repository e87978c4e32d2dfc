# %% [markdown]
# # 05 — Stepping stones: HF vs HFCDDPG (paper §4.4, Table 4, Fig. 14 and 16)
#
# CRANE crosses 14 stones 10 cm wide (the first at x = 1.5 m, after the start-up and a step-length ramp on
# a start platform) spaced 0.2 / 0.23 / 0.3 / 0.4 m, once with the HF joint controller alone and once with
# HFCDDPG (HF tracking the swing-leg references corrected by the four shipped CDDPG quadrant correctors,
# `crane_rl.walking.hfcddpg`) — the table also has HFCDDPG-CL, HF with the residual trained in the closed-loop
# walk (`crane_rl.walking.residual`, not in the paper); then stones with seeded random spacings (0.2–0.32 m) and heights (±0.02 m). The
# table is `crane reproduce`'s Table 4 section (`crane_rl.experiments.reproduce.walk_comparison` and
# `report_walk_table`); the plots show target vs achieved footholds of one seeded run per spacing and
# controller. A foothold more than 2 cm from its target (or off its stone) counts as misplaced.
#
# Quick by default (unset or `CRANE_QUICK=1`): the 0.4 m spacing only, one seed × 12 touchdowns per cell (the start-up, the ramp and the first stones; a smoke
# run, too few seeds and stones to compare the controllers); `CRANE_QUICK=0`: 5 seeds × 20 touchdowns.
# The grid runs on 2 worker processes.

# %%
import os
import tempfile
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from crane_rl.experiments.executors import LocalProcessExecutor
from crane_rl.experiments.reproduce import Context, walk_comparison
from crane_rl.report.paper import PAPER_SAME
from crane_rl.report.plots import plot_footholds
from crane_rl.report.sections import report_walk_table
from crane_rl.walking.walks import WalkSpec, simulate_walk

QUICK = os.environ.get("CRANE_QUICK", "1") != "0"  # the notebooks' one rule (README)
SPACINGS_M = [0.4] if QUICK else [0.2, 0.23, 0.3, 0.4]
CONTROLLERS = ("hf", "hfcddpg")
ctx = Context(
    out=Path(tempfile.mkdtemp(prefix="crane_nb05_")),
    quick=QUICK,
    executor=LocalProcessExecutor(max_workers=2),
    seeds=[0] if QUICK else [0, 1, 2, 3, 4],
)

# %% [markdown]
# ## Table 4: joint tracking errors and SAME
# Every (spacing, controller, seed) run is independent: `walk_comparison` runs the grid on the executor and
# summarises it per cell (mean ± SD of `q_ref − q` per joint, averaged over seeds; SAME = Σ_j |ME_j|).

# %%
t0 = time.perf_counter()
table = walk_comparison(ctx, "stones", SPACINGS_M, "step_length_m")
print(
    f"{sum(len(runs) for c in table['runs'].values() for runs in c.values())} runs in {time.perf_counter() - t0:.1f} s"
)
display(Markdown(report_walk_table(table, PAPER_SAME["stones"], "step length [m]")))

# %% [markdown]
# ## Our SAME next to the paper's
# The paper does not give SAME's unit; its values are printed as they are, next to ours in degrees and
# radians. The ratio HFCDDPG / HF compares the size of the improvement independently of the unit.

# %%


def fmt_paper(value: float | None) -> str:
    """A paper number, or a dash where the paper has none."""
    return "—" if value is None else f"{value:.4f}"


rows = []
for value, by_ctrl in table["summary"].items():
    ours = {c: by_ctrl[c]["same_deg"][0] for c in CONTROLLERS}
    ours_rad = {c: by_ctrl[c]["same_rad"] for c in CONTROLLERS}
    paper = {c: PAPER_SAME["stones"][c].get(float(value)) for c in CONTROLLERS}
    paper_ratio = "—" if None in paper.values() else f"{paper['hfcddpg'] / paper['hf']:.3f}"
    rows.append(
        f"| {value} | {ours['hf']:.3f}° ({ours_rad['hf']:.4f} rad) | {fmt_paper(paper['hf'])} "
        f"| {ours['hfcddpg']:.3f}° ({ours_rad['hfcddpg']:.4f} rad) | {fmt_paper(paper['hfcddpg'])} "
        f"| {ours['hfcddpg'] / ours['hf']:.3f} | {paper_ratio} "
        f"| {100 * by_ctrl['hf']['misplaced_fraction']:.0f}% / {100 * by_ctrl['hfcddpg']['misplaced_fraction']:.0f}% |"
    )
display(
    Markdown(
        "| step length [m] | HF SAME (ours) | HF SAME (paper) | HFCDDPG SAME (ours) | HFCDDPG SAME (paper) "
        "| ratio HFCDDPG/HF (ours) | ratio (paper) | misplaced HF / HFCDDPG (paper ≈ 30% / ≈ 0%) |\n"
        "|---|---|---|---|---|---|---|---|\n" + "\n".join(rows)
    )
)

# %% [markdown]
# ## Foot placement, target vs achieved (Fig. 14 style)
# Seed 0 of each cell, rerun in this process to get its foothold table (the simulation is deterministic:
# its SAME must equal the table's seed-0 run).


# %%
def foothold_run(spec: WalkSpec, ax, label: str) -> dict:
    """Simulate ``spec``, draw its footholds on ``ax``; returns the run's metrics."""
    run = simulate_walk(spec)
    tab = run.controller.foothold_table()
    m = run.metrics
    plot_footholds(
        ax,
        run.terrain,
        tab["target_xz"],
        tab["achieved_xz"],
        run.controller.config.footholds.tolerance_m,
        title=(
            f"{label} / {spec.controller.upper()}: {'walked' if m['success'] else m['termination']}\n"
            f"foothold |err| {100 * m['foothold_mean_abs_error_m']:.1f} cm, "
            f"misplaced {100 * m['misplaced_fraction']:.0f}%"
        ),
    )
    return m


t0 = time.perf_counter()
fig, axes = plt.subplots(
    len(SPACINGS_M), 2, figsize=(13, 3.2 * len(SPACINGS_M)), constrained_layout=True, squeeze=False
)
for row, spacing in enumerate(SPACINGS_M):
    for col, ctrl in enumerate(CONTROLLERS):
        spec = WalkSpec(
            terrain="stones",
            step_length_m=spacing,
            controller=ctrl,
            seed=0,
            steps=table["steps"],
            init_noise_rad=table["init_noise_rad"],
        )
        m = foothold_run(spec, axes[row, col], f"stones {spacing} m")
        seed0 = next(r for r in table["runs"][f"{spacing}"][ctrl] if r["seed"] == 0)
        assert np.isclose(m["same_deg"], seed0["same_deg"], rtol=0, atol=1e-9), (m["same_deg"], seed0)
print(f"plot runs in {time.perf_counter() - t0:.1f} s")
plt.show()

# %% [markdown]
# ## Random stones (Fig. 16 style)
# One seeded layout (seed 0: spacings uniform in [0.2, 0.32] m, heights uniform in ±0.02 m), both
# controllers on the same stones.

# %%
fig, axes = plt.subplots(1, 2, figsize=(13, 3.4), constrained_layout=True)
random_rows = []
for col, ctrl in enumerate(CONTROLLERS):
    spec = WalkSpec(
        terrain="random-stones",
        controller=ctrl,
        seed=0,
        steps=table["steps"],
        init_noise_rad=table["init_noise_rad"],
    )
    m = foothold_run(spec, axes[col], "random stones (seed 0)")
    random_rows.append(
        f"| {ctrl.upper()} | {'yes' if m['success'] else m['termination']} | {m['same_deg']:.3f} "
        f"| {100 * m['foothold_mean_abs_error_m']:.2f} | {100 * m['misplaced_fraction']:.0f}% |"
    )
plt.show()
display(
    Markdown(
        "| controller | walked | SAME [deg] | foothold mean abs error [cm] | misplaced |\n|---|---|---|---|---|\n"
        + "\n".join(random_rows)
    )
)

# %% [markdown]
# ## Reading the results
# Both controllers use the same planner, swing trajectory and IK; HFCDDPG only adds the corrector's
# bounded increment (|Δ| ≤ 0.05 rad, inside the joint limits) to the swing-leg references. The paper
# reports a lower SAME for HFCDDPG at every spacing and about 30% misplaced footholds for HF against about
# none for HFCDDPG; the tables above state how far that holds here. A run that ends early shows `**no**`
# under *walked* and its reason in the plot title (its SAME then covers only the steps it took). The quick mode (one seed, 12
# touchdowns) is too small to judge it — run with `CRANE_QUICK=0` (5 seeds × 20 steps) or `crane
# reproduce` for the numbers.
