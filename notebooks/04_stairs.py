# %% [markdown]
# # 04 — Up and down stairs: HF vs HFCDDPG (paper §4.3, Table 3, Fig. 11–12)
#
# CRANE walks 3 steps up, a 2-tread landing and 3 steps down (tread 0.3 m, one footstep per tread) with
# riser heights 0.01 / 0.02 / 0.03 m, once with the HF joint controller alone and once with HFCDDPG (HF
# tracking the swing-leg references corrected by the four shipped CDDPG quadrant correctors,
# `crane_rl.walking.hfcddpg`); the table also has HFCDDPG-CL, HF with the residual trained in the closed-loop walk
# (`crane_rl.walking.residual`, not in the paper). The table is `crane reproduce`'s Table 3 section (`crane_rl.experiments.reproduce.walk_comparison`
# and `report_walk_table`); the plots show target vs achieved footholds of one seeded run per height and
# controller.
#
# Quick by default (unset or `CRANE_QUICK=1`): the 0.02 m riser only, one seed × 12 touchdowns per cell (the start-up, the staircase and two level steps
# after it; a smoke run, too few seeds to compare the controllers); `CRANE_QUICK=0`: 5 seeds × 20 touchdowns.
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
HEIGHTS_M = [0.02] if QUICK else [0.01, 0.02, 0.03]
CONTROLLERS = ("hf", "hfcddpg")
ctx = Context(
    out=Path(tempfile.mkdtemp(prefix="crane_nb04_")),
    quick=QUICK,
    executor=LocalProcessExecutor(max_workers=2),
    seeds=[0] if QUICK else [0, 1, 2, 3, 4],
)

# %% [markdown]
# ## Table 3: joint tracking errors and SAME
# Every (height, controller, seed) run is independent: `walk_comparison` runs the grid on the executor and
# summarises it per cell (mean ± SD of `q_ref − q` per joint, averaged over seeds; SAME = Σ_j |ME_j|).

# %%
t0 = time.perf_counter()
table = walk_comparison(ctx, "stairs", HEIGHTS_M, "height_m")
print(
    f"{sum(len(runs) for c in table['runs'].values() for runs in c.values())} runs in {time.perf_counter() - t0:.1f} s"
)
display(Markdown(report_walk_table(table, PAPER_SAME["stairs"], "stair height [m]")))

# %% [markdown]
# ## Our SAME next to the paper's
# The paper does not give SAME's unit; its values are printed as they are, next to ours in degrees and
# radians. The ratio HFCDDPG / HF compares the size of the improvement independently of the unit.

# %%
rows = []
for value, by_ctrl in table["summary"].items():
    ours = {c: by_ctrl[c]["same_deg"][0] for c in CONTROLLERS}
    ours_rad = {c: by_ctrl[c]["same_rad"] for c in CONTROLLERS}
    paper = {c: PAPER_SAME["stairs"][c][float(value)] for c in CONTROLLERS}
    rows.append(
        f"| {value} | {ours['hf']:.3f}° ({ours_rad['hf']:.4f} rad) | {paper['hf']:.4f} "
        f"| {ours['hfcddpg']:.3f}° ({ours_rad['hfcddpg']:.4f} rad) | {paper['hfcddpg']:.4f} "
        f"| {ours['hfcddpg'] / ours['hf']:.3f} | {paper['hfcddpg'] / paper['hf']:.3f} |"
    )
display(
    Markdown(
        "| height [m] | HF SAME (ours) | HF SAME (paper) | HFCDDPG SAME (ours) | HFCDDPG SAME (paper) "
        "| ratio HFCDDPG/HF (ours) | ratio (paper) |\n|---|---|---|---|---|---|---|\n" + "\n".join(rows)
    )
)

# %% [markdown]
# ## Foot placement, target vs achieved (Fig. 11–12 style)
# Seed 0 of each cell, rerun in this process to get its foothold table (the simulation is deterministic:
# its SAME must equal the table's seed-0 run).

# %%
t0 = time.perf_counter()
fig, axes = plt.subplots(
    len(HEIGHTS_M), 2, figsize=(13, 3.2 * len(HEIGHTS_M)), constrained_layout=True, squeeze=False
)
for row, height in enumerate(HEIGHTS_M):
    for col, ctrl in enumerate(CONTROLLERS):
        spec = WalkSpec(
            terrain="stairs",
            height_m=height,
            controller=ctrl,
            seed=0,
            steps=table["steps"],
            init_noise_rad=table["init_noise_rad"],
        )
        run = simulate_walk(spec)
        tab = run.controller.foothold_table()
        m = run.metrics
        seed0 = next(r for r in table["runs"][f"{height}"][ctrl] if r["seed"] == 0)
        assert np.isclose(m["same_deg"], seed0["same_deg"], rtol=0, atol=1e-9), (m["same_deg"], seed0)
        plot_footholds(
            axes[row, col],
            run.terrain,
            tab["target_xz"],
            tab["achieved_xz"],
            run.controller.config.footholds.tolerance_m,
            title=(
                f"stairs {height} m / {ctrl.upper()}: {'walked' if m['success'] else m['termination']}\n"
                f"foothold |err| {100 * m['foothold_mean_abs_error_m']:.1f} cm, "
                f"misplaced {100 * m['misplaced_fraction']:.0f}%"
            ),
        )
print(f"plot runs in {time.perf_counter() - t0:.1f} s")
plt.show()

# %% [markdown]
# ## Reading the results
# Both controllers use the same planner, swing trajectory and IK; HFCDDPG only adds the corrector's
# bounded increment (|Δ| ≤ 0.05 rad, inside the joint limits) to the swing-leg references. The paper
# reports a lower SAME for HFCDDPG at every height; the table above states in how many of our cells that
# holds; the quick mode (one seed, 12 touchdowns) is too small to judge it — run with
# `CRANE_QUICK=0` (5 seeds × 20 steps, about 20 s on 2 cores with the fast backend) or `crane reproduce` for the numbers.
