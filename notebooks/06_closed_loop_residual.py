# %% [markdown]
# # 06 — The corrector trained in the closed-loop walk (HFCDDPG-CL, beyond the paper)
#
# The paper's corrector (notebook 03) learns offline to move a 2-D deviation to 0 and is then plugged
# into the HF loop. Here the same DDPG machinery (TorchRL's DDPG loss, `SoftUpdate`, replay buffer, a
# `Collector`) trains a swing-leg residual on the walk itself, through a batched TorchRL environment of N
# walks (`crane_rl.closed_loop.residual_env.ResidualWalkEnv`): every 10 ms the policy sees the swing leg's deviation and its
# rate, the swing phase, the speed error and the torso-pitch error, and picks a reference increment that
# passes the same constraint layer (eq. 16–17: |Δ| ≤ 0.05 rad, corrected reference inside the joint
# limits) at every 1 kHz tick. `crane_rl.walking.residual`, `crane_rl.closed_loop.residual_env`, `crane_rl.closed_loop.residual_training`,
# `crane train-residual`.
#
# `CRANE_QUICK=1` (as in the tests): a 300-decision training (a smoke run, no learning to speak of) and
# 8-step walks; otherwise 3000 decisions and 20-step walks. The shipped policy
# (`crane_rl/data/residual_policy.pt`) is `crane train-residual --seed 2 --decisions 30000` (≈ 2.5 min; the
# best of seeds 0–2 by its training curve's last-fifth return).

# %%
import os
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch
from IPython.display import Markdown, display

from crane_rl.closed_loop.residual_training import ResidualTrainConfig, train_residual
from crane_rl.report.plots import plot_footholds
from crane_rl.walking.residual import OBSERVATION_NAMES, load_residual_policy
from crane_rl.walking.walks import WalkSpec, simulate_walk

torch.set_num_threads(1)
QUICK = os.environ.get("CRANE_QUICK", "1") != "0"
DECISIONS = 300 if QUICK else 3000
WALK_STEPS = 8 if QUICK else 20

# %% [markdown]
# ## The shipped policy
# What it was trained with, and what it answers for a few observations (scaled as the network sees
# them; the output is the raw increment before the constraint layer, in rad).

# %%
policy = load_residual_policy()
train_cfg = policy.metadata["train_config"]
print(
    f"seed {policy.metadata['seed']}, {policy.metadata['decisions']} decisions, "
    f"reward: foothold weight {train_cfg['foothold_weight']}, fall penalty {train_cfg['fall_penalty']}, "
    f"actor updates after {train_cfg['actor_starts']} transitions"
)
rows = []
for name in OBSERVATION_NAMES:
    obs = np.zeros(len(OBSERVATION_NAMES))
    obs[OBSERVATION_NAMES.index(name)] = 1.0
    out = policy(obs)
    rows.append(f"| {name} = 1 scale | {out[0]:+.4f} | {out[1]:+.4f} |")
display(Markdown("| observation | Δ hip [rad] | Δ knee [rad] |\n|---|---|---|\n" + "\n".join(rows)))

# %% [markdown]
# ## The environment
# Three walks stepped together, one decision per step; each step's reward comes as named terms
# (tracking, foothold, fall). Here the action is 0 (plain HF), so the walks are HF's.

# %%
from torchrl.envs.utils import check_env_specs

from crane_rl.closed_loop.residual_env import REWARD_TERMS, ResidualWalkEnv, default_config

env = ResidualWalkEnv(default_config(episode_steps=4), num_walkers=3, seed=0)
check_env_specs(env, seed=0)
td = env.reset()
totals = dict.fromkeys(REWARD_TERMS, 0.0)
for _ in range(50):
    td_step, td = env.step_and_maybe_reset(td.set("action", torch.zeros(3, 2)))
    for name in REWARD_TERMS:
        totals[name] += float(td_step["next", "reward_terms", name].sum())
print({k: round(v, 3) for k, v in totals.items()}, "walks ended:", len(env.pop_finished()))

# %% [markdown]
# ## A short training run
# Seeded HF walks on the Table 3/4 terrains; the curve is one row per training walk. In quick mode this
# only shows that the loop runs and writes its files.

# %%
out = Path(tempfile.mkdtemp(prefix="crane_nb06_")) / "run"
cfg = ResidualTrainConfig(
    total_decisions=DECISIONS,
    episode_steps=6,
    learning_starts=min(1000, DECISIONS // 3),
    actor_starts=min(4000, DECISIONS // 2),
)
result = train_residual(cfg, out, progress=False)
curve = result.curve
print({k: result.summary[k] for k in ("decisions", "episodes", "gradient_updates", "falls_during_training")})
fig, ax = plt.subplots(figsize=(8, 3), constrained_layout=True)
ax.plot([r["decisions"] for r in curve], [r["mean_tracking_reward"] for r in curve], "o-")
ax.set_xlabel("decisions")
ax.set_ylabel("mean tracking reward per tick [-]")
ax.set_title("closed-loop residual training (this notebook's short run)")
plt.show()

# %% [markdown]
# ## HF vs HFCDDPG vs HFCDDPG-CL on 0.3 m stones
# One seeded walk each with the shipped policies; foot placement target vs achieved.

# %%
fig, axes = plt.subplots(3, 1, figsize=(11, 8), constrained_layout=True)
for ax, controller in zip(axes, ("hf", "hfcddpg", "hfcddpg-cl"), strict=True):
    run = simulate_walk(
        WalkSpec(
            terrain="stones", step_length_m=0.3, steps=WALK_STEPS, controller=controller, init_noise_rad=0.01
        )
    )
    table = run.controller.foothold_table()
    m = run.metrics
    plot_footholds(
        ax,
        run.terrain,
        table["target_xz"],
        table["achieved_xz"],
        run.controller.config.footholds.tolerance_m,
        title=(
            f"{controller.upper()}: {'walked' if m['success'] else m['termination']}, SAME "
            f"{m['same_deg']:.3f}°, foothold |err| {100 * m['foothold_mean_abs_error_m']:.2f} cm, "
            f"misplaced {100 * m['misplaced_fraction']:.0f}%"
        ),
    )
plt.show()

# %% [markdown]
# ## Reading the results
# In the reproduction with the default walker (`crane reproduce`, 5 seeds × 20 steps per cell, runs
# stopped at the first pull or slip; numbers of a full run) HF already puts every foot within 2 cm of its
# target; the shipped closed-loop residual walks every cell HF walks and lowers whole-run SAME below HF's
# on the 0.3 and 0.4 m stones (0.219 / 0.215° against 0.229 / 0.278°) — by sign cancellation: over the
# foothold steps alone its mean |e| is above HF's in every cell, while the paper's offline corrector's is
# 15–47 % below; over training seeds the residual is fragile (seed 0's policy collapses to 2.2–2.6°). On the legacy walker, whose stance foot pulled on
# the ground, it had lowered SAME in 5 of 7 cells and fixed HF's misplaced feet — a gain that came from the
# unphysical contact.
