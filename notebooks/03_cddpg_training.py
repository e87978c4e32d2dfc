# %% [markdown]
# # 03 — Constrained DDPG on the deviation task (paper §2.3.2, §3.3, §4.2, Fig. 7–9)
#
# The corrector of the paper is trained offline on a small task: the state is the swing leg's
# (hip, knee) joint-angle deviation [rad], the action a joint-angle increment [rad], the target a
# deviation of 0. **CDDPG** puts the constraint layer of eq. 16–17 at the actor's output (increment
# limited to ±Δq_max, next state limited to the deviation box), with exploration noise *before* the
# layer. The **conventional** baseline uses the same networks without the layer and terminates the
# episode on a violation.
#
# Quick mode (default, < 90 s): one seed per method on training state 1 with a small budget.
# `CRANE_QUICK=0` runs the Fig. 7–9 grid (2 methods × 4 states × 5 seeds, 5000 steps, 2 processes);
# `CRANE_FIG7_DIR=<folder>` reuses a grid written by
# `crane train-grid --out <folder>` (the runs are resumed, not retrained).

# %%
import os
import tempfile

import matplotlib.pyplot as plt
import numpy as np
import torch
from torchrl.envs.utils import check_env_specs

from crane_rl.experiments.training_experiment import (
    SerialExecutor,
    aggregate,
    plot_ratios,
    plot_reward_curves,
    plot_state_transitions,
    run_grid,
)
from crane_rl.learning.constraint_layer import constrain_increment_np
from crane_rl.learning.corrector import load_corrector
from crane_rl.learning.deviation_env import DeviationEnv, DeviationEnvConfig
from crane_rl.learning.training import TrainConfig, train

torch.set_num_threads(1)
QUICK = os.environ.get("CRANE_QUICK", "1") != "0"
GRID_DIR = os.environ.get("CRANE_FIG7_DIR")
OUT = tempfile.mkdtemp(prefix="crane_nb03_") if QUICK else os.path.abspath("runs/fig7")

# %% [markdown]
# ## The environment
# Default task: |e_max| = (0.3, 0.4) rad and the deviation box is ±e_max, so initial states reach the
# limit itself — the case where the constraint matters. In-box rewards lie in [0, 1]; a violation
# scores −30 (= episode length), so violating is never rewarding.

# %%
cfg = DeviationEnvConfig()
env = DeviationEnv(cfg, batch_size=8, seed=0)
check_env_specs(env)
low, high = cfg.bounds()
print(
    "deviation box [rad]:", low, high, " Δq_max [rad]:", cfg.dq_max_rad, " episode:", cfg.max_steps, "steps"
)

# %% [markdown]
# The constraint layer in the (hip, knee) plane: proposed increments from states near the corner
# of the box, and what the layer lets through.

# %%
rng = np.random.default_rng(0)
s = rng.uniform(low * 0.9, high * 0.9, (40, 2))
a = rng.normal(0.0, 0.08, (40, 2))
a_c = constrain_increment_np(s, a, np.asarray(cfg.dq_max_rad), low, high)
fig, ax = plt.subplots(figsize=(5, 5))
ax.add_patch(plt.Rectangle(low, *(high - low), fill=False, color="k", label="deviation box"))
ax.quiver(
    s[:, 0],
    s[:, 1],
    a[:, 0],
    a[:, 1],
    angles="xy",
    scale_units="xy",
    scale=1,
    color="C3",
    alpha=0.5,
    label="proposed",
)
ax.quiver(
    s[:, 0],
    s[:, 1],
    a_c[:, 0],
    a_c[:, 1],
    angles="xy",
    scale_units="xy",
    scale=1,
    color="C0",
    label="after eq. 16-17",
)
ax.set_xlabel("hip deviation [rad]")
ax.set_ylabel("knee deviation [rad]")
ax.set_aspect("equal")
ax.legend(loc="lower left", fontsize="small")
assert np.all(s + a_c >= low - 1e-12) and np.all(s + a_c <= high + 1e-12)

# %% [markdown]
# ## Training (Fig. 7)

# %%
if QUICK and GRID_DIR is None:
    quick = dict(
        hidden=(32, 32),
        updates_per_step=1.0,
        actor_lr=3e-3,
        critic_lr=3e-3,
        warmup_steps=200,
        learning_starts=200,
        batch_size=64,
    )
    runs = []
    for method in ("cddpg", "ddpg"):
        res = train(
            TrainConfig(method=method, state=1, seed=0, total_steps=2000, **quick),
            os.path.join(OUT, method),
            progress=False,
        )
        runs.append({"summary": res.summary, "curve": res.curve})
    agg = aggregate([r["summary"] for r in runs])
    policy = {m: os.path.join(OUT, m, "policy.pt") for m in ("cddpg", "ddpg")}
else:
    grid = run_grid(
        seeds=range(5),
        total_steps=5000,
        out_dir=GRID_DIR or OUT,
        executor=None if GRID_DIR is None else SerialExecutor(),
    )
    runs, agg = grid.runs, grid.aggregate
    print(grid.table())
    policy = {m: os.path.join(GRID_DIR or OUT, f"{m}_s1_seed0", "policy.pt") for m in ("cddpg", "ddpg")}

for r in runs:
    s_ = r["summary"]
    print(
        f"{s_['method']:>5} state {s_['state']} seed {s_['seed']}: steps_to_converge={s_['steps_to_converge']}, "
        f"max reward={s_['max_reward']:.2f}, violations={s_['violations_during_training']}"
    )
print(runs[0]["summary"]["convergence_definition"])
assert all(r["summary"]["violations_during_training"] == 0 for r in runs if r["summary"]["method"] == "cddpg")

# %%
states = sorted({r["summary"]["state"] for r in runs})
fig, axes = plt.subplots(1, len(states), figsize=(5 * len(states), 4), squeeze=False)
for ax, state in zip(axes[0], states, strict=True):
    plot_reward_curves(ax, runs, state)
fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=2)
fig.tight_layout()

# %%
if len(states) == 4 and "ratio" in agg[1]:
    fig, ax = plt.subplots(figsize=(6, 4))
    plot_ratios(ax, agg)

# %% [markdown]
# ## State transitions under the trained correctors (Fig. 8–9)
# The exported policy is loaded as a numpy function (weights only), exactly as the walking loop will
# use it: `increment = corrector(deviation)`.

# %%
fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
for ax, method in zip(axes, ("cddpg", "ddpg"), strict=True):
    corrector = load_corrector(policy[method])
    plot_state_transitions(ax, corrector, [0.28, 0.38], steps=cfg.max_steps, label=method, low=low, high=high)
    ax.set_title(f"{method.upper()} from (0.28, 0.38) rad")
fig.tight_layout()
